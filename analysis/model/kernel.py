"""Compiled (numba) building blocks of the reference simulator: chain geometry, Euler step, wrap.

These are hand-written re-statements of :mod:`derivations.kinematics` for speed; the test
``tests/test_kernel.py`` shows they agree with the lambdified sympy derivation to 1e-12.

State vector convention (used everywhere): ``state = [x0, y0, theta_0, ..., theta_N]`` with the
tractor rear-axle centre in m and headings in rad. Trailer axle positions are not states: they are
rebuilt along the hitch chain from the tractor position and the headings, so every L_i is exact.
``L = [L_0, L_1, ..., L_N]`` in m; ``a = [0, a_1, ..., a_N]`` the hitch offsets in m (hitch ``i`` lies
``a_i`` behind the axle of body ``i-1``; all zero: the paper's on-axle chain, computed exactly as before).

numba is used (rather than vectorised numpy) because the simulation is a sequential loop with
data-dependent termination and a windowed nearest-point search: compiled, one step costs well under
a microsecond, and the batch runs parallelise over initial states with ``prange``. Compiled code is
cached on disk (``cache=True``) so only the first call ever pays the JIT.

Examples
--------
>>> import numpy as np
>>> pos = np.zeros((3, 2)); vel = np.zeros(3); trig = np.zeros((3, 2))
>>> chain_geometry(np.array([0.0, 0.0, 0.0, 0.0, 0.0]), np.array([2.65, 2.5, 2.5]), np.zeros(3), -0.4, pos, vel, trig)
>>> pos[2].tolist(), vel.tolist()
([-5.0, 0.0], [-0.4, -0.4, -0.4])
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["chain_geometry", "cos_psi", "scratch", "euler_step", "heading_rates", "hitch_angles", "jackknifed",
           "nearest_in_window", "nearest_in_window_bruteforce", "pose_errors", "reference_point", "sin_psi", "steer",
           "wrap"]


TWO_PI = 2.0 * math.pi


@njit(cache=True, error_model="numpy")
def wrap(a: float) -> float:
    """Eq. (1), angle wrapped to [-pi, pi], rad.

    Equal to ``atan2(sin a, cos a)`` within a few ulp (tests/test_kernel.py) but without three
    transcendental calls: inside [-pi, pi] the angle is returned as is, otherwise shifted by 2 pi k.
    """
    if -math.pi <= a <= math.pi:
        return a
    return a - TWO_PI * math.floor((a + math.pi) / TWO_PI)


def wrap_angles(a) -> np.ndarray:
    """Eq. (1) on arrays: ``atan2(sin a, cos a)`` elementwise, rad (the numpy counterpart of :func:`wrap`).

    Examples
    --------
    >>> wrap_angles(np.array([3 * math.pi / 2, -0.5])).round(6).tolist()
    [-1.570796, -0.5]
    """
    a = np.asarray(a, dtype=float)
    return np.arctan2(np.sin(a), np.cos(a))


@njit(cache=True, error_model="numpy")
def chain_geometry(state: np.ndarray, L: np.ndarray, a: np.ndarray, v0: float, pos: np.ndarray, vel: np.ndarray,
                   trig: np.ndarray) -> None:
    """Axle positions, on-axle speeds and heading trigonometry of every body, in place.

    ``pos[i] = (x_i, y_i)`` m with ``p_i = p_{i-1} - a_i (cos theta_{i-1}, sin theta_{i-1}) - L_i (cos theta_i,
    sin theta_i)``; ``vel[i] = v_i`` m/s with ``v_i = v_{i-1} cos psi_i`` (the on-axle speeds: the true speeds
    when every ``a_i = 0``, and the published law's model of them otherwise; the off-axle speeds need the
    steering, :func:`euler_step`); ``trig[i] = (cos theta_i, sin theta_i)``. ``cos psi_i`` is formed from the
    products of the heading trigonometry (no extra calls).
    """
    n = L.shape[0] - 1
    pos[0, 0] = state[0]
    pos[0, 1] = state[1]
    vel[0] = v0
    trig[0, 0] = math.cos(state[2])
    trig[0, 1] = math.sin(state[2])
    for i in range(1, n + 1):
        c = math.cos(state[2 + i])
        s = math.sin(state[2 + i])
        trig[i, 0] = c
        trig[i, 1] = s
        pos[i, 0] = pos[i - 1, 0] - L[i] * c - a[i] * trig[i - 1, 0]
        pos[i, 1] = pos[i - 1, 1] - L[i] * s - a[i] * trig[i - 1, 1]
        vel[i] = vel[i - 1] * (trig[i - 1, 0] * c + trig[i - 1, 1] * s)  # cos(theta_{i-1} - theta_i)


@njit(cache=True, error_model="numpy")
def scratch(state: np.ndarray):
    """Work arrays of one simulation loop for ``state = [x0, y0, theta_0..theta_N]``.

    Returns ``(nxt, pos, vel, trig, errs, stage)``: next state, axle positions (N+1, 2), velocities
    (N+1), heading (cos, sin) (N+1, 2), controller errors (3) and stage diagnostics (5, N+1).
    """
    n = state.shape[0] - 3
    return (np.empty_like(state), np.empty((n + 1, 2)), np.empty(n + 1), np.empty((n + 1, 2)), np.zeros(3),
            np.zeros((5, n + 1)))


@njit(cache=True, error_model="numpy")
def sin_psi(trig: np.ndarray, i: int) -> float:
    """``sin psi_i = sin(theta_{i-1} - theta_i)`` from the heading trigonometry."""
    return trig[i - 1, 1] * trig[i, 0] - trig[i - 1, 0] * trig[i, 1]


@njit(cache=True, error_model="numpy")
def cos_psi(trig: np.ndarray, i: int) -> float:
    """``cos psi_i = cos(theta_{i-1} - theta_i)`` from the heading trigonometry."""
    return trig[i - 1, 0] * trig[i, 0] + trig[i - 1, 1] * trig[i, 1]


@njit(cache=True, error_model="numpy")
def jackknifed(trig: np.ndarray, cos_jk: float) -> bool:
    """Any ``|psi_i| >= psi_jk``, tested as ``cos psi_i <= cos psi_jk`` (equivalent on [0, pi])."""
    for i in range(1, trig.shape[0]):
        if cos_psi(trig, i) <= cos_jk:
            return True
    return False


@njit(cache=True, error_model="numpy")
def steer(delta_cmd: float, delta_prev: float, delta_max: float, rate_dt: float, alpha: float) -> float:
    """Steering actuator: applied angle (rad) after ``delta_prev`` (rad) for the command ``delta_cmd`` (rad).

    ``delta = delta_prev + sat(alpha (sat(delta_cmd, +-delta_max) - delta_prev), +-rate_dt)`` with the
    rate limit ``rate_dt = delta_rate_max dt`` (rad per step). ``alpha = 1`` is Eq. (28) (angle limit, then
    rate limit; the product with 1.0 is exact); ``alpha = dt / tau`` is the Euler step of a first-order
    lag of time constant ``tau >= dt`` (``actuator.steering_lag_s``).

    >>> steer(0.5, 0.0, 0.3, 0.1, 1.0), steer(0.05, 0.0, 0.3, 0.1, 1.0), steer(0.05, 0.0, 0.3, 0.1, 0.5)
    (0.1, 0.05, 0.025)
    """
    d_lim = min(max(delta_cmd, -delta_max), delta_max)
    return delta_prev + min(max(alpha * (d_lim - delta_prev), -rate_dt), rate_dt)


@njit(cache=True, error_model="numpy")
def _plain_chain(a: np.ndarray, tan_alpha: np.ndarray) -> bool:
    """Every hitch on-axle and no slip: the paper's chain."""
    for i in range(a.shape[0]):
        if a[i] != 0.0 or tan_alpha[i] != 0.0:
            return False
    return True


