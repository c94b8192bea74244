"""Nonlinear cross-checks of the linear margins: the simulator with a scaled or delayed steering command.

:func:`crosscheck` bisects, in the nonlinear simulation (compiled kinematics and BS-RVH law of the
simulator, with Eq. (28)), the steering gain factor ``k`` about its equilibrium value and the
delay of ``n`` steps at which the loop diverges (sign of the fitted growth rate of ``|e_y|`` and
of the steering), and compares them with the exact linear limits of :mod:`analysis.linear.margins`.
The method's settings (start offset, settling, path step, grids, horizon, perturbation) are
:class:`analysis.config.methods.CrossCheckSettings`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from analysis.config.methods import CrossCheckSettings
from analysis.config.params import Config
from analysis.config.paths import ReferencePath, Segment, from_profile
from analysis.errors import ConfigError
from analysis.linear.linearize import Linearization
from analysis.linear.margins import Margins, _finite, margins

__all__ = ["CrossCheck", "CrossCheckSettings", "DEFAULT_SETTINGS", "SettledTurn", "crosscheck", "growth_rate",
           "modified_run_path", "settled_turn", "simulate_modified"]

#: The default settings of the cross-check: ``CrossCheckSettings()``.
DEFAULT_SETTINGS = CrossCheckSettings()


def _checked(settings: CrossCheckSettings | None) -> CrossCheckSettings:
    """``settings``, default :data:`DEFAULT_SETTINGS`; anything but a CrossCheckSettings is rejected."""
    if settings is None:
        return DEFAULT_SETTINGS
    if not isinstance(settings, CrossCheckSettings):
        raise ConfigError(f"settings = {settings!r}: must be an analysis.config.methods.CrossCheckSettings")
    return settings


def _turn_cfg(cfg: Config, settings: CrossCheckSettings | None = None) -> Config:
    """Settings of the curvature runs: interpolated reference pose on a finely sampled arc."""
    s = _checked(settings)
    return cfg.with_overrides({"run": {"interpolate_reference": True, "path_ds_m": s.turn_path_ds_m,
                                       "window_points": s.turn_window_points}})


def modified_run_path(cfg: Config, horizon_s: float, kappa: float = 0.0,
                      settings: CrossCheckSettings | None = None) -> ReferencePath:
    """The path of :func:`simulate_modified`: a line (``kappa = 0``) or an arc long enough for ``horizon_s`` (s)."""
    length = abs(cfg.run.v0_m_s) * horizon_s + 20.0 + _checked(settings).arc_start_m
    name = "straight-long" if kappa == 0.0 else "arc-long"
    return from_profile(name, [Segment(length, kappa, kappa)], cfg.run.path_ds_m)


def _arc_state(cfg: Config, x: np.ndarray, kappa: float, settings: CrossCheckSettings | None = None) -> np.ndarray:
    """Simulator state ``[x0, y0, theta_0..N]`` for error state ``x`` with the last axle's reference at arc length
    ``settings.arc_start_m`` of an arc of curvature ``kappa`` that starts at the origin along +x."""
    from analysis.model.closed_loop import absolute_from_error, arc_pose
    from analysis.model.coordinates import hitch_offsets

    ref = arc_pose(kappa, _checked(settings).arc_start_m)
    L = np.array([cfg.vehicle.L0_m, *cfg.vehicle.L_m], dtype=float)
    return absolute_from_error(np.asarray(x, dtype=float), L, ref, cfg.run.reverse, hitch_offsets(cfg))[0]


def _run(cfg: Config, path: ReferencePath, state0: np.ndarray, steps: int, gain: float, delay: int,
         delta_ref: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``steps`` steps of the simulator loop (BS-RVH, Eq. (28), jackknife test) with the steering command
    ``delta_cmd -> delta_ref + gain (delta_cmd - delta_ref)`` delayed ``delay`` steps, from ``delta = delta_ref``.

    Returns ``(e_y (m), delta - delta_ref (rad), last state)``, cut at a jackknife (:func:`analysis.sim.loop.trace`).
    """
    from analysis.sim.loop import Command, trace
    from analysis.sim.simulate import make_setup

    setup = make_setup(cfg, path, "bsrvh")
    return trace(setup.model, setup.reference, setup.cparams, state0, steps,
                 Command(float(gain), float(delta_ref), int(delay), True), math.cos(setup.psi_jk))


