"""Rigorous evaluation of a tape in arb ball arithmetic (python-flint): the prover's proof.

:func:`evaluate` is the one-box counterpart of :func:`analysis.roa.interval.floatbox.evaluate`, with
arb balls (python-flint's binding of the Arb library, ``flint.arb``) instead of float bounds. Arb is
the reference for rigorous real arithmetic: every operation, including ``sin``, ``cos``, ``tan``,
``atan``, ``asin``, ``atan2`` and ``sqrt``, returns a ball that contains the exact result for every
point of its argument balls (Johansson, "Arb: efficient arbitrary-precision midpoint-radius interval
arithmetic", IEEE Trans. Computers 66(8), 2017), and an operation outside its domain returns a
non-finite ball. A proof in this module therefore depends on no floating-point rounding and on no
libm accuracy claim.

Non-smooth nodes follow the float filter: ``min``/``max`` take the union of the gradients of every
argument that can be the extremum in the box (the enclosure of Clarke's generalised gradient),
``abs`` the gradient ball ``[-1, 1]`` across 0, ``wrap(u)`` is ``u`` where ``|u| < pi`` is proved and
the whole of ``[-pi, pi]`` with an infinite gradient otherwise.

Examples
--------
>>> import sympy as sp
>>> from flint import arb
>>> from analysis.roa.interval.tape import build_tape
>>> x = sp.Symbol("x")
>>> (v, g), = evaluate(build_tape([sp.atan(x) ** 2], [x], []), [arb(0.5, 0.01)], [])
>>> bool(v.contains(arb(0.5).atan() ** 2)), bool(g[0].contains(2 * arb(0.5).atan() / (1 + arb(0.25))))
(True, True)
"""

from __future__ import annotations

from flint import arb

from .tape import Tape

__all__ = ["ball", "evaluate", "ONE_BALL"]

#: The ball ``[-1, 1]``.
ONE_BALL = arb(0, 1)
_NAN = arb.nan()  # an unknown gradient: every bound built on it is NaN and fails


def ball(lo: float, hi: float) -> arb:
    """The smallest arb ball containing the closed interval ``[lo, hi]`` of two floats (exact endpoints)."""
    return arb(lo).union(arb(hi))


_HALF_PI = arb.pi() / 2


def _ends(fun, x: arb, increasing: bool) -> arb:
    """A monotone ``fun`` over the ball ``x`` from its two endpoints (tighter than arb's mid-radius
    enclosure ``fun(m) +- r max|fun'|`` when the radius is not small against the curvature scale)."""
    if x.rad() == 0:
        return fun(x)
    a, b = fun(x.lower()), fun(x.upper())
    lo, hi = (a, b) if increasing else (b, a)
    return lo.lower().union(hi.upper())


def _sin(x: arb) -> arb:
    if abs(x) < _HALF_PI:  # increasing on (-pi/2, pi/2)
        return _ends(arb.sin, x, True).intersection(x.sin())
    return x.sin()


def _cos(x: arb) -> arb:
    c = x.cos()
    if x > 0 and x < arb.pi():
        return _ends(arb.cos, x, False).intersection(c)
    if x < 0 and x > -arb.pi():
        return _ends(arb.cos, x, True).intersection(c)
    if abs(x) < _HALF_PI:  # across 0: the maximum 1 is inside
        e = _ends(arb.cos, x, True).union(_ends(arb.cos, x, False))
        return e.union(arb(1)).intersection(c)
    return c


def _scale(s, g):
    return None if g is None else [s * gi for gi in g]


def _add(g, h):
    if g is None:
        return h
    if h is None:
        return g
    return [a + b for a, b in zip(g, h)]


def _ipow(x: arb, k: int) -> arb:
    """``x**k`` for an integer ``k`` by products (python-flint's ``**`` is NaN on a ball holding 0)."""
    if k < 0:
        return 1 / _ipow(x, -k)
    if k == 0:
        return arb(1)
    base = abs(x) if k % 2 == 0 else x
    a = abs(x)
    out = base
    for _ in range(k - 1):
        out = out * a
    return out


