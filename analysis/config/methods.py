"""Validated, frozen settings of the analysis methods (units in every field name and docstring).

:mod:`analysis.config.params` holds the *vehicle and controller* (the TOML configuration); this module
holds the settings of the numeric methods that analyse them: the region-of-attraction estimate
(:class:`ROASettings`), the nonlinear cross-check of the linear margins (:class:`CrossCheckSettings`)
the dimensions of the built-in reference paths (:class:`PathDimensions`) and the gain tuner
(:class:`TuneSettings`). The dataclass defaults
are the only place the default numbers are written; module-level names elsewhere (e.g.
``analysis.config.paths.C_RADIUS_M``) are read from a default instance.

Every field is declared with :func:`analysis.config.params._p` (unit, meaning, allowed range) and
checked in ``__post_init__`` by :func:`analysis.config.params._check_number`, so a bad value raises a
one-line :class:`~analysis.errors.ConfigError` naming the field, the value, the range and the unit.
Change a setting with :func:`dataclasses.replace`, which validates again.

Examples
--------
>>> ROASettings().grid, ROASettings(grid=5).grid
(21, 5)
>>> ROASettings(grid=100000)
Traceback (most recent call last):
...
analysis.errors.ConfigError: roa.grid = 100000: must be an integer in [3, 201] points
>>> PathDimensions().c_radius_m
15.5
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

from analysis.config.params import _check_number, _p, _range_text
from analysis.errors import ConfigError

__all__ = ["BifurcationSettings", "CrossCheckSettings", "ParetoSettings", "PathDimensions", "ProofSettings",
           "ROASettings", "RobustnessSettings", "TuneSettings", "method_settings_reference"]


def _s(default: Any, *args: Any, **kwargs: Any) -> Any:
    """A setting with its ``default``; the other arguments are :func:`analysis.config.params._p`'s."""
    return field(default=default, metadata=_p(*args, **kwargs).metadata)


def _choices_text(choices: tuple) -> str:
    """``'max or mean'``; booleans as TOML spells them (``true or false``)."""
    return " or ".join(str(c).lower() if isinstance(c, bool) else str(c) for c in choices)


def _validate(obj: Any, prefix: str) -> None:
    """Check every field of the frozen dataclass ``obj`` against its metadata (a range, or ``choices``);
    store the normalised value."""
    for f in fields(obj):
        value = getattr(obj, f.name)
        if "choices" in f.metadata:
            ch = f.metadata["choices"]
            if value not in ch or (isinstance(ch[0], bool) and not isinstance(value, bool)):
                raise ConfigError(f"{prefix}.{f.name} = {value!r}: choose {_choices_text(ch)}")
            continue
        object.__setattr__(obj, f.name, _check_number(f"{prefix}.{f.name}", value, f.metadata))


@dataclass(frozen=True)
class ROASettings:
    """Settings of the region-of-attraction estimate (:func:`analysis.roa.estimate.estimate_roa`).

    The simulations run on a straight line or circle of ``path_length_m``, from initial error states
    placed ``start_s_m`` after its start, resampled every ``path_ds_m`` (finer than the configured
    0.01 m: on the circle each reference-point step turns theta_ref by kappa ds, and at 0.01 m that
    quantisation alone keeps psi_1 rippling by ~1e-2 rad) with a search window of ``window_points``
    (2 m of arc). A completed run *converged* if its final ``e_y`` and every angle differ from the
    reference end by less than ``converged_tol_m`` and ``converged_tol_rad``.

    Raises
    ------
    ConfigError
        A field outside its range, or ``start_s_m >= path_length_m``.
    """

    grid: int = _s(21, "points", "points per side of each 2-D slice grid", 3, 201, kind=int)
    samples: int = _s(400, "states", "random initial states, half in a box, half inside the Lyapunov estimate",
                      2, 100000, kind=int)
    seed: int = _s(0, "-", "random seed of the sampling and of the NLP starts", 0, 2**32 - 1, kind=int)
    starts: int = _s(24, "starts", "IPOPT starts per Lyapunov-level NLP", 1, 1000, kind=int)
    verify_samples: int = _s(40000, "samples", "dense-sampling verification size of the Lyapunov level", 100, 10**7,
                             kind=int)
    converged_tol_m: float = _s(2e-3, "m", "largest final |e_y| difference to the reference end of a converged run",
                                0.0, 1.0, lo_open=True)
    converged_tol_rad: float = _s(1e-2, "rad", "largest final angle difference to the reference end of a converged run",
                                  0.0, math.pi, lo_open=True)
    path_length_m: float = _s(100.0, "m", "length of the simulated line or circle", 0.0, 10000.0, lo_open=True)
    start_s_m: float = _s(0.5, "m", "arc length of the reference pose of the initial states", 0.0, 100.0)
    path_ds_m: float = _s(0.002, "m", "resampling step of the simulated path", 0.001, 10.0)
    window_points: int = _s(1000, "points", "forward search window of the reference-point rule", 2, 100000, kind=int)

    def __post_init__(self) -> None:
        _validate(self, "roa")
        if self.start_s_m >= self.path_length_m:
            raise ConfigError(f"roa.start_s_m = {self.start_s_m!r}: must be below roa.path_length_m = "
                              f"{self.path_length_m:g} m")

    @property
    def converged_tol(self) -> tuple[float, float]:
        """``(converged_tol_m, converged_tol_rad)``: the convergence tolerance (m, rad)."""
        return self.converged_tol_m, self.converged_tol_rad


