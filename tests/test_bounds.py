"""Section 2.5: Eq. (20)-(22), (24)-(26) symbolically (N = 1..4) and on simulated trajectories."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, strategies as st

from analysis.bounds.trajectory import trajectory_bounds
from analysis.config.paths import builtin_path
from analysis.sim.simulate import default_initial_state, make_setup, simulate
from derivations.bounds import hitch_error_identities, lyapunov_bound, saturation_residual_identities


@pytest.mark.parametrize("N", [1, 2, 3, 4])
def test_eq20_hitch_error_dynamics(N):
    assert all(sp.simplify(e) == 0 for e in hitch_error_identities(N))


@pytest.mark.parametrize("N", [1, 2, 3, 4])
def test_eq26_saturation_residual_identity(N):
    assert all(e == 0 for e in saturation_residual_identities(N))


def test_eq21_lyapunov_derivative_and_eq22_bound():
    lb = lyapunov_bound()
    assert sp.simplify(lb.V_dot - (-lb.K * lb.e ** 2 + lb.e * lb.w)) == 0
    assert sp.simplify(lb.ultimate_bound - lb.w_bar / lb.K) == 0
    # outside the ultimate bound the Eq. (21) bound is negative
    assert sp.simplify(lb.V_dot_bound.subs(lb.e, 2 * lb.w_bar / lb.K)) == -2 * lb.w_bar ** 2 / lb.K


@given(e=st.floats(-10, 10), w=st.floats(-10, 10), K=st.floats(0.01, 10))
def test_eq21_inequality_property(e, w, K):
    """V' = -K e^2 + e w <= -K e^2 + |e| wbar whenever |w| <= wbar (Eq. 21), sampled."""
    lb = lyapunov_bound()
    w_bar = abs(w)
    vd = float(lb.V_dot.subs({lb.e: e, lb.w: w, lb.K: K}))
    vb = float(lb.V_dot_bound.subs({lb.e: e, lb.w_bar: w_bar, lb.K: K})) if w_bar > 0 else -K * e * e
    assert vd <= vb + 1e-9 * (1 + abs(vb))


@pytest.mark.parametrize("path_name", ["s-curve", "circular", "figure-eight"])
def test_nominal_runs_satisfy_bound(cfg2, path_name):
    rep = trajectory_bounds(simulate(cfg2, builtin_path(path_name, cfg2.run.path_ds_m)))
    for s in rep.stages:
        assert s.eq20_residual_max < 1e-12  # Eq. (20) holds on the Euler trajectory to round-off
        assert s.bound_holds and s.tightness_ratio <= 1.0
        assert s.tightness_ratio_final <= 1.0  # Eq. (22)'s limsup form, final window
        assert s.saturation_residual_max == 0.0 and s.saturated_fraction == 0.0


def test_saturated_stress_run_still_satisfies_bound(cfg2):
    """A 0.3 m lateral offset saturates the hitch commands; Eq. (20)-based bound still holds."""
    path = builtin_path("straight", cfg2.run.path_ds_m)
    s0 = default_initial_state(make_setup(cfg2, path))
    s0[1] += 0.3
    res = simulate(cfg2, path, initial_state=s0)
    rep = trajectory_bounds(res)
    assert max(s.saturated_fraction for s in rep.stages) > 0.5
    for s in rep.stages:
        assert s.eq20_residual_max < 1e-12 and s.bound_holds


def test_bound_check_can_fail(cfg2):
    """Corrupting the recorded hitch error (as a wrong kernel would) breaks the Eq. (20) identity."""
    res = simulate(cfg2, builtin_path("circular", cfg2.run.path_ds_m))
    object.__setattr__(res, "e_psi", res.e_psi * 1.5)
    rep = trajectory_bounds(res)
    assert max(s.eq20_residual_max for s in rep.stages) > 1e-3
    assert not all(s.bound_holds for s in rep.stages)
    np.testing.assert_array_less(0, [s.e_psi_max for s in rep.stages])
