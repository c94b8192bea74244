"""Numeric linearisation, Hurwitz verdicts, margins, gain maps and the ``linearize`` CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from analysis.model.closed_loop import ClosedLoop

from analysis.cli import main
from analysis.model.controllers.bsrvh import bsrvh_law as numba_law
from analysis.model.controllers.bsrvh import pack_bsrvh
from analysis.linear.gainmap import gain_map
from analysis.model.kernel import chain_geometry
from analysis.linear.linearize import find_equilibrium, linearize
from analysis.linear.crosscheck import crosscheck, growth_rate, simulate_modified
from analysis.linear.margins import delay_margin, margins
from analysis.config.params import load_config
from analysis.errors import ConfigError
from analysis.config.paths import C_RADIUS_M, Segment, from_profile
from analysis.sim.simulate import simulate
from analysis.linear.stability import assess

KAPPA_C = 1.0 / C_RADIUS_M


def _numba_error_rates(cfg, x, kappa):
    """Error-state derivative from the simulator's compiled geometry and BS-RVH law (hand-written path frame)."""
    N = cfg.N
    L = np.array([cfg.vehicle.L0_m, *cfg.vehicle.L_m])
    v0 = cfg.run.v0_m_s
    thr, xr, yr = 0.3, 1.0, 2.0  # any reference point and tangent: kappa enters only through s'
    th = np.empty(N + 1)
    th[N] = thr - x[1] + math.pi
    for i in range(N, 0, -1):
        th[i - 1] = th[i] + x[2 + N - i]
    n_r = np.array([-math.sin(thr), math.cos(thr)])
    t_r = np.array([math.cos(thr), math.sin(thr)])
    pN = np.array([xr, yr]) + x[0] * n_r
    p0 = pN + sum(L[i] * np.array([math.cos(th[i]), math.sin(th[i])]) for i in range(1, N + 1))
    state = np.array([p0[0], p0[1], *th])
    pos, vel, trig = np.empty((N + 1, 2)), np.empty(N + 1), np.empty((N + 1, 2))
    chain_geometry(state, L, np.zeros(N + 1), v0, pos, vel, trig)
    delta = numba_law(pack_bsrvh(cfg), state, pos, vel, xr, yr, thr, kappa, v0, L, True,
                      np.array([0.0, *[0.99] * N]), 10.0, np.zeros(3), np.zeros((5, N + 1)))
    rates = [v0 / L[0] * math.tan(delta)] + [vel[i - 1] / L[i] * math.sin(th[i - 1] - th[i]) for i in range(1, N + 1)]
    p_dot = vel[N] * np.array([math.cos(th[N]), math.sin(th[N])])
    s_dot = t_r @ p_dot / (1.0 - kappa * x[0])
    return np.array([n_r @ p_dot, kappa * s_dot - rates[N], *[rates[i - 1] - rates[i] for i in range(N, 0, -1)]])


@pytest.mark.parametrize("kappa", [0.0, KAPPA_C, -KAPPA_C])
def test_jacobian_matches_finite_differences_of_the_compiled_loop(cfg2, kappa):
    lin = linearize(cfg2, kappa)
    from oracles_linear import error_dynamics_functions, error_dynamics_params

    f_ed, A_ed = error_dynamics_functions(2)
    p = error_dynamics_params(cfg2, kappa)
    model = ClosedLoop(cfg2)
    rng = np.random.default_rng(42)
    x_eq = np.array(lin.equilibrium.x)
    for _ in range(4):
        x = x_eq + rng.normal(0, [1e-5, 1e-5, 1e-4, 1e-4])
        J = model.jacobian(x, kappa, saturated=False)
        # the model (unsimplified, AD) against the simplified symbolic error dynamics (lambdified)
        assert np.max(np.abs(J - np.asarray(A_ed(*x, *p), dtype=float))) < 1e-10 * max(1.0, np.max(np.abs(J)))
        assert np.max(np.abs(np.asarray(f_ed(*x, *p), dtype=float).ravel() - model.f(x, kappa))) < 1e-12
        assert np.max(np.abs(model.f(x, kappa) - _numba_error_rates(cfg2, x, kappa))) < 1e-9
        h = 1e-7
        J_fd = np.column_stack([(_numba_error_rates(cfg2, x + h * e, kappa) - _numba_error_rates(cfg2, x - h * e, kappa))
                                / (2 * h) for e in np.eye(4)])
        assert np.max(np.abs(J - J_fd)) < 1e-4 * max(1.0, np.max(np.abs(J)))


