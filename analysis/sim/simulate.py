"""Reference nonlinear simulator (Section 3.2-3.3): explicit Euler, Eq. (28) steering limits, termination.

One step ``k``:

1. rebuild the axle positions and velocities from the state (each L_i exact);
2. reference point ``j_k`` = nearest path point to the last trailer among ``j_{k-1} .. j_{k-1} + W``
   (``run.window_points``; ``j_{-1} = 0``), and ``C_path = s(j_k) / s(N_p)``; the reference pose is
   that sample, or with ``run.interpolate_reference`` a continuous projection onto the segments next to it
   (:func:`analysis.model.kernel.reference_point`);
3. ``delta_cmd`` from the controller, then Eq. (28): angle limit, then rate limit from ``delta(k-1)``
   (with ``actuator.steering_lag_s = tau > 0`` the step towards the limited command is scaled by
   ``alpha = dt / tau`` before the rate limit: a first-order lag; ``SimSetup.alpha``);
4. record sample ``k``; stop as *completed* if ``C_path >= C_succ``, as *timeout* if ``k dt >= T_max``;
5. Euler step with ``delta(k)``; stop as *jackknife* if any ``|psi_i|`` reaches ``psi_jk`` (the
   crossing sample is not stored, so the reported max may be slightly below 90 deg, as in the paper).

The step loop itself is :func:`analysis.sim.loop.run` (one compiled loop for every simulation).
:func:`simulate` records the full time series of one run; :func:`simulate_batch` runs many initial
states and/or parameter vectors in parallel and returns only the metrics and final states.

Examples
--------
>>> from analysis.config.params import load_config
>>> from analysis.config.paths import builtin_path
>>> cfg = load_config()
>>> res = simulate(cfg, builtin_path("straight", cfg.run.path_ds_m))
>>> res.metrics.status, res.metrics.rmse_y_m < 1e-3
('completed', True)
>>> simulate(cfg, "straight").metrics.rmse_y_m == res.metrics.rmse_y_m  # a path name works too
True
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
from analysis.config.feasibility import InfeasiblePathWarning, infeasibility_warning
from analysis.model.controllers import controller_spec
from analysis.model.controllers.bsrvh import gains_end
from analysis.model.kernel import wrap_angles
from analysis.sim.batch import BatchOut, run_batch
from analysis.sim.loop import COMPLETED, JACKKNIFE, PLAIN, RUNNING, SPEED_PROFILES, TIMEOUT, Command, Model, \
    Reference, Series, Stop, run
from analysis.sim.metrics import STATUS_NAMES, RunMetrics, SteeringChatter, metrics_from_record, steering_chatter
from analysis.config.params import Config
from analysis.errors import ConfigError
from analysis.config.paths import ReferencePath

__all__ = ["BatchResult", "COMPLETED", "JACKKNIFE", "RUNNING", "SimResult", "SimSetup", "TIMEOUT",
           "default_initial_state", "loop_model", "make_setup", "simulate", "simulate_batch"]


@dataclass(frozen=True, eq=False)
class SimSetup:
    """Everything the compiled loop needs, as arrays (SI units, rad).

    ``model`` and ``reference`` are the same values packed for :func:`analysis.sim.loop.run`; ``alpha`` is the
    actuator's lag factor ``dt / tau`` (1 without lag: Eq. (28) exactly).
    """

    cfg: Config
    path: ReferencePath
    controller: str
    code: int
    cparams: np.ndarray
    L: np.ndarray
    v0: float
    dt: float
    reverse: bool
    sin_psi_max: np.ndarray  # index 0 unused
    tan_delta_max: float
    delta_max: float
    delta_rate_max: float
    psi_jk: float
    step_max: float  # longest chord between consecutive path points, m (exact pruning bound)
    c_succ: float
    t_max: float
    window: int
    interpolate: bool  # run.interpolate_reference
    alpha: float  # steering lag factor dt / actuator.steering_lag_s, or 1.0 without lag
    model: Model
    reference: Reference
    command: Command = PLAIN  # the steering command line: actuator.steering_delay_s as a delay of whole steps

    @property
    def N(self) -> int:
        return self.L.shape[0] - 1


def loop_model(cfg: Config, code: int = 0) -> Model:
    """Vehicle, limits and actuator of ``cfg`` for the controller with dispatch ``code``, packed for the loop.

    ``alpha = run.dt_s / actuator.steering_lag_s`` if the lag is positive, else 1.0 (Eq. (28)); the hitch
    offsets ``vehicle.hitch_offsets_m`` and the ``[sensing]`` model (angles in rad).
    """
    lim = cfg.limits
    dt = float(cfg.run.dt_s)
    tau = float(cfg.actuator.steering_lag_s)
    se = cfg.sensing
    sense = np.array([se.noise_pos_m, math.radians(se.noise_heading_deg), math.radians(se.noise_hitch_deg),
                      se.bias_pos_m, math.radians(se.bias_heading_deg), math.radians(se.bias_hitch_deg),
                      math.radians(se.hitch_resolution_deg)], dtype=np.float64)
    return Model(L=np.array([cfg.vehicle.L0_m, *cfg.vehicle.L_m], dtype=np.float64), v0=float(cfg.run.v0_m_s),
                 dt=dt, reverse=bool(cfg.run.reverse), code=int(code),
                 sin_psi_max=np.array([0.0, *np.sin(np.radians(lim.psi_cmd_max_deg))]),
                 tan_delta_max=math.tan(math.radians(lim.delta_max_deg)), delta_max=math.radians(lim.delta_max_deg),
                 rate_dt=math.radians(lim.delta_rate_max_deg_s) * dt, alpha=dt / tau if tau > 0.0 else 1.0,
                 rate_limited=True, a=np.array([0.0, *cfg.vehicle.hitch_offsets_m], dtype=np.float64), sense=sense,
                 sensed=bool(se.active), seed=int(se.seed),
                 vprof=np.array([float(SPEED_PROFILES.index(cfg.speed.profile)), cfg.speed.amplitude, cfg.speed.period_s,
                                 cfg.speed.law_speed_ratio], dtype=np.float64), varying=bool(cfg.speed.varying),
                 tan_alpha=np.tan(np.radians(np.array(cfg.slip.angle_deg, dtype=np.float64))),
                 slip_random=math.radians(cfg.slip.random_deg), slipping=bool(cfg.slip.active))


def delay_command(cfg: Config) -> Command:
    """The command line of ``actuator.steering_delay_s``: a delay of ``round(T_d / dt)`` steps, or :data:`PLAIN`."""
    steps = int(round(cfg.actuator.steering_delay_s / cfg.run.dt_s))
    return Command(1.0, 0.0, steps, True) if steps > 0 else PLAIN


def preview_curvature(path: ReferencePath, length_m: float) -> np.ndarray:
    """Mean path curvature (1/m) over ``[s_j, s_j + length_m]`` at every sample ``j`` (shorter at the end).

    The curvature preview of ``bsrvh-ff``: from the trapezoid integral of ``kappa`` over ``s``, so a curvature
    step becomes a ramp that starts ``length_m`` before it; on an arc it is the arc's curvature.

    Examples
    --------
    >>> from analysis.config.paths import Segment, from_profile
    >>> p = from_profile("step", [Segment(10.0, 0.0, 0.0), Segment(10.0, 0.1, 0.1)], 0.5)
    >>> k = preview_curvature(p, 2.0)  # a ramp from s = 9 to 11 m (the samples' trapezoids shift it by ds / 2)
    >>> [round(float(v), 4) for v in k[17:23]]
    [0.0, 0.0125, 0.0375, 0.0625, 0.0875, 0.1]
    """
    s, k = path.s, path.kappa
    K = np.concatenate([[0.0], np.cumsum(0.5 * (k[1:] + k[:-1]) * np.diff(s))])
    half = 0.5 * length_m
    a, b = np.maximum(s - half, s[0]), np.minimum(s + half, s[-1])
    width = b - a
    out = k.copy()
    ok = width > 0
    out[ok] = (np.interp(b[ok], s, K) - np.interp(a[ok], s, K)) / width[ok]
    return out


def make_setup(cfg: Config, path: ReferencePath | str, controller: str = "bsrvh") -> SimSetup:
    """Pack a configuration, a path and a controller name for the compiled loop.

    ``controller = "bsrvh"`` runs the configuration's BS-RVH law (``bsrvh.feedforward``), and
    ``"bsrvh-ff"`` the feed-forward variant whatever the configuration; the setup is labelled with the law run.
    ``path`` is a :class:`ReferencePath` or a path spec for :func:`analysis.config.paths.resolve_path`
    (a built-in name such as ``"circular"``, or a CSV file), resampled at ``cfg.run.path_ds_m``.
    """
    if isinstance(path, str):
        from analysis.config.paths import resolve_path

        path = resolve_path(path, cfg.run.path_ds_m)
    spec = controller_spec(controller)
    m = loop_model(cfg, spec.code)
    slowest = 1.0 - cfg.speed.amplitude if cfg.speed.profile != "constant" else 1.0  # least p(t) of the profile
    t_max = min(cfg.run.t_max_s, cfg.run.t_max_factor * path.length / (abs(cfg.run.v0_m_s) * slowest))
    step_max = float(np.max(np.hypot(np.diff(path.x), np.diff(path.y))))
    cparams = spec.pack(cfg)
    ff = spec.code == 0 and bool(cparams[gains_end(cfg.N)])
    kappa = path.kappa
    if ff and cfg.bsrvh.kappa_preview_m > 0.0:
        kappa = preview_curvature(path, cfg.bsrvh.kappa_preview_m)
    ref = Reference(x=path.x, y=path.y, theta=path.theta, s=path.s, kappa=kappa,
                    window=int(cfg.run.window_points), step_max=step_max,
                    interpolate=bool(cfg.run.interpolate_reference), exact=False, curvature=0.0)
    name = ("bsrvh-ff" if ff else "bsrvh") if spec.code == 0 else spec.name  # the BS-RVH law actually run
    return SimSetup(
        cfg=cfg, path=path, controller=name, code=spec.code, cparams=cparams, L=m.L, v0=m.v0, dt=m.dt,
        reverse=m.reverse, sin_psi_max=m.sin_psi_max, tan_delta_max=m.tan_delta_max, delta_max=m.delta_max,
        delta_rate_max=math.radians(cfg.limits.delta_rate_max_deg_s),
        psi_jk=math.radians(cfg.limits.psi_jackknife_deg), step_max=step_max, c_succ=float(cfg.run.c_succ_pct),
        t_max=float(t_max), window=ref.window, interpolate=ref.interpolate, alpha=m.alpha, model=m, reference=ref,
        command=delay_command(cfg),
    )


def _stop(setup: SimSetup) -> Stop:
    """Completion / timeout / jackknife termination of :func:`simulate` and :func:`simulate_batch`."""
    return Stop(cos_jk=math.cos(setup.psi_jk), c_succ=setup.c_succ, t_max=setup.t_max,
                kmax=int(setup.t_max / setup.dt) + 2, fixed=False)


def default_initial_state(setup: SimSetup) -> np.ndarray:
    """Last trailer at the path start on its tangent, chain straight (``delta = 0`` is separate).

    Returns ``[x0, y0, theta_0..theta_N]``: every heading points against the travel direction in
    reverse (``theta_i = theta_ref(0) + pi``), and the tractor sits ``sum L_i`` from the last axle.
    """
    p = setup.path
    th = p.theta[0] + (math.pi if setup.reverse else 0.0)
    reach = float(np.sum(setup.L[1:]) + np.sum(setup.model.a[1:]))  # straight chain: L_i and a_i in line
    x0 = p.x[0] + reach * math.cos(th)
    y0 = p.y[0] + reach * math.sin(th)
    return np.array([x0, y0, *([th] * (setup.N + 1))], dtype=np.float64)


@dataclass(frozen=True, eq=False)
class SimResult:
    """Full time series of one run (sample ``k`` at ``t = k dt``) and its metrics.

    Arrays: ``state`` (n, N+3) [x0, y0, theta_0..N]; ``delta_cmd``, ``delta`` (n,) rad;
    ``e_y`` m, ``e_theta``, ``e_h`` rad (n,); ``theta_dot_d`` (n, N+1) rad/s; ``psi_d``, ``z``,
    ``d_sat``, ``e_psi`` (n, N+1), column 0 unused; ``j`` (n,) reference index; ``vel`` (n, N+1) m/s;
    ``psi`` (n, N+1) wrapped hitch angles rad, column 0 zero; ``pos`` (n, N+1, 2) axle positions m.
    """

    setup: SimSetup
    t: np.ndarray
    state: np.ndarray
    delta_cmd: np.ndarray
    delta: np.ndarray
    e_y: np.ndarray
    e_theta: np.ndarray
    e_h: np.ndarray
    theta_dot_d: np.ndarray
    psi_d: np.ndarray
    z: np.ndarray
    d_sat: np.ndarray
    e_psi: np.ndarray
    j: np.ndarray
    vel: np.ndarray
    metrics: RunMetrics = field(repr=False)

    @property
    def psi(self) -> np.ndarray:
        th = self.state[:, 2:]
        out = np.zeros_like(th)
        out[:, 1:] = wrap_angles(th[:, :-1] - th[:, 1:])
        return out

    @property
    def pos(self) -> np.ndarray:
        L = self.setup.L
        th = self.state[:, 2:]
        out = np.zeros((th.shape[0], L.shape[0], 2))
        out[:, 0, 0] = self.state[:, 0]
        out[:, 0, 1] = self.state[:, 1]
        a = self.setup.model.a
        for i in range(1, L.shape[0]):
            out[:, i, 0] = out[:, i - 1, 0] - L[i] * np.cos(th[:, i]) - a[i] * np.cos(th[:, i - 1])
            out[:, i, 1] = out[:, i - 1, 1] - L[i] * np.sin(th[:, i]) - a[i] * np.sin(th[:, i - 1])
        return out

    @property
    def chatter(self) -> SteeringChatter:
        """Rate-limited share, largest command step and increment spread of the steering."""
        return steering_chatter(self.delta, self.delta_cmd, self.setup.delta_rate_max * self.setup.dt)

    def series(self) -> dict:
        """The time series as named columns, units in the names (``t_s``, ``x0_m``, ``theta1_rad``, ``e_y_m``...).

        One row per sample ``k`` at ``t = k dt``; ``psi_i_rad`` are the wrapped hitch angles. The order is the
        column order of ``simulate --out run.csv``.
        """
        N = self.setup.N
        cols = {"t_s": self.t, "x0_m": self.state[:, 0], "y0_m": self.state[:, 1]}
        cols.update({f"theta{i}_rad": self.state[:, 2 + i] for i in range(N + 1)})
        cols.update({f"psi{i}_rad": self.psi[:, i] for i in range(1, N + 1)})
        cols.update({"delta_cmd_rad": self.delta_cmd, "delta_rad": self.delta, "e_y_m": self.e_y,
                     "e_theta_rad": self.e_theta, "e_h_rad": self.e_h, "ref_index": self.j})
        cols.update({f"v{i}_m_s": self.vel[:, i] for i in range(N + 1)})
        return cols

    def to_dict(self) -> dict:
        """The CLI's ``simulate --json`` contract plus run context."""
        d = self.metrics.to_dict()
        d.update(controller=self.setup.controller, path=self.setup.path.name, trailers=self.setup.N)
        return d

    def plot(self, out_png: str | None = None):
        """Trajectories over the reference path, hitch angles and steering over time (Figs. 3-6)."""
        from analysis.plotting import plot_run

        return plot_run(self, out_png)


