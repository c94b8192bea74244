"""Look-ahead machinery shared by the DSE and CURV baselines (Section 3.3, Eq. 29), compiled with numba.

The paper gives the bounds of the curvature-articulation scheduling term and the minimum look-aheads
but not the formula; ours (docs/baselines.md) is

    lambda_d = sat(1 - w_kappa |kappa_ref(j)| + w_psi max_i |psi_i|, lambda_min, lambda_max),
    L_d,i    = max(L_d,i^min, m_c lambda_d L_d,i^min)                          (Eq. 29)

so higher curvature shortens and higher articulation lengthens the preview, as Section 3.3 says.
``sched = [lambda_min, lambda_max, w_kappa (m), w_psi (1/rad)]`` is packed by :func:`pack_schedule`.

Path arrays are those of the simulator (``px, py, pth, ps``: m, m, rad, m), in the travel
direction of the last trailer.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from analysis.model.kernel import pose_errors, wrap

__all__ = ["lookahead_length", "nearest_between", "pack_schedule", "path_point_ahead", "path_errors",
           "pure_pursuit_curvature", "schedule_lambda", "travel_heading"]


def pack_schedule(cfg) -> list:
    """``[lambda_min, lambda_max, w_kappa (m), w_psi (1/rad)]`` from ``cfg.lookahead``."""
    la = cfg.lookahead
    return [la.lambda_min, la.lambda_max, la.kappa_weight_m, la.psi_weight_per_rad]


@njit(cache=True, error_model="numpy")
def travel_heading(theta: float, reverse: bool) -> float:
    """Heading of the travel direction (rad): ``wrap(theta + pi)`` in reverse, Eq. (14)."""
    return wrap(theta + math.pi) if reverse else wrap(theta)


@njit(cache=True, error_model="numpy")
def schedule_lambda(sched: np.ndarray, kappa_ref: float, state: np.ndarray) -> float:
    """The bounded curvature-articulation scheduling term lambda_d (-)."""
    n = state.shape[0] - 3
    psi_max = 0.0
    for i in range(1, n + 1):
        a = abs(wrap(state[1 + i] - state[2 + i]))
        if a > psi_max:
            psi_max = a
    lam = 1.0 - sched[2] * abs(kappa_ref) + sched[3] * psi_max
    return min(max(lam, sched[0]), sched[1])


@njit(cache=True, error_model="numpy")
def lookahead_length(l_min: float, multiplier: float, lam: float) -> float:
    """Eq. (29): ``max(L_min, multiplier * lambda_d * L_min)`` (m)."""
    return max(l_min, multiplier * lam * l_min)


@njit(cache=True, error_model="numpy")
def nearest_between(x: float, y: float, px: np.ndarray, py: np.ndarray, lo: int, hi: int) -> int:
    """Index of the path point nearest to ``(x, y)`` among ``lo..hi`` (clipped to the path)."""
    n = px.shape[0]
    lo = max(0, min(lo, n - 1))
    hi = max(lo, min(hi, n - 1))
    best = lo
    bestd = (px[lo] - x) ** 2 + (py[lo] - y) ** 2
    for k in range(lo + 1, hi + 1):
        d = (px[k] - x) ** 2 + (py[k] - y) ** 2
        if d < bestd:
            bestd = d
            best = k
    return best


@njit(cache=True, error_model="numpy")
def path_point_ahead(px: np.ndarray, py: np.ndarray, pth: np.ndarray, ps: np.ndarray, k: int,
                     dist: float) -> tuple:
    """The path point ``dist`` m of arc length after index ``k``: ``(x, y, theta, index)``.

    Beyond the end the path is extended along its final tangent (index = last point).
    """
    n = ps.shape[0]
    target = ps[k] + dist
    m = k
    while m < n - 1 and ps[m + 1] <= target:
        m += 1
    if m == n - 1:
        extra = target - ps[n - 1]
        th = pth[n - 1]
        return px[n - 1] + extra * math.cos(th), py[n - 1] + extra * math.sin(th), th, n - 1
    f = (target - ps[m]) / (ps[m + 1] - ps[m])
    return (px[m] + f * (px[m + 1] - px[m]), py[m] + f * (py[m + 1] - py[m]),
            pth[m] + f * (pth[m + 1] - pth[m]), m)


@njit(cache=True, error_model="numpy")
def path_errors(x: float, y: float, beta: float, px: np.ndarray, py: np.ndarray, pth: np.ndarray,
                k: int) -> tuple:
    """Eqs. (13)-(14) at path index ``k``: ``(e_y (m), e_theta (rad))`` of a point with travel heading beta."""
    return pose_errors(x, y, beta, px[k], py[k], pth[k])


@njit(cache=True, error_model="numpy")
def pure_pursuit_curvature(x: float, y: float, beta: float, tx: float, ty: float) -> float:
    """Pure-pursuit travel curvature ``2 sin(alpha) / l`` (1/m) towards the target ``(tx, ty)``."""
    dx = tx - x
    dy = ty - y
    ell = math.sqrt(dx * dx + dy * dy)
    if ell < 1e-9:
        return 0.0
    alpha = wrap(math.atan2(dy, dx) - beta)
    return 2.0 * math.sin(alpha) / ell
