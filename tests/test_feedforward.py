"""bsrvh-ff: the curvature feed-forward variant of Eq. (16) makes arcs equilibria with e_y* = 0.

Symbolic identity (N = 1, 2): the closed-form steady turn of derivations.equilibria with
``feedforward=True`` (``e_y = e_theta = 0``, path radius ``R_N``) is a zero of the symbolic closed loop
``closed_loop(N, feedforward=True).f_free``. Numeric (N = 2, 3): CasADi's Newton on the *saturated*
field, started away from it, lands on ``e_y* = 0`` at kappa = 1/15.5 to solver tolerance, and the
paper's law keeps its outward offset there.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from analysis.config.params import load_config
from analysis.model.closed_loop import ClosedLoop
from derivations.closed_loop import closed_loop
from derivations.equilibria import steady_turn

KAPPA = 1.0 / 15.5  # the paper's circle, 1/m


def _factor_roots(e: sp.Expr) -> sp.Expr:
    """sqrt(p) -> sqrt(factor(p)): sympy leaves sqrt((a + b)^4) expanded otherwise."""
    return e.replace(lambda x: isinstance(x, sp.Pow) and x.exp == sp.S.Half, lambda x: sp.sqrt(sp.factor(x.base)))


@pytest.mark.parametrize("N,sigma", [(1, 1), (1, -1), (2, 1), (2, -1)])
def test_steady_turn_is_an_equilibrium_of_the_feedforward_loop(N, sigma):
    cl = closed_loop(N, True, "ideal", True)
    st = steady_turn(N, sigma, True, True)
    assert st.e_y == 0 and st.e_h == 0 and st.path_radius == st.R_N
    sub = {cl.state[0]: 0, cl.state[1]: 0, cl.kappa: st.kappa}
    sub.update({cl.state[2 + k]: st.psi[N - k] for k in range(N)})
    speed = sp.Symbol("speed", positive=True)
    f = cl.f_free.xreplace(sub).xreplace({cl.law.kin.v0: -speed})  # reverse: v0 = -speed
    residual = [sp.simplify(_factor_roots(sp.simplify(sp.expand_trig(e)))) for e in f]
    assert residual == [0] * (N + 2)


def test_paper_law_turn_is_not_the_feedforward_turn():
    """The check can fail: the paper's steady turn (e_y* != 0) is not an equilibrium of the ff loop."""
    cl = closed_loop(1, True, "ideal", True)
    st = steady_turn(1, 1, True, False)
    sub = {cl.state[0]: st.e_y, cl.state[1]: 0, cl.kappa: st.kappa, cl.state[2]: st.psi[1]}
    vals = {cl.law.kin.v0: -0.4, cl.law.kin.L[0]: 3.5, cl.law.kin.L[1]: 2.8, st.R_N: 15.0, cl.law.K_ct: 1.0,
            cl.law.K_soft: 0.5, cl.law.K_head: 1.0, cl.law.K_psi[1]: 1.0}
    f = [float(e.xreplace(sub).xreplace(vals).evalf()) for e in cl.f_free]
    assert max(abs(v) for v in f) > 1e-4


@pytest.mark.parametrize("N", [2, 3])
def test_newton_equilibrium_has_zero_lateral_error_on_the_circle(N):
    cfg = load_config(None, N)
    ff = ClosedLoop(cfg.with_overrides({"bsrvh": {"feedforward": True}}))
    eq = ff.equilibrium(KAPPA)
    guess = np.array(eq.x) + np.concatenate([[1e-4, -1e-4], np.full(N, 1e-4)])  # Newton on the saturated field
    x = ff.newton_equilibrium(KAPPA, guess)  # saturated field, abstol 1e-14
    assert abs(x[0]) < 1e-12 and abs(x[1]) < 1e-12
    assert np.max(np.abs(x - np.array(eq.x))) < 1e-10  # the closed form agrees
    assert abs(eq.e_y_m) == 0.0
    paper = ClosedLoop(cfg).equilibrium(KAPPA)
    assert paper.e_y_m < -0.02  # the paper's law runs 22.6 mm (N = 2) / 85.2 mm (N = 3) outside the arc
    # the turn geometry is the same: hitch angles of the last axle on radius 15.5 m vs. R_N = 15.5 - |e_y*|
    assert np.all(np.abs(np.array(eq.psi_rad)) > 0.1)


def test_feedforward_config_and_controller_names():
    from analysis.model.controllers import controller_spec
    from analysis.sim.simulate import make_setup

    cfg = load_config()
    assert cfg.bsrvh.feedforward is False  # the paper's law stays the default
    assert make_setup(cfg, "circular", "bsrvh").controller == "bsrvh"
    assert make_setup(cfg, "circular", "bsrvh-ff").controller == "bsrvh-ff"
    ff = cfg.with_overrides({"bsrvh": {"feedforward": True}})
    assert make_setup(ff, "circular", "bsrvh").controller == "bsrvh-ff"  # labelled with the law run
    assert controller_spec("BS-RVH-FF").name == "bsrvh-ff"