@njit(cache=True, error_model="numpy")
def heading_rates(L: np.ndarray, a: np.ndarray, tan_alpha: np.ndarray, v0: float, delta: float, vel: np.ndarray,
                  trig: np.ndarray, out: np.ndarray) -> None:
    """theta_i' (rad/s) of every body for steering ``delta`` (rad), in place.

    The paper's chain (every ``a_i = 0``, no slip): ``v_{i-1} sin(psi_i) / L_i`` with the speeds of
    :func:`chain_geometry`. Otherwise the hitch step of :func:`derivations.kinematics.derive_hitch_step` from the
    tractor back, with the lateral velocity ``l`` of each axle (``u tan(alpha)``, ``tan_alpha`` per axle):
    the hitch moves with ``(u_{i-1}, l_{i-1} - a_i theta_{i-1}')`` in body ``i-1``'s frame, i.e.
    ``u_h = u_{i-1} cos psi_i - (l_{i-1} - a_i theta_{i-1}') sin psi_i`` and
    ``l_h = u_{i-1} sin psi_i + (l_{i-1} - a_i theta_{i-1}') cos psi_i`` in trailer ``i``'s, and
    ``theta_i' = (l_h - tan(alpha_i) u_h) / L_i``, ``u_i = u_h``.
    """
    n = L.shape[0] - 1
    if _plain_chain(a, tan_alpha):
        out[0] = v0 / L[0] * math.tan(delta)
        for i in range(1, n + 1):
            out[i] = vel[i - 1] / L[i] * sin_psi(trig, i)
        return
    out[0] = v0 * (math.tan(delta) - tan_alpha[0]) / L[0]
    u = v0
    lat = v0 * tan_alpha[0]
    for i in range(1, n + 1):
        s = sin_psi(trig, i)
        c = cos_psi(trig, i)
        y = lat - a[i] * out[i - 1]
        u_h = u * c - y * s
        l_h = u * s + y * c
        out[i] = (l_h - tan_alpha[i] * u_h) / L[i]
        u = u_h
        lat = u_h * tan_alpha[i]


