"""#18: Hopf points, the first Lyapunov coefficient, periodic orbits and the describing function.

Textbook oracles (the Hopf normal form, the van der Pol oscillator, the triangle wave of a saturated rate
limiter) check the algorithms; regressions check the closed loop's figures at the paper's gains (N = 2, straight).
"""

from __future__ import annotations

import json
import math

import casadi as ca
import numpy as np
import pytest

from analysis.cli import main
from analysis.config.params import load_config
from analysis.linear.linearize import linearize
from analysis.model.closed_loop import ClosedLoop
from analysis.nonlinear.describing import angle_df, predict_limit_cycle, steering_df
from analysis.nonlinear.hopf import first_lyapunov, hopf_points
from analysis.nonlinear.orbits import shoot
from analysis.nonlinear.poincare import _return, _section_basis, map_orbit


def _normal_form(omega: float, c1: complex):
    """``z' = i w z + c1 z |z|^2`` in ``(x, y) = (Re z, Im z)``."""
    x = ca.SX.sym("x", 2)
    z2 = x[0] ** 2 + x[1] ** 2
    a, b = c1.real, c1.imag
    f = ca.vertcat(-omega * x[1] + z2 * (a * x[0] - b * x[1]), omega * x[0] + z2 * (b * x[0] + a * x[1]))
    return f, x


@pytest.mark.parametrize("omega, c1", [(1.0, 0.5 + 0j), (2.0, -0.3 + 0.7j), (0.7, 1.1 - 2.0j)])
def test_l1_of_the_normal_form(omega, c1):
    """With <q, q> = 1 the coordinate is w = z / sqrt(2), so c1 doubles: l1 = 2 Re(c1) / omega."""
    f, x = _normal_form(omega, c1)
    lc = first_lyapunov(f, x, [0.0, 0.0])
    assert lc.omega_rad_s == pytest.approx(omega, rel=1e-12)
    assert lc.l1 == pytest.approx(2 * c1.real / omega, rel=1e-10)
    assert lc.criticality == ("subcritical" if c1.real > 0 else "supercritical")


def test_l1_of_van_der_pol_and_its_orbit():
    """x'' - (mu - s x^2) x' + x = 0 (van der Pol with the cubic term kept at mu = 0): averaging gives
    r' = mu r / 2 - s r^3 / 8, so l1 = -s / 4 (with <q, q> = 1); for s = 1, mu = 0.1 the stable cycle has amplitude
    2 sqrt(mu), period 2 pi + O(mu^2) and multiplier exp(-mu 2 pi); for s = -1, mu = -0.1 it is unstable."""
    x = ca.SX.sym("x", 2)
    mu, sg = ca.SX.sym("mu"), ca.SX.sym("s")
    f = ca.vertcat(x[1], -x[0] + (mu - sg * x[0] ** 2) * x[1])
    at = lambda m, s_: ca.substitute(ca.substitute(f, mu, m), sg, s_)  # noqa: E731
    for s_ in (1.0, -1.0):
        lc = first_lyapunov(at(0.0, s_), x, [0.0, 0.0])
        assert lc.l1 == pytest.approx(-s_ / 4, rel=1e-10)
    orb = shoot(ca.Function("f", [x], [at(0.1, 1.0)]), [0.6, 0.0], 2 * math.pi, x_eq=[0.0, 0.0])
    assert orb.amplitude(0) == pytest.approx(2 * math.sqrt(0.1), rel=1e-2)
    assert orb.period_s == pytest.approx(2 * math.pi, rel=2e-3)
    assert orb.stable and abs(orb.nontrivial_multipliers[0]) == pytest.approx(math.exp(-0.1 * 2 * math.pi), rel=2e-2)
    # the check can fail: the subcritical case has an unstable cycle of the same size
    orb_u = shoot(ca.Function("f", [x], [at(-0.1, -1.0)]), [0.6, 0.0], 2 * math.pi, x_eq=[0.0, 0.0])
    assert not orb_u.stable and orb_u.amplitude(0) == pytest.approx(2 * math.sqrt(0.1), rel=1e-2)


