"""The numba kernel agrees with the lambdified sympy derivation to 1e-12 (>= 1000 seeded states)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from analysis.model.agreement import law_agreement, random_law_inputs, step_agreement
from analysis.model.kernel import wrap

TOL = 1e-12  # absolute for |value| <= 1, relative above (see AgreementReport)
#: For N >= 5: the lambdified reference is the chain's expanded sum of products (hundreds of terms per rate at
#: N = 6), whose rounding grows with N; the worst of 300 states was 1.6e-12 at N = 6 (z_5), 5.8e-13 at N = 8 (z_8).
TOL_LONG_CHAIN = 1e-10


@pytest.mark.slow
@pytest.mark.parametrize("N", [1, 2, 3, 4])
def test_law_agrees_with_derivation(N):
    rep = law_agreement(N, n_states=1000, seed=1234 + N)
    assert rep.max_abs_diff < TOL, rep.per_quantity


@pytest.mark.parametrize("N", [1, 2, 3])
def test_feedforward_law_agrees_with_derivation(N):
    """bsrvh-ff: the numba law with its kappa_ref u_N term against derivations.bsrvh.bsrvh_law(feedforward=True)."""
    rep = law_agreement(N, n_states=400, seed=4321 + N, feedforward=True)
    assert rep.max_abs_diff < TOL, rep.per_quantity


def test_feedforward_agreement_can_fail():
    """The paper's law does not pass for the feed-forward derivation: the check sees the kappa_ref term."""
    rep = law_agreement(2, n_states=100, seed=3, feedforward=True,
                        kernel_law=lambda g, *a: _paper_only(g, *a))
    assert rep.per_quantity["theta_dot_d2"] > 1e-3


def _paper_only(g, st, pos, vel, xr, yr, thr, kr, *rest):
    from analysis.model.controllers.bsrvh import bsrvh_law

    from analysis.model.controllers.bsrvh import gains_end

    g = g.copy()
    g[gains_end(2)] = 0.0  # the law flag ff
    return bsrvh_law(g, st, pos, vel, xr, yr, thr, kr, *rest)


@pytest.mark.slow
def test_kernel_agrees_with_derivation_for_eight_trailers():
    """The numba law and Euler step against the N = 8 derivation (#20: the chain in 12 s, the law in 17 s of CPU,
    cold; the law's lambdify needs an unordered CSE, analysis.model.agreement.compiled_law). Measured: the law
    5.8e-13, the step 2.1e-16."""
    law = law_agreement(8, n_states=300, seed=8007)
    step = step_agreement(8, n_states=300, seed=8008)
    assert law.max_abs_diff < TOL_LONG_CHAIN, law.per_quantity
    assert step.max_abs_diff < TOL, step.per_quantity


@pytest.mark.parametrize("N", [1, 2, 3, 4])
def test_euler_step_agrees_with_derivation(N):
    rep = step_agreement(N, n_states=1000, seed=99 + N)
    assert rep.max_abs_diff < TOL, rep.per_quantity


def test_random_inputs_exercise_saturation():
    """The sample covers saturated and unsaturated Eq. (17) stages, so agreement means both branches."""
    N = 2
    inp = random_law_inputs(N, 1000, 7)
    from analysis.model.agreement import compiled_law

    f = compiled_law(N)
    n_sat = 0
    for k in range(1000):
        out = f(*inp["state"][k], inp["xr"][k], inp["yr"][k], inp["thr"][k], inp["v0"][k], *inp["L"][k],
                *inp["gains"][k], *inp["psi_max"][k], inp["delta_max"][k])
        d_sat = out[4 + N + 1 + 2]  # d_sat of stage 1
        n_sat += abs(d_sat) > 0
    assert 100 < n_sat < 900


@njit(cache=False)
def _wrong_law(cparams, state, pos, vel, xr, yr, thr, kr, v0, L, reverse, sin_psi_max, tan_delta_max, errs, stage):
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


