"""Reference nonlinear simulator (Section 3.2-3.3): explicit Euler, Eq. (28) steering limits, termination.

One step ``k``:

1. rebuild the axle positions and velocities from the state (each L_i exact);
2. reference point ``j_k`` = nearest path point to the last trailer among ``j_{k-1} .. j_{k-1} + W``
   (``run.window_points``; ``j_{-1} = 0``), and ``C_path = s(j_k) / s(N_p)``; the reference pose is
   that sample, or with ``run.interpolate_reference`` a continuous projection onto the segments next to it
   (:func:`analysis.model.kernel.reference_point`);
3. ``delta_cmd`` from the controller, then Eq. (28): angle limit, then rate limit from ``delta(k-1)``;
4. record sample ``k``; stop as *completed* if ``C_path >= C_succ``, as *timeout* if ``k dt >= T_max``;
5. Euler step with ``delta(k)``; stop as *jackknife* if any ``|psi_i|`` reaches ``psi_jk`` (the
   crossing sample is not stored, so the reported max may be slightly below 90 deg, as in the paper).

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit, prange

from analysis.model.controllers import control, controller_spec
from analysis.model.kernel import chain_geometry, cos_psi, euler_step, nearest_in_window, reference_point, scratch, sin_psi
from analysis.sim.metrics import STATUS_NAMES, RunMetrics, SteeringChatter, metrics_from_series, steering_chatter
from analysis.config.params import Config
from analysis.errors import ConfigError
from analysis.config.paths import ReferencePath

__all__ = ["BatchResult", "SimResult", "SimSetup", "default_initial_state", "make_setup", "simulate",
           "simulate_batch"]

RUNNING, COMPLETED, JACKKNIFE, TIMEOUT = 0, 1, 2, 3


@dataclass(frozen=True, eq=False)
class SimSetup:
    """Everything the compiled loop needs, as arrays (SI units, rad)."""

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

    @property
    def N(self) -> int:
        return self.L.shape[0] - 1


def make_setup(cfg: Config, path: ReferencePath, controller: str = "bsrvh") -> SimSetup:
    """Pack a configuration, a path and a controller name for the compiled loop."""
    spec = controller_spec(controller)
    lim = cfg.limits
    t_max = min(cfg.run.t_max_s, cfg.run.t_max_factor * path.length / abs(cfg.run.v0_m_s))
    return SimSetup(
        cfg=cfg, path=path, controller=spec.name, code=spec.code, cparams=spec.pack(cfg),
        L=np.array([cfg.vehicle.L0_m, *cfg.vehicle.L_m], dtype=np.float64), v0=float(cfg.run.v0_m_s),
        dt=float(cfg.run.dt_s), reverse=bool(cfg.run.reverse),
        sin_psi_max=np.array([0.0, *np.sin(np.radians(lim.psi_cmd_max_deg))]),
        tan_delta_max=math.tan(math.radians(lim.delta_max_deg)), delta_max=math.radians(lim.delta_max_deg),
        delta_rate_max=math.radians(lim.delta_rate_max_deg_s), psi_jk=math.radians(lim.psi_jackknife_deg),
        step_max=float(np.max(np.hypot(np.diff(path.x), np.diff(path.y)))),
        c_succ=float(cfg.run.c_succ_pct), t_max=float(t_max), window=int(cfg.run.window_points),
        interpolate=bool(cfg.run.interpolate_reference),
    )


def default_initial_state(setup: SimSetup) -> np.ndarray:
    """Last trailer at the path start on its tangent, chain straight (``delta = 0`` is separate).

    Returns ``[x0, y0, theta_0..theta_N]``: every heading points against the travel direction in
    reverse (``theta_i = theta_ref(0) + pi``), and the tractor sits ``sum L_i`` from the last axle.
    """
    p = setup.path
    th = p.theta[0] + (math.pi if setup.reverse else 0.0)
    reach = float(np.sum(setup.L[1:]))
    x0 = p.x[0] + reach * math.cos(th)
    y0 = p.y[0] + reach * math.sin(th)
    return np.array([x0, y0, *([th] * (setup.N + 1))], dtype=np.float64)


@njit(cache=True, error_model="numpy")
def _steer(delta_cmd: float, delta_prev: float, delta_max: float, rate_dt: float) -> float:
    """Eq. (28): angle limit, then rate limit relative to the previous applied angle."""
    d_lim = min(max(delta_cmd, -delta_max), delta_max)
    return delta_prev + min(max(d_lim - delta_prev, -rate_dt), rate_dt)


@njit(cache=True, error_model="numpy")
def _jackknifed(trig: np.ndarray, cos_jk: float) -> bool:
    """Any ``|psi_i| >= psi_jk``, tested as ``cos psi_i <= cos psi_jk`` (equivalent on [0, pi])."""
    for i in range(1, trig.shape[0]):
        if cos_psi(trig, i) <= cos_jk:
            return True
    return False


@njit(cache=True, error_model="numpy", inline="always")
def _sample(state, delta_prev, j, code, cparams, L, v0, dt, reverse, sin_psi_max, tan_dmax, dmax, drate, window,
            step_max, interp, px, py, pth, ps, pk, pos, vel, trig, errs, stage):
    """Steps 2-3 of the module docstring for a state whose geometry is already in pos/vel/trig."""
    n = L.shape[0] - 1
    j = nearest_in_window(pos[n, 0], pos[n, 1], px, py, j, window, step_max)
    xr, yr, thr = reference_point(pos[n, 0], pos[n, 1], px, py, pth, j, interp)
    cmd = control(code, cparams, state, pos, vel, j, xr, yr, thr, px, py, pth, ps, pk, v0, L, reverse, sin_psi_max,
                  tan_dmax, errs, stage)
    return j, cmd, _steer(cmd, delta_prev, dmax, drate * dt)


@njit(cache=True, error_model="numpy")
def _run_recorded(state0, delta0, code, cparams, L, v0, dt, reverse, sin_psi_max, tan_dmax, dmax, drate,
                  cos_jk, c_succ, t_max, window, step_max, interp, px, py, pth, ps, pk,
                  rec_state, rec_cmd, rec_delta, rec_err, rec_stage, rec_j, rec_vel):
    n = L.shape[0] - 1
    state = state0.copy()
    nxt, pos, vel, trig, errs, stage = scratch(state)
    j = 0
    delta_prev = delta0
    k = 0
    kmax = rec_cmd.shape[0]
    s_end = ps[ps.shape[0] - 1]
    while True:
        chain_geometry(state, L, v0, pos, vel, trig)
        if k > 0 and _jackknifed(trig, cos_jk):
            return k, 2  # the crossing state is not stored
        j, cmd, delta = _sample(state, delta_prev, j, code, cparams, L, v0, dt, reverse, sin_psi_max, tan_dmax,
                                dmax, drate, window, step_max, interp, px, py, pth, ps, pk, pos, vel, trig, errs,
                                stage)
        rec_state[k, :] = state
        rec_cmd[k] = cmd
        rec_delta[k] = delta
        rec_err[k, :] = errs
        rec_stage[k, :, :] = stage
        rec_j[k] = j
        rec_vel[k, :] = vel
        k += 1
        if ps[j] / s_end * 100.0 >= c_succ:
            return k, 1
        if (k - 1) * dt >= t_max or k >= kmax or not math.isfinite(cmd):
            return k, 3
        euler_step(state, L, v0, delta, dt, vel, trig, nxt)
        state[:] = nxt
        delta_prev = delta


@njit(cache=True, parallel=True, error_model="numpy")
def _run_batch(states0, deltas0, code, cparams, L, v0, dt, reverse, sin_psi_max, tan_dmax, dmax, drate,
               cos_jk, c_succ, t_max, window, step_max, interp, px, py, pth, ps, pk,
               out_status, out_steps, out_sum_ey2, out_psi_max, out_dsat_max, out_j, out_state, out_delta):
    """Metrics-only runs; row ``b`` of ``states0``/``cparams`` is run ``b`` (``cparams`` may have 1 row)."""
    n = L.shape[0] - 1
    B = states0.shape[0]
    s_end = ps[ps.shape[0] - 1]
    kmax = int(t_max / dt) + 2
    for b in prange(B):
        cp = cparams[b] if cparams.shape[0] > 1 else cparams[0]
        state = states0[b].copy()
        nxt, pos, vel, trig, errs, stage = scratch(state)
        # max |psi_i| is tracked as the (cos, sin) pair with the smallest cos: exact, no atan2 per step
        c_min = np.full(n + 1, 2.0)
        s_at = np.zeros(n + 1)
        dsat_max = np.zeros(n + 1)
        j = 0
        delta_prev = deltas0[b]
        status = 0
        k = 0
        sum_ey2 = 0.0
        while True:
            chain_geometry(state, L, v0, pos, vel, trig)
            if k > 0 and _jackknifed(trig, cos_jk):
                status = 2
                break
            j, cmd, delta = _sample(state, delta_prev, j, code, cp, L, v0, dt, reverse, sin_psi_max, tan_dmax,
                                    dmax, drate, window, step_max, interp, px, py, pth, ps, pk, pos, vel, trig, errs,
                                    stage)
            sum_ey2 += errs[0] * errs[0]
            for i in range(1, n + 1):
                c = cos_psi(trig, i)
                if c < c_min[i]:
                    c_min[i] = c
                    s_at[i] = sin_psi(trig, i)
                d = abs(stage[3, i])
                if d > dsat_max[i]:
                    dsat_max[i] = d
            k += 1
            if ps[j] / s_end * 100.0 >= c_succ:
                status = 1
                break
            if (k - 1) * dt >= t_max or k >= kmax or not math.isfinite(cmd):
                status = 3
                break
            euler_step(state, L, v0, delta, dt, vel, trig, nxt)
            state[:] = nxt
            delta_prev = delta
        out_status[b] = status
        out_steps[b] = k
        out_sum_ey2[b] = sum_ey2
        for i in range(1, n + 1):
            out_psi_max[b, i - 1] = math.atan2(abs(s_at[i]), c_min[i])
        out_dsat_max[b, :] = dsat_max[1:]
        out_j[b] = j
        out_state[b, :] = state
        out_delta[b] = delta_prev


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
        out[:, 1:] = np.arctan2(np.sin(th[:, :-1] - th[:, 1:]), np.cos(th[:, :-1] - th[:, 1:]))
        return out

    @property
    def pos(self) -> np.ndarray:
        L = self.setup.L
        th = self.state[:, 2:]
        out = np.zeros((th.shape[0], L.shape[0], 2))
        out[:, 0, 0] = self.state[:, 0]
        out[:, 0, 1] = self.state[:, 1]
        for i in range(1, L.shape[0]):
            out[:, i, 0] = out[:, i - 1, 0] - L[i] * np.cos(th[:, i])
            out[:, i, 1] = out[:, i - 1, 1] - L[i] * np.sin(th[:, i])
        return out

    @property
    def chatter(self) -> SteeringChatter:
        """Rate-limited share, largest command step and increment spread of the steering."""
        return steering_chatter(self.delta, self.delta_cmd, self.setup.delta_rate_max * self.setup.dt)

    def to_dict(self) -> dict:
        """The CLI's ``simulate --json`` contract plus run context."""
        d = self.metrics.to_dict()
        d.update(controller=self.setup.controller, path=self.setup.path.name, trailers=self.setup.N)
        return d

    def plot(self, out_png: str | None = None):
        """Trajectories over the reference path, hitch angles and steering over time (Figs. 3-6)."""
        from analysis.plotting import plot_run

        return plot_run(self, out_png)


