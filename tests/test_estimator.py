"""#19: the NMPC's extended Kalman filter on the chain (analysis.studies.estimator).

The filter runs beside the simulator's own kernel on a seeded noisy run: it must average the sensor noise down,
without a bias, and the NMPC fed by it must track under the benchmark's noise.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import analysis.studies.estimator as est
from analysis.config.params import load_config

NOISE = {"sensing": {"noise_pos_m": 0.02, "noise_heading_deg": 0.5, "noise_hitch_deg": 0.5}}


def _errors(steps: int = 3000, burn: int = 200):
    """(raw, filtered) errors against the true state over a run with a slowly varying steering angle."""
    from analysis.model.kernel import chain_geometry, euler_step, scratch
    from analysis.sim.loop import measure
    from analysis.sim.simulate import default_initial_state, make_setup
    from analysis.studies.nmpc import _seed_numba

    cfg = load_config().with_overrides(NOISE)
    setup = make_setup(cfg, "circular", controller="lqr")
    m = setup.model
    state = default_initial_state(setup).astype(float)
    nxt, pos, vel, trig, _e, _s = scratch(state)
    meas = scratch(state)[0]
    _seed_numba(1)
    ekf = est.ChainEKF.from_config(cfg)
    raw, fil = [], []
    for k in range(steps):
        measure(state, m.sense, meas)
        ekf.update(meas)
        if k >= burn:
            raw.append(ekf.H @ meas - ekf.H @ state)
            fil.append(ekf.H @ ekf.state - ekf.H @ state)
        delta = 0.05 * math.sin(0.01 * k)
        ekf.predict(delta)
        chain_geometry(state, m.L, m.a, m.v0, pos, vel, trig)
        euler_step(state, m.L, m.a, m.tan_alpha, m.v0, delta, m.dt, vel, trig, nxt)
        state, nxt = nxt, state
    wrap = lambda e: (e + math.pi) % (2 * math.pi) - math.pi  # noqa: E731
    raw, fil = np.array(raw), np.array(fil)
    raw[:, 2:], fil[:, 2:] = wrap(raw[:, 2:]), wrap(fil[:, 2:])
    return raw, fil


def test_filter_averages_the_noise_down_without_bias():
    """2 cm and 0.5 deg of noise: the filtered position is within 0.3 of the raw error's spread, the tractor heading
    and the hitch angles within 0.4 (measured: 0.16, 0.21 and 0.26), the mean errors below 1 mm and 0.05 deg."""
    raw, fil = _errors()
    ratio = fil.std(axis=0) / raw.std(axis=0)
    assert np.all(ratio[:2] < 0.3) and ratio[2] < 0.4 and np.all(ratio[3:] < 0.4)
    assert np.all(np.abs(fil.mean(axis=0)[:2]) < 1e-3)
    assert np.all(np.abs(fil.mean(axis=0)[2:]) < math.radians(0.05))
    assert raw.std(axis=0)[0] == pytest.approx(0.02, rel=0.1)  # the noise is the configured one


def test_a_filter_that_trusts_the_sensors_does_not_average(monkeypatch):
    """The check can fail: with a process noise far above the sensor noise the filter follows the measurement, and
    the spread ratio is near 1."""
    monkeypatch.setattr(est, "PROCESS_STD", (10.0, 10.0))
    raw, fil = _errors(steps=1200)
    assert np.all(fil.std(axis=0)[:2] / raw.std(axis=0)[:2] > 0.8)


def test_first_update_initialises_and_covariance_stays_symmetric_positive():
    cfg = load_config().with_overrides(NOISE)
    ekf = est.ChainEKF.from_config(cfg)
    ekf.predict(0.1)  # before any measurement: nothing to propagate
    assert ekf.state is None
    z = np.array([1.0, 2.0, 0.3, 0.25, 0.2])
    ekf.update(z)
    np.testing.assert_array_equal(ekf.state, z)
    for k in range(50):
        ekf.predict(0.05)
        ekf.update(z + 0.01 * np.sin(k))
    np.testing.assert_allclose(ekf.P, ekf.P.T, atol=1e-15)
    assert np.all(np.linalg.eigvalsh(ekf.P) > 0)


@pytest.mark.slow
def test_nmpc_through_the_filter_tracks_under_noise():
    """30 s of the circle under the benchmark's noise: through the filter every solve succeeds, nothing
    jackknifes, and the true lateral error stays below 2 cm (the benchmark's full circle: 6.6 mm; with the raw
    measurement the NMPC jackknifed on it)."""
    from analysis.studies.nmpc import run_nmpc

    cfg = load_config().with_overrides({**NOISE, "run": {"t_max_s": 30.0}})
    r = run_nmpc(cfg, "circular")
    assert r["status"] == "timeout" and r["failures"] == 0
    assert r["rmse_y_m"] < 0.02 and r["psi_max_deg"] < 30.0
