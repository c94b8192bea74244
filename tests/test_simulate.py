"""Reference simulator: Table 2's BS-RVH rows, termination rules, batch = single run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analysis.studies.paper import TABLE2
from analysis.errors import ConfigError
from analysis.config.paths import builtin_path
from analysis.sim.simulate import default_initial_state, make_setup, simulate, simulate_batch

# Issue #2 tolerances: RMSE_y within +-30 % of Table 2, |psi_i|max within +-2 deg.
RMSE_REL_TOL = 0.30
PSI_ABS_TOL_DEG = 2.0


@pytest.mark.parametrize("path_name", ["s-curve", "circular", "figure-eight"])
def test_table2_bsrvh_rows(cfg2, path_name):
    res = simulate(cfg2, builtin_path(path_name, cfg2.run.path_ds_m))
    m = res.metrics
    paper = TABLE2[("bsrvh", path_name)]
    assert m.status == "completed" and not m.jackknife
    assert m.completion_pct >= cfg2.run.c_succ_pct
    assert abs(m.rmse_y_m / paper["rmse_y_m"] - 1.0) <= RMSE_REL_TOL, m.rmse_y_m
    for ours, theirs in zip(m.psi_max_deg, paper["psi_max_deg"]):
        assert abs(ours - theirs) <= PSI_ABS_TOL_DEG, (m.psi_max_deg, paper["psi_max_deg"])
    # Section 4.3: the desired hitch-angle saturation is never active, so Eq. (26) is exactly zero
    assert max(m.saturation_residual_max) == 0.0


def test_straight_path_is_exact(cfg2):
    m = simulate(cfg2, builtin_path("straight", cfg2.run.path_ds_m)).metrics
    assert m.status == "completed"
    assert m.rmse_y_m < 1e-3
    assert max(m.psi_max_deg) < 1e-6


def test_rigid_lengths_exact_every_step(cfg2):
    res = simulate(cfg2, builtin_path("s-curve", cfg2.run.path_ds_m))
    pos = res.pos
    for i, L in enumerate(cfg2.vehicle.L_m, start=1):
        d = np.hypot(*(pos[:, i - 1] - pos[:, i]).T)
        assert np.max(np.abs(d - L)) < 1e-12


def test_steering_limits_respected(cfg2):
    res = simulate(cfg2, builtin_path("circular", cfg2.run.path_ds_m))
    dmax = math.radians(cfg2.limits.delta_max_deg)
    rate = math.radians(cfg2.limits.delta_rate_max_deg_s) * cfg2.run.dt_s
    assert np.max(np.abs(res.delta)) <= dmax + 1e-15
    assert np.max(np.abs(np.diff(res.delta))) <= rate * (1 + 1e-12)


def test_jackknife_detected_and_not_stored(cfg2):
    """A large initial hitch angle in reverse jackknifes; the crossing sample is not stored."""
    path = builtin_path("straight", cfg2.run.path_ds_m)
    setup = make_setup(cfg2, path)
    s0 = default_initial_state(setup)
    s0[3] -= math.radians(60.0)  # bend joint 1 (psi_1 = theta_0 - theta_1 = +60 deg)
    s0[4] -= math.radians(60.0)
    weak = cfg2.with_overrides({"bsrvh": {"K_psi": [0.05, 0.05]}})
    res = simulate(weak, path, initial_state=s0)
    assert res.metrics.status == "jackknife"
    assert max(res.metrics.psi_max_deg) < cfg2.limits.psi_jackknife_deg


def test_timeout(cfg2):
    short = cfg2.with_overrides({"run": {"t_max_s": 5.0}})
    m = simulate(short, builtin_path("straight", cfg2.run.path_ds_m)).metrics
    assert m.status == "timeout"
    assert m.duration_s == pytest.approx(5.0 + cfg2.run.dt_s, abs=1e-9)


def test_batch_matches_single_runs(cfg2):
    path = builtin_path("s-curve", cfg2.run.path_ds_m)
    setup = make_setup(cfg2, path)
    base = default_initial_state(setup)
    rng = np.random.default_rng(3)
    states = np.repeat(base[None, :], 4, axis=0)
    states[:, 1] += rng.uniform(-0.3, 0.3, 4)  # lateral shift of the whole chain
    batch = simulate_batch(cfg2, path, states)
    for b in range(4):
        m = simulate(cfg2, path, initial_state=states[b]).metrics
        assert batch.status_names[b] == m.status
        assert batch.steps[b] == m.steps
        assert batch.rmse_y_m[b] == pytest.approx(m.rmse_y_m, rel=1e-12)
        np.testing.assert_allclose(batch.psi_max_deg[b], m.psi_max_deg, rtol=1e-12)
        assert batch.completion_pct[b] == pytest.approx(m.completion_pct, rel=1e-12)


def test_gain_batch(cfg2):
    """One row of controller parameters per run (a gain sweep)."""
    path = builtin_path("circular", cfg2.run.path_ds_m)
    cp = np.array([[1.0, 0.5, 1.0, 2.0, 1.0], [1.0, 0.5, 1.0, 2.0, 1.5]])
    batch = simulate_batch(cfg2, path, cparams=cp)
    m0 = simulate(cfg2, path).metrics
    assert batch.rmse_y_m[0] == pytest.approx(m0.rmse_y_m, rel=1e-12)
    assert batch.rmse_y_m[1] != pytest.approx(m0.rmse_y_m, rel=1e-6)


def test_bad_initial_state(cfg2):
    path = builtin_path("straight", cfg2.run.path_ds_m)
    with pytest.raises(ConfigError, match="N \\+ 3 = 5"):
        simulate(cfg2, path, initial_state=np.zeros(3))
    with pytest.raises(ConfigError, match="finite"):
        simulate(cfg2, path, initial_state=np.array([0, 0, np.nan, 0, 0]))
    with pytest.raises(ConfigError, match="delta0"):
        simulate(cfg2, path, delta0=2.0)


def test_batch_matches_single_runs_saturated(cfg2):
    """Large perturbations (hitch-command saturation, jackknifes): every batch output equals the single run's."""
    path = builtin_path("straight", cfg2.run.path_ds_m)
    base = default_initial_state(make_setup(cfg2, path))
    rng = np.random.default_rng(11)
    states = np.repeat(base[None, :], 12, axis=0)
    states[:, 1] += rng.uniform(-0.5, 0.5, 12)
    states[:, 2:] += rng.uniform(-0.2, 0.2, (12, cfg2.N + 1))
    d0 = rng.uniform(-0.3, 0.3, 12)
    batch = simulate_batch(cfg2, path, states, deltas0=d0)
    assert np.max(batch.saturation_residual_max) > 0.1  # the saturation branch is exercised
    for b in range(12):
        res = simulate(cfg2, path, initial_state=states[b], delta0=d0[b])
        m = res.metrics
        assert batch.status_names[b] == m.status and batch.steps[b] == m.steps
        assert batch.rmse_y_m[b] == pytest.approx(m.rmse_y_m, rel=1e-12)
        np.testing.assert_allclose(batch.psi_max_deg[b], m.psi_max_deg, rtol=1e-12)
        np.testing.assert_array_equal(batch.saturation_residual_max[b], m.saturation_residual_max)
        if m.status != "jackknife":  # the batch keeps the crossing state, the series does not record it
            np.testing.assert_array_equal(batch.final_state[b], res.state[-1])


