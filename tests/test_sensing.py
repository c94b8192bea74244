"""The ``[sensing]`` model (noise, bias, encoder quantisation, seeded) and the steering delay in the simulator.

The runs use the shipped robust ``bsrvh-ff`` gains (analysis/data/robust_n2.toml): with the paper's gains even
0.05 deg of hitch-angle noise jackknifes every run, so the comparisons would only be about when it jackknifes.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from analysis.config.params import load_config
from analysis.data import robust_config_path
from analysis.errors import ConfigError
from analysis.model.kernel import steer, wrap_angles
from analysis.sim.loop import Series, measure, run
from analysis.sim.simulate import _stop, default_initial_state, make_setup, simulate, simulate_batch

PATH = "straight"  # 60 m, ~7500 steps: the shortest built-in path
B = 4  # runs per batch


@pytest.fixture(scope="module")
def robust():
    return load_config(robust_config_path(2))


def batch(cfg, path: str = PATH, runs: int = B):
    setup = make_setup(cfg, path)
    return simulate_batch(cfg, path, np.repeat(default_initial_state(setup)[None, :], runs, axis=0))


def same(a, b) -> bool:
    """Bit-identical batch results."""
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in
               ("status", "steps", "rmse_y_m", "psi_max_deg", "final_state", "final_delta"))


def sensed(cfg, seed: int = 0, **values):
    return cfg.with_overrides({"sensing": {**values, "seed": seed}})


@njit(cache=False)
def _seed_numba(s):
    np.random.seed(s)


# --- seeded noise ----------------------------------------------------------------------------------------------


def test_noise_is_seeded_and_reproducible(robust):
    """Two batches with the same sensing seed are bit-identical; another seed gives other runs; within a batch the
    runs differ (run b draws from seed + b), and run b of seed s is run 0 of seed s + b."""
    cfg = sensed(robust, 11, noise_hitch_deg=0.2, noise_pos_m=0.005)
    assert cfg.sensing.active
    a, b = batch(cfg), batch(cfg)
    assert same(a, b)
    assert a.status_names == ["completed"] * B
    assert len(set(a.rmse_y_m.tolist())) == B  # every run its own noise
    other = batch(sensed(robust, 12, noise_hitch_deg=0.2, noise_pos_m=0.005))
    assert not np.array_equal(other.rmse_y_m, a.rmse_y_m)
    # run b of the batch is seeded with seed + b
    assert other.rmse_y_m[0] == a.rmse_y_m[1] and np.array_equal(other.final_state[0], a.final_state[1])
    assert other.rmse_y_m[2] == a.rmse_y_m[3]


def test_single_run_is_run_zero_of_the_batch(robust):
    """simulate() draws the noise of run 0 (seed + 0): its last recorded state is the batch's final state of run 0."""
    cfg = sensed(robust, 5, noise_hitch_deg=0.2)
    one = simulate(cfg, PATH)
    many = batch(cfg, runs=2)
    assert one.metrics.steps == many.steps[0]
    assert np.array_equal(one.state[-1], many.final_state[0])
    assert one.metrics.rmse_y_m == pytest.approx(many.rmse_y_m[0], rel=1e-12)
    assert not np.array_equal(one.state[-1], many.final_state[1])


def test_noise_changes_the_run(robust):
    """Hitch noise of 0.2 deg moves the tracking away from the exact-measurement run (RMSE_y > 1e-4 m on the straight
    path, where the exact run's RMSE is at round-off), and the recorded e_y is the true one, not the measured."""
    exact = simulate(robust, PATH)
    noisy = simulate(sensed(robust, 0, noise_hitch_deg=0.2), PATH)
    assert exact.metrics.rmse_y_m < 1e-12
    assert noisy.metrics.rmse_y_m > 1e-4
    # e_y is recorded from the true last-axle position against the reference pose
    n = noisy.setup.N
    p = noisy.pos[:, n]
    assert np.max(np.abs(noisy.e_y - p[:, 1])) < 1e-9  # the straight path is the x axis


# --- zero noise is no sensing ------------------------------------------------------------------------------------


