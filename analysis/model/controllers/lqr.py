"""LQR baseline (#19): a path-following LQR on the linearised error model, gain-scheduled on the reference
curvature, compiled with numba.

Design (:func:`lqr_schedule`), for each curvature ``kappa_k`` of an odd grid over ``[-kappa_max, kappa_max]``
(``[lqr]`` in the configuration):

1. the plant's steady turn with the last axle on the path, ``e_y = e_theta = 0`` and the hitch angles and steering
   that hold it (:meth:`analysis.model.closed_loop.ClosedLoop.plant_steady_turn`, the one model's open-loop field);
2. the plant linearised there, ``(A, B)`` of the error state ``x = (e_y, e_theta, psi_N, ..., psi_1)`` and the
   steering angle (the one model's AD Jacobians);
3. ``K_k`` from the continuous-time Riccati equation (python-control ``lqr``), with Bryson's weights:
   ``Q = diag(1/e_y_max^2, 1/e_theta_max^2, 1/psi_max^2 ...)`` and ``R = 1/(delta_scale delta_max)^2``.

A curvature without a steady turn (beyond the chain's reach) is left out of the grid.

Law (:func:`lqr_law`): the error state against the reference pose of the last trailer (as Eqs. 13-14 take it),
the schedule interpolated linearly at the reference curvature ``kappa_ref(j)``, and
``delta_cmd = sat(delta*(kappa) - K(kappa) (x - x*(kappa)), +-delta_max)``; the simulator's actuator then applies
Eq. (28) as for every controller.

``cparams = [M, kappa_1..kappa_M, then per k: delta*_k, x*_k (n), K_k (n)]`` with ``n = N + 2``.
Diagnostics: ``errs = [e_y, e_theta, 0]``.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit

from analysis.errors import ConfigError
from analysis.model.kernel import pose_errors, wrap

__all__ = ["LQRSchedule", "lqr_law", "lqr_schedule", "pack_lqr"]


class LQRSchedule:
    """The gain schedule: curvatures (1/m), steady states, steering (rad), gains and closed-loop eigenvalues."""

    def __init__(self, kappa, x_eq, delta_eq, K, eigenvalues, S=None):
        self.kappa, self.x_eq, self.delta_eq, self.K, self.eigenvalues = kappa, x_eq, delta_eq, K, eigenvalues
        self.S = S  # the Riccati solutions (cost-to-go matrices), one per curvature

    def spectral_abscissa(self) -> np.ndarray:
        """Largest real part of ``A - B K`` per curvature (1/s): negative means Hurwitz."""
        return np.array([float(np.max(e.real)) for e in self.eigenvalues])


@functools.lru_cache(maxsize=16)
def lqr_schedule(cfg) -> LQRSchedule:
    """The LQR gain schedule of ``cfg`` (module docstring); memoised per configuration (a frozen dataclass)."""
    import control

    from analysis.model.closed_loop import ClosedLoop

    w = cfg.lqr
    model = ClosedLoop(cfg, steering_state=False)
    N = cfg.N
    dmax = math.radians(cfg.limits.delta_max_deg)
    Q = np.diag([1.0 / w.e_y_max_m ** 2, 1.0 / math.radians(w.e_theta_max_deg) ** 2,
                 *([1.0 / math.radians(w.psi_max_deg) ** 2] * N)])
    R = np.array([[1.0 / (w.delta_scale * dmax) ** 2]])
    grid = np.linspace(-w.kappa_max_inv_m, w.kappa_max_inv_m, w.kappa_points)
    ks, xs, ds, Ks, eigs, Ss = [], [], [], [], [], []
    for kappa in grid:
        try:
            x, d = model.plant_steady_turn(float(kappa))
        except ConfigError:
            continue
        if abs(d) >= dmax:
            continue
        A, B = model.plant_jacobians(x, d, float(kappa))
        K, S, E = control.lqr(A, B, Q, R)
        ks.append(float(kappa)), xs.append(x), ds.append(float(d)), Ks.append(np.asarray(K).ravel())
        eigs.append(np.asarray(E)), Ss.append(np.asarray(S))
    if 0.0 not in ks:
        raise ConfigError("lqr: no steady state on the straight line (kappa = 0) to design the LQR about")
    return LQRSchedule(np.array(ks), np.array(xs), np.array(ds), np.array(Ks), eigs, np.array(Ss))


def pack_lqr(cfg) -> np.ndarray:
    """``cparams`` for :func:`lqr_law` from a :class:`analysis.config.params.Config`."""
    s = lqr_schedule(cfg)
    rows = [np.r_[d, x, K] for d, x, K in zip(s.delta_eq, s.x_eq, s.K)]
    return np.concatenate([[float(s.kappa.size)], s.kappa, *rows]).astype(np.float64)


@njit(cache=True, error_model="numpy")
def lqr_law(cparams: np.ndarray, state: np.ndarray, pos: np.ndarray, kref: float, xr: float, yr: float, thr: float,
            reverse: bool, tan_delta_max: float, errs: np.ndarray) -> float:
    """Steering command (rad) before Eq. (28); ``kref`` is the reference curvature at the reference point (1/m)."""
    n_tr = pos.shape[0] - 1
    n = n_tr + 2
    M = int(cparams[0])
    beta = state[2 + n_tr] + (math.pi if reverse else 0.0)
    e_y, e_th = pose_errors(pos[n_tr, 0], pos[n_tr, 1], beta, xr, yr, thr)
    errs[0] = e_y
    errs[1] = e_th
    errs[2] = 0.0
    # interval of kref in the curvature grid (clamped at the ends)
    k = 0
    if kref <= cparams[1]:
        k, t = 0, 0.0
    elif kref >= cparams[M]:
        k, t = M - 2, 1.0
    else:
        while k < M - 2 and cparams[2 + k] < kref:
            k += 1
        t = (kref - cparams[1 + k]) / (cparams[2 + k] - cparams[1 + k])
    row = 2 * n + 1
    a = 1 + M + k * row
    b = a + row
    u = (1.0 - t) * cparams[a] + t * cparams[b]
    for i in range(n):
        if i == 0:
            xi = e_y
        elif i == 1:
            xi = e_th
        else:
            j = n_tr - (i - 2)  # x[2] = psi_N ... x[N+1] = psi_1
            xi = wrap(state[2 + j - 1] - state[2 + j])
        x_star = (1.0 - t) * cparams[a + 1 + i] + t * cparams[b + 1 + i]
        gain = (1.0 - t) * cparams[a + 1 + n + i] + t * cparams[b + 1 + n + i]
        u -= gain * (xi - x_star)
    dmax = math.atan(tan_delta_max)
    return min(max(u, -dmax), dmax)
