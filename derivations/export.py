"""Compiled artefacts from the sympy derivations: a sympy -> CasADi converter and lambdify helpers.

The converter walks the sympy expression tree once and builds the same graph out of CasADi
operations, so a CasADi model is *the* derivation, not a re-typed copy of it. Supported nodes:
numbers (integers, rationals, floats, ``pi``, ``E``), symbols (looked up in a mapping), ``Add``,
``Mul``, ``Pow``, ``sin``, ``cos``, ``tan``, ``asin``, ``acos``, ``atan``, ``atan2``, ``exp``,
``log``, ``Abs``, ``sign``, ``Min`` (-> ``fmin``) and ``Max`` (-> ``fmax``). Anything else raises
``TypeError`` naming the node, so an unsupported construct is never silently mistranslated.

Shared sub-expressions are converted once (memoised on the sympy node), so the CasADi graph keeps
the sharing of the sympy tree.

This module imports only sympy, numpy and (lazily, inside :func:`to_casadi`) casadi; it never
imports :mod:`analysis`.

Examples
--------
>>> import sympy as sp
>>> x, y = sp.symbols("x y")
>>> f = lambdify_numpy((x, y), sp.Min(sp.Max(x, -1), 1) + sp.atan2(y, 1))
>>> float(f(3.0, 0.0))
1.0
"""

from __future__ import annotations

import functools
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import sympy as sp

__all__ = ["lambdify_numpy", "lambdify_matrix", "to_casadi", "NUMPY_MODULES"]


def _fold(op: Callable, args: Sequence) -> Any:
    return functools.reduce(op, args)


#: Extra lambdify translations: element-wise, n-ary ``Min``/``Max`` (sympy's default reduces an array).
NUMPY_MODULES: list = [{"Min": lambda *a: _fold(np.minimum, a), "Max": lambda *a: _fold(np.maximum, a)}, "numpy"]


def lambdify_numpy(args: Sequence[sp.Symbol], expr: Any) -> Callable:
    """``sympy.lambdify`` with element-wise ``Min``/``Max`` (so saturations broadcast over arrays).

    Parameters
    ----------
    args : sequence of sympy.Symbol
        Positional arguments of the compiled function, in order.
    expr : sympy expression, Matrix or sequence
        What to evaluate.

    Returns
    -------
    callable
        ``f(*values)`` with numpy semantics.
    """
    # use_imps=False: no implemented_function is used, and the search for one walks the expression as a tree, not
    # a DAG (exponential in the depth of a shared-subexpression law: it did not finish in 10 minutes at N = 8)
    return sp.lambdify(tuple(args), expr, modules=NUMPY_MODULES, cse=True, use_imps=False)


def lambdify_matrix(args: Sequence[sp.Symbol], mat: sp.Matrix) -> Callable[..., np.ndarray]:
    """Compile a sympy Matrix to ``f(*values) -> numpy.ndarray`` (float64, the matrix's shape)."""
    f = lambdify_numpy(args, mat)
    shape = mat.shape

    def call(*values: float) -> np.ndarray:
        return np.asarray(f(*values), dtype=np.float64).reshape(shape)

    return call


def to_casadi(expr: Any, symbols: Mapping[sp.Symbol, Any], memo: dict | None = None) -> Any:
    """Convert a sympy expression (or Matrix) into a CasADi expression.

    Parameters
    ----------
    expr : sympy.Expr or sympy.Matrix
        The expression. A Matrix becomes a dense CasADi matrix of the same shape.
    symbols : mapping
        sympy Symbol -> CasADi expression (SX/MX) or float. Every free symbol of ``expr`` must be
        present.
    memo : dict, optional
        Conversion cache shared between calls (pass the same dict to keep sub-expression sharing
        across several expressions built from one derivation).

    Returns
    -------
    casadi.SX or casadi.MX or float

    Raises
    ------
    KeyError
        A free symbol has no entry in ``symbols``.
    TypeError
        The tree contains a node this converter does not know.

    Examples
    --------
    >>> import casadi as ca
    >>> x = sp.Symbol("x")
    >>> X = ca.SX.sym("X")
    >>> f = ca.Function("f", [X], [to_casadi(sp.Min(sp.Max(x**2, -1), 1) * sp.sin(x), {x: X})])
    >>> bool(round(float(f(0.5)), 12) == round(0.25 * np.sin(0.5), 12))
    True
    """
    import casadi as ca

    cache: dict = {} if memo is None else memo
    if isinstance(expr, sp.MatrixBase):
        rows = [[_convert(expr[i, j], symbols, cache, ca) for j in range(expr.cols)] for i in range(expr.rows)]
        return ca.vertcat(*[ca.horzcat(*r) for r in rows])
    return _convert(sp.sympify(expr), symbols, cache, ca)


_UNARY = {
    sp.sin: "sin", sp.cos: "cos", sp.tan: "tan", sp.asin: "asin", sp.acos: "acos", sp.atan: "atan",
    sp.exp: "exp", sp.log: "log", sp.Abs: "fabs", sp.sign: "sign",
}


def _convert(e: sp.Basic, symbols: Mapping, cache: dict, ca: Any) -> Any:
    hit = cache.get(e)
    if hit is not None:
        return hit
    out = _convert_node(e, symbols, cache, ca)
    cache[e] = out
    return out


def _convert_node(e: sp.Basic, symbols: Mapping, cache: dict, ca: Any) -> Any:
    if e.is_Symbol:
        if e not in symbols:
            raise KeyError(f"to_casadi: no value for symbol {e}")
        return symbols[e]
    if e.is_Number or e in (sp.pi, sp.E):
        return float(e)
    args = e.args
    if e.is_Add:
        parts = [_convert(a, symbols, cache, ca) for a in args]
        return _fold(lambda a, b: a + b, parts)
    if e.is_Mul:
        parts = [_convert(a, symbols, cache, ca) for a in args]
        return _fold(lambda a, b: a * b, parts)
    if e.is_Pow:
        base = _convert(args[0], symbols, cache, ca)
        ex = args[1]
        if ex == -1:
            return 1.0 / base
        if ex == sp.Rational(1, 2):
            return ca.sqrt(base)
        if ex == sp.Rational(-1, 2):
            return 1.0 / ca.sqrt(base)
        if ex.is_Integer and 2 <= int(ex) <= 4:
            return _fold(lambda a, b: a * b, [base] * int(ex))
        return base ** _convert(ex, symbols, cache, ca)
    if isinstance(e, sp.atan2):
        return ca.atan2(_convert(args[0], symbols, cache, ca), _convert(args[1], symbols, cache, ca))
    if isinstance(e, (sp.Min, sp.Max)):
        op = ca.fmin if isinstance(e, sp.Min) else ca.fmax
        return _fold(op, [_convert(a, symbols, cache, ca) for a in args])
    for fn, name in _UNARY.items():
        if isinstance(e, fn):
            return getattr(ca, name)(_convert(args[0], symbols, cache, ca))
    raise TypeError(f"to_casadi: unsupported sympy node {type(e).__name__} in {e}")

