"""Gain tuner and Dask sweeps: reproducibility, TOML round trip, linear filter, cluster, bad input."""

from __future__ import annotations

import io
import json
from contextlib import redirect_stderr, redirect_stdout

import numpy as np
import pytest

from analysis.cli import main
from analysis.studies.paper import TABLE3
from analysis.config.params import load_config
from analysis.errors import ConfigError
from analysis.config.paths import BUILTIN_PATHS
from analysis.linear.margins import margins
from analysis.model.closed_loop import ClosedLoop
from analysis.studies.sweep import dask_client, evaluate_gains, gain_grid, sweep
from analysis.studies.tune import StraightPathFilter, tune

#: A small box around the feasible region found for N = 3 (docs/three_trailers.md), to keep tests short.
SMALL_BOX = {"K_ct": (0.1, 1.0), "K_soft": (0.05, 0.5), "K_head": (0.1, 0.4), "K_psi1": (1.0, 4.0),
             "K_psi2": (0.3, 1.0), "K_psi3": (0.15, 0.6)}


def _cli(*argv):
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(list(argv))
    return code, out.getvalue(), err.getvalue()


# --- linear filter ------------------------------------------------------------------------------


def _carried_over_n3():
    from importlib import resources

    return load_config(str(resources.files("analysis.config.data").joinpath("carried_over_n3.toml")))


def test_n2_paper_gains_eigenvalues_match_lead_measurement(cfg2):
    lam = np.sort_complex(StraightPathFilter(cfg2)(None))
    want = [-0.894 - 0.113j, -0.894 + 0.113j, -0.026 - 1.046j, -0.026 + 1.046j]
    assert np.allclose(lam, want, atol=2e-3)


@pytest.mark.parametrize("N", [2, 3])
def test_filter_is_the_models_linearization(N):
    """The parameter-vector shortcut gives the eigenvalues of ``with_gains(...).linearize()`` (one model per row)."""
    cfg = load_config(trailers=N)
    filt = StraightPathFilter(cfg)
    model = ClosedLoop(cfg)
    rng = np.random.default_rng(N)
    for row in np.exp(rng.uniform(np.log(0.1), np.log(3.0), (3, N + 3))):
        lin = model.with_gains(**dict(zip(model.gain_names, row))).linearize()
        assert np.array_equal(filt.jacobian(row), lin.A)
        assert np.allclose(np.sort_complex(filt(row)), lin.eigenvalues_ct, rtol=1e-12, atol=1e-12)
        assert np.array_equal(filt.linearization(row).A, lin.A)
    assert np.array_equal(filt.jacobian(None), model.linearize().A)  # None: the configuration's gains


def test_filter_rejects_carried_over_n3_gains():
    """K_psi = [2, 1, 1] at N = 3: an unstable pair on the straight path (and it jackknifes there)."""
    filt = StraightPathFilter(_carried_over_n3())
    lam = filt(None)
    assert lam.real.max() > 0.2
    m = margins(filt.linearization(None))
    assert not m.nominal_stable and all(np.isnan(k) for k in m.gain_interval)


def test_tune_rejects_when_nothing_passes_filter(cfg3):
    with pytest.raises(ConfigError, match="linear filter"):
        tune(cfg3, budget=2, seed=0, eigenvalues=lambda g: np.array([1.0 + 0j]), progress=False)


# --- search ---------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def tuned3(cfg3):
    return tune(cfg3, budget=6, seed=3, bounds=SMALL_BOX, progress=False)


def test_same_seed_same_gains_and_toml_round_trip(cfg3, tuned3, tmp_path):
    a = tuned3
    b = tune(cfg3, budget=6, seed=3, bounds=SMALL_BOX, progress=False)
    assert np.array_equal(a.gains, b.gains)
    assert a.metrics == b.metrics
    assert a.history.cparams.shape[0] >= 6 and a.filter_stats["passed"] >= 6
    f = tmp_path / "gains.toml"
    f.write_text(a.to_toml(), encoding="utf-8")
    cfg = load_config(f, 3)
    g = cfg.bsrvh
    assert np.allclose([g.K_ct, g.K_soft, g.K_head, *g.K_psi], a.gains, rtol=0, atol=0)
    assert cfg.vehicle == cfg3.vehicle and cfg.run == cfg3.run and cfg.limits == cfg3.limits
    d = json.loads(json.dumps(a.to_dict(), allow_nan=False))
    assert set(d["metrics"]) == set(BUILTIN_PATHS) and d["settings"]["seed"] == 3
    assert d["settings"]["linear_filter"] == "StraightPathFilter"
    assert max(np.array(d["linear"]["eigenvalues"])[:, 0]) <= -0.02  # the filter's margin
    assert d["linear"]["verdict"] == "stable" and d["margins"]["nominal_stable"]


def test_tuned_margins_are_those_of_the_model(cfg3, tuned3):
    """The reported linearisation and margins are the model's at the chosen gains (printed by the CLI)."""
    from analysis.cli.commands.tune import _text

    base = ClosedLoop(cfg3)
    lin = base.with_gains(**dict(zip(base.gain_names, tuned3.gains))).linearize()
    assert np.array_equal(tuned3.linearization.A, lin.A)
    assert tuned3.margins == margins(lin)
    assert tuned3.margins.gain_interval[0] < 1.0 and tuned3.margins.phase_margin_deg is not None
    text = _text(tuned3)
    assert text.count("steering loop-gain interval") == 2 and "phase margin" in text and "stable: decay rate" in text


def test_gain_grid_order(cfg3):
    g = gain_grid(cfg3, K_head=[0.2, 0.3], K_psi3=[0.3, 0.5, 0.7])
    assert g.shape == (6, 6)
    assert g[:3, 2].tolist() == [0.2] * 3 and g[:3, 5].tolist() == [0.3, 0.5, 0.7]
    with pytest.raises(ConfigError):
        gain_grid(cfg3, K_psi4=[1.0])