def test_zero_sensing_equals_the_unsensed_run(robust):
    """A [sensing] table of zeros (any seed) is inactive: simulate and simulate_batch are bit-identical to the
    default (exact-measurement) configuration."""
    zeros = dict(noise_pos_m=0.0, noise_heading_deg=0.0, noise_hitch_deg=0.0, bias_pos_m=0.0, bias_heading_deg=0.0,
                 bias_hitch_deg=0.0, hitch_resolution_deg=0.0)
    cfg = sensed(robust, 1234, **zeros)
    assert not cfg.sensing.active and not make_setup(cfg, "circular").model.sensed
    a, b = simulate(cfg, "circular"), simulate(robust, "circular")
    assert np.array_equal(a.state, b.state) and np.array_equal(a.delta, b.delta) and np.array_equal(a.e_y, b.e_y)
    assert same(batch(cfg, runs=2), batch(robust, runs=2))


def test_measurement_path_with_zero_sense_is_transparent(robust):
    """The loop's measured branch (Model.sensed forced on) with a zero sense vector reproduces the unsensed run:
    same number of steps, states and commands within 1e-12."""
    setup = make_setup(robust, "circular")
    stop = _stop(setup)
    s0 = default_initial_state(setup)
    out = {}
    for flag in (False, True):
        model = setup.model._replace(sensed=flag, sense=np.zeros(7))
        rec = Series.empty(stop.kmax, setup.N)
        _, k, status, _, _ = run(model, setup.reference, stop, setup.command, setup.cparams, s0, 0.0, rec)
        out[flag] = (k, status, rec.state[:k].copy(), rec.cmd[:k].copy())
    assert out[False][:2] == out[True][:2]
    assert np.max(np.abs(out[False][2] - out[True][2])) < 1e-12
    assert np.max(np.abs(out[False][3] - out[True][3])) < 1e-12


# --- bias and quantisation ---------------------------------------------------------------------------------------


def test_hitch_bias_changes_the_result(robust):
    """A constant hitch-encoder bias of 0.5 deg is not noise: every run of the batch is the same (no randomness) and
    the chain settles off the path (RMSE_y > 1 cm on the straight path, against round-off without bias)."""
    res = batch(sensed(robust, 0, bias_hitch_deg=0.5))
    assert len(set(res.rmse_y_m.tolist())) == 1
    assert res.rmse_y_m[0] > 0.01
    assert batch(robust, runs=1).rmse_y_m[0] < 1e-12
    # the opposite bias mirrors it
    neg = batch(sensed(robust, 0, bias_hitch_deg=-0.5), runs=1)
    assert neg.rmse_y_m[0] == pytest.approx(res.rmse_y_m[0], rel=1e-6)
    assert neg.final_state[0, 1] == pytest.approx(-res.final_state[0, 1], rel=1e-6, abs=1e-9)


