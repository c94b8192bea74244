"""DSE and CURV baselines (issue #3): registry, dispatch, look-ahead helpers, behaviour, CLI contract."""

from __future__ import annotations

import io
import json
from contextlib import redirect_stdout

import numpy as np
import pytest

from analysis.cli import main
from analysis.model.controllers import CONTROLLERS, controller_spec
from analysis.model.controllers.curv import articulation_gains
from analysis.model.controllers.lookahead import lookahead_length, path_point_ahead, schedule_lambda
from analysis.config.params import load_config
from analysis.errors import ConfigError
from analysis.config.paths import builtin_path
from analysis.studies.reproduce import fig7_numbers, reproduce_table2
from analysis.sim.simulate import simulate

CURVED = ("s-curve", "circular", "figure-eight")
JSON_KEYS = {"controller", "path", "trailers", "status", "rmse_y_m", "psi_max_deg", "completion_pct", "jackknife",
             "paper"}


@pytest.fixture(scope="module")
def cfg():
    return load_config()


def test_registry_codes_and_lookup():
    assert {n: s.code for n, s in CONTROLLERS.items()} == {"bsrvh": 0, "bsrvh-ff": 0, "dse": 1, "curv": 2, "lqr": 3}
    assert controller_spec("CURV").name == "curv"
    assert controller_spec("DSE").code == 1
    with pytest.raises(ConfigError):
        controller_spec("mpc")


@pytest.mark.parametrize("name", ["dse", "curv"])
def test_pack_is_finite_for_n2_and_n3(name):
    for n in (2, 3):
        cp = CONTROLLERS[name].pack(load_config(trailers=n))
        assert cp.ndim == 1 and np.all(np.isfinite(cp))


@pytest.mark.parametrize("L", [(2.5, 2.5), (2.5, 2.5, 2.5), (1.0, 3.0)])
def test_articulation_gains_place_every_pole(L):
    p = 0.8
    K = articulation_gains(2.65, L, p, reverse=True)
    n = len(L)
    A = np.zeros((n, n))
    B = np.zeros(n)
    A[0, 0], B[0] = 1.0 / L[0], -1.0 / 2.65
    for i in range(1, n):
        A[i, i - 1], A[i, i] = -1.0 / L[i - 1], 1.0 / L[i]
    eig = np.linalg.eigvals(A - np.outer(B, K))
    np.testing.assert_allclose(np.sort(eig.real), -p, atol=2e-3 * n)  # repeated poles: loose by nature
    np.testing.assert_allclose(np.poly(A - np.outer(B, K)), np.poly([-p] * n), atol=1e-9)


def test_lookahead_helpers(cfg):
    p = builtin_path("straight", 0.01)
    x, y, th, k = path_point_ahead(p.x, p.y, p.theta, p.s, p.n_points - 10, 2.0)
    assert k == p.n_points - 1 and x == pytest.approx(p.x[-1] + 1.91, abs=1e-6) and y == pytest.approx(0.0)
    sched = np.array([0.55, 1.35, 1.2, 0.573])
    straight = np.zeros(5)
    assert schedule_lambda(sched, 0.0, straight) == pytest.approx(1.0)
    assert schedule_lambda(sched, 10.0, straight) == pytest.approx(0.55)
    assert schedule_lambda(sched, 0.0, np.array([0, 0, 1.2, 0.0, 0.0])) == pytest.approx(1.35)
    assert lookahead_length(2.8, 1.82, 0.55) == pytest.approx(2.8 * 1.001)
    assert lookahead_length(2.8, 1.0, 0.55) == 2.8


def test_config_rejects_bad_baseline_sections(cfg):
    with pytest.raises(ConfigError, match="lookahead.L_min_m"):
        cfg.with_overrides({"lookahead": {"L_min_m": [2.0, 2.8]}})
    with pytest.raises(ConfigError, match="lambda_min"):
        cfg.with_overrides({"lookahead": {"lambda_min": 2.0}})
    with pytest.raises(ConfigError, match="curv.error_preview"):
        cfg.with_overrides({"curv": {"error_preview": 1.5}})
    with pytest.raises(ConfigError, match="dse.nope"):
        cfg.with_overrides({"dse": {"nope": 1.0}})