def test_angle_limit_df_is_python_controls():
    import control

    for A in (0.7, 1.0, 2.5, 10.0):
        ref = float(np.real(control.describing_function(control.saturation_nonlinearity(0.61), A)))
        assert angle_df(A, 0.61) == pytest.approx(ref, rel=1e-12)
        assert steering_df(A, 1.0, 0.61, 1e9) == pytest.approx(ref, rel=1e-12)  # no rate limiting


def test_rate_limiter_df_tends_to_the_triangle_wave():
    """A fully rate-limited sine (A w / R = 50) becomes a triangle of amplitude R pi / (2 w): |N| -> 4 R / (pi A w),
    lagging by nearly 90 deg."""
    A, w, R = 1.0, 50.0, 1.0
    N = steering_df(A, w, delta_max=1e6, rate_max=R)
    assert abs(N) == pytest.approx(4 * R / (math.pi * A * w), rel=2e-2)
    assert -math.pi / 2 - 0.05 < np.angle(N) < -math.pi / 2 + 0.1


@pytest.fixture(scope="module")
def paper():
    cfg = load_config()
    return cfg, ClosedLoop(cfg), linearize(cfg)


def test_hopf_point_in_k_head(paper):
    """Regression (paper gains, N = 2, straight): a transversal supercritical Hopf point at K_head = 1.0876."""
    cfg, _m, _lin = paper
    (h,) = hopf_points(cfg, "K_head", np.linspace(0.3, 1.5, 25))
    assert h.value == pytest.approx(1.08764, abs=2e-4)
    assert h.omega_rad_s == pytest.approx(1.0873, abs=1e-3) and h.crossing_speed > 0.1
    assert h.l1 < 0 and h.criticality == "supercritical"
    lin = linearize(cfg, gains={"K_head": h.value})
    assert abs(np.max(lin.eigenvalues_ct.real)) < 1e-9  # a root of Re(lambda)


def test_l1_predicts_the_orbit_born_at_the_hopf_point(paper):
    """l1 against the nonlinear dynamics: just past the Hopf point the normal form's cycle, |w|^2 = -mu / (l1 w),
    has the e_y amplitude of the cycle that shooting finds in the full saturated model (to O(sqrt(mu)))."""
    from analysis.nonlinear.bifurcation import _field, _hopf_guess
    from analysis.nonlinear.hopf import configured, critical_pair

    cfg, _m, _lin = paper
    (h,) = hopf_points(cfg, "K_head", np.linspace(0.9, 1.2, 7))
    value = h.value + 1e-4
    x0, T = _hopf_guess(h, cfg, "K_head", value)
    c, _k = configured(cfg, "K_head", value)
    orb = shoot(_field(ClosedLoop(c), 0.0), x0, T, x_eq=np.zeros(4))
    assert orb.stable  # supercritical: the born cycle is stable
    lam = critical_pair(ClosedLoop(c), 0.0)[0]
    predicted = 2 * math.sqrt(-lam.real / (h.l1 * lam.imag)) * abs(h.q[0])
    assert orb.amplitude(0) == pytest.approx(predicted, rel=3e-2)
    wrong = 2 * math.sqrt(-lam.real / (2 * h.l1 * lam.imag)) * abs(h.q[0])  # the check can fail: l1 off by 2
    assert orb.amplitude(0) != pytest.approx(wrong, rel=3e-2)


