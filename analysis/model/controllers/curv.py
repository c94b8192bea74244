"""CURV, the curvature-based two-stage baseline after Zhao et al. [15] (Section 3.1), compiled with numba.

Section 3.1: CURV "generates the desired curvature of trailer 2 from the reference-path curvature,
lateral error, and corrected heading error, and subsequently calculates the tractor steering
command through an articulation-stabilization stage"; K_e and K_h (both 1/m) weight the lateral and
corrected-heading terms, kappa_max bounds the command, and "CURV used L_d,2 to calculate the
curvature-based tracking correction". Our reading (every choice and its alternatives:
docs/baselines.md; ``s = sign(v0)``):

Stage 1, desired curvature of the last trailer (travel direction)::

    q      = p_N + a L_d,N (cos beta_N, sin beta_N)         errors taken a = error_preview along
    e_y, e_theta  at q's nearest path point                  the look-ahead (Eqs. 13-14)
    e_h    = e_theta - atan(K_e e_y)                         (lateral_in_heading = true)
    kappa_N,d = sat(kappa_ref(s_j + b L_d,N) + K_h e_h, +-kappa_max)     b = kappa_preview

or, with ``lateral_in_heading = false``, ``kappa_N,d = kappa_ref + K_h e_theta - K_e e_y / L_d,N``.

Stage 2, reference articulation angles from the steady-state chain relations and their
stabilisation (Zhao et al.'s reduction of curvature tracking to articulation stabilisation)::

    psi_i,ref = atan(s L_i kappa_i),  kappa_{i-1} = s sin(psi_i,ref) / L_i,   i = N..1
    tan(delta) = s L_0 kappa_0 - sum_i K_i wrap(psi_i - psi_i,ref)

The gains ``K_i`` hold *every* joint (holding only the sum would leave the middle joint free to
diverge in reverse). They are computed in :func:`pack_curv` by pole placement on the chain
linearised about the straight line in arc length: all N poles at ``-articulation_pole_inv_m``.

``cparams = [K_e, K_h, kappa_max, multiplier, error_preview, kappa_preview, lateral_in_heading (0/1),
lambda_min, lambda_max, w_kappa, w_psi, L_d,N^min, K_1..K_N]``. Diagnostics: ``errs = [e_y,
e_theta, e_h]`` of the last trailer at ``j`` (e_h at the point the law uses); ``stage[0, N] =
kappa_N,d |v_N|`` (rad/s), ``stage[1, i] = psi_i,ref``, ``stage[4, i] = wrap(psi_i,ref - psi_i)``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from analysis.model.kernel import pose_errors, wrap
from analysis.errors import ConfigError
from analysis.model.controllers.lookahead import (lookahead_length, nearest_between, pack_schedule, path_errors, path_point_ahead,
                        schedule_lambda, travel_heading)

__all__ = ["articulation_gains", "curv_law", "pack_curv"]

_NGAIN = 12  # offset of K_1..K_N in cparams


@njit(cache=True, error_model="numpy")
def curv_law(cparams: np.ndarray, state: np.ndarray, pos: np.ndarray, vel: np.ndarray, j: int, xr: float,
             yr: float, thr: float, px: np.ndarray,
             py: np.ndarray, pth: np.ndarray, ps: np.ndarray, pk: np.ndarray, v0: float, L: np.ndarray,
             reverse: bool, tan_delta_max: float, errs: np.ndarray, stage: np.ndarray) -> float:
    """Steering command delta_CURV (rad) before Eq. (28)."""
    n = L.shape[0] - 1
    sgn = 1.0 if v0 > 0 else -1.0
    k_e = cparams[0]
    k_h = cparams[1]
    kap_max = cparams[2]
    beta = travel_heading(state[2 + n], reverse)
    e_y, e_th = pose_errors(pos[n, 0], pos[n, 1], beta, xr, yr, thr)
    errs[0] = e_y
    errs[1] = e_th
    lam = schedule_lambda(cparams[7:11], pk[j], state)
    l_d = lookahead_length(cparams[11], cparams[3], lam)
    # stage 1: desired curvature of the last trailer
    a = cparams[4] * l_d
    if a > 0.0:
        qx = pos[n, 0] + a * math.cos(beta)
        qy = pos[n, 1] + a * math.sin(beta)
        ds = ps[ps.shape[0] - 1] / (ps.shape[0] - 1)
        kq = nearest_between(qx, qy, px, py, j, j + int((a + 2.0) / ds) + 1)
        ey_c, eth_c = path_errors(qx, qy, beta, px, py, pth, kq)
    else:
        ey_c, eth_c = e_y, e_th
    _x, _y, _th, kk = path_point_ahead(px, py, pth, ps, j, cparams[5] * l_d)
    kap_ref = pk[kk]
    if cparams[6] > 0.5:
        e_h = wrap(eth_c - math.atan(k_e * ey_c))
        kap = kap_ref + k_h * e_h
    else:
        e_h = eth_c
        kap = kap_ref + k_h * eth_c - k_e * ey_c / l_d
    errs[2] = e_h
    kap = min(max(kap, -kap_max), kap_max)
    stage[0, n] = kap * abs(vel[n])
    # stage 2: reference articulation from the steady-state chain, then its stabilisation
    u = 0.0
    for i in range(n, 0, -1):
        psi_ref = math.atan(sgn * L[i] * kap)
        kap = sgn * math.sin(psi_ref) / L[i]
        e = wrap(state[1 + i] - state[2 + i] - psi_ref)
        stage[1, i] = psi_ref
        stage[4, i] = -e
        u -= cparams[_NGAIN + i - 1] * e
    u += sgn * L[0] * kap
    u = min(max(u, -tan_delta_max), tan_delta_max)
    return math.atan(u)


def articulation_gains(L0: float, L: tuple, pole: float, reverse: bool) -> np.ndarray:
    """Articulation feedback gains ``K_1..K_N`` placing all N poles at ``-pole`` (1/m), Ackermann's formula.

    The chain is linearised about the straight line in arc length ``s`` (``d/ds = d/dt / |v0|``),
    with input ``w = tan(delta)``: ``psi_1' = s (w / L_0 - psi_1 / L_1)``, ``psi_i' = s (psi_{i-1} /
    L_{i-1} - psi_i / L_i)`` (``s = -1`` in reverse); the law feeds back ``w = -K psi``.

    Examples
    --------
    >>> np.round(articulation_gains(2.65, (2.5, 2.5), 0.8, True), 3).tolist()
    [-6.36, 9.54]
    """
    n = len(L)
    s = -1.0 if reverse else 1.0
    A = np.zeros((n, n))
    B = np.zeros(n)
    A[0, 0] = -s / L[0]
    B[0] = s / L0
    for i in range(1, n):
        A[i, i - 1] = s / L[i - 1]
        A[i, i] = -s / L[i]
    ctrb = np.column_stack([np.linalg.matrix_power(A, k) @ B for k in range(n)])
    if abs(np.linalg.det(ctrb)) < 1e-12:
        raise ConfigError("curv.articulation_pole_inv_m: the linearised chain is not controllable")
    phi = np.linalg.matrix_power(A + pole * np.eye(n), n)
    e_last = np.zeros(n)
    e_last[-1] = 1.0
    return e_last @ np.linalg.solve(ctrb, np.eye(n)) @ phi


def pack_curv(cfg) -> np.ndarray:
    """``cparams`` for :func:`curv_law` from a :class:`analysis.config.params.Config`."""
    g = cfg.curv
    gains = articulation_gains(cfg.vehicle.L0_m, cfg.vehicle.L_m, g.articulation_pole_inv_m, cfg.run.reverse)
    return np.array([g.K_e_inv_m, g.K_h_inv_m, g.kappa_max_inv_m, g.multiplier, g.error_preview, g.kappa_preview,
                     1.0 if g.lateral_in_heading else 0.0, *pack_schedule(cfg), cfg.lookahead.L_min_m[-1],
                     *gains], dtype=np.float64)