def evaluate(tape: Tape, state: list, params: list, grad: bool = True, force: dict | None = None,
             kinks: list | None = None) -> list:
    """Balls of every output of ``tape`` over the box ``state`` (list of arb) at ``params`` (list of arb or float).

    Returns
    -------
    list of tuple
        Per output ``(value, gradient)``; the gradient is a list of ``n_state`` balls (zeros where the
        output does not depend on the state), or None when ``grad`` is False.

    ``force`` and ``kinks`` as in :func:`analysis.roa.interval.floatbox.evaluate` (``kinks`` is a list
    that receives the state-dependent ``min``/``max`` nodes whose extremum is not certain).
    """
    n = tape.n_state
    pi = arb.pi()
    zero = arb(0)
    V: list = [None] * len(tape.nodes)
    G: list = [None] * len(tape.nodes)
    for k, nd in enumerate(tape.nodes):
        op, a = nd.op, nd.args
        g = None
        if op == "var":
            if nd.data < n:
                V[k] = state[nd.data]
                if grad:
                    g = [arb(1) if j == nd.data else zero for j in range(n)]
            else:
                V[k] = arb(params[nd.data - n])
        elif op == "num":
            V[k] = arb(nd.data.numerator) / nd.data.denominator
        elif op == "pi":
            V[k] = pi
        elif op == "add":
            v = V[a[0]]
            for j in a[1:]:
                v = v + V[j]
            V[k] = v
            if grad:
                for j in a:
                    g = _add(g, G[j])
        elif op == "mul":
            v = V[a[0]]
            g = G[a[0]] if grad else None
            for j in a[1:]:
                if grad:
                    g = _add(_scale(V[j], g), _scale(v, G[j]))
                v = v * V[j]
            V[k] = v
        elif op == "pow":
            x, q = V[a[0]], nd.data
            if isinstance(q, int):
                V[k] = _ipow(x, q)
                if grad and G[a[0]] is not None:
                    g = _scale(q * _ipow(x, q - 1), G[a[0]])
            else:
                s = x.sqrt()
                V[k] = s if q > 0 else 1 / s
                if grad and G[a[0]] is not None:
                    g = _scale(1 / (2 * s) if q > 0 else -1 / (2 * s * x), G[a[0]])
        elif op == "sin":
            x = V[a[0]]
            V[k] = _sin(x)
            g = _scale(_cos(x), G[a[0]]) if grad else None
        elif op == "cos":
            x = V[a[0]]
            V[k] = _cos(x)
            g = _scale(-_sin(x), G[a[0]]) if grad else None
        elif op == "tan":
            x = V[a[0]]
            V[k] = x.tan()
            g = _scale(1 + V[k] * V[k], G[a[0]]) if grad else None
        elif op == "atan":
            x = V[a[0]]
            V[k] = _ends(arb.atan, x, True).intersection(x.atan())
            g = _scale(1 / (1 + abs(x) * abs(x)), G[a[0]]) if grad else None
        elif op == "asin":
            x = V[a[0]]
            V[k] = x.asin() if not (x.is_finite() and abs(x) < 1) else _ends(arb.asin, x, True).intersection(x.asin())
            g = _scale(1 / (1 - abs(x) * abs(x)).sqrt(), G[a[0]]) if grad else None
        elif op == "abs":
            x = V[a[0]]
            V[k] = abs(x)
            if grad:
                s = arb(1) if x > 0 else (arb(-1) if x < 0 else ONE_BALL)
                g = _scale(s, G[a[0]])
        elif op == "wrap":
            x = V[a[0]]
            if abs(x) < pi:
                V[k], g = x, G[a[0]]
            else:
                V[k] = arb(0).union(pi).union(-pi)
                g = None if G[a[0]] is None else [_NAN] * n
        elif op == "atan2":
            y, x = V[a[0]], V[a[1]]
            V[k] = arb.atan2(y, x)
            if grad and (G[a[0]] is not None or G[a[1]] is not None):
                den = x * x + y * y
                g = _scale(1 / den, _add(_scale(x, G[a[0]]), _scale(-y, G[a[1]])))
        elif op in ("min", "max") and force is not None and k in force:
            V[k], g = V[a[force[k]]], (G[a[force[k]]] if grad else None)
        elif op in ("min", "max"):
            vals = [V[j] for j in a]
            is_min = op == "min"
            v = vals[0]
            for w in vals[1:]:
                v = v.min(w) if is_min else v.max(w)
            V[k] = v
            if grad:
                grads = [G[j] for j in a]
                if any(gg is not None for gg in grads):
                    # argument j can attain the extremum unless it is certainly beaten by another one
                    cand = [j for j, w in enumerate(vals)
                            if not any((vals[i] < w) if is_min else (vals[i] > w) for i in range(len(vals)) if i != j)]
                    if kinks is not None and len(cand) > 1 and not nd.const:
                        kinks.append(k)
                    hull = None
                    for j in cand:
                        gj = grads[j] if grads[j] is not None else [zero] * n
                        hull = gj if hull is None else [p.union(q) for p, q in zip(hull, gj)]
                    g = hull
        else:  # pragma: no cover
            raise ValueError(f"unknown tape op {op}")
        if grad:
            G[k] = g
    out = []
    for o in tape.outputs:
        g = G[o] if grad else None
        if grad and g is None:
            g = [zero] * n
        out.append((V[o], g))
    return out
