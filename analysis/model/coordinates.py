"""Error coordinates <-> the simulator's absolute states, on a straight or circular reference.

The reference through the origin with tangent 0: the x axis (``kappa = 0``) or the circle of
centre ``(0, 1/kappa)``. Error state ``x = (e_y, e_theta, psi_N, ..., psi_1)`` (m, rad); simulator
state ``[x0, y0, theta_0..theta_N]`` (m, rad); ``L = [L_0, ..., L_N]`` (m); ``a = [0, a_1, ..., a_N]`` the hitch
offsets (m, :func:`hitch_offsets`; ``None``: on-axle).
"""

from __future__ import annotations

import math

import numpy as np

from analysis.model.kernel import wrap_angles
from numba import njit

__all__ = ["absolute_from_error", "arc_pose", "error_from_absolute", "hitch_offsets", "project"]


def hitch_offsets(cfg) -> np.ndarray:
    """``[0, a_1, ..., a_N]`` (m) of a configuration, the ``a`` of the conversions below."""
    return np.array([0.0, *cfg.vehicle.hitch_offsets_m], dtype=float)


def _reach(th: np.ndarray, L: np.ndarray, a: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Tractor axle minus last axle, ``sum L_i h(theta_i) + a_i h(theta_{i-1})`` (m), per row of headings."""
    dx = (L[1:] * np.cos(th[:, 1:])).sum(axis=1)
    dy = (L[1:] * np.sin(th[:, 1:])).sum(axis=1)
    if a is not None:
        dx = dx + (a[1:] * np.cos(th[:, :-1])).sum(axis=1)
        dy = dy + (a[1:] * np.sin(th[:, :-1])).sum(axis=1)
    return dx, dy



@njit(cache=True, error_model="numpy")
def project(px: float, py: float, kappa: float) -> tuple:
    """Exact nearest point ``(xr, yr, thr)`` on the reference through the origin with tangent 0.

    ``kappa = 0``: the x axis; otherwise the circle of centre ``(0, 1/kappa)`` travelled
    counter-clockwise for ``kappa > 0`` (clockwise for ``kappa < 0``). ``thr`` is in (-pi, pi].
    """
    if kappa == 0.0:
        return px, 0.0, 0.0
    r = 1.0 / abs(kappa)
    cy = 1.0 / kappa
    phi = math.atan2(py - cy, px)
    xr = r * math.cos(phi)
    yr = cy + r * math.sin(phi)
    thr = phi + math.copysign(0.5 * math.pi, kappa)
    return xr, yr, math.atan2(math.sin(thr), math.cos(thr))


def arc_pose(kappa: float, s: float) -> tuple[float, float, float]:
    """Pose ``(x (m), y (m), theta (rad))`` at arc length ``s`` of the reference of :func:`project`.

    Examples
    --------
    >>> arc_pose(0.0, 2.0)
    (2.0, 0.0, 0.0)
    >>> [round(v, 12) for v in arc_pose(0.5, math.pi)]  # a quarter of the circle of radius 2 about (0, 2)
    [2.0, 2.0, 1.570796326795]
    """
    if kappa == 0.0:
        return float(s), 0.0, 0.0
    return math.sin(kappa * s) / kappa, (1.0 - math.cos(kappa * s)) / kappa, kappa * s


def absolute_from_error(x: np.ndarray, L: np.ndarray, ref: tuple[float, float, float],
                        reverse: bool = True, a: np.ndarray | None = None) -> np.ndarray:
    """Simulator states ``[x0, y0, theta_0..theta_N]`` from error states (B, N+2) at reference ``ref``.

    ``ref = (xr, yr, thr)`` is the reference point (m) and tangent (rad) the last axle projects to;
    ``p_N = p_ref + e_y n``, ``theta_N = thr - e_theta + pi`` (reverse), ``theta_{i-1} = theta_i + psi_i``; the
    tractor follows along the chain with the hitch offsets ``a`` (m; ``None``: on-axle).
    """
    e = np.atleast_2d(np.asarray(x, dtype=float))
    N = L.shape[0] - 1
    xr, yr, thr = ref
    th = np.empty((e.shape[0], N + 1))
    th[:, N] = thr - e[:, 1] + (math.pi if reverse else 0.0)
    for i in range(N, 0, -1):
        th[:, i - 1] = th[:, i] + e[:, 2 + N - i]
    px = xr - math.sin(thr) * e[:, 0]
    py = yr + math.cos(thr) * e[:, 0]
    dx, dy = _reach(th, L, a)
    return np.column_stack([px + dx, py + dy, th])


def error_from_absolute(states: np.ndarray, L: np.ndarray, kappa: float, reverse: bool = True,
                        a: np.ndarray | None = None) -> np.ndarray:
    """Error states (B, N+2) of simulator states (B, N+3), by exact projection (:func:`project`)."""
    s = np.atleast_2d(np.asarray(states, dtype=float))
    N = L.shape[0] - 1
    th = s[:, 2:]
    dx, dy = _reach(th, L, a)
    px = s[:, 0] - dx
    py = s[:, 1] - dy
    out = np.empty((s.shape[0], N + 2))
    for b in range(s.shape[0]):
        xr, yr, thr = project(px[b], py[b], kappa)
        out[b, 0] = -math.sin(thr) * (px[b] - xr) + math.cos(thr) * (py[b] - yr)
        beta = th[b, N] + (math.pi if reverse else 0.0)
        out[b, 1] = math.atan2(math.sin(thr - beta), math.cos(thr - beta))
    for i in range(N, 0, -1):
        d = th[:, i - 1] - th[:, i]
        out[:, 2 + N - i] = wrap_angles(d)
    return out