def simulate(cfg: Config, path: ReferencePath | str, controller: str = "bsrvh", initial_state: np.ndarray | None = None,
             delta0: float = 0.0) -> SimResult:
    """Simulate one run and record its full time series.

    Parameters
    ----------
    cfg : Config
    path : ReferencePath or str
        The reference, or a built-in name / CSV file resolved at ``cfg.run.path_ds_m`` (``"circular"``).
    controller : str
        A name from :data:`analysis.model.controllers.CONTROLLERS`.
    initial_state : array, optional
        ``[x0, y0, theta_0..theta_N]`` (m, rad); default :func:`default_initial_state`.
    delta0 : float
        Steering angle applied before the first step, rad.

    Warns
    -----
    InfeasiblePathWarning
        The path asks for more than the limits allow (:func:`analysis.config.feasibility.check_path`); the run goes on.
    """
    setup = make_setup(cfg, path, controller)
    if (msg := infeasibility_warning(cfg, setup.path)) is not None:  # every controller alike; cached per path
        warnings.warn(msg, InfeasiblePathWarning, stacklevel=2)
    s0 = default_initial_state(setup) if initial_state is None else _check_state(initial_state, setup)
    if not math.isfinite(delta0) or abs(delta0) > setup.delta_max:
        raise ConfigError(f"delta0 = {delta0!r}: must be finite, within +-delta_max = {math.degrees(setup.delta_max):g} deg")
    stop = _stop(setup)
    rec = Series.empty(stop.kmax, setup.N)
    _, k, status, _, _ = run(setup.model, setup.reference, stop, setup.command, setup.cparams, s0, float(delta0), rec)
    p = setup.path
    st = rec.stage[:k]
    # views into the preallocated buffers (no copies): the result owns them
    res = dict(
        setup=setup, t=np.arange(k) * setup.dt, state=rec.state[:k], delta_cmd=rec.cmd[:k], delta=rec.delta[:k],
        e_y=rec.err[:k, 0], e_theta=rec.err[:k, 1], e_h=rec.err[:k, 2], theta_dot_d=st[:, 0], psi_d=st[:, 1],
        z=st[:, 2], d_sat=st[:, 3], e_psi=st[:, 4], j=rec.j[:k], vel=rec.vel[:k],
    )
    metrics = metrics_from_record(res["e_y"], res["state"], rec.peak, rec.near, rec.count, p.s[res["j"][-1]],
                                  p.length, STATUS_NAMES[status], setup.dt)
    return SimResult(metrics=metrics, **res)