def simulate(cfg: Config, path: ReferencePath, controller: str = "bsrvh", initial_state: np.ndarray | None = None,
             delta0: float = 0.0) -> SimResult:
    """Simulate one run and record its full time series.

    Parameters
    ----------
    cfg : Config
    path : ReferencePath
    controller : str
        A name from :data:`analysis.model.controllers.CONTROLLERS`.
    initial_state : array, optional
        ``[x0, y0, theta_0..theta_N]`` (m, rad); default :func:`default_initial_state`.
    delta0 : float
        Steering angle applied before the first step, rad.
    """
    setup = make_setup(cfg, path, controller)
    s0 = default_initial_state(setup) if initial_state is None else _check_state(initial_state, setup)
    if not math.isfinite(delta0) or abs(delta0) > setup.delta_max:
        raise ConfigError(f"delta0 = {delta0!r}: must be finite, within +-delta_max = {math.degrees(setup.delta_max):g} deg")
    n = setup.N
    kmax = int(setup.t_max / setup.dt) + 2
    rec_state = np.empty((kmax, n + 3))
    rec_cmd = np.empty(kmax)
    rec_delta = np.empty(kmax)
    rec_err = np.empty((kmax, 3))
    rec_stage = np.empty((kmax, 5, n + 1))
    rec_j = np.empty(kmax, dtype=np.int64)
    rec_vel = np.empty((kmax, n + 1))
    p = setup.path
    k, status = _run_recorded(s0, float(delta0), setup.code, setup.cparams, setup.L, setup.v0, setup.dt,
                              setup.reverse, setup.sin_psi_max, setup.tan_delta_max, setup.delta_max,
                              setup.delta_rate_max, math.cos(setup.psi_jk), setup.c_succ, setup.t_max,
                              setup.window, setup.step_max, setup.interpolate, p.x, p.y, p.theta, p.s, p.kappa,
                              rec_state, rec_cmd, rec_delta, rec_err, rec_stage, rec_j, rec_vel)
    st = rec_stage[:k]
    # views into the preallocated buffers (no copies): the result owns them
    res = dict(
        setup=setup, t=np.arange(k) * setup.dt, state=rec_state[:k], delta_cmd=rec_cmd[:k], delta=rec_delta[:k],
        e_y=rec_err[:k, 0], e_theta=rec_err[:k, 1], e_h=rec_err[:k, 2], theta_dot_d=st[:, 0], psi_d=st[:, 1],
        z=st[:, 2], d_sat=st[:, 3], e_psi=st[:, 4], j=rec_j[:k], vel=rec_vel[:k],
    )
    metrics = metrics_from_series(res["e_y"], res["state"], res["d_sat"], p.s[res["j"][-1]], p.length,
                                  STATUS_NAMES[status], setup.dt)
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
    psi = np.abs(np.arctan2(np.sin(dpsi), np.cos(dpsi)))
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


