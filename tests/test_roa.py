"""Region of attraction: Lyapunov level is verified by sampling; inside-estimate samples converge."""

import math

import numpy as np
import pytest

from analysis.model.closed_loop import ClosedLoop
from analysis.config.params import load_config
from analysis.roa.estimate import CONVERGED, _Runner, estimate_roa, lyapunov_estimate, vdot_violations


@pytest.fixture(scope="module")
def straight():
    m = ClosedLoop(load_config())
    x = np.array(m.equilibrium(0.0).x)
    return m, x, lyapunov_estimate(m, 0.0, x, starts=12, samples=20000, seed=1)


def test_level_verified_by_sampling(straight):
    m, x, est = straight
    assert est.nlp_feasible > 0 and est.level > 0
    count, _, _ = vdot_violations(m, est.P, x, 0.0, est.level, 50000, seed=7)
    assert count == 0
    assert est.level_free <= est.level


def test_inflated_level_fails(straight):
    """The check can fail: at twice the certified level, sampling finds V' >= 0."""
    m, x, est = straight
    count, v_min, _ = vdot_violations(m, est.P, x, 0.0, 2.0 * est.level, 50000, seed=7)
    assert count > 0 and v_min > est.level


def test_inside_estimate_converges(straight):
    m, x, est = straight
    rng = np.random.default_rng(3)
    n = x.size
    u = rng.standard_normal((64, n))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    C = np.linalg.cholesky(est.P)
    y = u * math.sqrt(est.level) * rng.random(64)[:, None] ** (1 / n)
    X = x + np.linalg.solve(C.T, y.T).T
    assert np.all(est.V(X) <= est.level * (1 + 1e-12))
    cls = _Runner(m.cfg, m, 0.0, x, False)(X)
    assert np.all(cls == CONVERGED)


def test_far_outside_jackknifes(straight):
    m, x, _ = straight
    cls = _Runner(m.cfg, m, 0.0, x, False)(np.array([[0.05, 0.0, 0.0, 0.0]]))
    assert cls[0] != CONVERGED


@pytest.mark.slow
@pytest.mark.parametrize("eq", ["straight", "curvature"])
def test_estimate_roa_consistent(eq):
    r = estimate_roa(load_config(), eq, grid=9, samples=120, progress=False)
    d = r.to_dict()
    assert d["inside_estimate_failures"] == 0
    cert, sim = d["estimate_axis_extent"], d["simulated_axis_extent"]
    assert cert["e_y_m"] <= sim["e_y_m"] and cert["e_theta_rad"] <= sim["e_theta_rad"]
    assert all(c <= s for c, s in zip(cert["psi_rad"], sim["psi_rad"]))
    assert sum(d["sampled"][k] for k in ("converged", "jackknifed", "timeout")) == d["sampled"]["n"]
