"""Interval-arithmetic region-of-attraction proofs (analysis/roa/interval): enclosures, textbook answers, failures.

Every proof here is checked against a known answer: the enclosures against CasADi's values and AD
Jacobians, the prover against textbook systems whose critical level is derived by hand, and the
prover's refusals against deliberately wrong levels, right-hand sides and filters.
"""

from __future__ import annotations

import math
from functools import lru_cache

import casadi as ca
import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from analysis.config.methods import ProofSettings
from analysis.config.params import load_config
from analysis.model.closed_loop import ClosedLoop
from analysis.roa.interval import arbbox, certify, floatbox, lyapunov, prove
from analysis.roa.interval.arbbox import ball
from analysis.roa.interval.lyapunov import Quadratic
from analysis.roa.interval.problem import Problem, build_problem
from analysis.roa.interval.tape import build_tape
from derivations.closed_loop import closed_loop

KAPPA_TURN = 1.0 / 15.5
#: Float rounding allowance of CasADi's own (non-rigorous) evaluation, relative and absolute.
CASADI_TOL = 1e-12
#: Today's optimised (sampled, not proved) level of `bsrvh roa`, N = 2 straight (docs/roa.md).
OPTIMISED_LEVEL_STRAIGHT = 1.3464e-3
#: Today's optimised level at kappa = 1/15.5 (docs/roa.md) and the issue's bracket of the true critical
#: level of Q = I there, as a fraction of it.
OPTIMISED_LEVEL_TURN = 5.05e-4
ISSUE_BRACKET = 0.01172


def _quick(budget: float = 5.0, **kw) -> ProofSettings:
    return ProofSettings(budget_s=budget, workers=kw.pop("workers", 1), **kw)


@lru_cache(maxsize=None)
def _cfg():
    return load_config()


@lru_cache(maxsize=None)
def _problem(model: str, kappa: float) -> Problem:
    return build_problem(_cfg(), model, kappa)


@lru_cache(maxsize=None)
def _loop(steering_state: bool) -> ClosedLoop:
    return ClosedLoop(_cfg(), steering_state=steering_state)


@lru_cache(maxsize=None)
def _euler_jacobian(kappa: float) -> ca.Function:
    """AD Jacobian of the simulator's Euler map (CasADi), at the configured dt."""
    m = _loop(True)
    x = ca.SX.sym("x", m.n_states)
    step = m._c.step(x, kappa, m.p, m.cfg.run.dt_s)
    return ca.Function("J_euler", [x], [ca.jacobian(step, x)])


def _flow(exprs, syms, A, x_eq=None, discrete=False, dt=float("nan")) -> Problem:
    """A hand-built Problem of a textbook flow (model "ct") or map (model "euler")."""
    n = len(syms)
    return Problem(model="euler" if discrete else "ct", names=tuple(str(s) for s in syms),
                   tape=build_tape(exprs, list(syms), []), params=np.empty(0),
                   x_eq=np.zeros(n) if x_eq is None else np.asarray(x_eq, dtype=float),
                   A=np.asarray(A, dtype=float), discrete=discrete, kappa=0.0, dt=dt, tau=float("nan"))


def _unit(n: int) -> Quadratic:
    return Quadratic(np.eye(n), "unit")


def _check_refutation(pb: Problem, q: Quadratic, cert, level: float) -> None:
    """A refuted certificate's counterexample has, re-checked in arb, V <= level and decrease >= 0."""
    assert cert.verdict == "refuted"
    assert cert.witness is not None and cert.witness_V <= level and cert.witness_decrease >= 0.0
    V, dec = prove.arb_point(prove._ArbContext(pb, q), cert.witness)
    assert float(V.upper()) <= level and bool(dec >= 0)


# --------------------------------------------------------------------------------------------- 1. tape
def test_tape_rejects_float_constants_and_free_symbols():
    """build_tape keeps numbers exact and refuses a float constant or an unknown symbol (ValueError)."""
    x, y = sp.symbols("x y")
    with pytest.raises(ValueError, match="float constant"):
        build_tape([sp.Float(0.5) * x], [x], [])
    with pytest.raises(ValueError, match="free symbol"):
        build_tape([x + y], [x], [])
    build_tape([sp.Rational(1, 2) * x + y], [x], [y])  # the same with y an input and 1/2 exact: accepted