@pytest.mark.slow
def test_the_orbit_that_bounds_the_basin(paper):
    """Regression: the unstable cycle of the CT model with the steering-angle limit at the paper's gains, its
    describing-function prediction, and the two-sided test that puts it on the basin boundary."""
    from analysis.nonlinear.bifurcation import _boundary_test, _df_guess, _field

    cfg, model, lin = paper
    d = predict_limit_cycle(lin, math.radians(cfg.limits.delta_max_deg), math.radians(cfg.limits.delta_rate_max_deg_s))
    assert d.amplitude_e_y_m == pytest.approx(0.8366e-3, rel=1e-2) and d.omega_rad_s == pytest.approx(1.0503, 1e-3)
    assert not d.rate_limited and d.residual < 1e-8
    x0, T = _df_guess(lin, d, np.zeros(4))
    orb = shoot(_field(model, 0.0), 1.2 * x0, T, x_eq=np.zeros(4))
    assert orb.period_s == pytest.approx(5.990, abs=0.01) and orb.amplitude(0) == pytest.approx(0.9589e-3, rel=1e-2)
    assert not orb.stable and max(abs(orb.multipliers)) == pytest.approx(7.01, rel=2e-2)
    b = _boundary_test(cfg, orb)
    assert b["bounds_basin"] and sorted(b["sides"].values()) == ["converges", "escapes"]


def _euler_hopf(h: float, eps: float = 1.0, mu: float = 1.0):
    """Euler map (step ``h``) of ``r' = eps r (mu - r^2)``, ``theta' = 1``, with its Jacobian."""
    x = ca.SX.sym("x", 2)
    r2 = x[0] ** 2 + x[1] ** 2
    step = x + h * ca.vertcat(eps * x[0] * (mu - r2) - x[1], eps * x[1] * (mu - r2) + x[0])
    return ca.Function("phi", [x], [step, ca.jacobian(step, x)])


@pytest.mark.parametrize("h", [0.01, 0.05, 0.1])
def test_poincare_fixed_point_of_the_euler_map_of_the_hopf_normal_form(h):
    """Oracle: the Euler map of the normal form (eps = 0.05) has the invariant circle
    r^2 = 1 + (1 - sqrt(1 - h^2)) / (h eps), rotated by asin(h) per step. The section fixed point lies on it within
    the chord of one step over 1 - mu (the returned point is off the curve by at most a chord, and the map
    contracts that offset by mu per return), its return time is 2 pi h / asin(h) within one step, and its radial multiplier is
    R'(r)^m over m = 2 pi / asin(h) steps, R(rho) = rho sqrt((1 + h eps (1 - rho^2))^2 + h^2), R'(r) =
    1 - 2 h eps r^2 (1 + h eps (1 - r^2))."""
    eps = 0.05
    orb = map_orbit(_euler_hopf(h, eps), [1.0, 0.0], [0.0, 1.0], dt=h, period_guess_s=2 * math.pi,
                    x_eq=[0.0, 0.0])
    r = math.sqrt(1 + (1 - math.sqrt(1 - h * h)) / (h * eps))
    chord = r * (1 - math.cos(math.asin(h) / 2))
    assert abs(np.hypot(*orb.x0) - r) <= chord / (1 - abs(orb.multipliers[0])) + 1e-12
    assert orb.period_s == pytest.approx(2 * math.pi * h / math.asin(h), abs=h)
    dR = 1 - 2 * h * eps * r * r * (1 + h * eps * (1 - r * r))
    m = 2 * math.pi / math.asin(h)
    assert abs(orb.multipliers[0]) == pytest.approx(dR ** m, rel=0.02)
    assert orb.stable and orb.residual < 1e-10


def test_poincare_map_jacobian_is_exact():
    """The analytic Jacobian of the Poincare map (products of the AD Jacobians and the interpolation's
    derivative) against central differences; the check fails without the interpolation term."""
    phi = _euler_hopf(0.05, mu=0.8)
    c, x_ref = np.array([0.0, 1.0]), np.array([0.9, 0.0])
    x = x_ref + np.array([0.01, 0.0])
    P, DP, k, s, _xs = _return(phi, x, c, x_ref, 60, 400)
    Q = _section_basis(c)
    fd = np.column_stack([(_return(phi, x + e * 1e-6, c, x_ref, 60, 400)[0]
                           - _return(phi, x - e * 1e-6, c, x_ref, 60, 400)[0]) / 2e-6 for e in np.eye(2)])
    assert np.max(np.abs(DP - fd)) < 1e-6
    assert np.max(np.abs(Q.T @ DP @ Q - Q.T @ fd @ Q)) < 1e-6
    M_k = np.eye(2)  # the naive Jacobian, the iterates' product alone, misses the moving crossing: it can fail
    for z in _xs[:-1]:
        M_k = np.array(phi(z)[1]) @ M_k
    assert np.max(np.abs(M_k - fd)) > 1e-3


