"""The one compiled step loop of the closed loop (explicit Euler), behind every simulation.

Step ``k`` of :func:`run` (``j_{-1} = 0``, ``delta(-1) = delta0``):

1. **geometry**: axle positions, velocities and heading trigonometry from the state
   (:func:`analysis.model.kernel.chain_geometry`); for ``k > 0`` stop as *jackknife* if any
   ``|psi_i| >= psi_jk`` (the crossing state is not recorded);
2. **reference** pose of the last axle: the path polyline (nearest sample ``j_k`` among
   ``j_{k-1} .. j_{k-1} + W``, optionally the interpolated foot point,
   :func:`analysis.model.kernel.reference_point`), or with ``Reference.exact`` the exact projection onto
   the line / circle of curvature ``Reference.curvature`` through the origin (``j`` stays 0);
3. **controller** command ``delta_cmd`` (:func:`analysis.model.controllers.control`);
4. **command line** (``Command.active``): ``delta_ref + gain (delta_cmd - delta_ref)``, delayed ``delay`` steps
   (the first ``delay`` steps apply ``delta_ref``);
5. **actuator** (``Model.rate_limited``; else the command is applied as is):
   ``delta(k) = delta(k-1) + sat(alpha (sat(u, +-delta_max) - delta(k-1)), +-rate_max dt)``
   (:func:`analysis.model.kernel.steer`; ``alpha = 1`` is Eq. (28), ``alpha = dt / tau`` a first-order lag);
6. **record** sample ``k``: the full series (:class:`Series`), running metrics (:class:`Metrics`) or
   ``e_y`` and the steering (:class:`Trace`);
7. **termination**: with ``Stop.fixed`` after ``Stop.kmax`` Euler steps (tested before step 1 of the next
   sample, so the last state is the one after the last step); otherwise *completed* if
   ``C_path = s(j_k) / s(N_p) >= C_succ``, *timeout* if ``k dt >= T_max``, the record is full or the command is
   not finite (the last recorded state is then the final state);
8. **Euler step** with ``delta(k)`` (:func:`analysis.model.kernel.euler_step`).

The data are small NamedTuples of arrays and scalars (:class:`Model`, :class:`Reference`, :class:`Stop`,
:class:`Command` and a record). The five options (record type, ``Reference.exact``, ``Model.rate_limited``,
``Command.active``, ``Stop.fixed``) are compile-time constants: :func:`step_loop` compiles the one loop
source for a combination of them (numba prunes the other branches before typing, so every
specialisation is as small and as fast as a hand-written loop), and :func:`run` picks the
specialisation from the tuples' flags. In use: the full series of one run
(:func:`analysis.sim.simulate.simulate`, through :func:`single_kernel`), the metrics of the parallel batch
(:func:`analysis.sim.batch.run_batch`, the loop inlined into its ``prange`` body), and :func:`trace`, the
fixed-step driver of the margin cross-check and of the CVODES comparison.

numba caveats: a tuple's array read inside the loop costs a reference-count update (an atomic
operation) per access, so the loop takes every array out of its tuples once, before the loop. Inside a
``prange`` body numba's dead-code elimination drops a write into an array it cannot trace to a function
argument (one reached through a tuple: numba issues #5872, #7135) unless the array is read or written
again later; the record arrays are written on every step of the loop, and
:func:`~analysis.sim.batch.run_batch` passes its outputs as separate arguments.

Examples
--------
>>> from analysis.config.params import load_config
>>> from analysis.config.paths import builtin_path
>>> from analysis.sim.simulate import default_initial_state, make_setup
>>> cfg = load_config()
>>> setup = make_setup(cfg, builtin_path("straight", cfg.run.path_ds_m))
>>> s0 = default_initial_state(setup)
>>> s0[1] += 0.001  # the chain 1 mm to the left of the line
>>> e_y, d, last = trace(setup.model, setup.reference, setup.cparams, s0, 1000)  # 1000 steps, no jackknife test
>>> e_y.shape, round(float(e_y[0]), 6), bool(np.abs(e_y[-100:]).max() < 0.5e-3)
((1000,), 0.001, True)
"""

from __future__ import annotations

import functools
import math
import types
import warnings
from typing import NamedTuple

import numpy as np
from numba import njit
from numba.core.errors import NumbaPerformanceWarning

