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


def test_curvature_preview_is_the_arc_curvature_on_arcs_and_a_ramp_across_a_step():
    """The preview (bsrvh.kappa_preview_m) is a centred mean of the path curvature: exact on arcs and on
    clothoid interiors (kappa linear in s), so every analysis about an arc is unchanged; a step becomes a ramp."""
    from analysis.config.paths import Segment, from_profile
    from analysis.sim.simulate import make_setup, preview_curvature

    arc = from_profile("arc", [Segment(30.0, KAPPA, KAPPA)], 0.01)
    assert np.max(np.abs(preview_curvature(arc, 8.0) - KAPPA)) < 1e-12
    clo = from_profile("clothoid", [Segment(30.0, 0.0, KAPPA)], 0.01)
    inner = (clo.s > 5.0) & (clo.s < 25.0)
    assert np.max(np.abs(preview_curvature(clo, 8.0)[inner] - clo.kappa[inner])) < 1e-9
    step = from_profile("step", [Segment(10.0, 0.0, 0.0), Segment(20.0, KAPPA, KAPPA)], 0.01)
    k = preview_curvature(step, 8.0)
    at = lambda s: float(k[np.argmin(np.abs(step.s - s))])  # noqa: E731
    assert at(5.9) == 0.0 and at(10.0) == pytest.approx(KAPPA / 2, rel=1e-2) and at(14.1) == pytest.approx(KAPPA)
    cfg = load_config().with_overrides({"bsrvh": {"kappa_preview_m": 8.0}})
    assert np.array_equal(make_setup(cfg, step, "bsrvh").reference.kappa, step.kappa)  # the paper's law: no preview
    assert np.array_equal(make_setup(cfg, step, "bsrvh-ff").reference.kappa, k)