@pytest.mark.parametrize("name", ["dse", "curv"])
def test_straight_path_completes_without_error(cfg, name):
    m = simulate(cfg, builtin_path("straight", cfg.run.path_ds_m), name).metrics
    assert m.status == "completed" and m.rmse_y_m < 1e-9 and max(m.psi_max_deg) < 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("path", CURVED)
def test_dse_jackknifes_through_psi2_on_curved_paths(cfg, path):
    res = simulate(cfg, builtin_path(path, cfg.run.path_ds_m), "dse")
    m = res.metrics
    assert m.status == "jackknife"
    assert m.psi_max_deg[1] > 85.0  # psi_2 is the joint that diverges (sum-only feedback)
    assert m.completion_pct < 30.0  # ours fails at the first curvature onset (paper: 85 / 99 / 10 %)


@pytest.mark.slow
@pytest.mark.parametrize("path", CURVED)
def test_curv_completes_curved_paths(cfg, path):
    m = simulate(cfg, builtin_path(path, cfg.run.path_ds_m), "curv").metrics
    assert m.status == "completed" and not m.jackknife
    assert m.completion_pct >= 99.5
    assert max(m.psi_max_deg) < 20.0
    assert 0.02 < m.rmse_y_m < 0.5


@pytest.mark.slow
def test_reproduce_json_contract_and_reduction():
    buf = io.StringIO()
    with redirect_stdout(buf):
        assert main(["reproduce", "--json"]) == 0
    rows = [r for r in json.loads(buf.getvalue()) if r["trailers"] == 2]  # Table 2 (Table 3 rows follow)
    assert isinstance(rows, list) and len(rows) == 12
    assert {(r["controller"], r["path"]) for r in rows} == {(c, p) for c in ("dse", "curv", "bsrvh")
                                                            for p in ("straight", *CURVED)}
    for r in rows:
        assert JSON_KEYS <= set(r)
        assert (r["paper"] is None) == (r["path"] == "straight")
    by = {(r["controller"], r["path"]): r for r in rows}
    for p in CURVED:
        red = by[("bsrvh", p)]["rmse_reduction_vs_curv_pct"]
        want = 100.0 * (1.0 - by[("bsrvh", p)]["rmse_y_m"] / by[("curv", p)]["rmse_y_m"])
        assert red == pytest.approx(want, rel=1e-12)
        assert by[("bsrvh", p)]["paper_rmse_reduction_vs_curv_pct"] in (93.4, 93.0, 93.2)
    assert "rmse_reduction_vs_curv_pct" not in by[("curv", "s-curve")]


@pytest.mark.slow
def test_fig7_numbers_and_figures(cfg, tmp_path):
    rep = reproduce_table2(cfg, controllers=("bsrvh",), paths=("figure-eight",))
    f7 = fig7_numbers(rep.runs[("bsrvh", "figure-eight", 2)])
    assert f7["v_range_m_s"][0] == [pytest.approx(-0.4), pytest.approx(-0.4)]
    assert f7["accel_peak_m_s2"][0] == 0.0
    for i in (1, 2):
        lo, hi = f7["v_range_m_s"][i]
        assert lo == pytest.approx(-0.4, abs=1e-9) and -0.400 < hi < -0.39
        assert 0.0 < f7["accel_peak_m_s2"][i] < 5e-3
    from analysis.studies.figures import write_reproduction_figures

    names = write_reproduction_figures(rep, str(tmp_path))
    assert [n.rsplit("/", 1)[-1] for n in names] == ["fig6_trajectories_figure-eight_N2.png",
                                                     "fig7_bsrvh_figure-eight_N2.png"]
    assert all((tmp_path / n.rsplit("/", 1)[-1]).stat().st_size > 10_000 for n in names)