@dataclass(frozen=True)
class ProofSettings:
    """Settings of the interval-arithmetic region-of-attraction proof (:func:`analysis.roa.interval.certify.certify`).

    Two budgets. With ``max_boxes = 0`` the proof is bounded by wall time alone: ``budget_s`` is split,
    ``select_fraction`` of it scores the Lyapunov candidates, then the float branch and bound gets
    ``search_fraction`` of what is left and the arb re-proof the rest (alternating while time is left),
    so the proved level depends on the machine and its load. With ``max_boxes > 0`` the float branch and
    bound evaluates at most that many boxes and the arb re-proof then takes every accepted box inside
    the level: the certificate is the same on any machine, for any ``workers``, and ``budget_s`` is only a
    safety limit (a certificate it cut short says so: ``budget.stopped_by = "time"``). A box still
    unproved at ``min_rel`` times its distance from ``x*`` (in ``sqrt V``) caps the level.

    Raises
    ------
    ConfigError
        A field outside its range, or an unknown ``lyapunov`` choice.
    """

    budget_s: float = _s(120.0, "s", "wall-time budget of one proof (a safety limit when max_boxes > 0)", 1.0, 86400.0)
    max_boxes: int = _s(0, "boxes", "box-count budget of the float branch and bound, which makes the proof "
                        "reproducible; 0: the wall-time budget alone", 0, 10**8, kind=int)
    workers: int = _s(2, "processes", "worker processes of the branch and bound and of the arb re-proof", 1, 64,
                      kind=int)
    min_rel: float = _s(1e-3, "-", "smallest box half-width, relative to its sqrt(V) distance from x*", 1e-6, 0.5)
    select_fraction: float = _s(0.1, "-", "share of the budget spent scoring the Lyapunov candidates", 0.0, 0.9)
    search_fraction: float = _s(0.35, "-", "share of the remaining budget for the float branch and bound", 0.05, 0.95)
    arb_depth: int = _s(3, "bisections", "bisections the arb re-proof may apply to a box the float filter accepted",
                        0, 10, kind=int)
    select_samples: int = _s(50000, "samples", "sampled states per Lyapunov candidate when scoring", 100, 10**7,
                             kind=int)
    seed: int = _s(0, "-", "seed of the candidate scoring", 0, 2**32 - 1, kind=int)
    lyapunov: str = field(default="auto", metadata=dict(unit="-", doc="Lyapunov candidate: 'auto' (the best-scored "
                          "of analysis.roa.interval.lyapunov.candidates) or 'identity' (Q = I only)",
                          choices=("auto", "identity")))

    def __post_init__(self) -> None:
        _validate(self, "proof")


