"""The Pareto search (analysis.studies.pareto) and the stress cases (analysis.studies.stress)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from analysis.config.feasibility import check_path
from analysis.config.methods import ParetoSettings
from analysis.config.params import load_config
from analysis.config.paths import DEFAULT_DIMENSIONS
from analysis.model.gains import gain_vector
from analysis.studies.pareto import ParetoPoint, _front, evaluate_point, pareto_front, simulated_basin
from analysis.studies.stress import circle_with_curvature_step, stress_cases

INTERP = {"run": {"interpolate_reference": True}}


def test_simulated_basin_of_the_paper_gains_is_millimetres():
    """Regression: the shifted-chain basin of the paper's gains, 2.35 mm in `bsrvh roa` (docs/roa.md); 5 %."""
    cfg = load_config()
    b = simulated_basin(cfg, gain_vector(cfg)[None, :])[0]
    assert b == pytest.approx(2.35e-3, rel=0.05)


def test_basin_is_per_row_and_wider_for_softer_gains():
    cfg = load_config().with_overrides({"bsrvh": {"feedforward": True}})
    rows = np.array([gain_vector(cfg), [0.2, 0.5, 0.2, 1.0, 1.0]])
    b = simulated_basin(cfg, rows, ParetoSettings(scan=8, bisect=4))
    assert b[1] > 20 * b[0]  # 0.19 m against 2.3 mm
    assert b[0] == pytest.approx(simulated_basin(cfg, rows[:1], ParetoSettings(scan=8, bisect=4))[0])


def test_paper_gains_violate_the_damping_constraint():
    """The published loop's slow pair has zeta = 0.021-0.025 < 0.1: the start is infeasible, with evidence."""
    cfg = load_config().with_overrides(INTERP)
    p = evaluate_point(cfg, gain_vector(cfg), force=True)
    assert not p.feasible
    assert p.violations["zeta"] > 0.07 and p.zeta_min < 0.03
    assert p.violations["stress"] == 2.0  # both the curvature step and the 0.25 m start jackknife
    assert p.delay_margin_s == pytest.approx(0.469, abs=0.01)
    assert p.accuracy == pytest.approx(0.0209 / 0.021, rel=0.02)  # the circle binds: 20.9 mm of 21 mm


def test_nearest_sample_rule_rate_limits_stiff_gains_only():
    """With the paper's reference rule Eq. (28) binds on 11-19 % of the steps at K_ct = K_head = 0.3 (the
    reference heading steps by kappa ds), on none at 0.1; the interpolated rule removes it at 0.3 too."""
    cfg = load_config().with_overrides({"bsrvh": {"feedforward": True}})
    s = ParetoSettings(stress=False)
    p = evaluate_point(cfg, np.array([0.3, 0.5, 0.3, 2.0, 1.0]), s, basin=0.0)
    assert not p.feasible and min(p.rate_limited_pct.values()) > 5.0
    assert evaluate_point(cfg, np.array([0.1, 0.5, 0.1, 1.0, 1.0]), s, basin=0.0).feasible
    q = evaluate_point(cfg.with_overrides(INTERP), np.array([0.3, 0.5, 0.3, 2.0, 1.0]), s, basin=0.0)
    assert q.feasible and q.accuracy < 1.0
    assert "stress" not in q.violations


def _pt(acc, basin, feasible=True):
    return ParetoPoint(gains={}, feasible=feasible, violations={}, accuracy=acc, rmse_y_m={}, basin_m=basin,
                       zeta_min=0.2, delay_margin_s=1.0)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(0.01, 10), st.floats(1e-3, 1.0), st.booleans()), min_size=1, max_size=30))
def test_front_is_exactly_the_non_dominated_feasible_set(raw):
    pts = [_pt(a, b, f) for a, b, f in raw]
    front = _front(pts)
    dominates = lambda q, p: (q.accuracy <= p.accuracy and q.basin_m >= p.basin_m  # noqa: E731
                              and (q.accuracy < p.accuracy or q.basin_m > p.basin_m))
    for p in front:
        assert p.feasible and not any(dominates(q, p) for q in pts if q.feasible)
    for p in pts:
        if p.feasible and not any(p is q for q in front):
            assert any(dominates(q, p) for q in front)