# --- Dask ------------------------------------------------------------------------------------------


#: Gains near those the tuner found for N = 3 (docs/three_trailers.md): they complete every path.
NEAR_TUNED = [0.182, 0.0847, 0.3, 2.16, 0.715, 0.275]


def test_sweep_on_local_dask_cluster_matches_in_process(cfg3):
    from analysis.studies.sweep import gains_to_overrides

    base = cfg3.with_overrides(gains_to_overrides(NEAR_TUNED))
    grid = gain_grid(base, K_head=[0.2, 0.3], K_psi3=[0.275, 1.0])
    paths = ("straight", "s-curve")
    ref = evaluate_gains(base, grid, paths)  # also starts numba's (thread-safe) layer: threads workers
    with dask_client(None, n_workers=2) as client:
        assert len(client.nthreads()) == 2
        ev = sweep(base, grid, paths, client=client, chunk_rows=1)
    assert np.array_equal(ev.cparams, grid)
    assert np.array_equal(ev.status, ref.status)
    assert np.array_equal(ev.rmse_y_m, ref.rmse_y_m)
    assert ev.status[:, 1].tolist() == [1, 2, 1, 2]  # K_psi3 = 1 (the carry-over) jackknifes on the S-curve


@pytest.mark.slow
def test_sweep_on_local_dask_process_cluster(cfg3):
    grid = gain_grid(cfg3, K_head=[0.2, 0.3])
    ref = evaluate_gains(cfg3, grid, ("s-curve",))
    with dask_client(None, n_workers=2, processes=True) as client:
        ev = sweep(cfg3, grid, ("s-curve",), client=client)
    assert np.array_equal(ev.status, ref.status) and np.array_equal(ev.rmse_y_m, ref.rmse_y_m)


# --- CLI ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("extra, needle", [
    (["--budget", "0"], "tune.budget = 0"),
    (["--budget", "-3"], "tune.budget = -3"),
    (["--out", "/nonexistent-dir/gains.toml"], "does not exist"),
    (["--out", "."], "--out ."),
    (["--out", "gains.txt"], ".toml"),
])
def test_tune_bad_input_exit_2(extra, needle):
    code, out, err = _cli("tune", "--trailers", "3", "--dask", "off", "--no-progress", *extra)
    assert code == 2 and out == ""
    assert needle in err and len(err.strip().splitlines()) == 1


def test_tune_unreachable_dask_exit_2(monkeypatch):
    import analysis.studies.sweep as sw

    monkeypatch.setattr(sw, "CONNECT_TIMEOUT_S", 1.0)
    code, out, err = _cli("tune", "--trailers", "3", "--budget", "1", "--dask", "tcp://127.0.0.1:9",
                          "--no-progress")
    assert code == 2 and "--dask tcp://127.0.0.1:9" in err and len(err.strip().splitlines()) == 1


def test_tune_cli_json_and_out(tmp_path):
    f = tmp_path / "g.toml"
    code, out, err = _cli("tune", "--trailers", "3", "--budget", "2", "--seed", "1", "--dask", "off",
                          "--no-progress", "--json", "--out", str(f))
    assert code == 0, err
    d = json.loads(out)
    assert d["trailers"] == 3 and d["out"] == str(f) and d["evaluated"] >= 2
    assert load_config(f).N == 3


# --- Table 3 in reproduce ------------------------------------------------------------------------


@pytest.mark.slow
def test_reproduce_has_table3_rows(tmp_path):
    code, out, err = _cli("reproduce", "--json", "--figures", str(tmp_path))
    assert code == 0, err
    rows = [r for r in json.loads(out) if r["trailers"] == 3]
    assert {r["path"] for r in rows} == set(BUILTIN_PATHS) and {r["controller"] for r in rows} == {"bsrvh"}
    for r in rows:
        assert r["paper"] == TABLE3[r["path"]] and len(r["psi_max_deg"]) == 3
    assert (tmp_path / "fig8_bsrvh_N3.png").stat().st_size > 10_000


def test_start_is_a_candidate_and_the_output_says_when_nothing_better_was_found(cfg3, capsys):
    """Before, a small budget could return gains worse than the start with no warning."""
    res = tune(cfg3, budget=2, seed=0, bounds=SMALL_BOX, progress=False)
    assert res.start_passed_filter
    # the chosen gains are never ranked below the start: no more failed paths, RMSE within the band
    rk = lambda m: [sum(v["status"] != "completed" for v in m.values()),  # noqa: E731
                    max(v["rmse_y_m"] for p, v in m.items() if p != "straight")]
    assert rk(res.metrics)[0] <= rk(res.baseline_metrics)[0]
    assert rk(res.metrics)[1] <= rk(res.baseline_metrics)[1] * (1 + res.settings["rmse_tol"]) + 1e-12
    d = res.to_dict()
    assert set(d["comparison"]) == set(res.metrics) and d["improved"] == res.improved


def test_out_never_overwrites_silently(tmp_path, capsys):
    existing = tmp_path / "gains.toml"
    existing.write_text("# mine\n")
    assert main(["tune", "--budget", "1", "--dask", "off", "--no-progress", "--out", str(existing)]) == 2
    assert "exists; choose another name or pass --force" in capsys.readouterr().err
    assert existing.read_text() == "# mine\n"
    cfg = tmp_path / "cfg.toml"
    cfg.write_text("[bsrvh]\nK_head = 1.0\n")
    assert main(["tune", "--budget", "1", "--dask", "off", "--no-progress", "--config", str(cfg), "--out", str(cfg),
                 "--force"]) == 2
    assert "is the --config file" in capsys.readouterr().err