def random_states(N: int, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    th = np.empty((n, N + 1))
    th[:, 0] = rng.uniform(-3 * math.pi, 3 * math.pi, n)
    for i in range(1, N + 1):
        th[:, i] = th[:, i - 1] - rng.uniform(-1.4, 1.4, n)
    return np.column_stack([rng.uniform(-50, 50, n), rng.uniform(-50, 50, n), th])


@pytest.mark.parametrize("res_deg", [0.1, 0.5, 1.0, 2.0])
@pytest.mark.parametrize("bias_deg", [0.0, 0.3])
def test_quantised_hitch_angles_are_multiples_of_the_resolution(res_deg, bias_deg):
    """measure() with resolution r returns hitch angles theta_{i-1} - theta_i that are integer multiples of r (to 1e-9
    r) and within r / 2 of the biased true angle; the tractor pose gets the bias only (no noise set)."""
    r = math.radians(res_deg)
    b = math.radians(bias_deg)
    sense = np.array([0.0, 0.0, 0.0, 0.02, 0.0, b, r])
    N = 3
    states = random_states(N, 400, 3)
    out = np.empty(N + 3)
    for s in states:
        measure(s, sense, out)
        assert out[0] == s[0] + 0.02 and out[1] == s[1] + 0.02 and out[2] == s[2]
        psi = out[2:-1] - out[3:]
        q = psi / r
        assert np.max(np.abs(q - np.round(q))) < 1e-9, q
        true = wrap_angles(s[2:-1] - s[3:]) + b
        assert np.max(np.abs(psi - true)) <= r / 2 + 1e-12


def test_measure_without_sensing_is_the_state():
    """measure() with a zero sense vector returns the state (hitch angles wrapped; headings within 1e-12 rad)."""
    states = random_states(2, 200, 4)
    out = np.empty(5)
    for s in states:
        measure(s, np.zeros(7), out)
        assert out[0] == s[0] and out[1] == s[1] and out[2] == s[2]
        assert np.max(np.abs(wrap_angles(out[2:] - s[2:]))) < 1e-12


def test_measure_noise_follows_numba_seed():
    """measure() draws its noise from numba's generator: the same seed gives the same measurement, another seed
    another one, and the spread of many draws matches sigma (within 10 %)."""
    s = np.array([1.0, 2.0, 0.3, 0.2, 0.1])
    sense = np.array([0.05, math.radians(1.0), math.radians(2.0), 0.0, 0.0, 0.0, 0.0])
    a, b, c = np.empty(5), np.empty(5), np.empty(5)
    _seed_numba(7)
    measure(s, sense, a)
    _seed_numba(7)
    measure(s, sense, b)
    _seed_numba(8)
    measure(s, sense, c)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    _seed_numba(9)
    draws = np.empty((4000, 5))
    for k in range(draws.shape[0]):
        measure(s, sense, draws[k])
    assert np.std(draws[:, 0] - s[0]) == pytest.approx(0.05, rel=0.1)
    assert np.std(draws[:, 2] - s[2]) == pytest.approx(math.radians(1.0), rel=0.1)
    psi1 = draws[:, 2] - draws[:, 3]
    assert np.std(psi1 - (s[2] - s[3])) == pytest.approx(math.radians(2.0), rel=0.1)


# --- configuration bounds ------------------------------------------------------------------------------------------

BAD_SENSING = [
    ("noise_pos_m", -0.1), ("noise_pos_m", 10.5), ("noise_pos_m", float("nan")), ("noise_pos_m", "0.1"),
    ("noise_heading_deg", -1.0), ("noise_heading_deg", 31.0), ("noise_hitch_deg", -0.01),
    ("noise_hitch_deg", float("inf")), ("bias_pos_m", 10.5), ("bias_pos_m", -11.0), ("bias_heading_deg", 30.5),
    ("bias_heading_deg", -31.0), ("bias_hitch_deg", 31.0), ("bias_hitch_deg", True), ("hitch_resolution_deg", -0.1),
    ("hitch_resolution_deg", 10.5), ("seed", -1), ("seed", 2**31), ("seed", 1.5), ("seed", True), ("seed", "1"),
]


def assert_one_line(exc: BaseException, where: str) -> None:
    msg = str(exc)
    assert "\n" not in msg, msg
    assert msg.startswith(where), msg


@pytest.mark.parametrize("key, value", BAD_SENSING)
def test_bad_sensing_values_are_rejected(key, value):
    """Every [sensing] value outside its range (or of the wrong type) raises a one-line ConfigError naming the field."""
    with pytest.raises(ConfigError) as ei:
        load_config().with_overrides({"sensing": {key: value}})
    assert_one_line(ei.value, f"sensing.{key}")


@pytest.mark.parametrize("key, value", [("noise_hitch_deg", -1.0), ("seed", 2**31), ("hitch_resolution_deg", 11.0)])
def test_bad_sensing_in_a_toml_file(tmp_path, key, value):
    """The same bounds apply to a TOML file: load_config raises a one-line ConfigError naming the field."""
    p = tmp_path / "bad.toml"
    p.write_text(f"[sensing]\n{key} = {value!r}\n", encoding="utf-8")
    with pytest.raises(ConfigError) as ei:
        load_config(p)
    assert_one_line(ei.value, f"sensing.{key}")


def test_unknown_sensing_key_is_rejected():
    """An unknown key in [sensing] is rejected, naming it and the allowed keys."""
    with pytest.raises(ConfigError) as ei:
        load_config().with_overrides({"sensing": {"noise_speed": 0.1}})
    assert_one_line(ei.value, "sensing.noise_speed")
    assert "noise_hitch_deg" in str(ei.value)


_BOUNDS = dict(noise_pos_m=(0.0, 10.0), noise_heading_deg=(0.0, 30.0), noise_hitch_deg=(0.0, 30.0),
               bias_pos_m=(-10.0, 10.0), bias_heading_deg=(-30.0, 30.0), bias_hitch_deg=(-30.0, 30.0),
               hitch_resolution_deg=(0.0, 10.0))


@st.composite
def sensing_tables(draw):
    table = {k: draw(st.floats(lo, hi, allow_nan=False, allow_infinity=False)) for k, (lo, hi) in _BOUNDS.items()
             if draw(st.booleans())}
    if draw(st.booleans()):
        table["seed"] = draw(st.integers(0, 2**31 - 1))
    return table


@settings(max_examples=60, deadline=None)
@given(table=sensing_tables())
def test_property_sensing_round_trips_through_toml(table):
    """Any valid [sensing] table (within the bounds) is accepted, kept exactly, and round-trips through
    Config.to_toml() and load_config to an equal configuration."""
    cfg = load_config().with_overrides({"sensing": table})
    for k, v in table.items():
        assert getattr(cfg.sensing, k) == v
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "cfg.toml"
        p.write_text(cfg.to_toml(), encoding="utf-8")
        again = load_config(p)
    assert again == cfg
    assert again.sensing.active == any(v != 0 for k, v in table.items() if k != "seed")


# --- steering delay ------------------------------------------------------------------------------------------------


def test_steering_delay_changes_the_run(robust):
    """actuator.steering_delay_s = 0.1 s (5 steps of 0.02 s) delays the command line by exactly 5 steps: the applied
    steering is Eq. (28) of the command 5 samples earlier (zero before), and the run differs from the nominal one."""
    cfg = robust.with_overrides({"actuator": {"steering_delay_s": 0.1}})
    nominal, delayed = simulate(robust, "circular"), simulate(cfg, "circular")
    assert delayed.setup.command.active and delayed.setup.command.delay == 5
    assert not nominal.setup.command.active
    assert delayed.metrics.status == "completed"
    assert delayed.metrics.rmse_y_m != nominal.metrics.rmse_y_m
    assert not np.array_equal(delayed.delta[:1000], nominal.delta[:1000])
    m = delayed.setup.model
    d, c = delayed.delta, delayed.delta_cmd
    assert np.all(d[:5] == 0.0)
    prev = 0.0
    for k in range(min(len(d), 3000)):
        u = c[k - 5] if k >= 5 else 0.0
        assert d[k] == steer(u, prev, m.delta_max, m.rate_dt, m.alpha), k
        prev = d[k]
    # the nominal run applies its own command at once
    mn = nominal.setup.model
    prev = 0.0
    for k in range(200):
        assert nominal.delta[k] == steer(nominal.delta_cmd[k], prev, mn.delta_max, mn.rate_dt, mn.alpha)
        prev = nominal.delta[k]


@pytest.mark.parametrize("delay", [0.03, 0.01, 0.105, 10.02, -0.02])
def test_steering_delay_must_be_whole_steps_in_range(delay):
    """A delay that is not a whole number of run.dt_s steps, or outside [0, 10] s, raises a one-line ConfigError
    naming actuator.steering_delay_s."""
    with pytest.raises(ConfigError) as ei:
        load_config().with_overrides({"actuator": {"steering_delay_s": delay}})
    assert_one_line(ei.value, "actuator.steering_delay_s")


def test_steering_delay_whole_steps_accepted():
    """Whole multiples of dt are accepted, including ones not exact in binary (0.1 / 0.02 = 5.000000000000001)."""
    for delay in (0.0, 0.02, 0.1, 0.46, 10.0):
        assert load_config().with_overrides({"actuator": {"steering_delay_s": delay}}).actuator.steering_delay_s == delay


# --- the interleaved order of the batch (analysis.sim.batch.interleaved_order) -----------------------------------


def test_batch_does_not_depend_on_the_thread_count(robust):
    """The noisy batch on one thread (runs in index order) and on two (every other run per thread): bit-identical."""
    import numba

    cfg = sensed(robust, 3, noise_hitch_deg=0.2, noise_pos_m=0.005)
    two = batch(cfg)
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        one = batch(cfg)
    finally:
        numba.set_num_threads(before)
    assert same(one, two)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 500), st.integers(1, 8))
def test_interleaved_order_is_a_cyclic_permutation(B, T):
    """Every run once; each thread's contiguous block of prange holds runs t, t + T, t + 2T, ..."""
    from analysis.sim.batch import interleaved_order

    order = interleaved_order(B, T)
    assert sorted(order.tolist()) == list(range(B))
    assert all(np.all(np.diff(order[order % T == t]) == T) for t in range(T))
    assert np.all(np.diff(order % T) >= 0)  # thread by thread
