"""The numba kernel agrees with the lambdified sympy derivation to 1e-12 (>= 1000 seeded states)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from analysis.agreement import law_agreement, random_law_inputs, step_agreement
from analysis.kernel import wrap

TOL = 1e-12  # absolute for |value| <= 1, relative above (see AgreementReport)


@pytest.mark.slow
@pytest.mark.parametrize("N", [1, 2, 3, 4])
def test_law_agrees_with_derivation(N):
    rep = law_agreement(N, n_states=1000, seed=1234 + N)
    assert rep.max_abs_diff < TOL, rep.per_quantity


@pytest.mark.parametrize("N", [1, 2, 3, 4])
def test_euler_step_agrees_with_derivation(N):
    rep = step_agreement(N, n_states=1000, seed=99 + N)
    assert rep.max_abs_diff < TOL, rep.per_quantity


def test_random_inputs_exercise_saturation():
    """The sample covers saturated and unsaturated Eq. (17) stages, so agreement means both branches."""
    N = 2
    inp = random_law_inputs(N, 1000, 7)
    from analysis.agreement import compiled_law

    f = compiled_law(N)
    n_sat = 0
    for k in range(1000):
        out = f(*inp["state"][k], inp["xr"][k], inp["yr"][k], inp["thr"][k], inp["v0"][k], *inp["L"][k],
                *inp["gains"][k], *inp["psi_max"][k], inp["delta_max"][k])
        d_sat = out[4 + N + 1 + 2]  # d_sat of stage 1
        n_sat += abs(d_sat) > 0
    assert 100 < n_sat < 900


@njit(cache=False)
def _wrong_law(cparams, state, pos, vel, xr, yr, thr, v0, L, reverse, sin_psi_max, tan_delta_max, errs, stage):
    """Eq. (17) with the *desired* heading rate theta_{i,d}' instead of the actual one: a known pitfall."""
    n = L.shape[0] - 1
    dx = pos[n, 0] - xr
    dy = pos[n, 1] - yr
    e_y = -math.sin(thr) * dx + math.cos(thr) * dy
    e_th = wrap(thr - wrap(state[2 + n] + math.pi))
    e_h = wrap(e_th - math.atan(cparams[0] * e_y / (cparams[1] + abs(v0))))
    errs[0] = e_y
    errs[1] = e_th
    errs[2] = e_h
    thd = cparams[2] * e_h
    stage[0, n] = thd
    for i in range(n, 0, -1):
        vp = vel[i - 1]
        z = L[i] * thd / vp
        zb = min(max(z, -sin_psi_max[i]), sin_psi_max[i])
        psi_d = math.asin(zb)
        e_psi = wrap(psi_d - (state[1 + i] - state[2 + i]))
        stage[1, i] = psi_d
        stage[2, i] = z
        stage[3, i] = vp / L[i] * (z - zb)
        stage[4, i] = e_psi
        thd = thd + cparams[2 + i] * e_psi  # WRONG: desired, not actual, heading rate
        stage[0, i - 1] = thd
    u = min(max(L[0] * thd / v0, -tan_delta_max), tan_delta_max)
    return math.atan(u)


def test_agreement_check_can_fail():
    """The same check flags a kernel that uses the desired heading rate in Eq. (17)."""
    rep = law_agreement(2, n_states=200, seed=5, kernel_law=_wrong_law)
    assert rep.max_abs_diff > 1e-3
    assert rep.per_quantity["e_y"] < TOL  # the shared part still agrees
    assert rep.per_quantity["theta_dot_d0"] > 1e-3