def test_tape_recognises_angle_wrap():
    """atan2(sin u, cos u) is the op "wrap"; atan2(sin u, cos v) stays a plain atan2."""
    u, v = sp.symbols("u v")
    t = build_tape([sp.atan2(sp.sin(u + v), sp.cos(u + v))], [u, v], [])
    assert t.nodes[t.outputs[0]].op == "wrap"
    assert "sin" not in [nd.op for nd in t.nodes] and "atan2" not in [nd.op for nd in t.nodes]
    t2 = build_tape([sp.atan2(sp.sin(u), sp.cos(v))], [u, v], [])
    assert t2.nodes[t2.outputs[0]].op == "atan2"


# --------------------------------------------------------------------------------------------- 2. enclosures
def _random_box(pb: Problem, dx, hw, seed):
    """Box centred at x_eq + dx with half-widths hw, its two corners and three random points in it."""
    c = pb.x_eq + np.asarray(dx)
    h = np.asarray(hw)
    rng = np.random.default_rng(seed)
    pts = np.vstack([c - h, c + h, c + h * rng.uniform(-1.0, 1.0, (3, c.size))])
    pts = np.clip(pts, c - h, c + h)  # rounding of c + h * u must not leave the box
    return c - h, c + h, pts


def _inside(lo, hi, v):
    tol = CASADI_TOL * (1.0 + abs(v))
    return lo - tol <= v <= hi + tol


def _check_enclosures(pb: Problem, lo, hi, pts, values, jacobians):
    n = pb.n
    fl = floatbox.evaluate(pb.tape, lo[None, :], hi[None, :], pb.params, grad=True)
    ab = arbbox.evaluate(pb.tape, [ball(a, b) for a, b in zip(lo, hi)], list(pb.params), grad=True)
    width = hi - lo
    for i in range(n):
        vlo, vhi, glo, ghi = fl[i][0][0], fl[i][1][0], fl[i][2][0], fl[i][3][0]
        v_arb, g_arb = ab[i]
        assert np.isfinite([vlo, vhi]).all() and np.isfinite(glo).all() and np.isfinite(ghi).all()
        assert v_arb.is_finite() and all(g.is_finite() for g in g_arb)
        # not vacuous: the natural (not mean-value) value enclosure stays within 1000 x the box width
        # (measured: at most 160 x over 1200 boxes; |J| reaches 90 for the flow, 630 for the map)
        # plus 1e-9 relative for the libm widening (2^-46 per elementary function) of a thin box
        assert vhi - vlo <= 1000.0 * float(np.max(width)) + 1e-9 * (1.0 + abs(vlo))
        # both back-ends enclose the one exact image, so their enclosures meet (rigorous, no tolerance)
        assert ball(vlo, vhi).overlaps(v_arb)
        assert all(ball(glo[j], ghi[j]).overlaps(g_arb[j]) for j in range(n))
        for p, f, J in zip(pts, values, jacobians):
            assert _inside(vlo, vhi, f[i]), (i, p, f[i], vlo, vhi)
            assert _inside(float(v_arb.lower()), float(v_arb.upper()), f[i]), (i, p, f[i], v_arb)
            for j in range(n):
                assert _inside(glo[j], ghi[j], J[i, j]), (i, j, p, J[i, j], glo[j], ghi[j])
                assert _inside(float(g_arb[j].lower()), float(g_arb[j].upper()), J[i, j]), (i, j, p, g_arb[j])


def _box_strategy(n):
    return dict(kappa=st.sampled_from([0.0, KAPPA_TURN]),
                dx=st.lists(st.floats(-0.05, 0.05), min_size=n, max_size=n),
                hw=st.lists(st.floats(0.0, 1e-3), min_size=n, max_size=n),
                seed=st.integers(0, 2 ** 32 - 1))


def _reference(model: str, kappa: float):
    """CasADi value and AD Jacobian of the model's right-hand side ("ct") or Euler map ("euler")."""
    if model == "ct":
        m = _loop(False)
        return (lambda p: m.f(p, kappa)), (lambda p: m.jacobian(p, kappa))
    m, J = _loop(True), _euler_jacobian(kappa)
    return (lambda p: m.euler(p, kappa)), (lambda p: np.array(J(p)))