@njit(cache=True, error_model="numpy")
def hitch_angles(state: np.ndarray, out: np.ndarray) -> None:
    """Wrapped hitch angles ``out[i] = psi_i`` (rad) for i = 1..N; ``out[0] = 0``."""
    n = state.shape[0] - 3
    out[0] = 0.0
    for i in range(1, n + 1):
        out[i] = wrap(state[1 + i] - state[2 + i])


@njit(cache=True, error_model="numpy")
def euler_step(state: np.ndarray, L: np.ndarray, a: np.ndarray, tan_alpha: np.ndarray, v0: float, delta: float,
               dt: float, vel: np.ndarray, trig: np.ndarray, out: np.ndarray) -> None:
    """One explicit-Euler step of Section 3.2: tractor position and all headings, into ``out``.

    ``vel`` and ``trig`` must come from :func:`chain_geometry` of ``state``; the rates are those of
    :func:`heading_rates` (the paper's chain: its formula, evaluated as before the off-axle and slip options).
    With the tractor's rear-axle slip its position moves along ``theta_0 + alpha_0`` at longitudinal speed ``v0``.
    """
    n = L.shape[0] - 1
    if _plain_chain(a, tan_alpha):
        out[0] = state[0] + dt * v0 * trig[0, 0]
        out[1] = state[1] + dt * v0 * trig[0, 1]
        out[2] = state[2] + dt * v0 / L[0] * math.tan(delta)
        for i in range(1, n + 1):
            out[2 + i] = state[2 + i] + dt * vel[i - 1] / L[i] * sin_psi(trig, i)
        return
    lat = v0 * tan_alpha[0]
    out[0] = state[0] + dt * (v0 * trig[0, 0] - lat * trig[0, 1])
    out[1] = state[1] + dt * (v0 * trig[0, 1] + lat * trig[0, 0])
    heading_rates(L, a, tan_alpha, v0, delta, vel, trig, out[2:])
    for i in range(n + 1):
        out[2 + i] = state[2 + i] + dt * out[2 + i]