from analysis.model.controllers import control_for
from analysis.model.coordinates import project
from analysis.model.kernel import chain_geometry, cos_psi, euler_step, jackknifed, nearest_in_window, \
    reference_point, scratch, sin_psi, steer, wrap
from analysis.sim.metrics import PEAK_CANDIDATE_TOL

__all__ = ["COMPLETED", "Command", "JACKKNIFE", "Metrics", "Model", "NO_JACKKNIFE", "PLAIN", "RUNNING", "Reference",
           "Series", "Stop", "TIMEOUT", "Trace", "arc_reference", "njit_with_globals", "run", "single_kernel",
           "step_loop", "trace", "track_abs_max", "track_peak"]

#: Status codes of :func:`run` (names in :data:`analysis.sim.metrics.STATUS_NAMES`).
RUNNING, COMPLETED, JACKKNIFE, TIMEOUT = 0, 1, 2, 3
#: ``Stop.cos_jk`` that never triggers (``cos psi >= -1``): no jackknife test.
NO_JACKKNIFE = -2.0


class Model(NamedTuple):
    """Vehicle, controller constants and steering actuator of the loop (SI units, rad).

    ``L = [L_0..L_N]`` (m), ``v0`` (m/s, negative in reverse), ``dt`` (s); ``code`` selects the controller
    (:data:`analysis.model.controllers.CONTROLLERS`), ``sin_psi_max`` (N+1, index 0 unused) and
    ``tan_delta_max`` are its limits; ``delta_max`` (rad), ``rate_dt`` (rad per step) and ``alpha`` (-) are the
    actuator's (module docstring, step 5); ``rate_limited = False`` applies the command unchanged. ``a = [0,
    a_1..a_N]`` (m) are the hitch offsets (all zero: on-axle). With ``sensed`` the controller sees the state through
    :func:`measure` with ``sense = [sigma_pos (m), sigma_theta, sigma_psi, b_pos (m), b_theta, b_psi, resolution]``
    (rad) and the noise of run ``b`` seeded with ``seed + b``. With ``varying`` the tractor moves at
    ``v0 speed_factor(vprof, t)`` and the law assumes ``vprof[3]`` times that (:func:`speed_factor`). ``tan_alpha``
    (N+1) are the tangents of the axles' lateral slip angles (:class:`analysis.config.params.Slip`); with
    ``slip_random > 0`` (rad) each run adds to every angle one uniform draw in ``+-slip_random``, from the run's
    seed ``seed + b``. ``slipping`` selects the slip path of the loop.
    """

    L: np.ndarray
    v0: float
    dt: float
    reverse: bool
    code: int
    sin_psi_max: np.ndarray
    tan_delta_max: float
    delta_max: float
    rate_dt: float
    alpha: float
    rate_limited: bool
    a: np.ndarray
    sense: np.ndarray
    sensed: bool
    seed: int
    vprof: np.ndarray
    varying: bool
    tan_alpha: np.ndarray
    slip_random: float
    slipping: bool


#: Profile codes of ``Model.vprof[0]`` (:class:`analysis.config.params.Speed`).
SPEED_PROFILES = ("constant", "ramp", "stop-and-go", "sine")


@njit(cache=True, error_model="numpy")
def speed_factor(vprof: np.ndarray, t: float) -> float:
    """``p(t)`` of :class:`analysis.config.params.Speed` for ``vprof = [code, amplitude, period (s), ratio]``.

    >>> import numpy as np
    >>> [round(speed_factor(np.array([2.0, 0.5, 40.0, 1.0]), t), 3) for t in (0.0, 5.0, 15.0, 25.0, 35.0)]
    [1.0, 0.75, 0.5, 0.75, 1.0]
    """
    code = int(vprof[0])
    A = vprof[1]
    P = vprof[2]
    if code == 1:
        return 1.0 - A + A * min(t / P, 1.0)
    if code == 2:
        ph = (t / P) % 1.0
        if ph < 0.25:
            w = 4.0 * ph
        elif ph < 0.5:
            w = 1.0
        elif ph < 0.75:
            w = 3.0 - 4.0 * ph
        else:
            w = 0.0
        return 1.0 - A * w
    if code == 3:
        return 1.0 + A * math.sin(2.0 * math.pi * t / P)
    return 1.0