def test_steering_lag_follows_first_order_update(cfg2):
    """``actuator.steering_lag_s = tau``: ``delta(k) = delta(k-1) + sat(dt/tau (sat(cmd) - delta(k-1)), +-rate dt)``."""
    tau = 0.5
    lag = cfg2.with_overrides({"actuator": {"steering_lag_s": tau}})
    path = builtin_path("straight", cfg2.run.path_ds_m)
    setup = make_setup(lag, path)
    assert setup.alpha == cfg2.run.dt_s / tau
    s0 = default_initial_state(setup)
    s0[1] += 0.05  # a 5 cm offset: a step in the command at k = 0
    res = simulate(lag, path, initial_state=s0)
    dmax, rate_dt = setup.delta_max, setup.model.rate_dt
    prev, inside = 0.0, 0
    for k in range(200):
        d_lim = min(max(float(res.delta_cmd[k]), -dmax), dmax)
        step = setup.alpha * (d_lim - prev)
        assert res.delta[k] == prev + min(max(step, -rate_dt), rate_dt), k
        inside += abs(step) < rate_dt and res.delta[k] != d_lim  # the lag, not the rate limit, acts
        prev = float(res.delta[k])
    assert inside > 50
    assert abs(res.delta_cmd[0]) > 10 * rate_dt  # it was a step