@pytest.mark.slow
def test_euler_map_orbit_bounds_the_simulators_basin(paper):
    """Regression (paper gains, N = 2): the simulator's Euler map (dt = 0.02 s, Eq. (28)) has an unstable orbit,
    the fixed point of its Poincare map, within 1 % in e_y of the steering-state CT orbit, with a return time
    within 1 % of its period; the map's two-sided test puts it on the basin boundary."""
    from analysis.nonlinear.bifurcation import _df_guess, _field, _map_boundary_test

    cfg, model, lin = paper
    dmax = math.radians(cfg.limits.delta_max_deg)
    d = predict_limit_cycle(lin, dmax, math.radians(cfg.limits.delta_rate_max_deg_s))
    x0, T = _df_guess(lin, d, np.zeros(4))
    orb = shoot(_field(model, 0.0), 1.2 * x0, T, x_eq=np.zeros(4))
    ms = ClosedLoop(cfg, steering_state=True)
    d0 = float(np.clip(model.delta_cmd(orb.x0[None, :], 0.0)[0], -dmax, dmax))
    ct = shoot(_field(ms, 0.0), np.r_[orb.x0, d0], orb.period_s, x_eq=np.zeros(5), tol=1e-9)
    eo = map_orbit(ms.euler_function(0.0), ct.x0, np.array(ms.F(ct.x0, 0.0)).ravel(), cfg.run.dt_s, ct.period_s,
                   x_eq=np.zeros(5))
    assert eo.amplitude(0) == pytest.approx(ct.amplitude(0), rel=1e-2)
    assert eo.amplitude(0) == pytest.approx(0.9343e-3, rel=1e-2)
    assert eo.period_s == pytest.approx(ct.period_s, rel=1e-2) and eo.steps == 299
    assert not eo.stable and abs(eo.multipliers[0]) == pytest.approx(5.19, rel=2e-2)
    b = _map_boundary_test(ms, eo, cfg.run.dt_s, 600.0)
    assert b["bounds_basin"] and sorted(b["sides"].values()) == ["converges", "escapes"]