@dataclass(frozen=True)
class CrossCheckSettings:
    """Settings of the nonlinear cross-check of the linear margins (:func:`analysis.linear.crosscheck.crosscheck`).

    The curvature runs use a path step ``turn_path_ds_m`` and window ``turn_window_points`` (2 m): on
    chords of an arc the reference pose ripples by the sagitta ds^2 / (8 R) = 8e-7 m at 0.01 m, a floor
    near the 1e-5 m perturbation; 8e-9 m at 0.001 m. Settling for ``settle_s`` (the slow pair decays at
    ~0.01 1/s in the Euler simulation: 1500 s leave ~3e-7 of the start error) must leave ``e_y``
    moving by at most ``settled_tol_m`` over the last 20 s (measured 6.5e-9 m, the chord ripple).

    Raises
    ------
    ConfigError
        A field outside its range.
    """

    arc_start_m: float = _s(0.5, "m", "arc length at which the runs start, so that the reference pose lies inside "
                            "the path", 0.0, 100.0, lo_open=True)
    settle_s: float = _s(1500.0, "s", "simulated time for the nominal loop to settle into the simulator's steady turn",
                         100.0, 1e5)
    turn_path_ds_m: float = _s(0.001, "m", "path step of the curvature runs", 0.001, 10.0)
    turn_window_points: int = _s(2000, "points", "reference-point search window of the curvature runs", 2, 100000,
                                 kind=int)
    settled_tol_m: float = _s(1e-7, "m", "largest e_y movement over the last 20 s of settling", 0.0, 1e-3,
                              lo_open=True)
    grid_points: int = _s(12, "gains", "gains tested (geometric grid from 1 to 1.5x the Euler-linear limit) before "
                          "a simulated gain limit is bisected", 2, 1000, kind=int)
    verify_points: int = _s(24, "gains", "gains between the bisected limit (x1.01) and the far end that must all "
                            "diverge", 1, 1000, kind=int)
    horizon_s: float = _s(240.0, "s", "simulated time of each run (growth rates fitted on 20 s windows)", 50.0, 1e5)
    e_y0_m: float = _s(1e-5, "m", "initial lateral offset of the perturbed runs", 0.0, 1.0, lo_open=True)
    iters: int = _s(12, "steps", "bisection steps on each gain limit", 1, 60, kind=int)

    def __post_init__(self) -> None:
        _validate(self, "crosscheck")


@dataclass(frozen=True)
class TuneSettings:
    """Settings of the gain tuner (:func:`analysis.studies.tune.tune`; method in its module docstring).

    ``budget`` counts simulated gain sets (each on every path); its upper bound keeps a search within
    the machine (each set costs four full runs; 1e5 sets take hours on two cores, not terabytes).

    Raises
    ------
    ConfigError
        A field outside its range, or ``rmse_stat`` other than ``"max"`` / ``"mean"``.
    """

    budget: int = _s(200, "gain sets", "gain sets to simulate, each on every built-in path", 1, 100000, kind=int)
    seed: int = _s(0, "-", "seed of every random draw", 0, 2**32 - 1, kind=int)
    sigma: float = _s(0.02, "1/s", "linear filter: required decay rate, max Re lambda <= -sigma", 0.0, 10.0)
    rmse_tol: float = _s(0.01, "-", "relative RMSE band within which the smaller max |psi| wins", 0.0, 1.0)
    global_fraction: float = _s(0.6, "-", "share of the budget drawn by the global Latin-hypercube stage", 0.0, 1.0,
                                lo_open=True)
    rounds: int = _s(4, "rounds", "local refinement rounds", 0, 100, kind=int)
    n_parents: int = _s(4, "gain sets", "best gain sets perturbed in each local round", 1, 1000, kind=int)
    rmse_stat: str = field(default="max", metadata=dict(unit="-", doc="aggregate of RMSE_y over the curved paths: "
                                                        "max or mean", choices=("max", "mean")))

    def __post_init__(self) -> None:
        _validate(self, "tune")

    @classmethod
    def with_overrides(cls, settings: "TuneSettings | None" = None, **overrides: Any) -> "TuneSettings":
        """``settings`` (default: the defaults) with the non-``None`` keyword ``overrides`` applied, validated."""
        from dataclasses import replace

        base = settings if settings is not None else cls()
        return replace(base, **{k: v for k, v in overrides.items() if v is not None})


