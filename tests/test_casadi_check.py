"""CasADi validation: AD vs sympy Jacobians, CVODES vs Euler (first order), rootfinder vs closed form."""

import numpy as np
import pytest

from analysis.roa.casadi_check import cvodes_run, euler_run, sympy_jacobian, validate
from analysis.model.closed_loop import ClosedLoop
from oracles_linear import closed_form_equilibrium
from analysis.config.params import load_config
from derivations.export import to_casadi

KAPPA = 1.0 / 15.5


@pytest.fixture(scope="module")
def model():
    return ClosedLoop(load_config())


def test_converter_rejects_unknown_node():
    import sympy as sp

    x = sp.Symbol("x")
    with pytest.raises(TypeError):
        to_casadi(sp.gamma(x), {x: 1.0})
    with pytest.raises(KeyError):
        to_casadi(x + 1, {})


@pytest.mark.parametrize("kappa", [0.0, KAPPA])
def test_ad_jacobian_equals_sympy_jacobian(model, kappa):
    cfg = model.cfg
    x = np.array(model.equilibrium(kappa).x)
    J = sympy_jacobian(cfg.N)(*x, kappa, *model.p)
    assert np.max(np.abs(model.jacobian(x, kappa) - J)) < 1e-10
    # also away from the equilibrium, still saturation-free (ratios < 1)
    x2 = x + np.array([1e-4, -1e-4, 1e-3, 2e-3])
    assert np.all(np.abs(model.ratios(x2, kappa)) < 1)
    J2 = sympy_jacobian(cfg.N)(*x2, kappa, *model.p)
    assert np.max(np.abs(model.jacobian(x2, kappa) - J2)) < 1e-10


def test_rootfinder_matches_closed_form(model):
    for kappa in (0.0, KAPPA, -KAPPA, 0.02):
        xr = model.newton_equilibrium(kappa)
        assert np.max(np.abs(xr - closed_form_equilibrium(model.cfg, kappa))) < 1e-12
        assert np.max(np.abs(xr - np.array(model.equilibrium(kappa).x))) < 1e-12


def test_euler_vs_cvodes_first_order(model):
    cfg = model.cfg
    x0 = np.array(model.equilibrium(KAPPA).x) + np.array([0.002, 0.002, 0.0, 0.0])
    ref = cvodes_run(model, x0, KAPPA, 10.0)
    d = [np.max(np.abs(euler_run(cfg, x0, KAPPA, dt, 10.0) - ref)) for dt in (0.01, 0.005, 0.0025)]
    ratios = np.array(d[:-1]) / np.array(d[1:])
    assert np.all((ratios > 1.9) & (ratios < 2.2)), ratios
    assert d[-1] < 1e-3


def test_feedforward_euler_vs_cvodes_first_order():
    """bsrvh-ff: the simulator's numba law on the exact arc (its kappa_ref from the arc) converges at first order
    to CVODES on the symbolic ff loop, and its Jacobian is sympy's."""
    from analysis.config.params import load_config
    from analysis.model.closed_loop import ClosedLoop

    m = ClosedLoop(load_config().with_overrides({"bsrvh": {"feedforward": True}}))
    x_eq = np.array(m.equilibrium(KAPPA).x)
    assert abs(x_eq[0]) == 0.0
    J = sympy_jacobian(2, True, True)(*x_eq, KAPPA, *m.p)
    assert np.max(np.abs(m.jacobian(x_eq, KAPPA) - J)) < 1e-10
    x0 = x_eq + np.array([0.002, 0.002, 0.0, 0.0])
    ref = cvodes_run(m, x0, KAPPA, 10.0)
    d = [np.max(np.abs(euler_run(m.cfg, x0, KAPPA, dt, 10.0) - ref)) for dt in (0.01, 0.005, 0.0025)]
    ratios = np.array(d[:-1]) / np.array(d[1:])
    assert np.all((ratios > 1.9) & (ratios < 2.2)), ratios


def test_wrong_model_is_detected(model):
    """A check that can fail: CVODES at a different curvature does not converge to Euler's answer."""
    cfg = model.cfg
    x0 = np.array(model.equilibrium(KAPPA).x) + np.array([0.002, 0.002, 0.0, 0.0])
    wrong = cvodes_run(model, x0, 1.05 * KAPPA, 10.0)
    d = [np.max(np.abs(euler_run(cfg, x0, KAPPA, dt, 10.0) - wrong)) for dt in (0.005, 0.0025)]
    assert d[0] / d[1] < 1.5  # the difference stalls instead of halving


@pytest.mark.slow
def test_validate_result():
    v = validate(load_config())
    d = v.to_dict()
    assert d["jacobian_max_abs_diff"] < 1e-10 and d["equilibrium_max_abs_diff"] < 1e-12
    assert abs(v.observed_order - 1.0) < 0.1


@pytest.mark.parametrize("N,kappa", [(2, 1 / 15.5), (2, -1 / 15.5), (2, 1 / 25.6), (3, 1 / 15.5)])
def test_rootfinder_matches_steady_turn_closed_form(N, kappa):
    """CasADi's Newton rootfinder on the saturated loop = derivations/equilibria.py's steady turn (1e-10)."""
    import numpy as np

    from analysis.model.closed_loop import ClosedLoop
    from analysis.linear.linearize import find_equilibrium
    from analysis.config.params import load_config

    cfg = load_config(trailers=N)
    eq = find_equilibrium(cfg, kappa)
    x_root = ClosedLoop(cfg).newton_equilibrium(kappa)
    assert np.max(np.abs(np.asarray(eq.x) - x_root)) < 1e-10


@pytest.mark.parametrize("N", [2, 3])
def test_saturation_free_loop_has_no_saturation_left(N):
    """f_free drops every stage's sat, inner ones included (they sit inside the outer stages' z)."""
    import sympy as sp

    from derivations.closed_loop import closed_loop

    sl = closed_loop(N)
    assert not sl.f_free.has(sp.Min, sp.Max)
    assert sl.f_sat.has(sp.Min, sp.Max)


def test_free_and_saturated_loops_agree_where_no_ratio_exceeds_one(model):
    """Inside the saturation-free set (every |ratio| <= 1) F_free and F are the same function."""
    rng = np.random.default_rng(3)
    X = rng.normal(0.0, 0.002, (4000, model.N + 2))
    inside = np.all(np.abs(model.ratios(X, 0.0)) <= 1.0, axis=1)
    assert inside.sum() > 100
    free = np.array([np.array(model.F_free(x, 0.0)).ravel() for x in X[inside]])
    assert np.max(np.abs(free - model.f(X[inside], 0.0))) < 1e-12
