"""derivations.expansion: the sparse-polynomial expand is structurally equal to sympy's, and the chain with it.

The chain kinematics (derivations.kinematics) use :func:`expand_polynomial` and :func:`replace_even_powers`; a
derivation with the sympy references in their place must give the same expressions (``==``, the same trees),
with and without off-axle hitches and slip.
"""

from __future__ import annotations

import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import derivations.kinematics as kinematics
from derivations.expansion import expand_polynomial, replace_even_powers, replace_even_powers_by_sympy

X, Y, L = sp.symbols("x y L")
A = sp.Symbol("a", positive=True)
TH = sp.symbols("th0 th1", real=True)
ATOMS = [X, Y, L, A, sp.sin(TH[0]), sp.cos(TH[0]), sp.cos(TH[1]), sp.tan(Y), sp.pi]


def _polys():
    leaf = st.one_of(st.sampled_from(ATOMS), st.integers(-3, 3).map(sp.Integer),
                     st.fractions(max_denominator=4).map(lambda f: sp.Rational(f.numerator, f.denominator)))
    return st.recursive(leaf, lambda kids: st.one_of(
        st.lists(kids, min_size=2, max_size=3).map(lambda a: sp.Add(*a)),
        st.lists(kids, min_size=2, max_size=3).map(lambda a: sp.Mul(*a)),
        st.tuples(kids, st.integers(0, 3)).map(lambda t: t[0] ** t[1]),
        st.sampled_from([X, Y, L, A, sp.cos(TH[0])]).map(lambda g: 1 / g)), max_leaves=12)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_polys())
def test_expand_polynomial_equals_sympy_expand(e):
    """Polynomials with integer powers (negative ones on atoms): the same tree as sympy.expand."""
    assert expand_polynomial(e) == sp.expand(e)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_polys())
def test_replace_even_powers_equals_sympy(e):
    bases = {sp.cos(TH[0]): 1 - sp.sin(TH[0]) ** 2, sp.cos(TH[1]): 1 - sp.sin(TH[1]) ** 2}
    assert replace_even_powers(e, bases) == replace_even_powers_by_sympy(e, bases)


def test_outside_the_polynomial_class_falls_back_to_sympy():
    """Non-integer powers, floats, exp, unexpanded function arguments."""
    for e in [sp.sqrt(X) * (X + 1), 0.5 * X * (X + Y), sp.exp(X + Y) * (X + 1),
              sp.sin(X * (Y + 1)) * (X + 1), X ** sp.Rational(3, 2) * (1 + X)]:
        assert expand_polynomial(e) == sp.expand(e), e


def test_a_negative_power_of_a_sum_is_kept_as_one_factor():
    """Not sympy's tree (it merges and expands the denominators), the same value."""
    e = (X + Y) ** -2 * (L + 1) / L
    fast = expand_polynomial(e)
    assert fast == L * (X + Y) ** -2 / L + (X + Y) ** -2 / L and fast != sp.expand(e)
    assert sp.simplify(fast - e) == 0


def test_denominators_reduce_as_in_the_chain():
    """The tractor's 1/(sin^2 + cos^2) becomes 1 under cos^2 -> 1 - sin^2, inside the denominator too."""
    s, c = sp.sin(TH[0]), sp.cos(TH[0])
    e = (X * c + L * s) / (s ** 2 + c ** 2) * (c + Y) / L
    bases = {c: 1 - s ** 2}
    assert replace_even_powers(e, bases) == replace_even_powers_by_sympy(e, bases)
    assert replace_even_powers(e, bases) == replace_even_powers_by_sympy((X * c + L * s) * (c + Y) / L, bases)


def test_a_check_that_can_fail():
    """A wrong generator (cos read as sin) is caught by the comparison the tests above make."""
    e = (sp.cos(TH[0]) + X) ** 2
    wrong = expand_polynomial(e.xreplace({sp.cos(TH[0]): sp.sin(TH[0])}))
    assert wrong != sp.expand(e)


@pytest.mark.parametrize(("N", "offsets", "slip"), [(1, False, False), (2, False, False), (3, False, False),
                                                    (2, True, False), (2, False, True), (2, True, True),
                                                    (3, True, True)])
def test_chain_with_fast_expansion_equals_sympy_chain(monkeypatch, N, offsets, slip):
    """The derived chain is the same tree with the sparse expansion as with sympy's (kinematics' own fields)."""
    fast = kinematics._derive_chain.__wrapped__(N, offsets, slip)
    monkeypatch.setattr(kinematics, "expand_polynomial", sp.expand)
    monkeypatch.setattr(kinematics, "replace_even_powers",
                        lambda e, bases, rename=None: replace_even_powers_by_sympy(e.xreplace(rename), bases))
    ref = kinematics._derive_chain.__wrapped__(N, offsets, slip)
    for field in ("heading_rates", "velocities", "psi", "state"):
        assert getattr(fast, field) == getattr(ref, field), field
    assert fast.rhs == ref.rhs
    assert all(p == q for p, q in zip(fast.positions, ref.positions))