@dataclass(frozen=True)
class ParetoSettings:
    """Settings of the multi-objective gain search (:func:`analysis.studies.pareto.pareto_front`).

    NSGA-II (pymoo) over the log-gains: ``population`` gain sets per generation, ``generations``
    generations (the start, the configuration's own gains, is seeded into the first). The simulated
    e_y basin of every feasible set is bisected: ``scan`` geometric offsets up to ``basin_max_m``,
    then ``bisect`` halvings of the bracket of the first failure.

    Raises
    ------
    ConfigError
        A field outside its range.
    """

    population: int = _s(24, "gain sets", "gain sets per NSGA-II generation", 4, 1000, kind=int)
    generations: int = _s(10, "generations", "NSGA-II generations", 1, 1000, kind=int)
    seed: int = _s(0, "-", "seed of NSGA-II", 0, 2**32 - 1, kind=int)
    zeta_min: float = _s(0.1, "-", "least damping ratio of every mode, straight line and the paper's circle", 0.0, 1.0)
    delay_margin_min_s: float = _s(0.2, "s", "least delay margin at the steering input", 0.0, 100.0)
    basin_max_m: float = _s(2.0, "m", "largest sideways offset tried for the simulated e_y basin", 0.01, 10.0)
    scan: int = _s(10, "offsets", "geometric offsets from 1 mm to basin_max_m before the bisection", 2, 100, kind=int)
    bisect: int = _s(7, "halvings", "bisection steps on the bracket of the first failing offset", 0, 50, kind=int)
    stress: bool = field(default=True, metadata=dict(unit="-", choices=(True, False), doc="constraint: the "
                         "curvature-step circle and the 0.25 m sideways start complete (analysis.studies.stress)"))
    preview_max_m: float = _s(16.0, "m", "bsrvh-ff: the curvature preview bsrvh.kappa_preview_m is searched in "
                              "[0, preview_max_m] (0: not searched)", 0.0, 100.0)
    prove: int = _s(4, "gain sets", "front points given an interval proof (the 'ct' model, straight line)",
                    0, 100, kind=int)
    proof_budget_s: float = _s(20.0, "s", "wall-time budget of each proof", 1.0, 3600.0)

    def __post_init__(self) -> None:
        _validate(self, "pareto")


@dataclass(frozen=True)
class RobustnessSettings:
    """Settings of the robustness analysis (:mod:`analysis.studies.robustness`, ``bsrvh robustness``).

    The linear envelope scans ``scan_points`` values of the factor over its range, from the nominal value
    outwards, and bisects the first loss of stability ``bisect`` times; the simulated limit bisects the sign of
    the fitted growth rate (:func:`analysis.linear.crosscheck.growth_rate`) of runs ``horizon_s`` long from a
    ``e_y0_m`` offset on the straight line. The Monte Carlo runs ``runs`` simulations per factor value and path,
    each from the path start displaced sideways by a Gaussian ``mc_e_y0_sigma_m``, with seeded sensing noise.

    Raises
    ------
    ConfigError
        A field outside its range.
    """

    scan_points: int = _s(24, "values", "factor values of the linear scan on each side of the nominal", 3, 500,
                          kind=int)
    bisect: int = _s(24, "halvings", "bisection steps of each linear limit", 1, 60, kind=int)
    sim_bisect: int = _s(10, "halvings", "bisection steps of each simulated limit", 1, 40, kind=int)
    horizon_s: float = _s(240.0, "s", "simulated time of each run of the simulated limit", 50.0, 1e4)
    e_y0_m: float = _s(1e-5, "m", "initial lateral offset of the simulated-limit runs", 0.0, 1.0, lo_open=True)
    pade_order: int = _s(6, "-", "order of the Pade approximant of the steering delay in state-space work", 1, 20,
                         kind=int)
    runs: int = _s(1000, "runs", "Monte Carlo runs per factor value and path (0: no Monte Carlo)", 0, 100000,
                   kind=int)
    mc_e_y0_sigma_m: float = _s(0.001, "m", "standard deviation of the sideways start offset of a Monte Carlo run",
                                0.0, 1.0)
    seed: int = _s(0, "-", "seed of the Monte Carlo start offsets and sensing noise", 0, 2**31 - 1, kind=int)

    def __post_init__(self) -> None:
        _validate(self, "robustness")


@dataclass(frozen=True)
class BifurcationSettings:
    """Settings of the bifurcation analysis (:mod:`analysis.nonlinear.bifurcation`, ``bsrvh bifurcation``).

    The equilibrium branch and the orbit continuation use ``points`` values of the parameter over its range; each
    periodic orbit is found by single shooting with CVODES at tolerance ``shoot_tol``. The basin map behind the
    orbit figure simulates ``map_grid`` x ``map_grid`` starts in the (e_y, e_theta) plane (the runs of
    ``bsrvh roa``). Where the orbit around the equilibrium ends in a fold of cycles, pseudo-arclength continuation
    (:mod:`analysis.nonlinear.arclength`) takes up to ``arclength_steps`` points through it.

    Raises
    ------
    ConfigError
        A field outside its range.
    """

    points: int = _s(41, "values", "parameter values of the branch and of the orbit continuation", 3, 400, kind=int)
    shoot_tol: float = _s(1e-10, "-", "CVODES tolerance of the shooting (Newton stops at 100 times it)", 1e-14, 1e-4)
    map_grid: int = _s(41, "points", "starts per side of the basin map in (e_y, e_theta)", 3, 201, kind=int)
    basin_horizon_s: float = _s(600.0, "s", "simulated time of each continuous-time basin run", 50.0, 1e4)
    arclength_steps: int = _s(60, "points", "pseudo-arclength points through a fold of cycles (0: bisect only)", 0,
                              1000, kind=int)

    def __post_init__(self) -> None:
        _validate(self, "bifurcation")


