"""BS-RVH law, Eqs. (13)-(18), compiled with numba (the simulator's fast path).

This restates :func:`derivations.bsrvh.bsrvh_law`; ``tests/test_kernel.py`` shows the two agree to
1e-12. Parameter vector ``cparams = [K_ct (1/s), K_soft (m/s), K_head (1/s), K_psi1..K_psiN (1/s), ff, aware,
a_1..a_N (m)]`` with ``ff = 1`` for the ``bsrvh-ff`` variant (curvature feed-forward ``kappa_ref u_N`` in Eq. 16,
``kappa_ref`` the path curvature at the reference sample ``j``) and ``0`` for the paper's law; ``aware = 1`` for
the offset-aware recursion with the hitch offsets ``a_i`` (:data:`GAINS_END` + 2 onwards), else the published
Eq. (17).

Diagnostics are written in place:

- ``errs = [e_y (m), e_theta (rad), e_h (rad)]``;
- ``stage[0, i] = theta_{i,d}'`` (rad/s, i = 0..N), ``stage[1, i] = psi_{i,d}`` (rad),
  ``stage[2, i] = z_i`` (-), ``stage[3, i] = d_{i,sat}`` (rad/s, Eq. 26) and
  ``stage[4, i] = e_psi_i`` (rad) for i = 1..N.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from analysis.model.kernel import pose_errors, wrap

__all__ = ["bsrvh_law", "gains_end", "pack_bsrvh", "pack_bsrvh_ff"]


def gains_end(N: int) -> int:
    """Index of the law flag ``ff`` in ``cparams``: the gains are ``cparams[:gains_end(N)]``."""
    return N + 3


@njit(cache=True, error_model="numpy", inline="always")
def bsrvh_law(cparams: np.ndarray, state: np.ndarray, pos: np.ndarray, vel: np.ndarray, xr: float, yr: float,
              thr: float, kr: float, v0: float, L: np.ndarray, reverse: bool, sin_psi_max: np.ndarray,
              tan_delta_max: float, errs: np.ndarray, stage: np.ndarray) -> float:
    """Steering command delta_BS-RVH (rad), Eq. (18), from the state and the reference point."""
    n = L.shape[0] - 1
    k_ct = cparams[0]
    k_soft = cparams[1]
    k_head = cparams[2]
    th_n = state[2 + n]
    beta = wrap(th_n + math.pi) if reverse else wrap(th_n)  # Eq. (14)
    e_y, e_th = pose_errors(pos[n, 0], pos[n, 1], beta, xr, yr, thr)  # Eqs. (13)-(14)
    e_h = wrap(e_th - math.atan(k_ct * e_y / (k_soft + abs(v0))))  # Eq. (15)
    errs[0] = e_y
    errs[1] = e_th
    errs[2] = e_h
    ff = cparams[3 + n] != 0.0
    if cparams[4 + n] != 0.0:
        return _offset_aware(cparams, state, v0, L, kr, k_head * e_h, ff, reverse, sin_psi_max, tan_delta_max, stage)
    thd = k_head * e_h  # Eq. (16)
    if ff:  # bsrvh-ff: the reference arc's heading rate at the last axle's travel speed
        thd += kr * (-vel[n] if reverse else vel[n])
    stage[0, n] = thd
    for i in range(n, 0, -1):  # Eq. (17), rear to front
        vp = vel[i - 1]
        z = L[i] * thd / vp
        lim = sin_psi_max[i]
        zb = min(max(z, -lim), lim)
        psi_d = math.asin(zb)
        psi_i = state[1 + i] - state[2 + i]
        e_psi = wrap(psi_d - psi_i)
        stage[1, i] = psi_d
        stage[2, i] = z
        stage[3, i] = vp / L[i] * (z - zb)  # Eq. (26), exactly 0 when unsaturated
        stage[4, i] = e_psi
        thd = vp / L[i] * math.sin(psi_i) + cparams[2 + i] * e_psi  # actual theta_i' + K_psi_i e_psi_i
        stage[0, i - 1] = thd
    u = L[0] * thd / v0
    u = min(max(u, -tan_delta_max), tan_delta_max)
    return math.atan(u)  # Eq. (18)


@njit(cache=True, error_model="numpy", inline="always")
def _offset_aware(cparams, state, v0, L, kr, head, ff, reverse, sin_psi_max, tan_delta_max, stage) -> float:
    """Eqs. (16)-(18) with the offset-aware recursion of :func:`derivations.bsrvh.bsrvh_law`.

    Under the steady hypothesis every speed is affine in the common rate ``w``: ``v_j = alpha_j + beta_j w``
    with ``alpha_j = alpha_{j-1} cos psi_j`` and ``beta_j = beta_{j-1} cos psi_j + a_j sin psi_j``.
    """
    n = L.shape[0] - 1
    a0 = 4 + n  # a_i at cparams[a0 + i]
    alpha = np.empty(n + 1)
    beta = np.empty(n + 1)
    sp_ = np.empty(n + 1)
    cp_ = np.empty(n + 1)
    alpha[0] = v0
    beta[0] = 0.0
    for j in range(1, n + 1):
        psi_j = state[1 + j] - state[2 + j]
        sp_[j] = math.sin(psi_j)
        cp_[j] = math.cos(psi_j)
        alpha[j] = alpha[j - 1] * cp_[j]
        beta[j] = beta[j - 1] * cp_[j] + cparams[a0 + j] * sp_[j]
    sig = -1.0 if reverse else 1.0
    thd = head
    if ff:  # w = kr u_N(w) + K_head e_h, u_N = sigma (alpha_N + beta_N w)
        thd = (head + kr * sig * alpha[n]) / (1.0 - kr * sig * beta[n])
    stage[0, n] = thd
    for i in range(n, 0, -1):
        a_i = cparams[a0 + i]
        vp = alpha[i - 1] + beta[i - 1] * thd
        c = a_i * thd / vp
        root = math.sqrt(1.0 + c * c)
        z = L[i] * thd / (vp * root)
        lim = sin_psi_max[i]
        zb = min(max(z, -lim), lim)
        psi_d = math.atan(c) + math.asin(zb)
        psi_i = state[1 + i] - state[2 + i]
        e_psi = wrap(psi_d - psi_i)
        stage[1, i] = psi_d
        stage[2, i] = z
        stage[3, i] = vp * root / L[i] * (z - zb)
        stage[4, i] = e_psi
        thd = (vp * sp_[i] / L[i] + cparams[2 + i] * e_psi) / (1.0 + a_i * cp_[i] / L[i])
        stage[0, i - 1] = thd
    u = L[0] * thd / v0
    u = min(max(u, -tan_delta_max), tan_delta_max)
    return math.atan(u)  # Eq. (18)


def pack_bsrvh(cfg) -> np.ndarray:
    """``cparams`` for :func:`bsrvh_law` from a :class:`analysis.config.params.Config` (module docstring)."""
    g = cfg.bsrvh
    return np.array([g.K_ct, g.K_soft, g.K_head, *g.K_psi, float(g.feedforward), float(g.offset_aware),
                     *cfg.vehicle.hitch_offsets_m], dtype=np.float64)


def pack_bsrvh_ff(cfg) -> np.ndarray:
    """``cparams`` of the ``bsrvh-ff`` variant: the configuration's gains with the feed-forward on."""
    p = pack_bsrvh(cfg)
    p[gains_end(cfg.N)] = 1.0
    return p
