"""Test oracle of the model's straight-path linearisation: central differences of the numba kernel.

:func:`kernel_straight_jacobian` differentiates the simulator's compiled kinematics
(:mod:`analysis.model.kernel`) and BS-RVH law (:func:`analysis.model.controllers.bsrvh.bsrvh_law`)
numerically about the straight-path equilibrium, and maps the result into the model's error
coordinates ``x = (e_y, e_theta, psi_N, ..., psi_1)``. It shares no code with
:class:`analysis.model.closed_loop.ClosedLoop` (sympy -> CasADi, AD Jacobian), which makes it an
independent check of that model. The tuner used it as its linear filter before the model existed.
"""

from __future__ import annotations

import math

import numpy as np

from analysis.config.params import Config


def _rates(q: np.ndarray, delta: float | None, cfg: Config) -> tuple[np.ndarray, float]:
    """``(y_0', theta_0'..theta_N')`` on the straight path along +x and the steering used (rad).

    ``q = (y_0, theta_0..theta_N)``; ``x_0`` drops out (translation along the path). ``delta=None``
    closes the loop with the BS-RVH command (its saturations are inactive near the equilibrium).
    """
    from analysis.model.controllers.bsrvh import bsrvh_law, pack_bsrvh
    from analysis.model.kernel import chain_geometry, heading_rates

    L = np.array([cfg.vehicle.L0_m, *cfg.vehicle.L_m], dtype=np.float64)
    spm = np.array([0.0, *np.sin(np.radians(cfg.limits.psi_cmd_max_deg))])
    tdm = math.tan(math.radians(cfg.limits.delta_max_deg))
    n = cfg.N
    v0 = cfg.run.v0_m_s
    state = np.concatenate([[0.0], q])
    pos, vel, trig = np.empty((n + 1, 2)), np.empty(n + 1), np.empty((n + 1, 2))
    chain_geometry(state, L, np.zeros(n + 1), v0, pos, vel, trig)
    if delta is None:
        # reference point: the projection of the last axle on the line y = 0, tangent heading 0
        delta = bsrvh_law(pack_bsrvh(cfg), state, pos, vel, pos[n, 0], 0.0, 0.0, 0.0, v0, L, bool(cfg.run.reverse), spm,
                          tdm, np.zeros(3), np.zeros((5, n + 1)))
    out = np.empty(n + 1)
    heading_rates(L, np.zeros(n + 1), np.zeros(n + 1), v0, float(delta), vel, trig, out)
    return np.concatenate([[v0 * trig[0, 1]], out]), float(delta)


def error_coordinates_map(cfg: Config) -> np.ndarray:
    """``T = d x / d q`` at the straight-path equilibrium: ``q = (y_0, theta_0..theta_N)`` to error coordinates.

    ``e_y = y_0 - sum L_i sin theta_i``, ``e_theta = -theta_N (+ pi in reverse)``,
    ``psi_i = theta_{i-1} - theta_i`` (row ``2 + N - i``), all about ``theta_i = pi`` (reverse) or 0.
    """
    n = cfg.N
    c = -1.0 if cfg.run.reverse else 1.0  # cos theta_i at the equilibrium
    T = np.zeros((n + 2, n + 2))
    T[0, 0] = 1.0
    T[0, 2:] = -c * np.asarray(cfg.vehicle.L_m, dtype=float)
    T[1, n + 1] = -1.0
    for i in range(1, n + 1):
        T[2 + n - i, i] = 1.0
        T[2 + n - i, i + 1] = -1.0
    return T


def kernel_straight_jacobian(cfg: Config, h: float = 1e-8) -> dict:
    """Jacobians about the straight-path equilibrium by central differences of the kernel (step ``h`` m / rad).

    The step is small because the cascade is high-gain: at N = 3 and v0 = -0.25 m/s the steering row
    reaches ~1e4 rad/rad, so the truncation error ``h^2 G^3`` of a 1e-6 step already moves the
    eigenvalues by 1e-3; at 1e-8 it is below the round-off of the differences.

    Returns
    -------
    dict
        In the model's error coordinates (:func:`error_coordinates_map`): ``A`` open loop with the
        steering angle as input, ``B`` its input column (n, 1), ``K`` the BS-RVH row
        ``d delta_cmd / d x`` (1, n) and ``J`` the closed loop; ``J_q`` the closed loop in
        ``q = (y_0, theta_0..theta_N)``, as differentiated.
    """
    n = cfg.N
    th = math.pi if cfg.run.reverse else 0.0
    q0 = np.array([0.0] + [th] * (n + 1))
    m = n + 2
    A, J, K = np.empty((m, m)), np.empty((m, m)), np.empty(m)
    for k in range(m):
        e = np.zeros(m)
        e[k] = h
        fp, dp = _rates(q0 + e, None, cfg)
        fm, dm = _rates(q0 - e, None, cfg)
        J[:, k] = (fp - fm) / (2 * h)
        K[k] = (dp - dm) / (2 * h)
        A[:, k] = (_rates(q0 + e, 0.0, cfg)[0] - _rates(q0 - e, 0.0, cfg)[0]) / (2 * h)
    B = (_rates(q0, h, cfg)[0] - _rates(q0, -h, cfg)[0]) / (2 * h)
    T = error_coordinates_map(cfg)
    Ti = np.linalg.inv(T)
    return dict(A=T @ A @ Ti, B=(T @ B).reshape(-1, 1), K=(K @ Ti).reshape(1, -1), J=T @ J @ Ti, J_q=J)