@njit(cache=True, error_model="numpy")
def measure(state: np.ndarray, sense: np.ndarray, out: np.ndarray) -> None:
    """The state as the sensors give it (:class:`analysis.config.params.Sensing`), into ``out``.

    Tractor pose with Gaussian noise and bias, hitch angles ``psi_i = theta_{i-1} - theta_i`` with noise, bias
    and the encoder quantiser; the trailer headings are rebuilt from them. Draws from numba's generator (seeded
    per run by the loop).
    """
    n = state.shape[0] - 3
    out[0] = state[0] + sense[3] + (sense[0] * np.random.normal() if sense[0] > 0.0 else 0.0)
    out[1] = state[1] + sense[3] + (sense[0] * np.random.normal() if sense[0] > 0.0 else 0.0)
    out[2] = state[2] + sense[4] + (sense[1] * np.random.normal() if sense[1] > 0.0 else 0.0)
    for i in range(1, n + 1):
        psi = wrap(state[1 + i] - state[2 + i]) + sense[5] + (sense[2] * np.random.normal() if sense[2] > 0.0 else 0.0)
        if sense[6] > 0.0:
            psi = sense[6] * math.floor(psi / sense[6] + 0.5)
        out[2 + i] = out[1 + i] - psi


class Reference(NamedTuple):
    """The reference: path arrays ``x, y`` (m), ``theta`` (rad), ``s`` (m), ``kappa`` (1/m), the search window
    (points), the longest chord ``step_max`` (m) and ``interpolate`` (:func:`analysis.model.kernel.reference_point`);
    or, with ``exact``, the line / circle of curvature ``curvature`` (1/m) of
    :func:`analysis.model.coordinates.project` (the path arrays are then placeholders)."""

    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    s: np.ndarray
    kappa: np.ndarray
    window: int
    step_max: float
    interpolate: bool
    exact: bool
    curvature: float


class Stop(NamedTuple):
    """Termination: ``cos_jk = cos psi_jk`` (:data:`NO_JACKKNIFE` disables the test), ``c_succ`` (%), ``t_max``
    (s), ``kmax`` the capacity of the record (samples), ``fixed``: exactly ``kmax`` Euler steps instead."""

    cos_jk: float
    c_succ: float
    t_max: float
    kmax: int
    fixed: bool


class Command(NamedTuple):
    """Steering command line: ``delta_ref + gain (delta_cmd - delta_ref)`` (rad) delayed ``delay`` steps when
    ``active``; ``delta_ref`` is also subtracted from the steering recorded in a :class:`Trace`."""

    gain: float
    delta_ref: float
    delay: int
    active: bool


#: The command as the controller gives it.
PLAIN = Command(1.0, 0.0, 0, False)


class Series(NamedTuple):
    """Full time series, row ``k`` = sample ``k``: ``state`` (K, N+3), ``cmd`` and ``delta`` (K,) rad,
    ``err`` (K, 3) ``[e_y (m), e_theta, e_h (rad)]``, ``stage`` (K, 5, N+1) controller diagnostics,
    ``j`` (K,) reference index, ``vel`` (K, N+1) axle speeds m/s; and the peaks kept as the loop runs
    (:func:`track_peak`, :func:`track_abs_max`, read by :func:`analysis.sim.metrics.metrics_from_record`):
    ``peak`` (3, N+1), ``near`` (N+1, C) and ``count`` (N+1,)."""

    state: np.ndarray
    cmd: np.ndarray
    delta: np.ndarray
    err: np.ndarray
    stage: np.ndarray
    j: np.ndarray
    vel: np.ndarray
    peak: np.ndarray
    near: np.ndarray
    count: np.ndarray

    @classmethod
    def empty(cls, kmax: int, n: int, candidates: int = 16) -> Series:
        """Room for ``kmax`` samples of a chain with ``n`` trailers, and ``candidates`` near-peak hitch angles
        per hitch (more fall back to a pass over the series)."""
        return cls(np.empty((kmax, n + 3)), np.empty(kmax), np.empty(kmax), np.empty((kmax, 3)),
                   np.empty((kmax, 5, n + 1)), np.empty(kmax, dtype=np.int64), np.empty((kmax, n + 1)),
                   np.zeros((3, n + 1)), np.zeros((n + 1, candidates)), np.zeros(n + 1, dtype=np.int64))