def test_fast_wrap_matches_atan2_definition():
    rng = np.random.default_rng(11)
    a = np.concatenate([rng.uniform(-60.0, 60.0, 20000), [math.pi, -math.pi, 3 * math.pi / 2, 0.0]])
    ref = np.arctan2(np.sin(a), np.cos(a))
    got = np.array([wrap(x) for x in a])
    diff = np.abs(np.arctan2(np.sin(got - ref), np.cos(got - ref)))  # +-pi are the same angle
    assert diff.max() < 1e-13
    assert np.all(np.abs(got) <= math.pi)


from hypothesis import given, settings, strategies as st  # noqa: E402

from analysis.model.kernel import nearest_in_window, nearest_in_window_bruteforce  # noqa: E402


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), window=st.integers(2, 400), offset=st.floats(0.0, 5.0),
       along=st.integers(0, 300))
def test_pruned_nearest_point_is_exactly_bruteforce(seed, window, offset, along):
    """The pruned search returns the same index as evaluating every point in the window."""
    rng = np.random.default_rng(seed)
    n = 800
    steps = rng.uniform(0.002, 0.05, n)  # non-uniform spacing
    heading = np.cumsum(rng.normal(0.0, 0.05, n))
    xs = np.cumsum(steps * np.cos(heading))
    ys = np.cumsum(steps * np.sin(heading))
    step_max = float(np.max(np.hypot(np.diff(xs), np.diff(ys))))
    j_prev = int(rng.integers(0, n - 1))
    k = min(n - 1, j_prev + along)
    px = xs[k] + offset * rng.normal()
    py = ys[k] + offset * rng.normal()
    assert nearest_in_window(px, py, xs, ys, j_prev, window, step_max) == nearest_in_window_bruteforce(
        px, py, xs, ys, j_prev, window)


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), window=st.integers(1, 500), turn=st.floats(0.0, 25.0),
       offset=st.sampled_from([0.0, 1e-4, 1e-2, 0.3, 3.0]))
def test_branch_and_bound_on_self_approaching_paths(seed, window, turn, offset):
    """Spirals and circles bring far indices close to the point: the pruning must stay exact."""
    rng = np.random.default_rng(seed)
    n = 900
    heading = np.linspace(0.0, turn, n)
    xs = np.cumsum(0.01 * np.cos(heading))
    ys = np.cumsum(0.01 * np.sin(heading))
    step_max = float(np.max(np.hypot(np.diff(xs), np.diff(ys))))
    j_prev = int(rng.integers(0, n))
    k = min(n - 1, j_prev + int(rng.integers(0, 400)))
    px, py = xs[k] + offset * rng.normal(), ys[k] + offset * rng.normal()
    assert nearest_in_window(px, py, xs, ys, j_prev, window, step_max) == nearest_in_window_bruteforce(
        px, py, xs, ys, j_prev, window)


def test_nearest_point_ties_go_to_lowest_index():
    xs = np.arange(7.0)
    ys = np.zeros(7)
    for px, want in [(3.0, 3), (2.5, 2), (0.5, 0), (5.5, 5), (6.5, 6), (-1.0, 0)]:
        assert nearest_in_window(px, 1.0, xs, ys, 0, 6, 1.0) == want == nearest_in_window_bruteforce(px, 1.0, xs, ys, 0, 6)


def test_steer_without_lag_is_eq28_bit_for_bit():
    """``alpha = 1``: angle limit, then rate limit from the previous angle (Eq. (28)), to the last bit; a lag
    ``alpha < 1`` only shrinks the step towards the limited command."""
    from analysis.model.kernel import steer

    rng = np.random.default_rng(5)
    dmax, rate = math.radians(30.0), math.radians(20.0) * 0.02
    for cmd, prev in zip(rng.uniform(-1.5, 1.5, 2000), rng.uniform(-dmax, dmax, 2000)):
        d_lim = min(max(float(cmd), -dmax), dmax)
        assert steer(cmd, prev, dmax, rate, 1.0) == prev + min(max(d_lim - prev, -rate), rate)
        lag = steer(cmd, prev, dmax, rate, 0.1)
        assert abs(lag - prev) <= abs(steer(cmd, prev, dmax, rate, 1.0) - prev)