@pytest.mark.parametrize("model,n", [("ct", 4), ("euler", 5)])
@settings(max_examples=50, deadline=None, derandomize=True)
@given(data=st.data())
def test_enclosures_contain_casadi(model, n, data):
    """N = 2, "ct" (flow) and "euler" (5-state map): floatbox and arbbox enclose CasADi's value and AD
    Jacobian at points of a box near x*."""
    d = {k: data.draw(v, label=k) for k, v in _box_strategy(n).items()}
    pb = _problem(model, d["kappa"])
    value, jac = _reference(model, d["kappa"])
    lo, hi, pts = _random_box(pb, d["dx"], d["hw"], d["seed"])
    _check_enclosures(pb, lo, hi, pts, [value(p) for p in pts], [jac(p) for p in pts])


# --------------------------------------------------------------------------------------------- 3. textbook flows
@pytest.fixture(scope="module")
def cubic_flow():
    """x' = -x + x^3: V = x^2 has V' = -2 x^2 + 2 x^4 < 0 exactly for 0 < x^2 < 1, critical level 1."""
    x = sp.Symbol("x")
    return _flow([-x + x ** 3], [x], [[-1.0]]), _unit(1)


def test_cubic_flow_proves_nearly_its_critical_level(cubic_flow):
    """x' = -x + x^3, V = x^2: the proved level is within 1% below the exact critical level 1."""
    pb, q = cubic_flow
    cert = certify.certify_problem(pb, 1, settings=_quick(), quadratic=q)
    assert cert.grade == "proved-interval" and cert.verdict == "proved"
    assert 0.99 <= cert.level <= 1.0


def test_cubic_flow_refuted_above_and_proved_below(cubic_flow):
    """x' = -x + x^3: level 1.05 is refuted (arb counterexample, proved level still <= 1), 0.95 is proved."""
    pb, q = cubic_flow
    above = certify.certify_problem(pb, 1, level=1.05, settings=_quick(), quadratic=q)
    _check_refutation(pb, q, above, 1.05)
    assert 0.99 <= above.level <= 1.0  # a requested level above the truth: what is proved never passes it
    below = certify.certify_problem(pb, 1, level=0.95, settings=_quick(), quadratic=q)
    assert below.verdict == "proved" and below.level == pytest.approx(0.95, rel=1e-12)
    assert below.witness is None


# x1' = -x1 + x1^2 x2, x2' = -x2, V = x1^2 + x2^2 (Khalil's example of a non-global ROA):
#   V' = -2 (x1^2 + x2^2) + 2 x1^3 x2. In polar coordinates V' >= 0 iff r^2 cos^3(t) sin(t) >= 1;
#   cos^3 sin is largest where d/dt = cos^2 (cos^2 - 3 sin^2) = 0, tan^2 t = 1/3, t = 30 deg (or 210 deg):
#   cos^3 sin = (sqrt(3)/2)^3 / 2 = 3 sqrt(3) / 16. So the critical level is c* = 16 / (3 sqrt(3)) = 3.0792;
#   V' = 0 at r^2 = c*, t = 30 deg, and V' < 0 on 0 < V < c*.
C_KHALIL = 16.0 / (3.0 * math.sqrt(3.0))


@pytest.fixture(scope="module")
def khalil_flow():
    """x1' = -x1 + x1^2 x2, x2' = -x2 with V = |x|^2 (critical level C_KHALIL, derived above)."""
    x1, x2 = sp.symbols("x1 x2")
    return _flow([-x1 + x1 ** 2 * x2, -x2], [x1, x2], [[-1.0, 0.0], [0.0, -1.0]]), _unit(2)


def test_planar_flow_critical_level(khalil_flow):
    """x1' = -x1 + x1^2 x2, x2' = -x2, V = |x|^2: 1.05 c* refuted with proved level in [0.99 c*, c*], 0.95 c* proved."""
    pb, q = khalil_flow
    above = certify.certify_problem(pb, 1, level=1.05 * C_KHALIL, settings=_quick(), quadratic=q)
    _check_refutation(pb, q, above, 1.05 * C_KHALIL)
    assert 0.99 * C_KHALIL <= above.level <= C_KHALIL
    assert above.witness_V >= C_KHALIL  # no point below c* has V' >= 0
    below = certify.certify_problem(pb, 1, level=0.95 * C_KHALIL, settings=_quick(), quadratic=q)
    assert below.verdict == "proved" and below.level == pytest.approx(0.95 * C_KHALIL, rel=1e-12)
    d = below.to_dict()  # the bracket's upper end, when the search met a counterexample, is beyond c*
    assert d["bracket"][0] == below.level and (d["bracket"][1] is None or d["bracket"][1] >= C_KHALIL)


