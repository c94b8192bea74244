"""How much of each un-modelled effect the law survives: linear envelopes and simulated limits per factor.

A *factor* is one effect the paper leaves untested (its conclusion), applied to the one closed-loop
model (:class:`analysis.model.closed_loop.ClosedLoop`) and to the simulator through the configuration:

============  =====  ==========================================================================
factor        unit   what is varied (everything else nominal)
============  =====  ==========================================================================
``offset``    m      hitch offset ``a``, the same on every hitch, both signs (``vehicle.hitch_offsets_m``)
``lag``       s      first-order steering lag ``tau_delta`` (``actuator.steering_lag_s``)
``delay``     s      pure steering delay ``T_d`` (``actuator.steering_delay_s``)
``speed``     m/s    reversing speed ``|v0|``, both directions from the nominal (``run.v0_m_s``)
``mismatch``  -      speed the law assumes over the true speed, both sides of 1 (``speed.law_speed_ratio``)
``slip``      deg    lateral slip angle, the same on every axle, both signs (``slip.angle_deg``; Monte Carlo:
                     the bound of a per-run random slip, ``slip.random_deg``)
``noise``     -      sensing noise (Monte Carlo only, :mod:`analysis.studies.montecarlo`)
``profile``   -      time-varying speed v0(t) (Monte Carlo only; ``[speed]`` profile and amplitude)
============  =====  ==========================================================================

For a factor and a configuration, :func:`linear_envelope` scans the factor from its nominal value outwards
(both sides for ``offset`` and ``speed``) at the straight line and at ``kappa = +-1/15.5``, records the
largest real part of the closed-loop eigenvalues, the least damping ratio and the delay margin against the
factor, and bisects the first value at which the loop stops being Hurwitz (or loses its unsaturated
equilibrium): the *linear limit*. The delay factor is exact: its linear limit is the delay margin of the
loop broken at the steering input with ``e^{-sT}`` (:func:`analysis.linear.margins.margins`), and the scan
shows the state-space loop closed through a Pade approximant of order ``RobustnessSettings.pade_order``
(:func:`pade_closed_loop`), whose own Hurwitz limit is reported beside it.

:func:`simulated_limit` bisects the same limit in the nonlinear simulator on the straight line: a run from a
``1e-5`` m offset is stable when the fitted growth rates of ``|e_y|`` and of the steering are negative
(:func:`analysis.linear.crosscheck.growth_rate`, the margins cross-check's criterion).

Examples
--------
>>> from analysis.config.params import load_config
>>> env = linear_envelope(load_config(), "lag", kappa=0.0)
>>> round(env.limits["upper"], 3)
0.393
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from analysis.config.methods import RobustnessSettings
from analysis.config.params import Config
from analysis.errors import ConfigError

__all__ = ["FACTORS", "Factor", "LinearEnvelope", "SimulatedLimit", "factor_config", "linear_envelope",
           "linear_point", "pade_closed_loop", "simulated_limit"]


@dataclass(frozen=True)
class Factor:
    """A robustness factor: its unit, meaning, range and whether it is varied on both sides of the nominal."""

    name: str
    unit: str
    meaning: str
    two_sided: bool
    envelope: bool  # has a stability limit (False: Monte Carlo only)


FACTORS: dict[str, Factor] = {
    "offset": Factor("offset", "m", "hitch offset a on every hitch (> 0 behind the axle ahead)", True, True),
    "lag": Factor("lag", "s", "first-order steering lag tau_delta", False, True),
    "delay": Factor("delay", "s", "pure steering delay T_d", False, True),
    "speed": Factor("speed", "m/s", "reversing speed |v0|", True, True),
    "mismatch": Factor("mismatch", "-", "speed the law assumes over the true speed", True, True),
    "slip": Factor("slip", "deg", "lateral slip angle on every axle (Monte Carlo: bound of a random one)", True, True),
    "noise": Factor("noise", "-", "sensing noise: hitch angles sigma_psi (deg) or position sigma_pos (m)", False,
                    False),
    "profile": Factor("profile", "-", "time-varying speed v0(t): profile and amplitude (period 60 s)", False, False),
}


#: Factors whose straight-line equilibrium is not the origin (the chain crabs under slip): their simulated runs
#: start from the simulator's settled state and are measured as differences to it, as the curvature runs of the
#: margins cross-check.
MOVES_EQUILIBRIUM = ("slip",)


def _factor(name: str) -> Factor:
    if name not in FACTORS:
        raise ConfigError(f"--factor {name!r}: unknown factor; choose one of {', '.join(FACTORS)}")
    return FACTORS[name]


def factor_range(cfg: Config, name: str) -> tuple[float, float, float]:
    """``(low, nominal, high)`` of a factor for ``cfg``: the values the scans may reach, in the factor's unit.

    ``offset``: ``+-0.95 min L_i`` (the law's ``1 + a cos(psi) / L`` must stay positive); ``lag`` and ``delay``:
    ``[0, 2]`` s; ``speed``: ``[0.02, 5]`` m/s; ``mismatch``: ``[0.2, 5]``; ``slip``: ``+-20`` deg.
    """
    if name == "offset":
        a = 0.95 * min(cfg.vehicle.L_m)
        return -a, 0.0, a
    if name in ("lag", "delay"):
        return 0.0, 0.0, 2.0
    if name == "speed":
        return 0.02, abs(cfg.run.v0_m_s), 5.0
    if name == "mismatch":
        return 0.2, 1.0, 5.0
    if name == "slip":
        return -20.0, 0.0, 20.0
    raise ConfigError(f"--factor {name!r}: has no stability envelope (Monte Carlo only)")


def factor_config(cfg: Config, name: str, value: float) -> Config:
    """``cfg`` with factor ``name`` set to ``value`` (its unit; the delay is rounded to whole Euler steps).

    Examples
    --------
    >>> from analysis.config.params import load_config
    >>> factor_config(load_config(), "offset", 0.3).vehicle.hitch_offsets_m
    (0.3, 0.3)
    """
    _factor(name)
    v = float(value)
    if name == "offset":
        return cfg.with_overrides({"vehicle": {"hitch_offsets_m": [v] * cfg.N}})
    if name == "lag":
        return cfg.with_overrides({"actuator": {"steering_lag_s": max(v, cfg.run.dt_s) if v > 0 else 0.0}})
    if name == "delay":
        return cfg.with_overrides({"actuator": {"steering_delay_s": round(v / cfg.run.dt_s) * cfg.run.dt_s}})
    if name == "speed":
        return cfg.with_overrides({"run": {"v0_m_s": -v if cfg.run.reverse else v}})
    if name == "mismatch":
        return cfg.with_overrides({"speed": {"law_speed_ratio": v}})
    if name == "slip":
        return cfg.with_overrides({"slip": {"angle_deg": [v] * (cfg.N + 1)}})
    raise ConfigError(f"--factor {name!r}: is applied per Monte Carlo run (analysis.studies.montecarlo)")


def pade_closed_loop(lin, delay_s: float, order: int) -> np.ndarray:
    """The closed loop ``A`` of ``lin`` with the steering command delayed by a Pade approximant (state-space).

    ``x' = A_ol x + B y``, ``y = pade(T, order) [K x]``: states ``(x, z)`` with the approximant's
    realisation ``(A_p, B_p, C_p, D_p)`` (python-control ``pade`` and ``tf2ss``).
    """
    import control

    if delay_s <= 0.0:
        return lin.A
    num, den = control.pade(float(delay_s), int(order))
    p = control.tf2ss(num, den)
    Ap, Bp, Cp, Dp = (np.asarray(m, dtype=float) for m in (p.A, p.B, p.C, p.D))
    A_ol, B, K = lin.A_ol, lin.B, lin.K
    top = np.hstack([A_ol + B @ (Dp @ K), B @ Cp])
    bottom = np.hstack([Bp @ K, Ap])
    return np.vstack([top, bottom])


def _damping_min(eig: np.ndarray) -> float:
    mag = np.abs(eig)
    ok = mag > 0
    return float(np.min(-eig.real[ok] / mag[ok])) if ok.any() else float("nan")


def _euler_radius(model, lin, kappa: float, delay_steps: int = 0) -> float:
    """Spectral radius of the simulator's Euler map linearised at the equilibrium, with ``delay_steps`` whole
    steps of command delay (the delay line's states appended); negative when the dominant eigenvalue is real
    and negative (a flip: the Euler step cannot follow a pole faster than ``2 / dt``)."""
    x = np.array(lin.equilibrium.x, dtype=float)
    if delay_steps == 0:
        ev = np.linalg.eigvals(model.euler_jacobian(x, kappa))
        top = ev[np.argmax(np.abs(ev))]
        return float(abs(top)) * (-1.0 if top.real < 0 and abs(top.imag) < 1e-9 else 1.0)
    n, d = lin.A.shape[0], int(delay_steps)
    dt = model.cfg.run.dt_s
    M = np.zeros((n + d, n + d))  # x(k+1) = (I + dt A_ol) x + dt B u(k - d); the line shifts K x(k) along
    M[:n, :n] = np.eye(n) + dt * lin.A_ol
    M[:n, n + d - 1:n + d] = dt * lin.B
    M[n, :n] = lin.K.ravel()
    for j in range(1, d):
        M[n + j, n + j - 1] = 1.0
    ev = np.linalg.eigvals(M)
    top = ev[np.argmax(np.abs(ev))]
    return float(abs(top)) * (-1.0 if top.real < 0 and abs(top.imag) < 1e-9 else 1.0)


def linear_point(cfg: Config, name: str, value: float, kappa: float = 0.0,
                 settings: RobustnessSettings | None = None) -> dict:
    """Linear figures at one factor value: ``hurwitz``, ``max_re`` (1/s), ``damping_min`` and ``delay_margin_s``.

    ``euler_radius`` is the spectral radius of the simulator's Euler map linearised at the same equilibrium
    (``euler_stable``: below 1), the discrete counterpart the simulated limit should approach. ``note`` is empty,
    or says why there is no linearisation (no unsaturated equilibrium). For the delay, ``max_re`` and
    ``hurwitz`` are those of the Pade loop, ``delay_margin_s`` what is left of the exact one, and the Euler map
    carries the delay as whole steps.
    """
    from analysis.linear.margins import delay_margin
    from analysis.model.closed_loop import ClosedLoop

    s = settings or RobustnessSettings()
    base = cfg if name == "delay" else factor_config(cfg, name, value)
    try:
        model = ClosedLoop(base)
        lin = model.linearize(kappa)
    except ConfigError as exc:
        return dict(value=float(value), hurwitz=False, max_re=None, damping_min=None, delay_margin_s=None,
                    euler_radius=None, euler_flip=False, euler_stable=False, note=str(exc))
    if name == "delay":
        eig = np.linalg.eigvals(pade_closed_loop(lin, value, s.pade_order))
        dm = delay_margin(lin) if lin.hurwitz else None
        dm = None if dm is None else dm - float(value)
        rho = _euler_radius(model, lin, kappa, int(round(value / cfg.run.dt_s)))
    else:
        eig = lin.eigenvalues_ct
        dm = delay_margin(lin) if lin.hurwitz else None
        rho = _euler_radius(model, lin, kappa)
    max_re = float(np.max(eig.real))
    return dict(value=float(value), hurwitz=bool(max_re < 0.0), max_re=max_re, damping_min=_damping_min(eig),
                delay_margin_s=dm, euler_radius=abs(rho), euler_flip=bool(rho < 0.0), euler_stable=bool(abs(rho) < 1.0),
                note="")


@dataclass(frozen=True)
class LinearEnvelope:
    """The linear scan of one factor at one curvature.

    ``points`` are :func:`linear_point` dicts sorted by value; ``limits`` ``{"lower", "upper"}`` the bisected
    values at which stability is lost below and above the nominal (``None``: not within the range; ``lower`` is
    ``None`` for one-sided factors); ``notes`` say why a limit is missing; ``euler_limits`` the same for the
    simulator's Euler map (spectral radius 1); ``exact_delay_margin_s`` (delay only) is the ``e^{-sT}`` limit,
    and ``limits`` are then the Pade loop's.
    """

    factor: str
    unit: str
    kappa: float
    nominal: float
    points: list
    limits: dict
    notes: dict
    euler_limits: dict = field(default_factory=dict)
    exact_delay_margin_s: float | None = None
    pade_order: int | None = None

    @property
    def limit(self) -> dict:
        """The headline limits: the exact delay margin for ``delay``, else :attr:`limits`."""
        if self.factor == "delay":
            return dict(lower=None, upper=self.exact_delay_margin_s)
        return dict(self.limits)

    def to_dict(self) -> dict:
        d = dict(factor=self.factor, unit=self.unit, kappa_inv_m=self.kappa, nominal=self.nominal,
                 limit=self.limit, euler_limit=self.euler_limits, notes=self.notes, points=self.points)
        if self.factor == "delay":
            d.update(exact_delay_margin_s=self.exact_delay_margin_s, pade_order=self.pade_order,
                     pade_limit=self.limits)
        return d


def _bisect(pred, good: float, bad: float, iters: int) -> float:
    """The boundary between ``good`` (pred True) and ``bad`` (pred False), bisected ``iters`` times."""
    for _ in range(iters):
        mid = 0.5 * (good + bad)
        good, bad = (mid, bad) if pred(mid) else (good, mid)
    return 0.5 * (good + bad)


def linear_envelope(cfg: Config, name: str, kappa: float = 0.0,
                    settings: RobustnessSettings | None = None) -> LinearEnvelope:
    """Scan factor ``name`` at curvature ``kappa`` (1/m) and bisect its linear stability limits (module docstring).

    Raises
    ------
    ConfigError
        For a factor without an envelope (``noise``).
    """
    from analysis.linear.margins import delay_margin
    from analysis.model.closed_loop import ClosedLoop

    f = _factor(name)
    s = settings or RobustnessSettings()
    lo, nom, hi = factor_range(cfg, name)
    points: dict[float, dict] = {}

    def at(v: float) -> dict:
        if v not in points:
            points[v] = linear_point(cfg, name, v, kappa, s)
        return points[v]

    nominal = at(nom)
    limits: dict = dict(lower=None, upper=None)
    euler: dict = dict(lower=None, upper=None)
    notes: dict = dict(lower="one-sided factor" if not f.two_sided else "", upper="")
    sides = [("upper", hi)] + ([("lower", lo)] if f.two_sided else [])
    for side, end in sides:
        if not nominal["hurwitz"]:
            notes[side] = "the nominal loop is not stable"
            continue
        grid = [float(v) for v in np.linspace(nom, end, s.scan_points + 1)[1:]]
        for key, out in (("hurwitz", limits), ("euler_stable", euler)):
            if key == "euler_stable" and name == "delay":  # whole steps: the first unstable one
                out[side] = _first_unstable_step(cfg, name, kappa, s, end)
                continue
            prev = nom
            for v in grid:
                if not at(v)[key]:
                    out[side] = _bisect(lambda x: linear_point(cfg, name, x, kappa, s)[key], prev, v, s.bisect)
                    break
                prev = v
        if limits[side] is None:
            notes[side] = f"stable up to the end of the range, {end:g} {f.unit}"
        else:
            past = linear_point(cfg, name, limits[side] + 1e-6 * (end - nom), kappa, s)
            if past["note"]:  # not an eigenvalue crossing: the unsaturated equilibrium ends there
                notes[side] = f"the unsaturated equilibrium ends at {limits[side]:.4g} {f.unit}: {past['note']}"
        if euler[side] is not None and name != "delay":
            past = linear_point(cfg, name, euler[side] + 1e-6 * (end - nom), kappa, s)
            if past["euler_flip"]:
                notes[side] = "; ".join(x for x in (notes[side], (
                    f"the Euler map is lost at {euler[side]:.4g} {f.unit} by a flip: a real closed-loop pole faster "
                    f"than 2 / dt = {2 / cfg.run.dt_s:g} 1/s, an artefact of the step; in the simulator the steering "
                    "then alternates every step at the rate limit (a period-2 limit cycle that the growth-rate test "
                    "does not classify consistently)")) if x)
        # the figure's points: a uniform grid to 1.5 x the limit (the whole range without one)
        reach = end if limits[side] is None else nom + 1.5 * (limits[side] - nom)
        reach = min(reach, end) if side == "upper" else max(reach, end)
        for v in np.linspace(nom, reach, s.scan_points + 1)[1:]:
            at(float(v))
    exact = None
    if name == "delay":
        try:
            lin = ClosedLoop(cfg).linearize(kappa)
            exact = delay_margin(lin) if lin.hurwitz else None
        except ConfigError:
            exact = None
    return LinearEnvelope(factor=name, unit=f.unit, kappa=float(kappa), nominal=float(nom),
                          points=[points[k] for k in sorted(points)], limits=limits, notes=notes, euler_limits=euler,
                          exact_delay_margin_s=exact, pade_order=s.pade_order if name == "delay" else None)


def _first_unstable_step(cfg: Config, name: str, kappa: float, s: RobustnessSettings, end: float) -> float | None:
    """The Euler map's delay limit: the first whole number of steps (s) whose spectral radius reaches 1."""
    good, bad = 0, int(round(end / cfg.run.dt_s))
    if linear_point(cfg, name, bad * cfg.run.dt_s, kappa, s)["euler_stable"]:
        return None
    while bad - good > 1:
        mid = (good + bad) // 2
        good, bad = (mid, bad) if linear_point(cfg, name, mid * cfg.run.dt_s, kappa, s)["euler_stable"] else (good, mid)
    return bad * cfg.run.dt_s


@dataclass(frozen=True)
class SimulatedLimit:
    """The simulated stability limits of a factor on the straight line (``None`` with a note when not found)."""

    factor: str
    limits: dict
    notes: dict
    runs: int = 0
    horizon_s: float = 0.0
    e_y0_m: float = 0.0
    verdicts: list = field(default_factory=list)  # [value, stable] of every run

    def to_dict(self) -> dict:
        return dict(factor=self.factor, limit=self.limits, notes=self.notes, runs=self.runs, horizon_s=self.horizon_s,
                    e_y0_m=self.e_y0_m)


def simulated_limit(cfg: Config, name: str, linear: LinearEnvelope | None = None,
                    settings: RobustnessSettings | None = None) -> SimulatedLimit:
    """Bisect the factor's stability limit in the nonlinear simulator on the straight line.

    For the factors of :data:`MOVES_EQUILIBRIUM` each run starts from the simulator's settled straight-line state
    (:func:`analysis.linear.crosscheck.settled_turn` at ``kappa = 0``); a value whose loop does not settle is
    unstable.

    The bracket on each side is ``[nominal, 1.5 x linear limit]`` (clipped to the range; the range end without
    a linear limit). A side is left undetermined when the nominal run is not stable or the far end is stable.
    """
    from analysis.linear.crosscheck import _turn_cfg, growth_rate, modified_run_path, settled_turn, simulate_modified

    f = _factor(name)
    s = settings or RobustnessSettings()
    lo, nom, hi = factor_range(cfg, name)
    if linear is None:
        linear = linear_envelope(cfg, name, 0.0, s)
    verdicts: list = []
    paths: dict = {}

    def stable(v: float, e0: float = s.e_y0_m) -> bool:
        c = cfg if name == "delay" else factor_config(cfg, name, v)
        steps = int(round(v / cfg.run.dt_s)) if name == "delay" else 0
        turn = None
        if name in MOVES_EQUILIBRIUM:  # the runs start from, and are measured against, the simulator's own state
            try:
                turn = settled_turn(c, 0.0)
            except ConfigError:  # no equilibrium, or the nominal loop does not settle: not stable
                verdicts.append([float(v), False])
                return False
            path = modified_run_path(_turn_cfg(c), s.horizon_s)
        else:
            key = c.run.v0_m_s
            if key not in paths:
                paths[key] = modified_run_path(c, s.horizon_s)
            path = paths[key]
        ok = all(growth_rate(sig, c.run.dt_s, s.horizon_s) < 0.0
                 for sig in simulate_modified(c, 1.0, steps, s.horizon_s, e0, path, turn))
        verdicts.append([float(v), bool(ok)])
        return ok

    limits: dict = dict(lower=None, upper=None)
    notes: dict = dict(lower="one-sided factor" if not f.two_sided else "", upper="")
    if not stable(nom):
        notes.update({k: "the nominal loop is not stable in simulation" for k in ("lower", "upper")
                      if f.two_sided or k == "upper"})
        return SimulatedLimit(name, limits, notes, len(verdicts), s.horizon_s, s.e_y0_m, verdicts)
    for side, end in [("upper", hi)] + ([("lower", lo)] if f.two_sided else []):
        lin = linear.limit[side]
        far = end if lin is None else (min(end, nom + 1.5 * (lin - nom)) if side == "upper"
                                       else max(end, nom + 1.5 * (lin - nom)))
        if stable(far):
            notes[side] = f"stable at {far:.4g} {f.unit}, the far end of the bracket"
            continue
        if name == "delay":  # whole Euler steps
            good, bad = 0, int(round(far / cfg.run.dt_s))
            while bad - good > 1:
                mid = (good + bad) // 2
                good, bad = (mid, bad) if stable(mid * cfg.run.dt_s) else (good, mid)
            limits[side] = beyond = bad * cfg.run.dt_s
        else:
            limits[side] = _bisect(stable, nom, far, s.sim_bisect)
            beyond = limits[side] + 0.02 * (far - nom)
        notes[side] = _diagnose(cfg, name, beyond, s, stable)
    return SimulatedLimit(name, limits, notes, len(verdicts), s.horizon_s, s.e_y0_m, verdicts)


def _diagnose(cfg: Config, name: str, beyond: float, s: RobustnessSettings, stable) -> str:
    """Why the simulation fails just beyond its limit, when it is not a linear instability.

    The start offset ``e_y0`` asks the linear law for ``|K_ey e_y0|`` of steering; beyond the steering rate limit
    per step (``delta_rate_max dt``) the loop runs saturated. A run from ``e_y0 / 100`` tells an amplitude-dependent
    loss from a linear one.
    """
    from analysis.model.closed_loop import ClosedLoop

    c = cfg if name == "delay" else factor_config(cfg, name, beyond)
    parts = []
    try:
        k_ey = abs(float(ClosedLoop(c).linearize(0.0).K[0, 0]))
        rate_dt = math.radians(c.limits.delta_rate_max_deg_s) * c.run.dt_s
        if k_ey * s.e_y0_m > rate_dt:
            parts.append(f"at {beyond:.4g} the start offset asks for |K_ey e_y0| = {k_ey * s.e_y0_m:.3g} rad of "
                         f"steering, beyond the rate limit per step {rate_dt:.3g} rad: the loop runs rate-limited")
    except ConfigError:
        pass
    if stable(beyond, s.e_y0_m / 100.0):
        parts.append(f"from e_y0 / 100 = {s.e_y0_m / 100:g} m the run at {beyond:.4g} is stable: the loss is "
                     "amplitude-dependent (a saturation), not a linear instability")
    return "; ".join(parts)


def agreement(linear: float | None, simulated: float | None, nominal: float) -> float | None:
    """Relative difference of the two limits, measured from the nominal value (``None`` if either is missing)."""
    if linear is None or simulated is None or not math.isfinite(linear) or linear == nominal:
        return None
    return abs(simulated - linear) / abs(linear - nominal)