def test_steering_lag_of_one_step_is_eq28(cfg2):
    """``tau = dt`` gives ``alpha = 1``: exactly the run without lag (both are Eq. (28))."""
    path = builtin_path("s-curve", cfg2.run.path_ds_m)
    one = cfg2.with_overrides({"actuator": {"steering_lag_s": cfg2.run.dt_s}})
    assert make_setup(one, path).alpha == 1.0 == make_setup(cfg2, path).alpha
    a, b = simulate(cfg2, path), simulate(one, path)
    for name in ("state", "delta", "delta_cmd", "e_y"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


# --- max |psi| without wrapping every sample (analysis.sim.metrics._abs_wrapped_max) -----------------------------

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.extra.numpy import arrays  # noqa: E402

from analysis.model.kernel import wrap_angles  # noqa: E402
from analysis.sim.metrics import _abs_wrapped_max  # noqa: E402


def _full(d: np.ndarray) -> float:
    return float(np.abs(wrap_angles(d)).max())


@settings(max_examples=400, deadline=None)
@given(arrays(np.float64, st.integers(1, 400), elements=st.one_of(
    st.floats(-1.6, 1.6), st.floats(-7.0, 7.0), st.sampled_from([0.0, -0.0, 1e-300, math.pi, -math.pi,
                                                               math.pi - 1e-7, 1.5707963267948966]))))
def test_wrapped_max_is_the_full_computation_bit_for_bit(d):
    assert _abs_wrapped_max(d) == _full(d)


def test_wrapped_max_on_recorded_runs():
    """Completed and jackknifed runs: psi_max_deg equals the wrap-every-sample figure exactly."""
    from analysis.config.params import load_config

    cfg = load_config()
    for path, controller in (("figure-eight", "bsrvh"), ("s-curve", "dse"), ("circular", "curv")):
        res = simulate(cfg, path, controller)
        th = res.state[:, 2:]
        full = tuple(float(v) for v in np.degrees(np.abs(wrap_angles(th[:, :-1] - th[:, 1:])).max(axis=0)))
        assert res.metrics.psi_max_deg == full, (path, controller)


def test_unwrapped_max_would_differ():
    """The check can fail: max |d| without the wrap is not the wrapped figure (last bits, and across the cut)."""
    d = np.array([0.3, 1.2345678901234567, 2 * math.pi - 0.1])
    assert float(np.abs(d).max()) != _full(d)
    rng = np.random.default_rng(0)
    x = rng.uniform(-1.5, 1.5, 2000)
    assert any(float(np.abs(x[i:i + 1]).max()) != _full(x[i:i + 1]) for i in range(x.size))


# --- the recorded loop's in-loop peaks (analysis.sim.loop.track_peak, analysis.sim.metrics.metrics_from_record) --

from numba import njit  # noqa: E402

from analysis.sim.loop import track_abs_max, track_peak  # noqa: E402
from analysis.sim.metrics import PEAK_CANDIDATE_TOL, metrics_from_record, metrics_from_series  # noqa: E402


@njit(cache=False)
def _fold(d, s, capacity):
    """The loop's bookkeeping over one hitch's series ``d`` (rad) and ``d_sat`` series ``s``."""
    peak = np.zeros((3, 2))
    near = np.empty((2, capacity))
    count = np.zeros(2, dtype=np.int64)
    for k in range(d.shape[0]):
        track_peak(peak, near, count, 1, d[k])
        track_abs_max(peak, 1, s[k])
    return peak, near, count


_ANGLES = st.one_of(st.floats(-1.6, 1.6), st.floats(-7.0, 7.0), st.floats(allow_nan=True, allow_infinity=True),
                    st.sampled_from([0.0, -0.0, math.pi, -math.pi, math.pi - 1e-7, 0.5, -0.5, 0.5 + 1e-10,
                                     0.5 - 1e-10, -0.5 - 5e-10]))


#: Values a few tenths of the candidate tolerance apart, of both signs: overflow, pruning and recovery.
_BAND = st.sampled_from([sign * (0.5 + k * 3e-10) for sign in (1.0, -1.0) for k in range(-4, 5)] + [0.0, 0.25])


@settings(max_examples=600, deadline=None)
@given(st.one_of(arrays(np.float64, st.integers(1, 300), elements=_ANGLES),
                 arrays(np.float64, st.integers(1, 40), elements=_BAND)), st.integers(1, 6), st.data())
def test_in_loop_peaks_give_the_series_metrics_bit_for_bit(d, capacity, data):
    """Fuzzed series (repeats within 1e-9 of the peak, NaN, inf, the +-pi cut) and tiny candidate buffers (overflow
    and recovery): the metrics from the in-loop peaks equal those of the whole series, bit for bit."""
    s = data.draw(arrays(np.float64, d.shape[0], elements=_ANGLES))
    state = np.zeros((d.shape[0], 4))
    state[:, 2] = d  # theta_0 - theta_1 = d exactly
    d_sat = np.column_stack([np.zeros(d.shape[0]), s])
    e_y = np.zeros(d.shape[0])
    peak, near, count = _fold(d, s, capacity)
    with np.errstate(invalid="ignore"):  # sin/cos of +-inf: NaN, as intended
        got = metrics_from_record(e_y, state, peak, near, count, 1.0, 2.0, "completed", 0.02)
        want = metrics_from_series(e_y, state, d_sat, 1.0, 2.0, "completed", 0.02)
    assert np.array_equal(got.psi_max_deg, want.psi_max_deg, equal_nan=True)
    assert np.array_equal(got.saturation_residual_max, want.saturation_residual_max, equal_nan=True)
    # the bookkeeping itself (the wrap is monotone in practice, so the metrics alone would not see a lost
    # candidate): whenever the buffer is complete it holds exactly the samples within the tolerance of the peak
    top = float(np.abs(d).max())
    assert np.array_equal(peak[0, 1], top, equal_nan=True)
    if count[1] >= 0 and math.isfinite(top):
        band = d[np.abs(d) >= top - PEAK_CANDIDATE_TOL]
        assert np.array_equal(np.sort(near[1, :count[1]]), np.sort(band))


def test_in_loop_peaks_on_recorded_runs_and_the_wrap_matters():
    """Every built-in path and controller, N = 2 and 3: simulate's metrics (in-loop peaks) equal metrics_from_series
    on the recorded series exactly. The check can fail: the unwrapped peak alone differs in the last bits on some
    of these runs, so a metrics_from_record that skipped the candidates' wrap would be caught here."""
    from analysis.config.params import load_config

    unwrapped_differs = 0
    for N in (2, 3):
        cfg = load_config(trailers=N)
        for path in ("straight", "s-curve", "circular", "figure-eight"):
            for controller in ("bsrvh", "bsrvh-ff", "dse", "curv", "lqr"):
                r = simulate(cfg, path, controller)
                p = r.setup.path
                want = metrics_from_series(r.e_y, r.state, r.d_sat, p.s[r.j[-1]], p.length, r.metrics.status,
                                           r.setup.dt)
                assert r.metrics == want, (N, path, controller)
                th = r.state[:, 2:]
                raw = tuple(float(v) for v in np.degrees(np.abs(th[:, :-1] - th[:, 1:]).max(axis=0)))
                unwrapped_differs += raw != r.metrics.psi_max_deg
    assert unwrapped_differs > 0


def test_single_kernel_is_the_loop_bit_for_bit():
    """What run() uses, the parallel-pipeline wrapper (no parfor, no thread) around the loop compiled for one
    controller (control_for(code)), records exactly what the plain loop dispatching on the run-time code records,
    on the figure-eight with every controller."""
    from analysis.config.params import load_config
    from analysis.sim.loop import Series, run, step_loop
    from analysis.sim.simulate import _stop

    cfg = load_config()
    for controller in ("bsrvh", "bsrvh-ff", "dse", "curv", "lqr"):
        setup = make_setup(cfg, "figure-eight", controller)
        stop = _stop(setup)
        m, ref = setup.model, setup.reference
        s0 = default_initial_state(setup)
        a, b = Series.empty(stop.kmax, setup.N), Series.empty(stop.kmax, setup.N)
        plain = step_loop(Series, ref.exact, m.rate_limited, setup.command.active, stop.fixed, m.sensed, m.varying,
                          m.slipping, -1)
        out_a = plain(m, ref, stop, setup.command, setup.cparams, s0, 0.0, a, 0)
        out_b = run(m, ref, stop, setup.command, setup.cparams, s0, 0.0, b)
        k = out_a[1]
        assert out_b[1] == k and np.array_equal(out_a[0], out_b[0]) and out_a[2:] == out_b[2:]
        for name, x, y in zip(Series._fields, a, b):
            same = np.array_equal(x[:k], y[:k]) if x.shape[0] == stop.kmax else np.array_equal(x, y)
            assert same, (controller, name)


def test_control_for_rejects_an_unknown_code():
    from analysis.model.controllers import control_for

    with pytest.raises(ValueError, match="not a controller code"):
        control_for(4)