# --------------------------------------------------------------------------------------------- 4. textbook maps
# x+ = F(x) = x (1 + h (x^2 - 1)), V = x^2: V(F(x)) - V(x) < 0 iff |1 + h (x^2 - 1)| < 1 (x != 0), i.e.
#   h (x^2 - 1) < 0  (x^2 < 1)  and  h (x^2 - 1) > -2  (x^2 > 1 - 2/h = -19 at h = 0.1, always):
#   critical level 1, the flow's.
# x+ = G(x) = x (1 - h (1 + x^2)), h = 3/2 (the step of the map, not of the flow x' = -x - x^3, which is
#   globally stable): |1 - h (1 + x^2)| < 1 iff 0 < h (1 + x^2) < 2 iff x^2 < 2/h - 1 = 1/3: the map
#   overshoots, critical level 1/3, set by the lower branch.
@pytest.mark.parametrize("h, sign, critical", [(sp.Rational(1, 10), 1, 1.0), (sp.Rational(3, 2), -1, 1.0 / 3.0)])
def test_euler_map_critical_level(h, sign, critical):
    """Euler maps x+ = x + h (-x +- x^3), V = x^2: proved level within 1% below the hand-derived c*, refuted above."""
    x = sp.Symbol("x")
    pb = _flow([x + h * (-x + sign * x ** 3)], [x], [[1.0 - float(h)]], discrete=True, dt=float(h))
    q = _unit(1)
    above = certify.certify_problem(pb, 1, level=1.05 * critical, settings=_quick(), quadratic=q)
    _check_refutation(pb, q, above, 1.05 * critical)
    assert 0.99 * critical <= above.level <= critical
    assert above.witness_V >= critical
    below = certify.certify_problem(pb, 1, level=0.95 * critical, settings=_quick(), quadratic=q)
    assert below.verdict == "proved" and below.contraction.rule.startswith("map")


# --------------------------------------------------------------------------------------------- 5. failing checks
def test_doubled_optimised_level_is_not_proved():
    """N = 2 straight, Q = I: twice today's optimised level is refuted or undetermined, never proved."""
    level = 2.0 * OPTIMISED_LEVEL_STRAIGHT
    cert = certify.certify(_cfg(), "ct", 0.0, level=level, settings=_quick(6.0, lyapunov="identity"))
    assert cert.verdict in {"refuted", "undetermined"}
    assert cert.level < level
    if cert.verdict == "refuted":
        _check_refutation(_problem("ct", 0.0), cert.quadratic, cert, level)


#: A level the true N = 2 straight loop proves with Q = I in about 1.5 s (the proof ends when done; the
#: budget is only a ceiling for a loaded machine).
QUICK_LEVEL_STRAIGHT = 1e-6


def test_wrong_right_hand_side_is_refuted():
    """A law with K_head -> -K_head, proved against the true loop's V at a level the true loop proves: refuted in arb."""
    true_pb = _problem("ct", 0.0)
    q = lyapunov.candidates(true_pb)[0]
    true_cert = certify.certify_problem(true_pb, 2, level=QUICK_LEVEL_STRAIGHT, settings=_quick(30.0), quadratic=q)
    assert true_cert.verdict == "proved" and true_cert.level == QUICK_LEVEL_STRAIGHT
    sym = closed_loop(2)
    K_head = sym.params[sym.param_names.index("K_head")]
    wrong = sym.f_sat.xreplace({K_head: -K_head})
    assert wrong != sym.f_sat
    tape = build_tape(list(wrong), list(sym.state), [sym.kappa, *sym.params])  # problem.build_problem's inputs
    out = floatbox.evaluate(tape, true_pb.x_eq[None, :], true_pb.x_eq[None, :], true_pb.params)
    A = np.array([0.5 * (o[2][0] + o[3][0]) for o in out])
    wrong_pb = Problem(model="ct", names=true_pb.names, tape=tape, params=true_pb.params, x_eq=true_pb.x_eq, A=A,
                       discrete=False, kappa=0.0, dt=true_pb.dt, tau=true_pb.tau)
    cert = certify.certify_problem(wrong_pb, 2, level=true_cert.level, settings=_quick(5.0), quadratic=q)
    _check_refutation(wrong_pb, q, cert, true_cert.level)
    assert cert.level < true_cert.level
    # the counterexample is one of the wrong law only: the true loop decreases there
    _, dec_true = prove.arb_point(prove._ArbContext(true_pb, q), cert.witness)
    assert bool(dec_true < 0)


