"""Path feasibility check (analysis/config/feasibility.py, ``bsrvh path --check``): built-in paths, a curvature
step, a too-tight arc, the steady-turn closed form, JSON, figures, the CLI exit codes and the simulate() warning."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from analysis.cli import main
from analysis.config.feasibility import InfeasiblePathWarning, check_path, infeasibility_warning
from analysis.config.params import load_config
from analysis.config.paths import BUILTIN_PATHS, ReferencePath, Segment, builtin_path, from_profile
from analysis.sim.simulate import simulate

CFG = {2: load_config(None, 2), 3: load_config(None, 3)}
DS = CFG[2].run.path_ds_m  # 0.01 m
L0 = CFG[2].vehicle.L0_m  # 2.65 m
LI = CFG[2].vehicle.L_m[0]  # 2.5 m, every trailer
DELTA_MAX = math.radians(CFG[2].limits.delta_max_deg)  # 35 deg
PSI_MAX = math.radians(CFG[2].limits.psi_cmd_max_deg[0])  # 70 deg (< psi_jk = 90 deg)


def step_path() -> ReferencePath:
    """A 20 m line, then an arc of R = 15.5 m with no clothoid: a curvature step at s = 20 m."""
    return from_profile("step", [Segment(20.0, 0.0, 0.0), Segment(30.0, 1 / 15.5, 1 / 15.5)], DS)


def tight_path(radius: float, lead: float = 10.0, clothoid: float = 12.0) -> ReferencePath:
    """Line, clothoid 0 -> 1/radius, then 5 m of arc."""
    k = 1.0 / radius
    return from_profile("tight", [Segment(lead, 0.0, 0.0), Segment(clothoid, 0.0, k), Segment(5.0, k, k)], DS)


def closed_form(R_N: float, L0: float, L: tuple, s_v: float, sigma: float) -> tuple[float, list[float]]:
    """delta and psi_1..psi_N of the steady turn, from R_{i-1}^2 = R_i^2 + L_i^2 (independent of the module)."""
    R = [0.0] * (len(L) + 1)
    R[-1] = R_N
    for i in range(len(L), 0, -1):
        R[i - 1] = math.sqrt(R[i] ** 2 + L[i - 1] ** 2)
    psi = [sigma * s_v * math.atan(L[i - 1] / R[i]) for i in range(1, len(L) + 1)]
    return sigma * s_v * math.atan(L0 / R[0]), psi


# --- built-in paths ---------------------------------------------------------------------------


@pytest.mark.parametrize("N", [2, 3])
@pytest.mark.parametrize("name", BUILTIN_PATHS)
def test_builtin_paths_are_feasible(N, name):
    """Measured (docs/paths.md): every built-in path is feasible at N = 2 and 3, by wide margins.

    The largest |delta| is the arc's steady turn (<= 9.47 deg of 35); the largest |delta_dot| is at most
    0.33 deg/s of 110 (12 m clothoids at |v0| <= 0.4 m/s); |psi_i| <= 9.17 deg of 70.
    """
    cfg = CFG[N]
    r = check_path(cfg, builtin_path(name, DS))
    assert r.feasible and r.first_violation is None and r.violations == []
    assert r.psi_rad.shape == (N, r.s.size)
    assert r.maxima["delta"][0] <= math.radians(9.47)
    assert r.maxima["delta_dot"][0] <= math.radians(0.33)
    assert max(r.maxima[f"psi_{i}"][0] for i in range(1, N + 1)) <= math.radians(9.17)
    if name != "straight":  # the arc stations carry the closed-form steady turn
        kmax = float(np.abs(r.kappa).max())
        d, psi = closed_form(1.0 / kmax, L0, cfg.vehicle.L_m, -1.0, 1.0)
        assert r.maxima["delta"][0] == pytest.approx(abs(d), abs=1e-12)
        assert r.maxima[f"psi_{N}"][0] == pytest.approx(abs(psi[-1]), abs=1e-12)
        # continuity: the largest step between samples is one clothoid slope times ds, far from a step
        assert r.kappa_step_max < 1e-3 * kmax


# --- a curvature step and a too-tight arc ------------------------------------------------------


@pytest.mark.parametrize("N", [2, 3])
def test_curvature_step_fails_on_steering_rate_at_the_step(N):
    r = check_path(CFG[N], step_path())
    assert not r.feasible
    v = r.first_violation
    assert v.quantity == "delta_dot" and v.unit == "deg/s"
    assert abs(v.s_m - 20.0) <= 2 * DS
    assert v.value > v.limit == 110.0
    # delta jumps by the arc's steady turn in one sample: ~374 deg/s at N = 2 (|v0| 0.4), ~229 at N = 3 (0.25)
    d, psi = closed_form(15.5, L0, CFG[N].vehicle.L_m, -1.0, 1.0)
    u_n = abs(CFG[N].run.v0_m_s) * (1 + np.prod(np.cos(psi))) / 2
    assert v.value == pytest.approx(math.degrees(abs(d)) / DS * u_n, rel=1e-9)
    # the only violation: the angles themselves are those of the 15.5 m arc
    assert [w.quantity for w in r.violations] == ["delta_dot"]
    assert r.kappa_step_max == pytest.approx(1 / 15.5) and abs(r.kappa_step_s_m - 20.0) <= 2 * DS
    assert r.kappa_slope_max == pytest.approx(1 / 15.5 / DS, rel=1e-6)


def test_too_tight_arc_fails_on_delta_for_two_trailers():
    """N = 2: |delta| reaches 35 deg at R_2 = sqrt((L0 / tan 35)^2 - 2 L^2) = 1.350 m, before psi_2 reaches
    70 deg (R_2 = L / tan 70 = 0.910 m). A 3 m arc is still feasible (delta 29.7 deg), so the test uses 1 m."""
    r2_crit = math.sqrt((L0 / math.tan(DELTA_MAX)) ** 2 - 2 * LI**2)
    assert r2_crit == pytest.approx(1.3502, abs=1e-4)
    assert check_path(CFG[2], tight_path(3.0)).feasible
    r = check_path(CFG[2], tight_path(1.0))
    v = r.first_violation
    assert v.quantity == "delta" and v.limit == 35.0
    s_crit = 10.0 + 12.0 * (1.0 / r2_crit) / 1.0  # kappa = (s - 10) / 12 on the clothoid
    assert abs(v.s_m - s_crit) <= 2 * DS
    assert [w.quantity for w in r.violations] == ["delta"]  # psi_2 peaks at atan(2.5) = 68.2 deg < 70


def test_too_tight_arc_fails_on_the_last_hitch_for_three_trailers():
    """N = 3: |delta| < atan(L0 / sqrt(L1^2 + L2^2 + L3^2)) = 31.5 deg for every radius, so delta can never bind;
    psi_3 reaches 70 deg at R_3 = L / tan 70 = 0.910 m. The 1 m arc is feasible, the 0.8 m one is not."""
    assert math.degrees(math.atan(L0 / math.sqrt(3 * LI**2))) < 35.0
    assert check_path(CFG[3], tight_path(1.0)).feasible
    r = check_path(CFG[3], tight_path(0.8))
    v = r.first_violation
    assert v.quantity == "psi_3" and v.limit == 70.0
    s_crit = 10.0 + 12.0 * 0.8 * math.tan(PSI_MAX) / LI
    assert abs(v.s_m - s_crit) <= 2 * DS
    assert [w.quantity for w in r.violations] == ["psi_3"]


# --- the steady-turn closed form ---------------------------------------------------------------


@pytest.mark.parametrize("reverse", [True, False])
@pytest.mark.parametrize("sigma", [1, -1])
def test_signs_match_derivations_steady_turn(sigma, reverse):
    from derivations.equilibria import steady_turn

    N = 2
    cfg = CFG[N] if reverse else CFG[N].with_overrides({"run": {"v0_m_s": 0.4, "reverse": False}})
    turn = steady_turn(N, sigma, reverse)
    R_N = 15.5
    by_name = {"L0": L0, "L1": LI, "L2": LI, "R_N": R_N}

    def num(expr) -> float:
        return float(sp.lambdify(sorted(expr.free_symbols, key=str), expr)(
            *(by_name[s.name] for s in sorted(expr.free_symbols, key=str))))

    r = check_path(cfg, from_profile("arc", [Segment(5.0, sigma / R_N, sigma / R_N)], DS))
    assert r.delta_rad[0] == pytest.approx(num(turn.delta), abs=1e-12)
    for i in range(1, N + 1):
        assert r.psi_rad[i - 1, 0] == pytest.approx(num(turn.psi[i]), abs=1e-12)
    assert np.sign(r.delta_rad[0]) == sigma * (-1 if reverse else 1)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(N=st.sampled_from([2, 3]), lead=st.floats(0.5, 20.0), clothoid=st.floats(1.0, 20.0),
       radius=st.floats(8.0, 500.0), arc=st.floats(1.0, 30.0), sigma=st.sampled_from([1.0, -1.0]),
       forward=st.booleans())
def test_arc_stations_equal_the_closed_form(N, lead, clothoid, radius, arc, sigma, forward):
    cfg = CFG[N].with_overrides({"run": {"v0_m_s": 0.3, "reverse": False}}) if forward else CFG[N]
    k = sigma / radius
    p = from_profile("random", [Segment(lead, 0.0, 0.0), Segment(clothoid, 0.0, k), Segment(arc, k, k)], DS)
    r = check_path(cfg, p)
    on_arc = p.s > lead + clothoid + DS
    assert on_arc.sum() >= 50
    d, psi = closed_form(radius, L0, cfg.vehicle.L_m, 1.0 if forward else -1.0, sigma)
    np.testing.assert_allclose(r.delta_rad[on_arc], d, rtol=0, atol=1e-9)
    for i in range(N):
        np.testing.assert_allclose(r.psi_rad[i, on_arc], psi[i], rtol=0, atol=1e-9)
    # on the arc nothing changes, so the required rate is zero (up to the last interval's repeat)
    np.testing.assert_allclose(r.delta_dot_rad_s[on_arc][1:-1], 0.0, atol=1e-9)
    assert r.feasible  # gentle: R >= 8 m, clothoids >= 1 m


# --- results: JSON and figure ------------------------------------------------------------------


def _plain(obj) -> bool:
    if isinstance(obj, dict):
        return all(isinstance(k, str) and _plain(v) for k, v in obj.items())
    if isinstance(obj, list):
        return all(_plain(v) for v in obj)
    return obj is None or type(obj) in (bool, int, float, str)


def test_to_dict_is_json_ready_and_summary_only_by_default():
    r = check_path(CFG[2], step_path())
    d = r.to_dict()
    assert _plain(d) and json.loads(json.dumps(d, allow_nan=False)) == d
    assert "profiles" not in d
    assert d["feasible"] is False and d["first_violation"]["quantity"] == "delta_dot"
    assert set(d["maxima"]["delta_dot"]) == {"max_abs_deg_s", "s_m", "limit_deg_s"}
    assert set(d["maxima"]["psi_2"]) == {"max_abs_deg", "s_m", "limit_deg"}
    full = r.to_dict(profiles=True)
    assert _plain(full) and len(full["profiles"]["delta_deg"]) == r.s.size
    assert np.array(full["profiles"]["psi_deg"]).shape == (2, r.s.size)


def test_plot_has_three_panels_and_names_the_outcome():
    from matplotlib.figure import Figure

    fig = check_path(CFG[3], step_path()).plot()
    assert isinstance(fig, Figure) and len(fig.axes) == 3
    assert "infeasible" in fig._suptitle.get_text() and "19.99" in fig._suptitle.get_text()
    assert "feasible" in check_path(CFG[2], builtin_path("circular", DS)).plot()._suptitle.get_text()


def test_warning_text_is_cached(monkeypatch):
    import analysis.config.feasibility as F

    p = step_path()
    first = infeasibility_warning(CFG[2], p)
    assert first is not None and "delta_dot" in first and "\n" not in first

    def boom(*a, **k):
        raise AssertionError("check_path called again")

    monkeypatch.setattr(F, "check_path", boom)
    assert infeasibility_warning(CFG[2], step_path()) == first  # an equal path, another object: still cached


# --- simulate() warns ----------------------------------------------------------------------------


def test_simulate_warns_on_an_infeasible_path_only():
    with pytest.warns(InfeasiblePathWarning, match="delta_dot"):
        simulate(CFG[2], step_path())
    with warnings.catch_warnings():
        warnings.simplefilter("error", InfeasiblePathWarning)
        simulate(CFG[2], "circular")


# --- CLI ---------------------------------------------------------------------------------------


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_feasible_path_exits_0(capsys):
    code, out, err = run(capsys, "path", "circular", "--check")
    assert code == 0 and err == ""
    lines = out.splitlines()
    assert lines[0] == "feasible"
    assert any(line.split()[0] == "delta_dot" for line in lines[1:])


def test_cli_infeasible_csv_exits_1(tmp_path, capsys):
    f = tmp_path / "tight.csv"
    f.write_text(tight_path(1.0).to_csv())
    code, out, err = run(capsys, "path", str(f), "--check")
    assert code == 1 and err == ""
    assert out.splitlines()[0].startswith("infeasible: first at s = 18.9")
    assert "|delta| = 35.0" in out.splitlines()[0]


def test_cli_step_as_csv_is_smoothed_and_feasible(tmp_path, capsys):
    """Honest outcome: a CSV is read as x,y waypoints and its curvature is smoothed over ~1 m
    (analysis.config.paths.path_from_waypoints), so the step becomes a 1 m ramp that needs only ~3.9 deg/s
    at |v0| = 0.4 m/s. The curvature figures still show it: |dkappa/ds| ~ 0.065 1/m^2, 12 x the clothoids'."""
    f = tmp_path / "step.csv"
    f.write_text(step_path().to_csv())
    code, out, err = run(capsys, "path", str(f), "--check", "--json")
    assert code == 0 and err == ""
    d = json.loads(out)
    assert d["feasible"] is True
    assert 3.0 < d["maxima"]["delta_dot"]["max_abs_deg_s"] < 5.0
    assert d["curvature"]["slope_max_inv_m2"] > 10 * (1 / 15.5) / 12.0