def test_paper_point_n2(cfg2):
    lin = linearize(cfg2)
    lam = lin.eigenvalues_ct
    assert lam[[0, 2]].real == pytest.approx([-0.8939, -0.0261], abs=1e-4)
    assert abs(lam[2].imag) == pytest.approx(1.0461, abs=1e-4)
    assert lin.reduced.eigenvalues.real == pytest.approx([-0.5, -0.5])
    assert abs(lin.reduced.eigenvalues[0].imag) == pytest.approx(0.4410, abs=1e-4)
    assert min(m["damping"] for m in lin.modes) < 0.03  # the full chain is barely damped; Eq. (23) says 0.75
    assert np.allclose(lin.A_ol + lin.B @ lin.K, lin.A, atol=1e-10)


def test_state_space_objects(cfg2):
    import control

    lin = linearize(cfg2, KAPPA_C)
    assert np.allclose(np.sort_complex(control.poles(lin.ss_closed())), np.sort_complex(lin.eigenvalues_ct), atol=1e-8)
    cl = control.feedback(lin.loop(), 1)  # negative unit feedback of L = -K (sI - A_ol)^-1 B
    assert np.allclose(np.sort_complex(control.poles(cl)), np.sort_complex(lin.eigenvalues_ct), atol=1e-6)
    assert np.allclose(np.sort_complex(control.poles(lin.ss_closed(dt=True))), np.sort_complex(lin.eigenvalues_dt))