def test_arb_reproof_catches_a_broken_filter(cubic_flow, monkeypatch):
    """With a float filter that accepts every box, the arb re-proof still keeps x' = -x + x^3 at level <= 1."""
    pb, q = cubic_flow
    real = prove._float_bound

    def accept_all(pb_, fd, Zc, H, loss=False):
        out = real(pb_, fd, Zc, H, loss=loss)
        return (np.full(Zc.shape[0], -1.0), np.full(Zc.shape[0], -1.0), *out[2:])  # "decreasing", no witness

    monkeypatch.setattr(prove, "_float_bound", accept_all)
    cert = certify.certify_problem(pb, 1, level=1.5, settings=_quick(), quadratic=q)
    assert cert.level <= 1.0
    assert cert.verdict != "proved"
    # and the broken filter did accept the whole target: only arb stands between it and a false proof
    bs = prove.search(pb, q, 1.5, cert.rho, budget_s=5.0)
    assert bs.level == 1.5


# --------------------------------------------------------------------------------------------- 6. issue regression
ISSUE_POINT = np.array([-0.022626264882887118, 1.7248536587286944e-05, -0.15967734439707104, -0.15768573049896645])


def test_issue_point_increases_v_in_arb():
    """kappa = 1/15.5, Q = I: the issue's state has, in arb, V' > 0 at V = 0.0285 x 5.05e-4 (within [0.02, 0.04])."""
    pb = _problem("ct", KAPPA_TURN)
    assert pb.names == ("e_y", "e_theta", "psi_2", "psi_1")
    q = lyapunov.candidates(pb)[0]
    assert q.label == "lyap Q=I"
    V, dec = prove.arb_point(prove._ArbContext(pb, q), ISSUE_POINT)
    assert bool(dec > 0)
    ratio = V / OPTIMISED_LEVEL_TURN
    assert bool(ratio > 0.02) and bool(ratio < 0.04)
    assert float(ratio.mid()) == pytest.approx(0.0285, abs=5e-4)


def test_issue_point_as_witness_refutes_the_issue_level():
    """kappa = 1/15.5, Q = I: with the issue's point as a witness, level 5.05e-4 is refuted at that point's V."""
    pb = _problem("ct", KAPPA_TURN)
    cert = certify.certify(_cfg(), "ct", KAPPA_TURN, level=OPTIMISED_LEVEL_TURN,
                           settings=_quick(5.0, lyapunov="identity"), witnesses=[ISSUE_POINT])
    _check_refutation(pb, cert.quadratic, cert, OPTIMISED_LEVEL_TURN)
    V, _ = prove.arb_point(prove._ArbContext(pb, cert.quadratic), ISSUE_POINT)
    assert cert.witness_V <= float(V.upper())  # the issue's point, or a smaller counterexample of the search
    assert cert.level < ISSUE_BRACKET * OPTIMISED_LEVEL_TURN and cert.level <= cert.witness_V


@pytest.mark.slow
def test_issue_level_refuted_and_proved_level_below_bracket():
    """kappa = 1/15.5, Q = I, no witness given: the prover's own search refutes 5.05e-4; proved level < 0.01172 x 5.05e-4."""
    # search_fraction 0.9: the refuting centre needs ~1e5 boxes (3 s on an idle 2-core machine, 25 s when
    # loaded 4x); the arb pass only affects the proved level, which must stay below the bracket anyway
    cert = certify.certify(_cfg(), "ct", KAPPA_TURN, level=OPTIMISED_LEVEL_TURN,
                           settings=ProofSettings(budget_s=60.0, workers=2, lyapunov="identity", search_fraction=0.9))
    pb = _problem("ct", KAPPA_TURN)
    _check_refutation(pb, cert.quadratic, cert, OPTIMISED_LEVEL_TURN)
    assert cert.quadratic.label == "lyap Q=I"
    assert 0.0 <= cert.level < ISSUE_BRACKET * OPTIMISED_LEVEL_TURN
    assert cert.level <= cert.witness_V