@dataclass(frozen=True)
class SettledTurn:
    """The simulator's own steady turn at ``kappa``: error state (m, rad; ``e_y, e_theta, psi_N..psi_1``),
    steering (rad) and how far it is from the continuous-time equilibrium of issue #4."""

    kappa: float
    x: np.ndarray
    delta_rad: float
    x_ct: np.ndarray
    delta_ct_rad: float
    residual_m: float  # max |e_y - final e_y| over the last 20 s of settling


def settled_turn(cfg: Config, kappa: float, settings: CrossCheckSettings | None = None) -> SettledTurn:
    """Run the nominal loop (interpolated reference pose) from the CT steady turn until it settles.

    Euler in absolute coordinates moves the steady turn by O(dt) from the continuous-time one
    (``e_y`` by about 0.2 mm at the paper's point): a perturbation analysis of the simulator must
    start from, and measure against, the simulator's own fixed point.

    Parameters
    ----------
    kappa : float
        Curvature of the turn, 1/m.
    settings : CrossCheckSettings, optional
        ``settle_s`` (s), ``settled_tol_m`` (m), the path step and window; default :data:`DEFAULT_SETTINGS`.

    Raises
    ------
    ConfigError
        If the loop does not settle within ``settings.settled_tol_m``.
    """
    from analysis.model.closed_loop import error_from_absolute
    from analysis.model.coordinates import hitch_offsets
    from analysis.linear.linearize import find_equilibrium

    s = _checked(settings)
    settle_s = s.settle_s
    cfg = _turn_cfg(cfg, s)
    eq = find_equilibrium(cfg, kappa)
    L = np.array([cfg.vehicle.L0_m, *cfg.vehicle.L_m], dtype=float)
    path = modified_run_path(cfg, settle_s, kappa, s)
    x_ct = np.array(eq.x, dtype=float)
    s0 = _arc_state(cfg, x_ct, kappa, s)
    steps = int(round(settle_s / cfg.run.dt_s))
    tail = int(round(20.0 / cfg.run.dt_s))
    e_y, d, last = _run(cfg, path, s0, steps, 1.0, 0, float(eq.delta_rad))
    if e_y.size < steps:
        raise ConfigError(f"kappa = {kappa:g} 1/m: the nominal loop does not settle into a steady turn")
    x_last = error_from_absolute(last[None, :], L, kappa, cfg.run.reverse, hitch_offsets(cfg))[0]
    residual = float(np.max(np.abs(e_y[-tail:] - e_y[-1])))
    if residual > s.settled_tol_m:
        raise ConfigError(f"kappa = {kappa:g} 1/m: the nominal loop still moves by {residual:.3g} m after "
                          f"{settle_s:g} s (needs <= {s.settled_tol_m:g} m); no steady turn to perturb")
    return SettledTurn(kappa=float(kappa), x=x_last, delta_rad=float(eq.delta_rad + d[-1]), x_ct=x_ct,
                       delta_ct_rad=float(eq.delta_rad), residual_m=residual)