class Metrics(NamedTuple):
    """Running metrics: ``sum_ey2`` (1,) sum of ``e_y^2`` (m^2); per hitch i = 1..N (index 0 unused) the
    ``(cos, sin)`` of the largest ``|psi_i|`` so far (``c_min``, ``s_at``; start 2 and 0: exact, no atan2 per
    step) and ``dsat_max``, the largest ``|d_i,sat|`` (rad/s)."""

    sum_ey2: np.ndarray
    c_min: np.ndarray
    s_at: np.ndarray
    dsat_max: np.ndarray


class Trace(NamedTuple):
    """``e_y`` (K,) m and ``delta`` (K,), the applied steering minus ``Command.delta_ref``, rad."""

    e_y: np.ndarray
    delta: np.ndarray


@njit(cache=True, error_model="numpy", inline="always")
def track_peak(peak: np.ndarray, near: np.ndarray, count: np.ndarray, i: int, d: float) -> None:
    """Fold hitch ``i``'s unwrapped angle ``d = theta_{i-1} - theta_i`` (rad) of one sample into the peaks.

    ``peak[0, i]`` is the largest ``|d|`` so far (NaN once a NaN came, as numpy's ``max``); ``near[i, :count[i]]``
    are the samples within :data:`~analysis.sim.metrics.PEAK_CANDIDATE_TOL` of it, pruned when it grows, so at
    the end they are every sample within that tolerance of the final peak. When more than ``near.shape[1]``
    are needed, ``count[i] = -1`` and ``peak[2, i]`` keeps the largest ``|d|`` that did not fit; a later peak
    beyond that by more than the tolerance makes the stored ones complete again.
    """
    a = abs(d)
    top = peak[0, i]
    if top != top:  # a NaN came: the metrics are computed from the series
        return
    m = count[i]
    if not (a <= top):  # a new peak, or a NaN
        peak[0, i] = a
        if a != a:
            return
        lo = a - PEAK_CANDIDATE_TOL
        if m < 0 and peak[2, i] < lo:  # every sample that did not fit is now out of the band
            m = near.shape[1]
        if m >= 0:
            kept = 0
            for c in range(m):
                if abs(near[i, c]) >= lo:
                    near[i, kept] = near[i, c]
                    kept += 1
            m = kept
    elif a < top - PEAK_CANDIDATE_TOL:
        return
    if m < 0 or m >= near.shape[1]:
        count[i] = -1
        if not (a <= peak[2, i]):
            peak[2, i] = a
        return
    near[i, m] = d
    count[i] = m + 1


@njit(cache=True, error_model="numpy", inline="always")
def track_abs_max(peak: np.ndarray, i: int, x: float) -> None:
    """``peak[1, i] = max(peak[1, i], |x|)``, NaN once a NaN came (numpy's ``max``)."""
    a = abs(x)
    top = peak[1, i]
    if top == top and not (a <= top):
        peak[1, i] = a


def arc_reference(kappa: float) -> Reference:
    """Exact reference on the line (``kappa = 0``) or circle of curvature ``kappa`` (1/m) through the origin."""
    z = np.zeros(1)
    # the curvature array holds the arc's curvature: the bsrvh-ff law reads its feed-forward from it (j = 0)
    return Reference(z, z, z, z, np.full(1, float(kappa)), 0, 0.0, False, True, float(kappa))


#: Record types of :func:`step_loop`.
_RECORDS = (Series, Metrics, Trace)


def njit_with_globals(fn, names: dict, **options):
    """``njit(cache=True, error_model="numpy", **options)`` of ``fn`` with the compiled functions ``names`` as
    globals of its own copy of its module's namespace.

    numba keys its on-disk cache on the pickled closure cells, and a dispatcher pickles with a per-process random
    id, so a closure over a compiled function missed the cache in every new process (the batch recompiled, about
    5 s, and appended one more entry to the cache index each time). As globals they are not part of the key; the
    closure holds only the plain flags that tell the specialisations apart, and ``fn`` must read them.
    """
    copy = types.FunctionType(fn.__code__, dict(fn.__globals__, **names), fn.__name__, fn.__defaults__,
                              fn.__closure__)
    copy.__qualname__ = fn.__qualname__
    return njit(cache=True, error_model="numpy", **options)(copy)


