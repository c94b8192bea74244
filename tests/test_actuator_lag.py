"""A steering first-order lag (``actuator.steering_lag_s``) seen by every analysis of the one model.

The option is defined once, in the symbolic plant (derivations/closed_loop.py) and its setting
(analysis/config/params.py). These tests show that the equilibria, the linearisation, the margins, the
region of attraction and the simulator all see it without code of their own.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from analysis.config.params import load_config
from analysis.config.paths import builtin_path
from analysis.linear.margins import margins
from analysis.model.closed_loop import ClosedLoop
from analysis.model.coordinates import absolute_from_error, error_from_absolute
from analysis.roa.casadi_check import cvodes_run
from analysis.sim.simulate import simulate

KAPPA = 1.0 / 15.5
TAU = 0.1


def lag_cfg(tau: float = TAU, **run):
    return load_config().with_overrides({"actuator": {"steering_lag_s": tau}, "run": run})


def test_lag_adds_the_steering_state_and_keeps_the_steady_turn():
    ideal, lag = ClosedLoop(load_config()), ClosedLoop(lag_cfg())
    assert lag.names == (*ideal.names, "delta")
    e0, e1 = ideal.equilibrium(KAPPA), lag.equilibrium(KAPPA)
    assert np.allclose(e1.x[:-1], e0.x, atol=1e-14)  # a lag does not move the steady turn
    assert e1.x[-1] == pytest.approx(e0.delta_rad, abs=1e-14)
    assert np.max(np.abs(lag.f(np.array(e1.x), KAPPA))) < 1e-12


def test_lag_linearisation_margins_and_loop_names():
    lin = ClosedLoop(lag_cfg()).linearize(KAPPA)
    assert lin.A.shape == (5, 5) and lin.hurwitz
    assert np.allclose(lin.A, lin.A_ol + lin.B @ lin.K, atol=1e-9)
    assert lin.B[-1, 0] == pytest.approx(1.0 / TAU)  # the command enters through the lag only
    assert lin.ss_open().input_labels == ["delta_cmd"] and lin.ss_open().state_labels[-1] == "delta"
    # a lag costs delay margin: the straight-path delay margin shrinks by roughly tau
    d_ideal = margins(ClosedLoop(load_config()).linearize()).delay_margin_s
    d_lag = margins(ClosedLoop(lag_cfg()).linearize()).delay_margin_s
    assert 0.5 * TAU < d_ideal - d_lag < 1.5 * TAU


def _sim_vs_cvodes(tau_sim: float, tau_model: float, dt: float, T: float = 5.0) -> float:
    """Scaled max difference at ``T`` between the simulator (straight path, exact projection) and CVODES."""
    cfg = lag_cfg(tau_sim, dt_s=dt, interpolate_reference=True)  # on a line the interpolated pose is exact
    model = ClosedLoop(cfg.with_overrides({"actuator": {"steering_lag_s": tau_model}}))
    x0 = np.array([1e-3, 0.0, 0.0, 0.0, 0.0])
    L = np.array([cfg.vehicle.L0_m, *cfg.vehicle.L_m])
    res = simulate(cfg, builtin_path("straight", cfg.run.path_ds_m),
                   initial_state=absolute_from_error(x0[:4], L, (1.0, 0.0, 0.0))[0], delta0=0.0)
    k = int(round(T / dt))
    # sample k: state k, and delta(k) applied from it; the continuous state at t = k dt carries delta(k-1)
    x_sim = np.r_[error_from_absolute(res.state[k][None, :], L, 0.0)[0], res.delta[k - 1]]
    return float(np.max(np.abs(x_sim - cvodes_run(model, x0, 0.0, T)) / np.r_[1e-3, 1e-3, 1e-2, 1e-2, 1e-2]))


@pytest.mark.slow
def test_simulator_applies_the_models_lag():
    """The simulator's actuator update converges to the model's lagged ODE at first order in dt.

    Both discretisations differ by O(dt) (Euler in absolute coordinates against the exact flow), so the
    Richardson combination 2 d(dt/2) - d(dt) removes the first-order term: measured 0.004 (scaled) with the
    same tau, 0.149 when the model assumes tau = 0.15 s. The second case is the check failing.
    """
    d1, d2 = _sim_vs_cvodes(TAU, TAU, 0.01), _sim_vs_cvodes(TAU, TAU, 0.005)
    assert d1 / d2 == pytest.approx(2.0, rel=0.05)
    assert abs(2 * d2 - d1) < 0.02
    w1, w2 = _sim_vs_cvodes(TAU, 0.15, 0.01), _sim_vs_cvodes(TAU, 0.15, 0.005)
    assert abs(2 * w2 - w1) > 0.1


def test_roa_sees_the_steering_state():
    from analysis.roa.estimate import estimate_roa

    res = estimate_roa(lag_cfg(), grid=5, samples=20, verify_samples=2000, starts=4, progress=False)
    d = res.to_dict()
    assert d["details"]["state_order"][-1] == "delta"
    assert "delta_rad" in d["estimate_axis_extent"] and math.isfinite(d["lyapunov_level"])