def simulate_batch(cfg: Config, path: ReferencePath, initial_states: np.ndarray | None = None,
                   cparams: np.ndarray | None = None, controller: str = "bsrvh",
                   deltas0: np.ndarray | None = None) -> BatchResult:
    """Run many simulations at once (parallel over runs), metrics only.

    Parameters
    ----------
    initial_states : array (B, N+3), optional
        One initial state per run; default: ``B`` copies of :func:`default_initial_state` where
        ``B`` is the number of ``cparams`` rows.
    cparams : array (B, P) or (1, P), optional
        One controller parameter vector per run (a gain sweep); default: the configuration's.
    deltas0 : array (B,), optional
        Initial steering angles, rad; default zeros.
    """
    setup = make_setup(cfg, path, controller)
    cp = setup.cparams[None, :] if cparams is None else np.atleast_2d(np.asarray(cparams, dtype=np.float64))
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
    n = setup.N
    out_status = np.empty(B, dtype=np.int64)
    out_steps = np.empty(B, dtype=np.int64)
    out_sum = np.empty(B)
    out_psi = np.empty((B, n))
    out_dsat = np.empty((B, n))
    out_j = np.empty(B, dtype=np.int64)
    out_state = np.empty((B, n + 3))
    out_delta = np.empty(B)
    p = setup.path
    _run_batch(states, d0, setup.code, cp, setup.L, setup.v0, setup.dt, setup.reverse, setup.sin_psi_max,
               setup.tan_delta_max, setup.delta_max, setup.delta_rate_max, math.cos(setup.psi_jk), setup.c_succ,
               setup.t_max, setup.window, setup.step_max, setup.interpolate, p.x, p.y, p.theta, p.s, p.kappa,
               out_status, out_steps, out_sum, out_psi, out_dsat, out_j, out_state, out_delta)
    return BatchResult(setup=setup, status=out_status, steps=out_steps, rmse_y_m=np.sqrt(out_sum / out_steps),
                       psi_max_deg=np.degrees(out_psi), completion_pct=p.s[out_j] / p.length * 100.0,
                       saturation_residual_max=out_dsat, final_state=out_state, final_delta=out_delta)