@njit(cache=True, error_model="numpy")
def _dist(px: float, py: float, xs: np.ndarray, ys: np.ndarray, j: int) -> float:
    dx = xs[j] - px
    dy = ys[j] - py
    return math.sqrt(dx * dx + dy * dy)


@njit(cache=True, error_model="numpy")
def nearest_in_window(px: float, py: float, xs: np.ndarray, ys: np.ndarray, j_prev: int, window: int,
                      step_max: float) -> int:
    """Reference-point rule: the nearest path point among ``j_prev .. j_prev + window`` (monotone).

    Ties go to the lowest index. Because the search never looks backwards and only ``window``
    points ahead, the index cannot jump to another part of a self-crossing path (the figure-eight)
    as long as ``window`` points span less arc than the two passes of the crossing are apart.

    The result is *exactly* the brute-force minimum (:func:`nearest_in_window_bruteforce`; a
    hypothesis test checks it), found by branch and bound: with ``h = step_max`` the longest chord
    between consecutive points, the triangle inequality gives ``d_k >= d_a - (k - a) h`` and
    ``d_k >= d_b - (b - k) h`` for ``a <= k <= b``, so no point of ``[a, b]`` is nearer than
    ``(d_a + d_b - (b - a) h) / 2``; an interval whose bound exceeds the best distance is skipped
    whole. Near the path this needs about four distance evaluations instead of ``window``.
    """
    n = xs.shape[0]
    hi = min(n - 1, j_prev + window)
    best = j_prev
    bestd = _dist(px, py, xs, ys, j_prev)
    j = j_prev + 1
    # walk forward while the distance falls (the usual case: the index advances by 0 or 1 per step)
    dj = 0.0
    while j <= hi:
        dj = _dist(px, py, xs, ys, j)
        if dj < bestd:
            bestd = dj
            best = j
            j += 1
        else:
            break
    if j >= hi:
        return best
    dh = _dist(px, py, xs, ys, hi)
    if dh < bestd:
        bestd = dh
        best = hi
    # the usual case: after one or two more points nothing between them and hi can be nearer
    for _ in range(3):
        lower = 0.5 * (dj + dh - (hi - j) * step_max)
        if hi - j <= 1 or lower - 1e-12 * (1.0 + lower) > bestd:
            return best
        j += 1
        dj = _dist(px, py, xs, ys, j)
        if dj < bestd or (dj == bestd and j < best):
            bestd = dj
            best = j
    # intervals [a, b] with both end distances known; depth-first, left half first
    sa = np.empty(64, dtype=np.int64)
    sb = np.empty(64, dtype=np.int64)
    sda = np.empty(64)
    sdb = np.empty(64)
    top = 0
    sa[0] = j
    sb[0] = hi
    sda[0] = dj
    sdb[0] = dh
    top = 1
    while top > 0:
        top -= 1
        a = sa[top]
        b = sb[top]
        da = sda[top]
        db = sdb[top]
        if b - a <= 1:
            continue
        lower = 0.5 * (da + db - (b - a) * step_max)
        if lower - 1e-12 * (1.0 + lower) > bestd:
            continue
        m = (a + b) // 2
        dm = _dist(px, py, xs, ys, m)
        if dm < bestd or (dm == bestd and m < best):
            bestd = dm
            best = m
        if top + 2 > 64:  # cannot happen for windows below 2^31 points; fall back to a scan
            for k in range(a + 1, b):
                dk = _dist(px, py, xs, ys, k)
                if dk < bestd or (dk == bestd and k < best):
                    bestd = dk
                    best = k
            continue
        sa[top] = m
        sb[top] = b
        sda[top] = dm
        sdb[top] = db
        sa[top + 1] = a
        sb[top + 1] = m
        sda[top + 1] = da
        sdb[top + 1] = dm
        top += 2
    return best


