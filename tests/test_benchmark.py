"""#19: the path suite regenerates bit for bit and is feasible; the benchmark's leaderboard aggregates its rows."""

from __future__ import annotations

import json

import numpy as np
import pytest

from analysis.cli import main
from analysis.config.feasibility import check_path
from analysis.config.params import load_config
from analysis.config.path_suite import GENERATOR_VERSION, random_path, random_suite
from analysis.studies.benchmark import _aggregate, benchmark


def test_suite_regenerates_bit_for_bit_and_is_feasible():
    a = random_suite(4, seed=3)
    b = random_suite(4, seed=3)
    assert [p.name for p in a.paths] == [p.name for p in b.paths]
    assert all(np.array_equal(p.x, q.x) and np.array_equal(p.y, q.y) for p, q in zip(a.paths, b.paths))
    assert a.manifest["generator_version"] == GENERATOR_VERSION and a.manifest["seed"] == 3
    for n in (2, 3):
        cfg = load_config(trailers=n)
        assert all(not check_path(cfg, p).violations for p in a.paths)
    # from the manifest alone: index, seed and attempt give the same path
    e = a.manifest["paths"][2]
    p, e2 = random_path(e["index"], e["seed"], a.manifest["ds_m"])
    assert e2 == e and np.array_equal(p.x, a.paths[2].x)
    # the check can fail: another seed draws other paths
    assert not np.array_equal(random_suite(1, seed=4).paths[0].x[:100], a.paths[0].x[:100])


def test_paths_are_curvature_continuous():
    for p in random_suite(3, seed=0).paths:
        assert np.max(np.abs(np.diff(p.kappa))) < 0.01 * 0.2  # a clothoid step of ds over >= 3 m per 1/14 m


def test_aggregate():
    rows = [dict(status="completed", rmse_y_m=0.01, psi_max_deg=5.0, effort_rad=1.0, rate_limited_share=0.0,
                 us_per_step=1.0),
            dict(status="jackknife", rmse_y_m=0.5, psi_max_deg=89.0, effort_rad=3.0, rate_limited_share=0.5,
                 us_per_step=3.0)]
    a = _aggregate(rows)
    assert a["success_rate"] == 0.5 and a["rmse_median_m"] == 0.01 and a["effort"] == 2.0


def test_benchmark_builtin_circle():
    res = benchmark(load_config(), ["bsrvh", "lqr", "dse"], suite="builtin", paths=["circular"])
    b = res.leaderboard
    assert b["lqr"]["success_rate"] == 1.0 and b["bsrvh"]["success_rate"] == 1.0 and b["dse"]["success_rate"] == 0.0
    assert b["lqr"]["rmse_median_m"] < b["bsrvh"]["rmse_median_m"]
    d = res.to_dict()
    assert {"success_rate", "rmse_median_m", "rmse_p95_m", "psi_max_p95_deg", "effort", "rate_limited_share",
            "us_per_step"} <= set(d["controllers"]["lqr"])
    assert d["paths"][0]["name"] == "circular" and {"status", "rmse_y_m", "psi_max_deg"} <= set(
        d["paths"][0]["results"]["lqr"])


def test_cli_bad_inputs(capsys, tmp_path):
    for argv, needle in ((["benchmark", "--suite", "random0"], "--suite"),
                         (["benchmark", "--controllers", "bsrvh,mpc"], "mpc"),
                         (["benchmark", "--controllers", ","], "--controllers"),
                         (["benchmark", "--seed", "-1"], "--seed"),
                         (["benchmark", "--workers", "0"], "--workers")):
        assert main([*argv, "--no-progress", "--dask", "off"]) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and needle in err[0], (argv, err)


def test_cli_export_writes_the_paths_and_manifest(tmp_path, capsys):
    out = tmp_path / "suite"
    assert main(["benchmark", "--suite", "random2", "--controllers", "lqr", "--export", str(out), "--json",
                 "--no-progress", "--dask", "off"]) == 0
    data = json.loads(capsys.readouterr().out)
    man = json.loads((out / "manifest.json").read_text())
    assert len(man["paths"]) == 2 and sorted(p.name for p in out.glob("*.csv")) == [
        "random-000-000.csv", "random-000-001.csv"]
    assert data["controllers"]["lqr"]["success_rate"] == 1.0
    # the exported CSV reads back as the same path (the CLI's own reader)
    from analysis.config.paths import load_csv_path

    p = load_csv_path(out / "random-000-000.csv", 0.01)
    assert abs(p.s[-1] - man["paths"][0]["length_m"]) < 0.02


@pytest.mark.slow
def test_dask_cluster_gives_the_rows_of_the_serial_run():
    """Two worker processes give the same rows, in the same order, as the run in this process (every run is
    deterministic; the noise is seeded per run). us_per_step is a timing and is left out."""
    from analysis.studies.sweep import dask_client

    cfg = load_config()
    kw = dict(suite="random3", factor="noise", controllers=["bsrvh", "lqr", "curv"])
    serial = benchmark(cfg, **kw)
    with dask_client(None, n_workers=2, processes=True) as client:
        par = benchmark(cfg, client=client, **kw)

    def rows(res):
        return [(p["name"], {c: {k: v for k, v in r.items() if k != "us_per_step"} for c, r in p["results"].items()})
                for p in res.paths]

    assert rows(par) == rows(serial)
    assert [p["name"] for p in par.paths] == [p.name for p in random_suite(3, seed=0).paths]


@pytest.mark.slow
def test_nmpc_tracks_the_circle_within_its_constraints():
    """20 s of the circular path: every solve succeeds, the tracking error stays at millimetres, the hitch angles
    stay inside the hard bounds (psi_cmd_max), and the NMPC is solved every SOLVE_EVERY steps."""
    from analysis.studies.nmpc import SOLVE_EVERY, run_nmpc

    cfg = load_config().with_overrides({"run": {"t_max_s": 20.0}})
    r = run_nmpc(cfg, "circular")
    assert r["status"] == "timeout"  # the horizon of this test, not a failure
    kmax = int(20.0 / cfg.run.dt_s) + 2  # the simulator's step budget for t_max
    assert r["failures"] == 0 and r["solves"] == len(range(0, kmax, SOLVE_EVERY))
    assert r["rmse_y_m"] < 0.02 and r["psi_max_deg"] < min(cfg.limits.psi_cmd_max_deg)
    assert r["rate_limited_share"] < 0.05