@functools.lru_cache(maxsize=None)
def step_loop(record: type, exact: bool, rate_limited: bool, scaled: bool, fixed: bool, sensed: bool = False,
              varying: bool = False, slipping: bool = False, law: int = -1):
    """The compiled loop for one combination of options (module docstring); memoised.

    Parameters
    ----------
    record : type
        :class:`Series`, :class:`Metrics` or :class:`Trace`.
    exact, rate_limited, scaled, fixed, sensed, varying, slipping : bool
        ``Reference.exact``, ``Model.rate_limited``, ``Command.active``, ``Stop.fixed``, ``Model.sensed``,
        ``Model.varying``, ``Model.slipping``.
    law : int
        ``Model.code``: the loop compiles that controller alone
        (:func:`analysis.model.controllers.control_for`); -1 dispatches on ``model.code`` at run time.

    Returns
    -------
    numba dispatcher
        ``run(model, ref, stop, command, cparams, state0, delta0, rec, index) -> (state, k, status, j, delta)`` as
        :func:`run` (``inline="always"``: inlined where compiled code calls it); ``index`` is the run's number in
        a batch (the sensing noise is seeded with ``model.seed + index``).
    """
    if record not in _RECORDS:
        raise TypeError(f"record: one of {[r.__name__ for r in _RECORDS]}, got {record!r}")
    full = record is Series
    metrics = record is Metrics
    exact, rate_limited, scaled, fixed, sensed = bool(exact), bool(rate_limited), bool(scaled), bool(fixed), bool(sensed)
    varying, slipping, law = bool(varying), bool(slipping), int(law)

    # The flags above are closure constants: numba prunes every `if` on them before typing. Every array
    # is taken out of its tuple here, once (module docstring).
    def loop(model, ref, stop, command, cparams, state0, delta0, rec, index):
        L = model.L
        a_off = model.a
        tan_alpha = model.tan_alpha
        v0 = model.v0
        dt = model.dt
        sin_psi_max = model.sin_psi_max
        px = ref.x
        py = ref.y
        pth = ref.theta
        ps = ref.s
        pk = ref.kappa
        if full:
            r_state, r_cmd, r_delta, r_err, r_stage, r_j, r_vel, r_peak, r_near, r_count = rec
            for i in range(L.shape[0]):  # a record may be reused: the peaks start afresh
                r_peak[0, i] = 0.0
                r_peak[1, i] = 0.0
                r_peak[2, i] = 0.0
                r_count[i] = 0
        elif metrics:
            r_sum, r_cmin, r_sat, r_dsat = rec
        else:
            r_ey, r_delta = rec
        n = L.shape[0] - 1
        state = state0.copy()
        nxt, pos, vel, trig, errs, stage = scratch(state)
        if sensed or slipping:
            np.random.seed(model.seed + index)
        if slipping:  # the run's slip: the configured angles plus one bounded draw per axle
            tan_a = tan_alpha.copy()
            if model.slip_random > 0.0:
                for i in range(n + 1):
                    tan_a[i] = math.tan(math.atan(tan_a[i]) + model.slip_random * (2.0 * np.random.random() - 1.0))
        else:
            tan_a = np.zeros(0)
        if sensed:
            meas, pos_m, vel_m, trig_m, _e, _s = scratch(state)
        if scaled:
            buf = np.full(command.delay + 1, command.delta_ref)
        s_end = ps[ps.shape[0] - 1]
        j = 0
        delta_prev = delta0
        k = 0
        while True:
            if fixed:
                if k >= stop.kmax:
                    return state, k, TIMEOUT, j, delta_prev
            if varying:  # the true speed, and the law's (its speeds and v0 follow the assumed one)
                v_true = v0 * speed_factor(model.vprof, k * dt)
                v_law = v_true * model.vprof[3]
            else:
                v_true = v0
                v_law = v0
            chain_geometry(state, L, a_off, v_law, pos, vel, trig)
            if k > 0 and jackknifed(trig, stop.cos_jk):
                return state, k, JACKKNIFE, j, delta_prev
            # two copies of the reference and control calls, not one call on aliased arrays: an alias of an array
            # costs reference-count updates every step (998 -> 751 ns per step, benchmarks/bench.py --quick --sim)
            if sensed:  # the controller sees the measured state; the e_y recorded is the true one (below)
                measure(state, model.sense, meas)
                chain_geometry(meas, L, a_off, v_law, pos_m, vel_m, trig_m)
                if exact:
                    xr, yr, thr = project(pos_m[n, 0], pos_m[n, 1], ref.curvature)
                else:
                    j = nearest_in_window(pos_m[n, 0], pos_m[n, 1], px, py, j, ref.window, ref.step_max)
                    xr, yr, thr = reference_point(pos_m[n, 0], pos_m[n, 1], px, py, pth, j, ref.interpolate)
                cmd = control(model.code + 0 * law, cparams, meas, pos_m, vel_m, j, xr, yr, thr, px, py, pth, ps, pk,
                              v_law, L,
                              model.reverse, sin_psi_max, model.tan_delta_max, errs, stage)
            else:
                if exact:
                    xr, yr, thr = project(pos[n, 0], pos[n, 1], ref.curvature)
                else:
                    j = nearest_in_window(pos[n, 0], pos[n, 1], px, py, j, ref.window, ref.step_max)
                    xr, yr, thr = reference_point(pos[n, 0], pos[n, 1], px, py, pth, j, ref.interpolate)
                cmd = control(model.code + 0 * law, cparams, state, pos, vel, j, xr, yr, thr, px, py, pth, ps, pk,
                              v_law, L,
                              model.reverse, sin_psi_max, model.tan_delta_max, errs, stage)
            if sensed:
                errs[0] = -math.sin(thr) * (pos[n, 0] - xr) + math.cos(thr) * (pos[n, 1] - yr)
            u = cmd
            if scaled:
                buf[k % (command.delay + 1)] = command.delta_ref + command.gain * (cmd - command.delta_ref)
                u = buf[(k + 1) % (command.delay + 1)]
            delta = u
            if rate_limited:
                delta = steer(u, delta_prev, model.delta_max, model.rate_dt, model.alpha)
            if full:  # element loops: a slice copy costs ~10 ns each outside a parfor
                for i in range(n + 3):
                    r_state[k, i] = state[i]
                r_cmd[k] = cmd
                r_delta[k] = delta
                for i in range(3):
                    r_err[k, i] = errs[i]
                for i in range(n + 1):
                    for row in range(5):
                        r_stage[k, row, i] = stage[row, i]
                    r_vel[k, i] = vel[i]
                r_j[k] = j
                for i in range(1, n + 1):  # the peaks of the metrics (metrics_from_record), as numpy takes them
                    track_peak(r_peak, r_near, r_count, i, state[1 + i] - state[2 + i])
                    track_abs_max(r_peak, i, stage[3, i])
            elif metrics:
                r_sum[0] += errs[0] * errs[0]
                for i in range(1, n + 1):
                    c = cos_psi(trig, i)
                    if c < r_cmin[i]:
                        r_cmin[i] = c
                        r_sat[i] = sin_psi(trig, i)
                    d = abs(stage[3, i])
                    if d > r_dsat[i]:
                        r_dsat[i] = d
            else:
                r_ey[k] = errs[0]
                r_delta[k] = delta - command.delta_ref
            k += 1
            if not fixed:
                if ps[j] / s_end * 100.0 >= stop.c_succ:
                    return state, k, COMPLETED, j, delta_prev
                if (k - 1) * dt >= stop.t_max or k >= stop.kmax or not math.isfinite(cmd):
                    return state, k, TIMEOUT, j, delta_prev
            if varying:
                chain_geometry(state, L, a_off, v_true, pos, vel, trig)
            if slipping:
                euler_step(state, L, a_off, tan_a, v_true, delta, dt, vel, trig, nxt)
            else:
                euler_step(state, L, a_off, tan_alpha, v_true, delta, dt, vel, trig, nxt)
            state, nxt = nxt, state  # no copy
            delta_prev = delta

    # ``law``, a closure cell read above, keys the cache entry of each specialisation
    return njit_with_globals(loop, {"control": control_for(law)}, inline="always")


