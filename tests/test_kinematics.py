"""Symbolic identities: the derived chain kinematics are the paper's Eqs. (2)-(12)."""

from __future__ import annotations

import pytest
import sympy as sp

from derivations.kinematics import derive_chain


def _zero(expr: sp.Expr) -> bool:
    return sp.simplify(sp.expand_trig(expr)) == 0


def test_n2_is_eqs_2_to_12():
    k = derive_chain(2)
    th0, th1, th2 = k.theta
    v0, L0, L1, L2, delta = k.v0, k.L[0], k.L[1], k.L[2], k.delta
    psi1, psi2 = th0 - th1, th1 - th2
    # Eqs. (2)-(4): tractor
    assert _zero(k.rhs[0] - v0 * sp.cos(th0))
    assert _zero(k.rhs[1] - v0 * sp.sin(th0))
    assert _zero(k.rhs[2] - v0 / L0 * sp.tan(delta))
    # Eqs. (5)-(6): velocity propagation
    assert _zero(k.velocities[1] - v0 * sp.cos(psi1))
    assert _zero(k.velocities[2] - v0 * sp.cos(psi1) * sp.cos(psi2))
    # Eqs. (7)-(8): heading rates
    assert _zero(k.heading_rates[1] - v0 / L1 * sp.sin(psi1))
    assert _zero(k.heading_rates[2] - v0 * sp.cos(psi1) / L2 * sp.sin(psi2))
    # Eqs. (9)-(10): trailer axle velocities are v_i along their headings
    for i in (1, 2):
        # d/dt of the rebuilt position, by the chain rule through the state derivatives
        p = k.positions[i]
        pdot = sp.Matrix([sum(sp.diff(c, q) * f for q, f in zip(k.state, k.rhs)) for c in p])
        assert _zero(pdot[0] - k.velocities[i] * sp.cos(k.theta[i]))
        assert _zero(pdot[1] - k.velocities[i] * sp.sin(k.theta[i]))
    # Eqs. (11)-(12): hitch angles
    assert k.psi == (psi1, psi2)
    # rigid lengths: |p_{i-1} - p_i| = L_i
    for i in (1, 2):
        d = k.positions[i - 1] - k.positions[i]
        assert _zero(d.dot(d) - k.L[i] ** 2)


@pytest.mark.parametrize("N", [1, 2, 3, 4])
def test_general_recursion(N):
    """theta_i' = (v_{i-1}/L_i) sin psi_i and v_i = v_{i-1} cos psi_i for every stage."""
    k = derive_chain(N)
    v_prev = k.v0
    for i in range(1, N + 1):
        psi = k.theta[i - 1] - k.theta[i]
        assert _zero(k.heading_rates[i] - v_prev / k.L[i] * sp.sin(psi))
        assert _zero(k.velocities[i] - v_prev * sp.cos(psi))
        v_prev = k.velocities[i]


def test_no_slip_holds_for_every_axle():
    """The derived motion satisfies each axle's no-slip constraint identically (N = 3)."""
    k = derive_chain(3)
    for i in range(1, 4):
        p = k.positions[i]
        pdot = sp.Matrix([sum(sp.diff(c, q) * f for q, f in zip(k.state, k.rhs)) for c in p])
        lateral = -sp.sin(k.theta[i]) * pdot[0] + sp.cos(k.theta[i]) * pdot[1]
        assert _zero(lateral)


def test_rejects_bad_N():
    with pytest.raises(ValueError, match="N = 0"):
        derive_chain(0)


def test_one_memo_entry_per_model():
    """derive_chain(2), derive_chain(2, False) and derive_chain(2, offsets=False, slip=False) are one derivation
    (lru_cache keyed on the spelling derived the N = 6 chain twice per process)."""
    assert derive_chain(2) is derive_chain(2, False) is derive_chain(2, offsets=False, slip=False)
    assert derive_chain(2, True) is not derive_chain(2)


def test_fast_unevaluated_minmax_is_sympys():
    """Every Min/Max of the saturated N = 2 closed loop, rebuilt by the linear-time constructor from its arguments in
    reverse order, has sympy's argument order (the unevaluated constructor sorts them); ties fall back to sympy."""
    from derivations.bsrvh import _minmax_unevaluated
    from derivations.closed_loop import closed_loop

    c = closed_loop(2, feedforward=True)
    nodes = {n for e in [*c.f_sat, *c.ratios] for n in sp.preorder_traversal(e) if isinstance(n, (sp.Min, sp.Max))}
    assert len(nodes) >= 6  # the N = 2 loop: Eq. (17) per trailer, the steering, the ratios
    for n in nodes:
        args = list(n.args[::-1])
        fast = _minmax_unevaluated(n.func, args, {})
        assert fast.args == n.func(*args, evaluate=False).args == n.args
    x, y = sp.symbols("x y")
    assert _minmax_unevaluated(sp.Max, [y, x], {}).args == sp.Max(y, x, evaluate=False).args  # a tie: sympy's
    # the check can fail: the arguments left in the given (reversed) order are not sympy's order
    n = max(nodes, key=lambda m: len(m.args))
    assert sp.Expr.__new__(n.func, *n.args[::-1]).args != n.args