def simulate_modified(cfg: Config, gain: float = 1.0, delay_steps: int = 0, horizon_s: float | None = None,
                      e_y0_m: float | None = None, path: ReferencePath | None = None,
                      turn: SettledTurn | None = None,
                      settings: CrossCheckSettings | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Nonlinear run with a scaled and/or delayed steering command, about a steady state.

    ``horizon_s`` (s) and ``e_y0_m`` (m) default to those of ``settings`` (default :data:`DEFAULT_SETTINGS`),
    which also gives the start offset and the path step of the curvature runs.

    Returns ``(e_y - e_y*, delta - delta*)``: lateral error (m) and applied steering angle (rad) per
    step, relative to the steady state (zero on the straight path). The series is cut at a jackknife.

    ``turn = None``: straight path; the chain starts straight and parallel to it, offset ``e_y0_m``
    to the left. The default is 10 micrometres because the loop gain is huge (about 10 deg of
    steering per mm of ``e_y`` at the paper's gains): a millimetre already drives Eq. (28)'s rate
    limit and the cascade's ``asin`` saturation, and the run then leaves the (millimetre-sized) basin.

    ``turn`` (:func:`settled_turn`): on an arc of curvature ``turn.kappa``, from the simulator's own
    steady turn with ``e_y`` shifted by ``e_y0_m``, the steering scaled about ``turn.delta_rad``
    (so the steady turn stays a fixed point for every gain and delay); returned as the difference
    to the same run started exactly at the steady turn. The run uses the interpolated
    reference pose (``run.interpolate_reference``): with the nearest-sample rule the chatter keeps the
    lightly damped pair going (docs/linearization.md), and no growth rate near zero could be measured.
    """
    from analysis.sim.simulate import default_initial_state, make_setup

    st = _checked(settings)
    horizon_s = st.horizon_s if horizon_s is None else horizon_s
    e_y0_m = st.e_y0_m if e_y0_m is None else e_y0_m
    kappa = 0.0 if turn is None else turn.kappa
    if turn is not None:
        cfg = _turn_cfg(cfg, st)
    if path is None:
        path = modified_run_path(cfg, horizon_s, kappa, st)
    elif turn is not None and abs(path.s[1] - path.s[0] - st.turn_path_ds_m) > 1e-9:
        raise ConfigError(f"path: the curvature runs need a {st.turn_path_ds_m:g} m path step "
                          "(use modified_run_path(_turn_cfg(cfg), ...))")
    steps = int(round(horizon_s / cfg.run.dt_s))
    if turn is None:
        s0 = default_initial_state(make_setup(cfg, path, "bsrvh"))
        s0[1] += e_y0_m
        e_y, d, _ = _run(cfg, path, s0, steps, gain, delay_steps, 0.0)
        return e_y, d
    x0 = turn.x.copy()
    x0[0] += e_y0_m
    e_y, d, _ = _run(cfg, path, _arc_state(cfg, x0, kappa, st), steps, gain, delay_steps, turn.delta_rad)
    # the same run without the perturbation: the sampled arc forces a tiny ripple (chords, ~1e-8 m) that the
    # difference removes, leaving the perturbation's own response
    e_y_0, d_0, _ = _run(cfg, path, _arc_state(cfg, turn.x, kappa, st), steps, gain, delay_steps, turn.delta_rad)
    k = min(e_y.size, e_y_0.size)
    return e_y[:k] - e_y_0[:k], d[:k] - d_0[:k]


def growth_rate(e_y: np.ndarray, dt: float, horizon_s: float) -> float:
    """Exponential rate (1/s) of the envelope of ``|e_y|`` (or any signal): log-ratio of late to middle peaks.

    A run cut short by a jackknife returns ``+inf``.
    """
    n = int(round(horizon_s / dt))
    if e_y.size < n:
        return float("inf")
    w = max(1, int(round(20.0 / dt)))  # 20 s windows (several periods of the slow mode)
    a = np.max(np.abs(e_y[n // 2 - w:n // 2]))
    b = np.max(np.abs(e_y[n - w:n]))
    if b < 1e-7 * np.max(np.abs(e_y[:w])):  # decayed into round-off: stable, rate not measurable
        return float("-inf")
    return float(math.log(max(b, 1e-300) / max(a, 1e-300)) / ((n - n // 2) * dt))


@dataclass(frozen=True)
class CrossCheck:
    """Simulated stability limits against the linear prediction."""

    gain_interval_sim: tuple
    gain_notes: tuple  # per side: "" when determined, else why the simulated limit is None
    gain_interval_linear: tuple
    gain_interval_linear_dt: tuple
    delay_steps_sim: int | None
    delay_steps_linear: int | None
    delay_margin_linear_s: float | None
    dt: float
    horizon_s: float
    e_y0_m: float

    def to_dict(self) -> dict:
        return dict(gain_interval_sim=[_finite(x) for x in self.gain_interval_sim], gain_notes=list(self.gain_notes),
                    gain_interval_linear=[_finite(x) for x in self.gain_interval_linear],
                    gain_interval_linear_dt=[_finite(x) for x in self.gain_interval_linear_dt],
                    delay_steps_sim=self.delay_steps_sim, delay_steps_linear=self.delay_steps_linear,
                    delay_margin_sim_s=None if self.delay_steps_sim is None else self.delay_steps_sim * self.dt,
                    delay_margin_linear_s=self.delay_margin_linear_s, horizon_s=self.horizon_s, e_y0_m=self.e_y0_m)


def crosscheck(cfg: Config, lin: Linearization, m: Margins | None = None,
               settings: CrossCheckSettings | None = None) -> CrossCheck:
    """Bisect the gain factor (both sides of 1) and the delay (whole steps) at which the simulation diverges.

    At a curvature equilibrium (``lin.kappa != 0``) the runs start from the simulator's own steady turn
    (:func:`settled_turn`) on a finely sampled arc with the interpolated reference pose, and the
    signals are the differences to the unperturbed run (:func:`simulate_modified`). A run diverges if
    the fitted growth rate of ``e_y`` or of the steering is not negative.

    Parameters
    ----------
    m : Margins, optional
        The linear margins of ``lin``; computed if not given.
    settings : CrossCheckSettings, optional
        Horizon (s), perturbation (m), bisection steps, gain grids and the curvature runs' path;
        default :data:`DEFAULT_SETTINGS`.
    """
    st = _checked(settings)
    horizon_s, e_y0_m, iters = st.horizon_s, st.e_y0_m, st.iters
    m = m or margins(lin)
    kappa = float(lin.kappa)
    turn = None if kappa == 0.0 else settled_turn(cfg, kappa, st)
    path = modified_run_path(cfg if turn is None else _turn_cfg(cfg, st), horizon_s, kappa, st)

    def stable(gain=1.0, delay=0):
        # both signals: a fast (delay-induced) mode shows in the steering long before it shows in e_y
        return all(growth_rate(s, cfg.run.dt_s, horizon_s) < 0.0
                   for s in simulate_modified(cfg, gain, delay, horizon_s, e_y0_m, path, turn, st))

    gains, notes = [], []
    for k_lin in m.gain_interval_dt:
        if k_lin is None or not math.isfinite(k_lin):
            gains.append(None)
            notes.append("no linear limit")
            continue
        far = k_lin * 1.5 if k_lin > 1 else k_lin / 1.5
        # the verdict along a geometric grid from 1 outwards must switch once (stable -> unstable) for the
        # bisected limit to mean anything; near a saturated (rate-limited) regime it flips back and forth
        grid = np.geomspace(1.0, far, st.grid_points)
        verdicts = [stable(float(g)) for g in grid]
        switches = int(np.sum(np.diff(np.array(verdicts, dtype=int)) != 0))
        if not verdicts[0]:
            gains.append(None)
            notes.append("nominal loop not stable in simulation")
            continue
        if switches == 0:
            gains.append(None)
            notes.append(f"no limit up to {far:.4g}")
            continue
        if switches > 1:
            gains.append(None)
            notes.append(f"not determined: the verdict changes {switches} times between 1 and {far:.4g} "
                         "(the rate limit acts there)")
            continue
        k_sw = int(np.argmax(~np.array(verdicts)))  # first unstable grid point
        lo, hi = float(grid[k_sw - 1]), float(grid[k_sw])
        for _ in range(iters):
            mid = math.sqrt(lo * hi)
            lo, hi = (mid, hi) if stable(mid) else (lo, mid)
        k_sim = math.sqrt(lo * hi)
        # confirm: stable between 1 and just inside, unstable on a dense grid from just outside to the far end
        step = 1.01 if far > 1.0 else 1.0 / 1.01  # outwards, away from the nominal gain 1
        inside = np.geomspace(1.0, k_sim / step, 6)[1:]
        outside = np.geomspace(k_sim * step, far, st.verify_points)
        bad = [g for g in inside if not stable(float(g))] + [g for g in outside if stable(float(g))]
        if bad:
            gains.append(None)
            notes.append(f"not determined: bisected {k_sim:.4g}, but the verdict disagrees at {len(bad)} of "
                         f"{inside.size + outside.size} check gains (e.g. {float(bad[0]):.4g}; the rate limit "
                         "acts there)")
            continue
        gains.append(k_sim)
        notes.append("")
    n_lin = m.delay_steps_dt
    d_sim = None
    if n_lin is not None:
        lo, hi = 0, max(2, 2 * n_lin)
        if not stable(delay=hi):
            while hi - lo > 1:
                mid = (lo + hi) // 2
                lo, hi = (mid, hi) if stable(delay=mid) else (lo, mid)
            d_sim = hi
    return CrossCheck(gain_interval_sim=tuple(gains), gain_notes=tuple(notes), gain_interval_linear=m.gain_interval,
                      gain_interval_linear_dt=m.gain_interval_dt, delay_steps_sim=d_sim,
                      delay_steps_linear=n_lin, delay_margin_linear_s=m.delay_margin_s, dt=cfg.run.dt_s,
                      horizon_s=horizon_s, e_y0_m=e_y0_m)