def _check_state(s: np.ndarray, setup: SimSetup) -> np.ndarray:
    N = setup.N
    a = np.asarray(s, dtype=np.float64)
    if a.shape != (N + 3,):
        raise ConfigError(f"initial_state: must have N + 3 = {N + 3} entries [x0, y0, theta_0..theta_N], got shape {a.shape}")
    _check_states(a[None, :], setup, "initial_state")
    return a


def _check_states(a: np.ndarray, setup: SimSetup, name: str) -> None:
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"{name}: every entry must be finite (m, rad)")
    dpsi = a[:, 2:-1] - a[:, 3:]
    psi = np.abs(wrap_angles(dpsi))
    if np.any(psi >= setup.psi_jk):
        raise ConfigError(f"{name}: hitch angles must be within +-psi_jk = {math.degrees(setup.psi_jk):g} deg")


@dataclass(frozen=True, eq=False)
class BatchResult:
    """Per-run metrics of a batch (arrays of length B) and the final states."""

    setup: SimSetup
    status: np.ndarray  # int codes, see STATUS_NAMES
    steps: np.ndarray
    rmse_y_m: np.ndarray
    psi_max_deg: np.ndarray  # (B, N)
    completion_pct: np.ndarray
    saturation_residual_max: np.ndarray  # (B, N) rad/s
    final_state: np.ndarray
    final_delta: np.ndarray

    @property
    def status_names(self) -> list[str]:
        return [STATUS_NAMES[int(s)] for s in self.status]

    def to_dict(self) -> dict:
        return dict(n=int(self.status.size), status=self.status_names, rmse_y_m=self.rmse_y_m.tolist(),
                    psi_max_deg=self.psi_max_deg.tolist(), completion_pct=self.completion_pct.tolist(),
                    steps=self.steps.tolist())