@njit(cache=True, error_model="numpy")
def pose_errors(x: float, y: float, beta: float, xr: float, yr: float, thr: float) -> tuple:
    """Eqs. (13)-(14): ``(e_y (m), e_theta (rad))`` of a point ``(x, y)`` with travel heading ``beta``
    against the reference pose ``(xr, yr, thr)``."""
    e_y = -math.sin(thr) * (x - xr) + math.cos(thr) * (y - yr)
    return e_y, wrap(thr - beta)


@njit(cache=True, error_model="numpy")
def reference_point(px: float, py: float, xs: np.ndarray, ys: np.ndarray, ths: np.ndarray, j: int,
                    interpolate: bool) -> tuple:
    """Reference pose ``(x_r (m), y_r (m), theta_r (rad))`` for the last trailer at ``(px, py)``.

    ``interpolate = False`` is the paper's rule (Section 2.3): the nearest path sample ``j`` itself.

    ``interpolate = True`` treats the samples as a polyline whose tangent heading is interpolated
    linearly along each segment, ``theta(t) = theta_a + t wrap(theta_{a+1} - theta_a)``, and takes the
    point ``P(t)`` of segment ``[a, a+1]`` (``a = j-1`` or ``j``) at which the offset ``p - P(t)`` is
    normal to that tangent: the root of ``g(t) = (p - P(t)) . T(theta(t))``, by one secant step
    between ``g(0)`` and ``g(1)``. Both neighbouring segments give the same pose at their shared sample
    (``g = 0`` there), so the pose is a *continuous* function of the trailer position on both sides
    of the path, unlike the nearest polyline point, which jumps between segments on the inner side
    of a bend. On a straight line it is the orthogonal projection; on a circle of radius R sampled
    every ds the pose lies within the sagitta ds^2 / (8 R) of the arc and carries the tangent of the
    trailer's own polar angle (tests/test_reference_point.py). If neither segment brackets a root
    (beyond the path ends, or farther from the path than its radius of curvature), the sample ``j``
    is returned. The secant step's error in ``t`` is of order ``(kappa ds)^2``.
    """
    if not interpolate:
        return xs[j], ys[j], ths[j]
    n = xs.shape[0]
    for a in (j - 1, j):
        if a < 0 or a + 1 >= n:
            continue
        c0 = math.cos(ths[a])
        s0 = math.sin(ths[a])
        c1 = math.cos(ths[a + 1])
        s1 = math.sin(ths[a + 1])
        g0 = (px - xs[a]) * c0 + (py - ys[a]) * s0
        g1 = (px - xs[a + 1]) * c1 + (py - ys[a + 1]) * s1
        if g0 < 0.0 or g1 > 0.0 or g0 - g1 <= 0.0:
            continue
        t = g0 / (g0 - g1)
        return (xs[a] + t * (xs[a + 1] - xs[a]), ys[a] + t * (ys[a + 1] - ys[a]),
                ths[a] + t * wrap(ths[a + 1] - ths[a]))
    return xs[j], ys[j], ths[j]


@njit(cache=True, error_model="numpy")
def nearest_in_window_bruteforce(px: float, py: float, xs: np.ndarray, ys: np.ndarray, j_prev: int,
                                 window: int) -> int:
    """The reference definition of :func:`nearest_in_window` (every point evaluated)."""
    n = xs.shape[0]
    hi = min(n - 1, j_prev + window)
    best = j_prev
    dx = xs[j_prev] - px
    dy = ys[j_prev] - py
    bestd = math.sqrt(dx * dx + dy * dy)
    for j in range(j_prev + 1, hi + 1):
        dx = xs[j] - px
        dy = ys[j] - py
        d = math.sqrt(dx * dx + dy * dy)
        if d < bestd:
            bestd = d
            best = j
    return best