def _turn_room(name: str, turn_deg: float, radius_m: float, clothoids: float, clothoid_m: float) -> None:
    """Raise unless the arc of a turn, ``radians(turn_deg) radius_m - clothoids clothoid_m``, is positive."""
    room = math.radians(turn_deg) * radius_m
    if room - clothoids * clothoid_m <= 0.0:
        raise ConfigError(f"paths.clothoid_m = {clothoid_m!r}: must be below {room / clothoids:.4g} m, where the "
                          f"{name}'s clothoids take its whole turn")


@dataclass(frozen=True)
class PathDimensions:
    """Dimensions of the built-in reference paths (:func:`analysis.config.paths.builtin_path`; docs/paths.md).

    The radii come from the on-axle equilibrium ``psi_2 = atan(L_2 / R_2)`` set to Table 2's BS-RVH
    ``|psi_2|max``: S-curve 8.82 deg, circular 9.16 deg, figure-eight 5.58 deg (with L_2 = 2.50 m).
    Every curvature transition of every path is one clothoid of ``clothoid_m``.

    Raises
    ------
    ConfigError
        A field outside its range, or clothoids that take a whole turn.
    """

    straight_length_m: float = _s(60.0, "m", "length of the straight path", 0.0, 10000.0, lo_open=True)
    clothoid_m: float = _s(12.0, "m", "length of every clothoid (curvature transition) of every path", 0.0, 1000.0,
                           lo_open=True)
    s_radius_m: float = _s(16.1, "m", "arc radius of the S-curve", 0.0, 10000.0, lo_open=True)
    c_radius_m: float = _s(15.5, "m", "arc radius of the circular path", 0.0, 10000.0, lo_open=True)
    f_radius_m: float = _s(25.6, "m", "lobe radius of the figure-eight", 0.0, 10000.0, lo_open=True)
    s_turn_deg: float = _s(90.0, "deg", "turn of each S-curve arc", 0.0, 180.0, lo_open=True)
    s_lead_m: float = _s(15.0, "m", "straight lead-in and lead-out of the S-curve", 0.0, 10000.0, lo_open=True)
    c_turn_deg: float = _s(360.0, "deg", "total turn of the circular path", 0.0, 360.0, lo_open=True)
    c_lead_m: float = _s(10.0, "m", "straight lead-in of the circular path", 0.0, 10000.0, lo_open=True)
    f_half_angle_deg: float = _s(45.0, "deg", "half-angle between the figure-eight's two diagonals", 0.0, 90.0,
                                 lo_open=True, hi_open=True)

    def __post_init__(self) -> None:
        _validate(self, "paths")
        _turn_room("s-curve", self.s_turn_deg, self.s_radius_m, 1.0, self.clothoid_m)
        _turn_room("circular path", self.c_turn_deg, self.c_radius_m, 0.5, self.clothoid_m)
        _turn_room("figure-eight", 180.0 + 2.0 * self.f_half_angle_deg, self.f_radius_m, 1.0, self.clothoid_m)


def method_settings_reference() -> list[dict[str, Any]]:
    """Every method setting with its default, unit, allowed range and meaning (for docs and tests).

    Examples
    --------
    >>> row = method_settings_reference()[0]
    >>> row["key"], row["default"], row["allowed"]
    ('roa.grid', 21, '[3, 201] points')
    """
    rows = []
    for prefix, cls in (("roa", ROASettings), ("crosscheck", CrossCheckSettings), ("paths", PathDimensions),
                        ("tune", TuneSettings), ("proof", ProofSettings), ("pareto", ParetoSettings),
                        ("robustness", RobustnessSettings),
                        ("bifurcation", BifurcationSettings)):
        for f in fields(cls):
            allowed = (_choices_text(f.metadata["choices"]) if "choices" in f.metadata else _range_text(f.metadata))
            rows.append(dict(key=f"{prefix}.{f.name}", cls=cls.__name__, field=f.name, default=f.default,
                             unit=f.metadata["unit"], allowed=allowed, meaning=f.metadata["doc"]))
    return rows