def test_cli_bad_parameter_is_one_line(capsys):
    assert main(["bifurcation", "--param", "K_nope", "--range", "0", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "K_nope" in err[0] and "K_head" in err[0]
    assert main(["bifurcation", "--param", "K_head", "--range", "1", "0.5"]) == 2
    assert "--range" in capsys.readouterr().err
    assert main(["bifurcation", "--param", "v0", "--range", "-1", "1"]) == 2
    assert "one sign" in capsys.readouterr().err
    assert main(["bifurcation", "--param", "K_head", "--range", "0.3", "1.5", "--points", "1"]) == 2
    assert "bifurcation.points" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_json_has_the_documented_keys(capsys, tmp_path):
    assert main(["bifurcation", "--param", "K_ct", "--range", "0.8", "1.3", "--points", "6", "--json",
                 "--no-progress"]) == 0
    (res,) = json.loads(capsys.readouterr().out)
    assert {"param", "value", "omega_rad_s", "l1", "criticality"} <= set(res["hopf_points"][0])
    assert {"param_value", "amplitude_e_y_m", "period_s", "multipliers", "stable"} <= set(res["orbits"][0])
    assert {"amplitude_e_y_m", "omega_rad_s"} <= set(res["describing_function"])
    assert res["hopf_points"][0]["value"] == pytest.approx(1.1165, abs=1e-3)


def test_arclength_rounds_the_fold_of_a_textbook_family():
    """``r' = r (mu + 2 r^2 - r^4)``: the cycles are ``mu = r^4 - 2 r^2``, unstable for ``r < 1``, stable beyond, with
    the fold at ``(mu, r) = (-1, 1)`` where the nontrivial multiplier is 1. Natural continuation cannot pass it."""
    from analysis.nonlinear.arclength import continue_orbits

    x, mu = ca.SX.sym("x", 2), ca.SX.sym("mu")
    r2 = x[0] ** 2 + x[1] ** 2
    g = mu + 2 * r2 - r2 ** 2
    F = ca.Function("F", [x, mu], [ca.vertcat(g * x[0] - x[1], g * x[1] + x[0])])
    m = lambda r: r ** 4 - 2 * r ** 2  # noqa: E731
    c = continue_orbits(F, [0.6, 0.0], 2 * math.pi, m(0.6), [0.62, 0.0], m(0.62), (-2.0, 0.0), max_steps=60,
                        stop_amplitude=1.3)
    for p in c.points:
        assert p.param_value == pytest.approx(m(p.amplitude), abs=1e-6)
        assert p.period_s == pytest.approx(2 * math.pi, rel=1e-8)
        assert p.stable == (p.amplitude > 1.0)
    assert c.points[0].amplitude < 1.0 < c.points[-1].amplitude  # it went round
    assert len(c.folds) == 1
    f = c.folds[0]
    assert f.param_value == pytest.approx(-1.0, abs=1e-7) and f.amplitude == pytest.approx(1.0, abs=1e-4)
    np.testing.assert_allclose(np.abs(f.multipliers), [1.0, 1.0], atol=1e-4)
    # the check can fail: at a fixed mu just past the fold, natural continuation (shooting) finds no cycle
    from analysis.errors import ConfigError

    past = ca.Function("F", [x], [F(x, -1.01)])
    with pytest.raises(ConfigError):
        shoot(past, f.x0, f.period_s, x_eq=[0.0, 0.0])


@pytest.mark.slow
def test_arclength_joins_the_basin_orbit_to_the_hopf_orbit(paper):
    """Paper gains, K_head: from the unstable orbit around the equilibrium (1.05, 1.08) the curve passes the fold of
    cycles at the bisected K_head = 1.09116 (to 1e-5), turns stable there, and runs down the orbit born at the Hopf
    point (1.08764) to a tenth of the nominal orbit's size. One turning point, one change of stability."""
    from analysis.config.methods import BifurcationSettings
    from analysis.nonlinear.arclength import continue_orbits
    from analysis.nonlinear.bifurcation import _df_guess, _field
    from analysis.nonlinear.hopf import configured, parametric_field

    cfg, model, lin = paper
    lim = cfg.limits
    pred = predict_limit_cycle(lin, math.radians(lim.delta_max_deg), math.radians(lim.delta_rate_max_deg_s))
    g0, T0 = _df_guess(lin, pred, np.zeros(4))
    nominal = shoot(_field(model, 0.0), 1.2 * g0, T0, x_eq=np.zeros(4))
    rows, prev = [], (nominal.x0, nominal.period_s)
    for v in (1.05, 1.08):
        o = shoot(_field(ClosedLoop(configured(cfg, "K_head", v)[0]), 0.0), *prev, x_eq=np.zeros(4))
        rows.append(o)
        prev = (o.x0, o.period_s)
    F = parametric_field(cfg, "K_head", np.array([0.3, 1.5]))
    c = continue_orbits(F, rows[0].x0, rows[0].period_s, 1.05, rows[1].x0, 1.08, (0.3, 1.5), T_b=rows[1].period_s,
                        max_steps=BifurcationSettings().arclength_steps, min_amplitude=0.1 * nominal.amplitude(0))
    assert len(c.folds) == 1 and c.folds[0].param_value == pytest.approx(1.091162, abs=1e-5)
    stable = [p.stable for p in c.points]
    assert not stable[0] and stable[-1] and sum(a != b for a, b in zip(stable, stable[1:])) == 1
    mu = np.array([p.param_value for p in c.points])
    assert np.sum(np.diff(np.sign(np.diff(mu))) != 0) == 1
    assert c.points[-1].param_value == pytest.approx(1.08764, abs=5e-4)
    assert c.points[-1].amplitude < 0.1 * nominal.amplitude(0)