def run(model: Model, ref: Reference, stop: Stop, command: Command, cparams: np.ndarray, state0: np.ndarray,
        delta0: float, rec: Series | Metrics | Trace, index: int = 0) -> tuple:
    """Simulate one run (module docstring) from ``state0 = [x0, y0, theta_0..N]`` (m, rad), ``delta0`` (rad).

    ``cparams`` is the controller's parameter vector; ``rec`` a :class:`Series` or :class:`Trace` with room for
    ``stop.kmax`` samples, or a :class:`Metrics`; ``index`` seeds the sensing noise (``model.seed + index``).

    Returns
    -------
    tuple
        ``(state, k, status, j, delta)``: the final state (a new array), the number of recorded samples, the
        status code, the last reference index and the last steering angle applied in an Euler step (rad).
    """
    loop = single_kernel(type(rec), ref.exact, model.rate_limited, command.active, stop.fixed, model.sensed,
                         model.varying, model.slipping, model.code)
    args = (model, ref, stop, command, cparams, state0, float(delta0), rec, int(index))
    if loop.signatures:
        return loop(*args)
    with warnings.catch_warnings():  # the first call compiles (or loads): see single_kernel
        warnings.simplefilter("ignore", NumbaPerformanceWarning)
        return loop(*args)


@functools.lru_cache(maxsize=None)
def single_kernel(record: type, exact: bool, rate_limited: bool, scaled: bool, fixed: bool, sensed: bool = False,
                  varying: bool = False, slipping: bool = False, law: int = -1):
    """:func:`step_loop`'s loop for one run, inlined into a function compiled on numba's parallel pipeline.

    The body holds no ``prange`` and no array expression numba could parallelise (every parallel transform is
    off), so no parfor is created and no thread is started: the loop runs in the calling thread. The parallel
    pipeline alone makes it faster, and its results are the same bit for bit: the figure-eight run with full
    recording, 353 against 292 ns per step (idle machine, best of 15, three interleaved rounds), every record
    array ``np.array_equal`` (``tests/test_simulate.py``). Memoised: each combination compiles once.
    """
    flags = (record, bool(exact), bool(rate_limited), bool(scaled), bool(fixed), bool(sensed), bool(varying),
             bool(slipping), int(law))

    def single(model, ref, stop, command, cparams, state0, delta0, rec, index):
        return inlined_loop(model, ref, stop, command, cparams, state0, delta0, rec, index + 0 * len(flags))

    return njit_with_globals(single, {"inlined_loop": step_loop(*flags)}, parallel=_NO_PARALLEL_TRANSFORMS)