def test_cli_json_names_the_first_violation(tmp_path, capsys):
    f = tmp_path / "tight.csv"
    f.write_text(tight_path(0.8).to_csv())
    code, out, err = run(capsys, "path", str(f), "--check", "--json", "--trailers", "3")
    assert code == 1 and err == ""
    d = json.loads(out)
    assert d["feasible"] is False
    fv = d["first_violation"]
    assert set(fv) >= {"s_m", "quantity", "value", "limit"}
    assert fv["quantity"] == "psi_3" and fv["limit"] == 70.0 and fv["value"] > 70.0


def test_cli_figures(tmp_path, capsys):
    d = tmp_path / "figs"
    code, out, err = run(capsys, "path", "s-curve", "--check", "--figures", str(d))
    assert code == 0, err
    png = d / "feasibility_s-curve_n2.png"
    assert png.read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
    assert str(png) in out
    assert [p.name for p in d.iterdir()] == [png.name]  # no temporary left behind


@pytest.mark.parametrize("argv", [
    ["path", "circular"],  # neither --csv nor --check
    ["path", "circular", "--csv", "--check"],
    ["path", "circular", "--csv", "--json"],
    ["path", "nowhere", "--check"],
])
def test_cli_bad_arguments_exit_2(capsys, argv):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert len(err.splitlines()) == 1 and err.startswith("bsrvh: error: ")


@pytest.mark.parametrize("text", ["x,y\n0,0\n1,oops\n", "x,y\n0,0\n"])
def test_cli_bad_file_exits_2(tmp_path, capsys, text):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    code, out, err = run(capsys, "path", str(f), "--check")
    assert code == 2 and out == ""
    assert len(err.splitlines()) == 1 and err.startswith("bsrvh: error: ")


def test_cli_csv_output_unchanged(capsys):
    code, out, err = run(capsys, "path", "straight", "--csv")
    assert code == 0 and out.startswith("x,y,theta,s,kappa\n") and len(out.splitlines()) == 6002


def test_cli_simulate_prints_the_warning_as_one_line(tmp_path, capsys):
    f = tmp_path / "tight.csv"
    f.write_text(tight_path(1.0).to_csv())
    code, out, err = run(capsys, "simulate", "--path", str(f), "--json")
    assert code == 0
    json.loads(out)
    lines = [line for line in err.splitlines() if not line.startswith("bsrvh: compiling")]
    assert len(lines) == 1 and lines[0].startswith("bsrvh: warning: path tight is infeasible"), err