def test_small_search_has_the_start_and_writes_a_loadable_toml(tmp_path):
    cfg = load_config().with_overrides({**INTERP, "bsrvh": {"feedforward": True}})
    res = pareto_front(cfg, ParetoSettings(population=6, generations=2, prove=0, seed=1))
    assert len(res.points) == 12
    assert res.start.gains["K_head"] == 1.0 and res.start.basin_m > 0
    d = json.loads(json.dumps(res.to_dict(), allow_nan=False))
    assert d["law"] == "bsrvh-ff" and d["evaluated"] == 12
    for name in res.chosen:
        f = tmp_path / f"{name}.toml"
        f.write_text(res.to_toml(name))
        back = load_config(str(f))
        assert back.bsrvh.feedforward and back.run.interpolate_reference
        assert math.isclose(back.bsrvh.K_ct, res.chosen[name].gains["K_ct"], rel_tol=1e-12)
    assert res.plot().axes[0].get_xscale() == "log"


def test_curvature_step_path_fails_the_checker_at_the_step():
    cfg = load_config()
    p = circle_with_curvature_step(cfg.run.path_ds_m)
    res = check_path(cfg, p)
    assert not res.feasible
    first = res.first_violation
    assert first.quantity.startswith("delta_dot")
    assert abs(first.s_m - DEFAULT_DIMENSIONS.c_lead_m) < 2 * cfg.run.path_ds_m  # the end of the circle's lead-in


def test_stress_cases_of_the_paper_gains_jackknife():
    """Finding: with the paper's gains a 0.1 m sideways start and the curvature step both jackknife."""
    r = stress_cases(load_config(), cases=("curvature step", "offset 0.1 m"))
    assert [row["status"] for row in r.rows] == ["jackknife", "jackknife"]
    assert json.dumps(r.to_dict())


def _cli(capsys, *argv):
    from analysis.cli import main

    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("argv,needle", [
    (["--population", "2"], "pareto.population"),
    (["--generations", "0"], "pareto.generations"),
    (["--prove", "-1"], "pareto.prove"),
    (["--controller", "dse"], "--controller"),
])
def test_pareto_cli_rejects_bad_options_in_one_line(capsys, argv, needle):
    code, out, err = _cli(capsys, "tune", "--objective", "pareto", "--no-progress", *argv)
    assert code == 2 and out == "" and len(err.splitlines()) == 1 and needle in err, err


def test_pareto_cli_writes_front_and_tomls(capsys, tmp_path):
    d = tmp_path / "front"
    code, out, err = _cli(capsys, "tune", "--objective", "pareto", "--controller", "bsrvh-ff", "--population", "4",
                          "--generations", "1", "--prove", "0", "--no-stress", "--no-progress", "--dask", "off",
                          "--out-dir", str(d))
    assert code == 0, err
    assert "bsrvh-ff Pareto search, N = 2: 4 sets evaluated" in out
    front = json.loads((d / "front.json").read_text())
    assert front["law"] == "bsrvh-ff" and front["start"]["violations"]["zeta"] > 0
    assert (d / "front.png").read_bytes()[:4] == b"\x89PNG"
    for name in front["chosen"]:
        assert load_config(str(d / f"{name}.toml")).bsrvh.feedforward


def test_controller_flag_selects_the_law_everywhere(capsys):
    code, out, _ = _cli(capsys, "linearize", "--controller", "bsrvh-ff", "--equilibrium", "curvature", "--json")
    d = json.loads(out)
    assert code == 0 and d["law"] == "bsrvh-ff" and abs(d["equilibrium"]["e_y_m"]) < 1e-12
    code, out, _ = _cli(capsys, "linearize", "--equilibrium", "curvature", "--json")
    d = json.loads(out)
    assert d["law"] == "bsrvh" and d["equilibrium"]["e_y_m"] < -0.02
    code, out, _ = _cli(capsys, "config", "--dump", "--controller", "bsrvh-ff")
    assert "feedforward = true" in out


def test_front_does_not_depend_on_the_cluster():
    """The candidates evaluated on a Dask worker give the same points as in-process (placed by candidate)."""
    from distributed import Client, LocalCluster

    cfg = load_config().with_overrides({"bsrvh": {"feedforward": True}})
    s = ParetoSettings(population=4, generations=1, prove=0, stress=False, seed=3)
    local = pareto_front(cfg, s)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        remote = pareto_front(cfg, s, client=client)
    key = lambda r: [(p.gains, p.feasible, p.accuracy, p.basin_m) for p in r.points]  # noqa: E731
    assert key(local) == key(remote)