#: numba's parallel pipeline with every transform off (:func:`single_kernel`).
_NO_PARALLEL_TRANSFORMS = dict(comprehension=False, prange=False, inplace_binop=False, reduction=False, setitem=False,
                               numpy=False, stencil=False, fusion=False)
# the pipeline then says, correctly, that it parallelised nothing: that is the intent, so run() silences that
# warning (NumbaPerformanceWarning) around the compiling call


def trace(model: Model, ref: Reference, cparams: np.ndarray, state0: np.ndarray, steps: int,
          command: Command = PLAIN, cos_jk: float = NO_JACKKNIFE, delta0: float | None = None):
    """Fixed-step run: ``steps`` Euler steps (fewer if it jackknifes), recording ``e_y`` and the steering.

    Parameters
    ----------
    model, ref : Model, Reference
    cparams : array
        Controller parameter vector.
    state0 : array
        ``[x0, y0, theta_0..theta_N]`` (m, rad).
    steps : int
        Number of Euler steps.
    command : Command
        Scaling and delay of the steering command (default: none).
    cos_jk : float
        ``cos psi_jk``; default :data:`NO_JACKKNIFE`.
    delta0 : float, optional
        Steering angle before the first step, rad; default ``command.delta_ref``.

    Returns
    -------
    tuple
        ``(e_y (m), delta - delta_ref (rad), last state)``; the series have one entry per step taken.
    """
    steps = int(steps)
    rec = Trace(np.zeros(steps), np.zeros(steps))
    stop = Stop(float(cos_jk), 0.0, 0.0, steps, True)
    d0 = command.delta_ref if delta0 is None else delta0
    last, k, _, _, _ = run(model, ref, stop, command, cparams, np.ascontiguousarray(state0, dtype=np.float64), d0,
                           rec)
    return rec.e_y[:k], rec.delta[:k], last
