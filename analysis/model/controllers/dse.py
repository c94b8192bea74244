"""DSE, the direct single-trailer extension of reverse pure pursuit (Section 3.1), compiled with numba.

The paper describes DSE in two sentences: it "combines the heading difference between the tractor and
trailer 2 into a single equivalent virtual hitch angle and does not employ a separate backstepping
stage for trailer 1", and it "used L_d,0, L_d,1 and L_d,2 to generate virtual target motions for the
tractor, trailer 1, and trailer 2". K_DSE "converts the equivalent virtual hitch-angle error into the
tractor steering command". Our reading (docs/baselines.md), after reverse pure pursuit [6] where the
preceding body's heading is the trailer's virtual steering input:

1. each body ``i`` pursues the path point ``L_d,i`` (Eq. 29) ahead of its own nearest path point,
   ``kappa_i,d = 2 sin(alpha_i) / l_i`` in its travel direction;
2. each desired curvature becomes a hitch angle by the on-axle relation ``kappa_i = tan(psi_i) / L_i``
   (reverse sign): ``psi_i,d = atan(s L_i kappa_i,d)``, ``s = sign(v0)``;
3. the equivalent virtual hitch angle ``psi_eq = theta_0 - theta_N = sum psi_i`` is regulated to
   ``psi_eq,d = sum psi_i,d`` with the one gain K_DSE, on top of the tractor's own pursuit
   curvature: ``tan(delta) = s L_0 kappa_0,d - s K_DSE wrap(psi_eq - psi_eq,d)``.

With ``per_body_targets = false`` only the last trailer pursues its target and the chain is one
equivalent trailer of length ``L_eq = sum L_i`` (the literal single-trailer extension of [6]):
``psi_eq,d = atan(s L_eq kappa_N,d)`` and ``tan(delta_ff) = (L_0 / L_eq) sin(psi_eq,d)`` (its
steady state). Either way no joint is regulated on its own: only the sum ``psi_1 + ... + psi_N``.

``cparams = [K_DSE, multiplier, per_body (0/1), lambda_min, lambda_max, w_kappa, w_psi,
L_d,0^min..L_d,N^min]``. Diagnostics: ``errs = [e_y, e_theta, 0]`` of the last trailer at ``j``;
``stage[0, i] = kappa_i,d |v_i|`` (rad/s, the pursued heading rate), ``stage[1, i] = psi_i,d`` and
``stage[4, i] = wrap(psi_i,d - psi_i)`` (rad); rows 2 and 3 stay 0 (no Eq. 26 residual).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from analysis.model.kernel import pose_errors, wrap
from analysis.model.controllers.lookahead import (lookahead_length, nearest_between, pack_schedule, path_point_ahead,
                        pure_pursuit_curvature, schedule_lambda, travel_heading)

__all__ = ["dse_law", "pack_dse"]

_NSCHED = 3  # offset of the schedule block in cparams


@njit(cache=True, error_model="numpy")
def dse_law(cparams: np.ndarray, state: np.ndarray, pos: np.ndarray, vel: np.ndarray, j: int, xr: float,
            yr: float, thr: float, px: np.ndarray,
            py: np.ndarray, pth: np.ndarray, ps: np.ndarray, pk: np.ndarray, v0: float, L: np.ndarray,
            reverse: bool, tan_delta_max: float, errs: np.ndarray, stage: np.ndarray) -> float:
    """Steering command delta_DSE (rad) before Eq. (28)."""
    n = L.shape[0] - 1
    sgn = 1.0 if v0 > 0 else -1.0
    k_dse = cparams[0]
    mult = cparams[1]
    per_body = cparams[2] > 0.5
    sched = cparams[_NSCHED:_NSCHED + 4]
    lmin = cparams[_NSCHED + 4:]
    beta_n = travel_heading(state[2 + n], reverse)
    e_y, e_th = pose_errors(pos[n, 0], pos[n, 1], beta_n, xr, yr, thr)
    errs[0] = e_y
    errs[1] = e_th
    errs[2] = 0.0
    lam = schedule_lambda(sched, pk[j], state)
    ds = ps[ps.shape[0] - 1] / (ps.shape[0] - 1)
    reach = 2.0
    for i in range(1, n + 1):
        reach += L[i]
    half = int(reach / ds) + 1
    kappa = np.zeros(n + 1)
    first = 0 if per_body else n
    for i in range(first, n + 1):
        k = j if i == n else nearest_between(pos[i, 0], pos[i, 1], px, py, j - half, j + half)
        tx, ty, _th, _m = path_point_ahead(px, py, pth, ps, k, lookahead_length(lmin[i], mult, lam))
        kappa[i] = pure_pursuit_curvature(pos[i, 0], pos[i, 1], travel_heading(state[2 + i], reverse), tx, ty)
        stage[0, i] = kappa[i] * abs(vel[i])
    psi_eq = wrap(state[2] - state[2 + n])
    if per_body:
        psi_eq_d = 0.0
        for i in range(1, n + 1):
            psi_d = math.atan(sgn * L[i] * kappa[i])
            stage[1, i] = psi_d
            stage[4, i] = wrap(psi_d - wrap(state[1 + i] - state[2 + i]))
            psi_eq_d += psi_d
        u_ff = sgn * L[0] * kappa[0]
    else:
        l_eq = reach - 2.0
        psi_eq_d = math.atan(sgn * l_eq * kappa[n])
        stage[1, n] = psi_eq_d
        stage[4, n] = wrap(psi_eq_d - psi_eq)
        u_ff = L[0] / l_eq * math.sin(psi_eq_d)
    u = u_ff - sgn * k_dse * wrap(psi_eq - psi_eq_d)
    u = min(max(u, -tan_delta_max), tan_delta_max)
    return math.atan(u)


def pack_dse(cfg) -> np.ndarray:
    """``cparams`` for :func:`dse_law` from a :class:`analysis.config.params.Config`."""
    g = cfg.dse
    return np.array([g.K_DSE, g.multiplier, 1.0 if g.per_body_targets else 0.0, *pack_schedule(cfg),
                     *cfg.lookahead.L_min_m], dtype=np.float64)
