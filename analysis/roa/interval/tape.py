"""A sympy expression as a straight-line program ("tape") of elementary operations, for interval evaluation.

The region-of-attraction prover (:mod:`analysis.roa.interval.prove`) evaluates the closed loop of
:mod:`derivations.closed_loop` *as derived*: every ``sin``, ``atan``, ``asin``, ``atan2`` and
``Min``/``Max`` saturation is kept. This module turns a list of sympy expressions into a tape that the
two interval back-ends walk, the vectorised float filter (:mod:`~analysis.roa.interval.floatbox`) and
the rigorous arb re-proof (:mod:`~analysis.roa.interval.arbbox`), so that both evaluate one program.

Nodes (``op``, ``args``, ``data``):

- ``var`` (input ``k``), ``num`` (an exact rational ``p/q``), ``pi``;
- ``add``, ``mul`` (n-ary), ``pow`` (integer exponent, or ``1/2`` and ``-1/2``);
- ``sin``, ``cos``, ``tan``, ``atan``, ``asin``, ``abs``, ``atan2(y, x)``, ``min``, ``max`` (n-ary);
- ``wrap(u)``: the pattern ``atan2(sin u, cos u)`` of Eq. (1), the angle wrap, recognised so that it is
  evaluated as ``u`` wherever ``u`` lies in ``(-pi, pi)`` (where it *is* ``u``) instead of through
  three enclosures that each widen.

No floating-point constant is created: numbers stay exact rationals, and the numeric parameters are
inputs (thin intervals holding the configuration's binary64 values), so the program proved is exactly
the derived loop at those values. Nodes that depend on the parameters only are flagged ``const`` so
the back-ends compute them once per evaluation and carry no gradient for them.

Examples
--------
>>> import sympy as sp
>>> x, a = sp.symbols("x a")
>>> t = build_tape([sp.atan2(sp.sin(x), sp.cos(x)) + a * x ** 2], [x], [a])
>>> [n.op for n in t.nodes]
['var', 'var', 'pow', 'mul', 'wrap', 'add']
>>> t.nodes[4].const, t.nodes[1].const
(False, True)
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import sympy as sp

__all__ = ["Node", "Tape", "build_tape"]

_UNARY = {sp.sin: "sin", sp.cos: "cos", sp.tan: "tan", sp.atan: "atan", sp.asin: "asin", sp.Abs: "abs"}


@dataclass(frozen=True)
class Node:
    """One tape entry: operation, argument node indices, data (input index, rational or exponent)."""

    op: str
    args: tuple[int, ...] = ()
    data: object = None
    const: bool = False


@dataclass(frozen=True)
class Tape:
    """A straight-line program.

    Attributes
    ----------
    nodes : tuple of Node
        In evaluation order.
    outputs : tuple of int
        Node index of each output expression.
    n_state : int
        Inputs ``0 .. n_state - 1`` are the state (the differentiation variables); the rest are parameters.
    n_inputs : int
    """

    nodes: tuple[Node, ...]
    outputs: tuple[int, ...]
    n_state: int
    n_inputs: int

    def __len__(self) -> int:
        return len(self.nodes)


def _split_trig(e, kind):
    """``e = c * kind(u)`` with exactly one ``kind`` factor: ``(u, c)``, else None."""
    if isinstance(e, kind):
        return e.args[0], sp.S.One
    if isinstance(e, sp.Mul):
        hits = [a for a in e.args if isinstance(a, kind)]
        if len(hits) == 1:
            return hits[0].args[0], sp.Mul(*[a for a in e.args if a is not hits[0]])
    return None


def _unit_factor(c, u) -> bool:
    """``c`` is 1 or ``(sin(u)^2 + cos(u)^2)^(-1/2)`` (which is 1): a factor that changes no angle."""
    if c == 1:
        return True
    return (isinstance(c, sp.Pow) and c.exp == sp.Rational(-1, 2)
            and sp.expand(c.base - sp.sin(u) ** 2 - sp.cos(u) ** 2) == 0)


def _wrap_argument(y, x):
    """``u`` (or ``-u``) when ``atan2(y, x)`` is Eq. (1)'s ``wrap``: ``y = +-c sin u``, ``x = c cos u``, ``c`` a unit factor.

    sympy rewrites ``wrap(-u)`` as ``atan2(-sin u, cos u)`` and ``sin(wrap(u))`` as ``sin u / sqrt(sin^2 u +
    cos^2 u)``; both are recognised, so that the angle is evaluated as itself.
    """
    sy, cx = _split_trig(y, sp.sin), _split_trig(x, sp.cos)
    if sy is None or cx is None or sy[0] != cx[0]:
        return None
    u, c_y, c_x = sy[0], sy[1], cx[1]
    if not _unit_factor(c_x, u):
        return None
    if c_y == c_x:
        return u
    if c_y == -c_x:
        return -u
    return None


def build_tape(exprs, state: list, params: list) -> Tape:
    """Tape of ``exprs`` in the inputs ``state`` (differentiated) and ``params`` (held fixed).

    Raises
    ------
    ValueError
        For a free symbol that is not an input, a float constant, or an unsupported function.
    """
    inputs = list(state) + list(params)
    index = {s: k for k, s in enumerate(inputs)}
    nodes: list[Node] = []
    memo: dict = {}

    def push(op, args=(), data=None):
        const = all(nodes[a].const for a in args) if args else (op in ("num", "pi"))
        if op == "var":
            const = data >= len(state)
        key = (op, args, data)
        if key in memo:
            return memo[key]
        nodes.append(Node(op, tuple(args), data, const))
        memo[key] = len(nodes) - 1
        return memo[key]

    for k in range(len(inputs)):
        push("var", (), k)
    cache: dict = {}

    def rec(e):
        hit = cache.get(e)
        if hit is not None:
            return hit
        out = _node(e)
        cache[e] = out
        return out

    def _node(e):
        if e in index:
            return push("var", (), index[e])
        if e.is_Symbol:
            raise ValueError(f"free symbol {e} is not an input of the tape")
        if e is sp.pi:
            return push("pi")
        if e.is_Rational:
            return push("num", (), Fraction(int(e.p), int(e.q)))
        if e.is_Float:
            raise ValueError(f"float constant {e} in the expression: the tape keeps numbers exact")
        if isinstance(e, sp.Add):
            return push("add", tuple(rec(a) for a in e.args))
        if isinstance(e, sp.Mul):
            return push("mul", tuple(rec(a) for a in e.args))
        if isinstance(e, sp.Pow):
            b, q = e.args
            if q.is_Integer:
                return push("pow", (rec(b),), int(q))
            if q in (sp.Rational(1, 2), sp.Rational(-1, 2)):
                return push("pow", (rec(b),), Fraction(int(q.p), int(q.q)))
            raise ValueError(f"unsupported power {e}")
        if isinstance(e, sp.atan2):
            y, x = e.args
            u = _wrap_argument(y, x)
            if u is not None:
                return push("wrap", (rec(u),))
            return push("atan2", (rec(y), rec(x)))
        if isinstance(e, (sp.Min, sp.Max)):
            return push("min" if isinstance(e, sp.Min) else "max", tuple(rec(a) for a in e.args))
        name = _UNARY.get(e.func)
        if name is not None:
            return push(name, (rec(e.args[0]),))
        raise ValueError(f"unsupported function {e.func} in {e}")

    outs = tuple(rec(sp.sympify(e)) for e in exprs)
    return Tape(nodes=tuple(nodes), outputs=outs, n_state=len(state), n_inputs=len(inputs))