def simulate_batch(cfg: Config, path: ReferencePath | str, initial_states: np.ndarray | None = None,
                   cparams: np.ndarray | None = None, controller: str = "bsrvh",
                   deltas0: np.ndarray | None = None) -> BatchResult:
    """Run many simulations at once (parallel over runs), metrics only.

    Parameters
    ----------
    initial_states : array (B, N+3), optional
        One initial state per run; default: ``B`` copies of :func:`default_initial_state` where
        ``B`` is the number of ``cparams`` rows.
    cparams : array (B, P) or (1, P), optional
        One controller parameter vector per run (a gain sweep); default: the configuration's. BS-RVH rows may
        hold the gains only (``N + 3`` columns); the law flag (``bsrvh-ff``) is then the setup's.
    deltas0 : array (B,), optional
        Initial steering angles, rad; default zeros.
    """
    setup = make_setup(cfg, path, controller)
    cp = setup.cparams[None, :] if cparams is None else np.ascontiguousarray(np.atleast_2d(cparams), dtype=np.float64)
    g_end = gains_end(setup.N)
    if setup.code == 0 and cp.shape[1] == g_end:  # BS-RVH gain rows without the law flags: the setup's
        cp = np.ascontiguousarray(np.column_stack([cp, np.repeat(setup.cparams[None, g_end:], cp.shape[0], axis=0)]))
    if cp.shape[1] != setup.cparams.size or not np.all(np.isfinite(cp)):
        raise ConfigError(f"cparams: must be finite with {setup.cparams.size} columns for {setup.controller}")
    if initial_states is None:
        states = np.repeat(default_initial_state(setup)[None, :], cp.shape[0], axis=0)
    else:
        states = np.atleast_2d(np.asarray(initial_states, dtype=np.float64))
        if states.shape[1] != setup.N + 3:
            raise ConfigError(f"initial_states: must have N + 3 = {setup.N + 3} columns")
        _check_states(states, setup, "initial_states")
    B = states.shape[0]
    if cp.shape[0] not in (1, B):
        raise ConfigError(f"cparams: has {cp.shape[0]} rows; need 1 or one per initial state ({B})")
    d0 = np.zeros(B) if deltas0 is None else np.asarray(deltas0, dtype=np.float64).reshape(B)
    out = BatchOut.empty(B, setup.N)
    p = setup.path
    run_batch(setup.model, setup.reference, _stop(setup), cp, np.ascontiguousarray(states), d0, out, setup.command)
    return BatchResult(setup=setup, status=out.status, steps=out.steps, rmse_y_m=np.sqrt(out.sum_ey2 / out.steps),
                       psi_max_deg=np.degrees(out.psi_max), completion_pct=p.s[out.j] / p.length * 100.0,
                       saturation_residual_max=out.dsat_max, final_state=out.state, final_delta=out.delta)