@pytest.mark.parametrize("kappa", [KAPPA_C, -KAPPA_C])
def test_equilibrium_matches_long_circle_simulation(cfg2, kappa):
    path = from_profile("circle", [Segment(5.0, 0.0, 0.0), Segment(12.0, 0.0, kappa),
                                   Segment(3 * 2 * math.pi / abs(kappa), kappa, kappa)], cfg2.run.path_ds_m)
    res = simulate(cfg2, path)
    assert res.metrics.status == "completed"
    eq = find_equilibrium(cfg2, kappa)
    steady = slice(res.e_y.size // 2, None)  # average over the steady part (reference-point chatter)
    assert np.mean(res.e_y[steady]) == pytest.approx(eq.e_y_m, rel=0.02)
    assert np.mean(res.psi[steady, 1:], axis=0) == pytest.approx(list(eq.psi_rad), rel=0.02)
    assert np.sign(eq.e_y_m) == -np.sign(kappa)  # no curvature feed-forward: the offset points outward


def test_equilibrium_agrees_with_independent_closed_form(cfg2):
    from oracles_linear import closed_form_equilibrium

    other = closed_form_equilibrium(cfg2, KAPPA_C)
    assert np.allclose(find_equilibrium(cfg2, KAPPA_C).x, other, atol=1e-10)


def test_no_unsaturated_equilibrium_is_a_config_error(cfg2):
    with pytest.raises(ConfigError, match="no unsaturated equilibrium"):
        find_equilibrium(cfg2, 1.0)
    with pytest.raises(ConfigError):
        find_equilibrium(cfg2, float("inf"))


def test_stability_verdict_unstable_gains(cfg2):
    """K_psi1 = 1 violates the full chain's Routh row 3 (Eq. 23 alone still says stable)."""
    lin = linearize(cfg2, gains={"K_psi1": 1.0})
    v = assess(lin, cfg=cfg2.with_overrides({"bsrvh": {"K_psi": [1.0, 1.0]}}))
    assert v.verdict == "unstable" and not v.routh_hurwitz and v.agree
    assert np.all(lin.reduced.eigenvalues.real < 0)
    # ... and the nonlinear simulation diverges from a 10 micrometre offset
    cfg = cfg2.with_overrides({"bsrvh": {"K_psi": [1.0, 1.0]}})
    assert growth_rate(simulate_modified(cfg, horizon_s=120.0)[0], cfg.run.dt_s, 120.0) > 0


def test_hurwitz_check_fails_for_unstable_gains(cfg2):
    """The check can fail: with K_psi1 = 1 (others as the paper) the same analysis finds the loop unstable.

    This used to be a strict xfail (``assert ...hurwitz`` expected to fail), which every run listed like a
    known bug; it is the same property stated directly.
    """
    from analysis.linear.stability import assess

    lin = linearize(cfg2, gains={"K_psi1": 1.0})
    v = assess(lin, cfg=cfg2)
    assert not lin.hurwitz and v.verdict == "unstable" and not v.routh_hurwitz and v.agree
    assert linearize(cfg2).hurwitz  # and the paper's K_psi1 = 2 is stable


@pytest.mark.parametrize("gx,gy", [("K_head", "K_psi1"), ("K_psi2", "K_psi1"), ("K_ct", "K_soft")])
def test_gain_map_routh_agrees_with_eigenvalues(cfg2, gx, gy):
    gm = gain_map(cfg2, gx, gy, (0.05, 3.0), (0.05, 4.0), n=25)
    assert gm.disagreements_off_boundary == 0
    assert gm.agreement >= 0.99
    assert gm.paper_point_stable


def test_margins_and_simulation_crosscheck(cfg2):
    lin = linearize(cfg2)
    m = margins(lin)
    assert m.gain_margin == pytest.approx(0.9221, abs=1e-3)  # a LOWER gain margin: the open loop is unstable
    assert m.gain_interval[0] == pytest.approx(m.gain_margin, rel=1e-6) and m.gain_interval[1] is None
    assert m.delay_margin_s == pytest.approx(0.469, abs=2e-3)
    cc = crosscheck(cfg2, lin, m)
    assert cc.gain_interval_sim[0] == pytest.approx(m.gain_interval_dt[0], rel=0.01)
    assert abs(cc.delay_steps_sim - m.delay_steps_dt) <= 1
    assert abs(cc.delay_steps_sim * cfg2.run.dt_s - m.delay_margin_s) < 0.05


@pytest.mark.parametrize("kappa", [0.0, 1 / 15.5])
def test_delay_margin_alone_is_the_margins_one(cfg2, kappa):
    """The robustness bisections call delay_margin; it must be margins' own figure, to the bit."""
    lin = linearize(cfg2, kappa)
    assert delay_margin(lin) == margins(lin).delay_margin_s


@pytest.mark.parametrize("kappa", [1 / 15.5, -1 / 15.5])
def test_margins_crosscheck_on_the_curve(cfg2, kappa):
    """On the circle (from the simulator's own steady turn, interpolated pose, differential signals) the
    simulated lower gain limit is within 1 % of the Euler-linear one (measured +0.5 %) and the delay limit
    within one step (measured equal)."""
    lin = linearize(cfg2, kappa=kappa)
    m = margins(lin)
    cc = crosscheck(cfg2, lin, m)
    assert cc.gain_interval_sim[0] == pytest.approx(m.gain_interval_dt[0], rel=0.01)
    assert abs(cc.delay_steps_sim - m.delay_steps_dt) <= 1


def test_settled_turn_is_the_simulator_fixed_point(cfg2):
    """The settled state no longer moves (residual of e_y over the last 20 s < 1e-7 m, measured 6.5e-9) and
    differs from the continuous-time equilibrium by the O(dt) Euler shift (0.2 mm in e_y)."""
    from analysis.linear.crosscheck import settled_turn

    tr = settled_turn(cfg2, 1 / 15.5)
    assert tr.residual_m < 1e-7
    assert 1e-5 < abs(tr.x[0] - tr.x_ct[0]) < 1e-3


def test_cli_json(capsys):
    assert main(["linearize", "--equilibrium", "curvature", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for key in ("eigenvalues_ct", "eigenvalues_dt", "hurwitz", "equilibrium", "reduced_eq23", "margins"):
        assert key in d
    assert {"e_y_m", "delta_deg", "psi_deg"} <= set(d["equilibrium"])
    assert {"coefficients", "eigenvalues"} <= set(d["reduced_eq23"])
    assert {"gain_margin", "phase_margin_deg", "delay_margin_s"} <= set(d["margins"])
    assert d["hurwitz"] is True and d["equilibrium"]["e_y_m"] < 0


@pytest.mark.parametrize("argv", [["linearize", "--curvature", "0.1"],
                                  ["linearize", "--equilibrium", "curvature", "--curvature", "1.0"],
                                  ["linearize", "--equilibrium", "curvature", "--curvature", "nan"]])
def test_cli_bad_input(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("bsrvh: error:") and "\n" not in err


@pytest.mark.slow
def test_carried_over_n3_gains_are_unstable():
    from importlib import resources

    cfg = load_config(resources.files("analysis.config.data") / "carried_over_n3.toml", 3)
    for kappa in (0.0, KAPPA_C, -KAPPA_C):
        v = assess(linearize(cfg, kappa))
        assert v.verdict == "unstable" and v.agree
    tuned = assess(linearize(load_config(trailers=3)))
    assert tuned.verdict == "stable" and tuned.agree


@pytest.mark.parametrize("gain, delay", [(0.96, 0), (1.5, 0), (30.0, 0), (1.0, 20), (1.0, 23)])
def test_settled_turn_is_a_fixed_point_for_every_gain_and_delay(cfg2, gain, delay):
    """Unperturbed (e_y0 = 0) runs from the settled turn stay on it whatever the gain or delay: the steering is
    scaled about the settled steering. Bound 1e-7 m over 240 s (the chord ripple is ~1e-8 m)."""
    from analysis.linear.crosscheck import _run, _arc_state, _turn_cfg, modified_run_path, settled_turn

    tr = settled_turn(cfg2, 1 / 15.5)
    c = _turn_cfg(cfg2)
    e_y, _, _ = _run(c, modified_run_path(c, 240.0, tr.kappa), _arc_state(c, tr.x, tr.kappa), 12000, gain, delay,
                     tr.delta_rad)
    assert e_y.size == 12000
    assert np.max(np.abs(e_y - tr.x[0])) < 1e-7


def test_upper_gain_limit_left_open_where_the_verdict_is_not_monotone(cfg2):
    """Near k ~ 40 on the curve the rate limit acts on most steps and the stable/unstable verdict flips with the
    gain: the cross-check must not report a number there (it bisected 39.45 and 39.34 for the two turns)."""
    lin = linearize(cfg2, kappa=1 / 15.5)
    cc = crosscheck(cfg2, lin)
    assert cc.gain_interval_sim[1] is None and cc.gain_notes[1].startswith("not determined")
    assert cc.gain_notes[0] == ""


def test_margins_text_has_db_scan_ends_and_nothing_for_an_unstable_loop(capsys):
    """#17: margins in dB with the scan's ends named (no None), and no PM/DM for a closed loop that is unstable."""
    from analysis.cli import main
    from analysis.linear.margins import margins
    from analysis.report.context import carried_over_n3

    stable = margins(linearize(load_config())).to_text()
    assert "dB" in stable[0] and "None" not in " ".join(stable) and stable[1].startswith("phase margin 48.1 deg")
    unstable = margins(linearize(carried_over_n3())).to_text()
    assert unstable == ["undefined: the closed loop is not Hurwitz (no gain, phase or delay margin)"]
    assert main(["linearize", "--trailers", "3", "--config", "analysis/config/data/carried_over_n3.toml"]) == 0
    out = capsys.readouterr().out
    import re

    assert not re.search(r"phase margin [\d.]+ deg|delay margin [\d.]+ s", out) and "not Hurwitz" in out


@pytest.mark.parametrize("which", ["paper", "carried_over_n3"])
def test_nyquist_count_equals_the_closed_loop_eigenvalues(which):
    """Z = N + P from the Nyquist curve equals the number of closed-loop eigenvalues in the right half plane:
    0 for the paper's loop, 2 for the carried-over N = 3 gains (a check that can fail, and does there).
    The reversing plant has one unstable (jackknife) pole per trailer."""
    from analysis.linear.loopplot import nyquist_count
    from analysis.report.context import carried_over_n3

    lin = linearize(load_config() if which == "paper" else carried_over_n3())
    c = nyquist_count(lin)
    assert c["open_loop_rhp_poles"] == lin.N
    assert c["closed_loop_rhp_poles"] == int(np.sum(np.linalg.eigvals(lin.A).real > 1e-9))
    assert (c["closed_loop_rhp_poles"] == 0) == (which == "paper")
