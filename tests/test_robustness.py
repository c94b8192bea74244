"""Robustness study: Pade delay loop, linear envelopes against simulated limits, Monte Carlo JSON and the CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from analysis.config.methods import RobustnessSettings
from analysis.config.params import load_config
from analysis.errors import ConfigError
from analysis.model.closed_loop import ClosedLoop
from analysis.studies.robustness import FACTORS, factor_config, linear_envelope, pade_closed_loop, simulated_limit
from analysis.studies.robustness_study import robustness_study

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
#: Small settings for the limit comparisons (the default bisects 24 / 10 times on a 24-point scan).
SMALL = RobustnessSettings(scan_points=8, bisect=16, sim_bisect=8)


@pytest.fixture(scope="module")
def cfg():
    return load_config()


# --- (a) Pade delay loop --------------------------------------------------------------------------------------------


def test_pade_at_zero_delay_is_the_loop(cfg):
    """pade_closed_loop(lin, 0, order) is the undelayed closed loop lin.A, for every order."""
    lin = ClosedLoop(cfg).linearize(0.0)
    for order in (1, 3, 6):
        assert np.array_equal(pade_closed_loop(lin, 0.0, order), lin.A)


def test_pade_loop_is_the_closed_loop_for_tiny_delays(cfg):
    """For a delay of 1e-6 s the Pade(6) loop's slowest eigenvalues are those of lin.A (within 1e-4): the
    construction closes x' = A_ol x + B y, y = pade [K x] around the same loop."""
    lin = ClosedLoop(cfg).linearize(0.0)
    A = pade_closed_loop(lin, 1e-6, 6)
    n = lin.A.shape[0]
    assert A.shape == (n + 6, n + 6)
    eig = np.linalg.eigvals(A)
    slow = sorted(eig[np.abs(eig) < 100.0], key=lambda z: (z.real, z.imag))
    ref = sorted(np.linalg.eigvals(lin.A), key=lambda z: (z.real, z.imag))
    assert len(slow) == n
    assert np.max(np.abs(np.array(slow) - np.array(ref))) < 1e-4


def test_pade_limit_matches_the_exact_delay_margin(cfg):
    """The Pade(6) loop's Hurwitz limit of the paper loop on the straight line is within 1 % of the exact e^{-sT}
    delay margin; the headline limit is the exact margin, and the Euler map's (whole steps) is within one step."""
    env = linear_envelope(cfg, "delay", 0.0)
    exact = env.exact_delay_margin_s
    pade = env.limits["upper"]
    assert exact is not None and pade is not None
    assert abs(pade - exact) <= 0.01 * exact, (pade, exact)
    assert env.limit == dict(lower=None, upper=exact)
    assert env.pade_order == 6
    assert abs(env.euler_limits["upper"] - exact) <= cfg.run.dt_s + 1e-12
    # the scan's points: stable (Pade loop Hurwitz) below the limit, unstable above
    for p in env.points:
        if p["value"] < pade * 0.999:
            assert p["hurwitz"], p
        elif p["value"] > pade * 1.001:
            assert not p["hurwitz"], p


# --- (b) linear (Euler map) limit against the simulated limit -------------------------------------------------------


@pytest.fixture(scope="module")
def limits(cfg):
    """Linear envelope (straight) and simulated limit of the four factors with an envelope, small settings."""
    out = {}
    for name in ("lag", "delay", "offset", "speed"):
        env = linear_envelope(cfg, name, 0.0, SMALL)
        out[name] = (env, simulated_limit(cfg, name, env, SMALL))
    return out


@pytest.mark.parametrize("name", ["lag", "delay", "offset", "speed"])
def test_simulated_limit_agrees_with_euler_map(limits, name):
    """On every side where both exist, the simulated limit is within 10 % of the Euler-map limit's distance from the
    nominal value; and at least one side of each factor is compared."""
    env, sim = limits[name]
    compared = 0
    for side in ("lower", "upper"):
        lin, s = env.euler_limits.get(side), sim.limits.get(side)
        if lin is None or s is None:
            continue
        compared += 1
        assert abs(s - lin) <= 0.1 * abs(lin - env.nominal), (name, side, lin, s, env.nominal)
    assert compared >= 1, (name, env.euler_limits, sim.limits, env.notes, sim.notes)


@pytest.mark.parametrize("name", ["lag", "delay", "offset", "speed"])
def test_envelope_limits_are_consistent(limits, name):
    """The bisected limits lie on the right side of the nominal, inside the factor's range, and one-sided factors have
    no lower limit; a missing continuous-time limit comes with a note."""
    env, sim = limits[name]
    assert env.factor == name and env.unit == FACTORS[name].unit
    for lim in (env.limits, env.euler_limits, sim.limits):
        if lim.get("upper") is not None:
            assert lim["upper"] > env.nominal
        if lim.get("lower") is not None:
            assert lim["lower"] < env.nominal
    if not FACTORS[name].two_sided:
        assert env.limits["lower"] is None and sim.limits["lower"] is None
    for side in ("lower", "upper") if FACTORS[name].two_sided else ("upper",):
        if env.limits[side] is None:
            assert env.notes[side], (name, side)


def test_delay_limits_in_whole_steps(limits, cfg):
    """The Euler map's and the simulator's delay limits are whole numbers of dt, and equal here."""
    env, sim = limits["delay"]
    for v in (env.euler_limits["upper"], sim.limits["upper"]):
        steps = v / cfg.run.dt_s
        assert abs(steps - round(steps)) < 1e-9
    assert sim.limits["upper"] == pytest.approx(env.euler_limits["upper"], abs=1e-12)


