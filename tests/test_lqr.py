"""#19: the LQR baseline. Its design is sound on the one model (Hurwitz on the straight line and on the circle), its
numba law agrees with the schedule, and it completes the built-in paths."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analysis.config.params import load_config
from analysis.model.closed_loop import ClosedLoop
from analysis.model.controllers import controller_spec
from analysis.model.controllers.lqr import lqr_law, lqr_schedule, pack_lqr
from analysis.sim.simulate import simulate


@pytest.mark.parametrize("N", [2, 3])
def test_lqr_is_hurwitz_on_the_straight_line_and_the_circle(N):
    cfg = load_config(trailers=N)
    s = lqr_schedule(cfg)
    model = ClosedLoop(cfg, steering_state=False)
    for kappa in (0.0, 1 / 15.5, -1 / 15.5):
        k = int(np.argmin(np.abs(s.kappa - kappa)))
        # the closed loop of the one model's plant linearisation with the scheduled gain, recomputed here
        A, B = model.plant_jacobians(s.x_eq[k], s.delta_eq[k], float(s.kappa[k]))
        ev = np.linalg.eigvals(A - B @ s.K[k][None, :])
        assert np.max(ev.real) < -0.05, (kappa, ev)
        assert np.allclose(np.sort_complex(ev), np.sort_complex(s.eigenvalues[k]), atol=1e-9)
    # the check can fail: without feedback the reversing chain is unstable
    A, B = model.plant_jacobians(s.x_eq[0], s.delta_eq[0], float(s.kappa[0]))
    assert np.max(np.linalg.eigvals(A).real) > 0


def test_steady_turn_is_an_equilibrium_of_the_plant():
    cfg = load_config()
    model = ClosedLoop(cfg, steering_state=False)
    x, d = model.plant_steady_turn(1 / 15.5)
    assert x[0] == 0.0 and x[1] == 0.0
    assert np.max(np.abs(model.open_loop(x, d, 1 / 15.5))) < 1e-13
    assert x[2] == pytest.approx(-math.atan(2.5 / 15.5), abs=1e-12)  # psi_2 = atan(L_2 / R_2), turn direction sign


def test_numba_law_interpolates_the_schedule():
    """At a grid curvature and a state x* + dx the law returns delta* - K dx."""
    cfg = load_config()
    s = lqr_schedule(cfg)
    cp = pack_lqr(cfg)
    k = int(np.argmin(np.abs(s.kappa - 0.05)))
    N = cfg.N
    dx = np.array([0.01, -0.02, 0.03, -0.01])
    x = s.x_eq[k] + dx
    # a chain with the last axle at (0, e_y) on the x axis path (thr = 0) and headings from the error state
    theta_N = math.pi - x[1]  # reverse: beta = theta_N + pi, e_theta = wrap(thr - beta)
    th = np.zeros(N + 1)
    th[N] = theta_N
    for i in range(N, 0, -1):
        th[i - 1] = th[i] + x[2 + N - i]
    state = np.r_[0.0, 0.0, th]
    pos = np.zeros((N + 1, 2))
    pos[N] = [0.0, x[0]]
    errs = np.zeros(3)
    got = lqr_law(cp, state, pos, float(s.kappa[k]), 0.0, 0.0, 0.0, True, math.tan(math.radians(35.0)), errs)
    want = s.delta_eq[k] - s.K[k] @ dx
    assert got == pytest.approx(want, abs=1e-12)
    assert errs[0] == pytest.approx(x[0], abs=1e-15) and errs[1] == pytest.approx(x[1], abs=1e-15)


@pytest.mark.parametrize("path", ["s-curve", "circular", "figure-eight"])
def test_lqr_completes_the_builtin_paths(path):
    """Regression, N = 2: completes with RMSE_y below the paper's BS-RVH rows of Table 2 in our simulator."""
    cfg = load_config()
    lqr = simulate(cfg, path, controller="lqr").metrics
    bs = simulate(cfg, path, controller="bsrvh").metrics
    assert lqr.status == "completed" and lqr.rmse_y_m <= bs.rmse_y_m * 1.01
    assert controller_spec("LQR").name == "lqr"