# --------------------------------------------------------------------------------------------- 7. no traceback
def test_previously_crashing_gains_give_a_certificate():
    """K_ct = 0.166, K_head = 0.285, K_psi = (0.831, 0.197): certify returns a Certificate with a valid verdict."""
    cfg = _cfg().with_overrides({"bsrvh": {"K_ct": 0.166, "K_head": 0.285, "K_psi": [0.831, 0.197]}})
    cert = certify.certify(cfg, "ct", 0.0, settings=_quick(5.0))
    assert isinstance(cert, certify.Certificate)
    assert cert.verdict in {"proved", "refuted", "undetermined"}
    d = cert.to_dict()
    assert d["verdict"] == cert.verdict and d["grade"] in {"proved-interval", "none"}
    assert cert.level >= 0.0 and math.isfinite(cert.level)


# --------------------------------------------------------------------------------------------- 8. box budget
#: Boxes of the reproducibility tests: N = 2 straight proves level 1.3997e-6 with them (about 4 s).
SMALL_BOX_BUDGET = 20_000


@pytest.fixture(scope="module")
def boxed_certificates():
    """N = 2 straight, a 20 000-box budget, on one worker and on two (the wall-time limit far away)."""
    return {w: certify.certify(_cfg(), "ct", 0.0, settings=ProofSettings(budget_s=600.0, max_boxes=SMALL_BOX_BUDGET,
                                                                            workers=w))
            for w in (1, 2)}


def test_box_budget_gives_the_same_certificate_on_one_worker_and_two(boxed_certificates):
    """With ``max_boxes`` the search stops at exactly that many boxes and the certificate does not depend on the
    worker count: the same level (bit for bit), boxes, verdict and counterexample bracket."""
    one, two = boxed_certificates[1], boxed_certificates[2]
    for c in (one, two):
        assert c.boxes_searched == SMALL_BOX_BUDGET
        assert c.budget == {"max_boxes": SMALL_BOX_BUDGET, "budget_s": 600.0, "stopped_by": "boxes",
                            "reproducible": True}
        assert c.grade == "proved-interval" and c.level > 0.0
    assert one.level == two.level
    assert (one.boxes_proved, one.boxes_left, one.verdict) == (two.boxes_proved, two.boxes_left, two.verdict)
    assert one.witness_V == two.witness_V
    d = one.to_dict()
    assert d["budget"]["stopped_by"] == "boxes"


def test_box_budget_binds(boxed_certificates):
    """A check that can fail: twice the boxes prove a strictly larger level (were ``max_boxes`` ignored, or the
    search stopped by time, the two would not be ordered this way by construction)."""
    more = certify.certify(_cfg(), "ct", 0.0, settings=ProofSettings(budget_s=600.0, max_boxes=2 * SMALL_BOX_BUDGET,
                                                                        workers=2))
    assert more.boxes_searched == 2 * SMALL_BOX_BUDGET and more.budget["stopped_by"] == "boxes"
    assert more.level > boxed_certificates[2].level


def test_safety_time_limit_is_reported_as_not_reproducible(cubic_flow):
    """A box budget out of reach within the wall-time limit (N = 2 straight, 1 s, 1e8 boxes): the certificate
    says it was stopped by time and is not reproducible; a search that completes is."""
    cert = certify.certify(_cfg(), "ct", 0.0, settings=ProofSettings(budget_s=1.0, max_boxes=10**8, workers=1))
    assert cert.boxes_searched < 10**8
    assert cert.budget == {"max_boxes": 10**8, "budget_s": 1.0, "stopped_by": "time", "reproducible": False}
    pb, q = cubic_flow  # the default (no box budget) on a search that completes: nothing was cut short
    done = certify.certify_problem(pb, 1, level=0.95, settings=_quick(), quadratic=q)
    assert done.budget == {"max_boxes": 0, "budget_s": 5.0, "stopped_by": "complete", "reproducible": True}