def test_factor_config_applies_the_factor(cfg):
    """factor_config sets the one configuration field of each factor (delay rounded to whole steps)."""
    assert factor_config(cfg, "offset", -0.2).vehicle.hitch_offsets_m == (-0.2, -0.2)
    assert factor_config(cfg, "lag", 0.1).actuator.steering_lag_s == 0.1
    assert factor_config(cfg, "lag", 0.005).actuator.steering_lag_s == cfg.run.dt_s  # at least dt
    assert factor_config(cfg, "delay", 0.135).actuator.steering_delay_s == pytest.approx(0.14)  # 6.75 steps -> 7
    assert factor_config(cfg, "speed", 0.8).run.v0_m_s == -0.8
    with pytest.raises(ConfigError):
        factor_config(cfg, "bogus", 1.0)
    with pytest.raises(ConfigError):
        linear_envelope(cfg, "noise", 0.0)


# --- (c) Monte Carlo study JSON -------------------------------------------------------------------------------------


@pytest.mark.slow
def test_noise_study_to_dict_is_strict_json(cfg):
    """robustness_study for "noise" with 20 Monte Carlo runs: to_dict() passes json.dumps(allow_nan=False), and
    every monte_carlo row holds per-path completion rates in [0, 1], 20 runs and ordered percentiles."""
    res = robustness_study({"bsrvh": cfg}, "noise", monte_carlo_runs=20)
    d = res.to_dict()
    json.loads(json.dumps(d, allow_nan=False))
    assert d["factor"] == "noise" and d["trailers"] == 2 and set(d["controllers"]) == {"bsrvh"}
    rows = d["controllers"]["bsrvh"]["monte_carlo"]
    assert len(rows) >= 2
    for row in rows:
        assert "error" not in row
        assert {"sigma_psi_deg", "sigma_pos_m"} <= set(row)
        assert set(row["paths"]) == {"s-curve", "circular", "figure-eight"}
        for p in row["paths"].values():
            assert 0.0 <= p["completion_rate"] <= 1.0
            assert p["runs"] == 20 and sum(p["statuses"].values()) == 20
            assert p["completion_rate"] == pytest.approx(p["statuses"].get("completed", 0) / 20)
            assert 0.0 <= p["rmse_median_m"] <= p["rmse_p95_m"]
            assert p["psi_max_median_deg"] <= p["psi_max_p95_deg"] <= 90.0 + 1e-9
    # without noise the paper's gains complete most runs (the start offsets are 1 mm)
    clean = rows[0]
    assert clean["sigma_psi_deg"] == 0.0 and clean["sigma_pos_m"] == 0.0
    assert min(p["completion_rate"] for p in clean["paths"].values()) >= 0.8
    assert res.to_text()[0].startswith("factor noise")


# --- (d) CLI ----------------------------------------------------------------------------------------------------------


from test_cli import assert_bad_input, run  # noqa: E402 - the CLI helpers of tests/test_cli.py


@pytest.mark.slow
def test_cli_robustness_json_and_figures(capsys, tmp_path):
    """`bsrvh robustness --factor delay --runs 5 --no-curves --dask off --json --no-progress --figures DIR` exits 0,
    prints a JSON list with one entry (factor, unit, controllers bsrvh and bsrvh-ff-robust) and writes
    envelope_delay.png, montecarlo_delay.png and robustness.json (the same list)."""
    figs = tmp_path / "figs"
    code, out, err = run(capsys, "robustness", "--factor", "delay", "--runs", "5", "--no-curves", "--dask", "off",
                         "--json", "--no-progress", "--figures", str(figs))
    assert code == 0, err
    assert err == ""
    d = json.loads(out)
    assert isinstance(d, list) and len(d) == 1
    e = d[0]
    assert {"factor", "unit", "controllers"} <= set(e)
    assert e["factor"] == "delay" and e["unit"] == "s"
    assert set(e["controllers"]) == {"bsrvh", "bsrvh-ff-robust"}
    for c in e["controllers"].values():
        assert c["linear_limit"]["upper"] > 0 and "curves" not in c
        assert all(len(row["paths"]) == 3 for row in c["monte_carlo"])
        assert all(p["runs"] == 5 for row in c["monte_carlo"] for p in row["paths"].values())
    assert e["controllers"]["bsrvh"]["linear_limit"]["upper"] == pytest.approx(0.469, abs=2e-3)
    for name in ("envelope_delay.png", "montecarlo_delay.png"):
        assert (figs / name).read_bytes()[:8] == PNG_MAGIC, name
    saved = json.loads((figs / "robustness.json").read_text(encoding="utf-8"))
    assert saved == d


def test_cli_robustness_bad_factor(capsys):
    """An unknown factor exits 2 with one stderr line naming the argument."""
    assert_bad_input(capsys, "robustness", "--factor", "bogus", needles=("--factor", "bogus"))


def test_cli_robustness_negative_runs(capsys):
    """--runs -1 exits 2 with one stderr line naming --runs."""
    assert_bad_input(capsys, "robustness", "--runs", "-1", needles=("--runs",))


def test_cli_robustness_bad_runs_type(capsys):
    """--runs 1.5 (not an integer) exits 2 with one stderr line."""
    assert_bad_input(capsys, "robustness", "--runs", "1.5", needles=("--runs",))


def test_robustness_settings_bounds():
    """RobustnessSettings rejects values outside its ranges with a ConfigError naming the field."""
    with pytest.raises(ConfigError, match="scan_points"):
        RobustnessSettings(scan_points=1)
    with pytest.raises(ConfigError, match="runs"):
        RobustnessSettings(runs=-1)
    assert math.isfinite(RobustnessSettings().horizon_s)
