"""Vectorised interval arithmetic with first-order forward differentiation: the prover's fast filter.

:func:`evaluate` walks a :class:`~analysis.roa.interval.tape.Tape` over a batch of boxes at once
(numpy arrays of lower and upper bounds), and returns an enclosure of every output and, on request,
of its gradient with respect to the state over each box: the interval Jacobian of the mean-value form.

Soundness. Every ``+ - * /`` and ``sqrt`` result is rounded outward by one unit in the last place
(``numpy.nextafter``); IEEE 754 rounds these operations to nearest, within half a unit, so the
enclosure holds. The elementary functions (``sin``, ``cos``, ``tan``, ``atan``, ``asin``) are widened
by 2^-46 relative plus 2^-1060 absolute, far beyond the few-ulp errors of any libm, but the C
library gives no written guarantee, so this back-end is only the *filter*: every box it accepts is
proved again in arb (:mod:`~analysis.roa.interval.arbbox`), and only that proof counts.

Non-smooth nodes. ``min``/``max`` take the hull of the gradients of every argument that can be the
extremum somewhere in the box, ``abs`` the gradient ``[-1, 1]`` where the box straddles 0: enclosures
of Clarke's generalised gradient, so that Lebourg's mean-value theorem ``f(y) - f(x) in
<df(u), y - x>`` holds across a saturation kink.

Outside a function's domain (``asin`` beyond [-1, 1], ``sqrt`` of a negative, a division by an
interval holding 0, ``wrap`` beyond (-pi, pi)) the enclosure is the whole real line, which no proof
accepts.

Examples
--------
>>> import sympy as sp
>>> from analysis.roa.interval.tape import build_tape
>>> x = sp.Symbol("x")
>>> t = build_tape([sp.sin(x) * x], [x], [])
>>> (lo, hi, glo, ghi), = evaluate(t, np.array([[0.1]]), np.array([[0.2]]), np.empty(0))
>>> bool(lo[0] <= 0.1 * math.sin(0.1) and math.sin(0.2) * 0.2 <= hi[0])
True
>>> bool(glo[0, 0] <= math.sin(0.1) + 0.1 * math.cos(0.1))
True
"""

from __future__ import annotations

import math

import numpy as np

from .tape import Tape

__all__ = ["evaluate", "imul", "iadd", "isq"]

_INF = np.inf
_REL = 2.0 ** -46
_ABS = 2.0 ** -1060
_PI_LO, _PI_HI = np.nextafter(math.pi, 0.0), np.nextafter(math.pi, 4.0)  # float pi is below pi
_TWO_PI = 2.0 * math.pi


def _dn(a):
    return np.nextafter(a, -_INF)


def _up(a):
    return np.nextafter(a, _INF)


def _fix(lo, hi):
    """NaN bounds (0 * inf, inf - inf) become the whole line."""
    return np.where(np.isnan(lo), -_INF, lo), np.where(np.isnan(hi), _INF, hi)


def iadd(alo, ahi, blo, bhi):
    """``[a] + [b]``, outward rounded."""
    with np.errstate(invalid="ignore"):
        return _fix(_dn(alo + blo), _up(ahi + bhi))


def imul(alo, ahi, blo, bhi):
    """``[a] * [b]``, outward rounded (broadcasting)."""
    with np.errstate(invalid="ignore", over="ignore"):
        p1, p2, p3, p4 = alo * blo, alo * bhi, ahi * blo, ahi * bhi
        lo = np.minimum(np.minimum(p1, p2), np.minimum(p3, p4))
        hi = np.maximum(np.maximum(p1, p2), np.maximum(p3, p4))
    return _fix(_dn(lo), _up(hi))


def isq(alo, ahi):
    """``[a]^2``, tight (0 inside when ``[a]`` holds 0), outward rounded."""
    mlo = np.where((alo <= 0) & (ahi >= 0), 0.0, np.minimum(np.abs(alo), np.abs(ahi)))
    mhi = np.maximum(np.abs(alo), np.abs(ahi))
    with np.errstate(over="ignore"):
        return _dn(mlo * mlo), _up(mhi * mhi)


def _irecip(alo, ahi):
    bad = (alo <= 0) & (ahi >= 0)
    with np.errstate(divide="ignore"):
        lo, hi = _dn(1.0 / ahi), _up(1.0 / alo)
    return np.where(bad, -_INF, lo), np.where(bad, _INF, hi)


def _widen(lo, hi):
    return _dn(lo - (np.abs(lo) * _REL + _ABS)), _up(hi + (np.abs(hi) * _REL + _ABS))


def _contains_point(alo, ahi, offset):
    """Whether ``[a]`` may contain ``offset + 2 k pi`` for some integer k (conservative)."""
    k_lo = np.ceil((alo - offset) / _TWO_PI - 1e-9)
    k_hi = np.floor((ahi - offset) / _TWO_PI + 1e-9)
    return k_hi >= k_lo


def _isin_shift(alo, ahi, max_at, min_at, fun):
    with np.errstate(invalid="ignore"):
        flo, fhi = fun(alo), fun(ahi)
    lo, hi = _widen(np.minimum(flo, fhi), np.maximum(flo, fhi))
    wide = ~np.isfinite(alo) | ~np.isfinite(ahi) | (ahi - alo >= _TWO_PI)
    hi = np.where(wide | _contains_point(alo, ahi, max_at), 1.0, np.minimum(hi, 1.0))
    lo = np.where(wide | _contains_point(alo, ahi, min_at), -1.0, np.maximum(lo, -1.0))
    return lo, hi


def isin(alo, ahi):
    """``sin [a]``."""
    return _isin_shift(alo, ahi, 0.5 * math.pi, -0.5 * math.pi, np.sin)


def icos(alo, ahi):
    """``cos [a]``."""
    return _isin_shift(alo, ahi, 0.0, math.pi, np.cos)


def _imono(fun, alo, ahi, dom_lo=-_INF, dom_hi=_INF):
    ok = (alo >= dom_lo) & (ahi <= dom_hi)
    with np.errstate(invalid="ignore"):
        lo, hi = _widen(fun(np.where(ok, alo, 0.0)), fun(np.where(ok, ahi, 0.0)))
    return np.where(ok, lo, -_INF), np.where(ok, hi, _INF)


def _isqrt(alo, ahi):
    ok = alo >= 0
    lo, hi = _dn(np.sqrt(np.where(ok, alo, 0.0))), _up(np.sqrt(np.where(ok, ahi, 0.0)))
    return np.where(ok, np.maximum(lo, 0.0), -_INF), np.where(ok, hi, _INF)


def _ipow(alo, ahi, k):
    if k == 0:
        return np.ones_like(alo), np.ones_like(ahi)
    if k < 0:
        return _irecip(*_ipow(alo, ahi, -k))
    if k % 2 == 0:
        lo, hi = isq(alo, ahi)
        return _ipow(lo, hi, k // 2) if k > 2 else (lo, hi)
    lo, hi = alo, ahi
    for _ in range(k - 1):
        lo, hi = imul(lo, hi, alo, ahi)
    return lo, hi


def _gscale(slo, shi, g):
    """Interval scalar per box (B,) times an interval gradient (B, n)."""
    if g is None:
        return None
    return imul(slo[..., None], shi[..., None], g[0], g[1])


def _gadd(g, h):
    if g is None:
        return h
    if h is None:
        return g
    return iadd(g[0], g[1], h[0], h[1])


def _full(shape):
    return np.full(shape, -_INF), np.full(shape, _INF)


def _ambiguous(vals, out, is_min, batch) -> np.ndarray:
    """(B,) whether more than one argument can attain the extremum ``out`` in the box."""
    if is_min:
        cand = [np.broadcast_to(l <= out[1], (batch,)) for l, _ in vals]
    else:
        cand = [np.broadcast_to(h >= out[0], (batch,)) for _, h in vals]
    return np.sum(cand, axis=0) > 1


def _extremum(vals, grads, is_min, n_state, batch):
    """``min``/``max`` of intervals with the Clarke gradient hull (module docstring)."""
    los = [v[0] for v in vals]
    his = [v[1] for v in vals]
    if is_min:
        lo, hi = np.minimum.reduce(np.broadcast_arrays(*los)), np.minimum.reduce(np.broadcast_arrays(*his))
        cand = [l <= hi for l in los]  # arg k can be the minimum somewhere: its lower end is below the min's upper end
    else:
        lo, hi = np.maximum.reduce(np.broadcast_arrays(*los)), np.maximum.reduce(np.broadcast_arrays(*his))
        cand = [h >= lo for h in his]
    if all(g is None for g in grads):
        return (lo, hi), None
    glo = np.full((batch, n_state), _INF)
    ghi = np.full((batch, n_state), -_INF)
    zero = np.zeros((batch, n_state))
    for c, g in zip(cand, grads):
        gl, gh = (zero, zero) if g is None else g
        c2 = np.broadcast_to(np.asarray(c)[..., None] if np.ndim(c) else c, (batch, n_state))
        glo = np.where(c2, np.minimum(glo, gl), glo)
        ghi = np.where(c2, np.maximum(ghi, gh), ghi)
    return (lo, hi), (glo, ghi)


def evaluate(tape: Tape, lo: np.ndarray, hi: np.ndarray, params: np.ndarray, grad: bool = True,
             force: dict | None = None, kinks: dict | None = None) -> list:
    """Enclose every output of ``tape`` over boxes ``[lo, hi]`` (B, n_state) at parameter values ``params``.

    Returns
    -------
    list of tuple
        Per output ``(lo, hi, glo, ghi)``: value bounds (B,) and gradient bounds (B, n_state) (``None``
        when ``grad`` is False).

    ``force`` maps a ``min``/``max`` node to the argument position it returns (one smooth branch of the
    saturation); ``kinks``, when given, is filled with ``{node: (B,) bool}``, the boxes in which each
    state-dependent ``min``/``max`` node's extremum is not certain.
    """
    B, n = lo.shape
    params = np.asarray(params, dtype=float)
    V: list = [None] * len(tape.nodes)  # value (lo, hi)
    G: list = [None] * len(tape.nodes)  # gradient (glo, ghi) or None
    for k, nd in enumerate(tape.nodes):
        op, a = nd.op, nd.args
        g = None
        if op == "var":
            if nd.data < n:
                V[k] = (lo[:, nd.data], hi[:, nd.data])
                if grad:
                    e = np.zeros((B, n))
                    e[:, nd.data] = 1.0
                    g = (e, e)
            else:
                p = params[nd.data - n]
                V[k] = (np.array([p]), np.array([p]))
        elif op == "num":
            q = nd.data
            if q.denominator == 1 and abs(q.numerator) < 2 ** 53:
                V[k] = (np.array([float(q.numerator)]), np.array([float(q.numerator)]))
            else:
                f = q.numerator / q.denominator
                V[k] = (np.array([_dn(f)]), np.array([_up(f)]))
        elif op == "pi":
            V[k] = (np.array([_PI_LO]), np.array([_PI_HI]))
        elif op == "add":
            vlo, vhi = V[a[0]]
            for j in a[1:]:
                vlo, vhi = iadd(vlo, vhi, *V[j])
            V[k] = (vlo, vhi)
            if grad:
                for j in a:
                    g = _gadd(g, G[j])
        elif op == "mul":
            vlo, vhi = V[a[0]]
            g = G[a[0]] if grad else None
            for j in a[1:]:
                wlo, whi = V[j]
                if grad:
                    g = _gadd(_gscale(wlo, whi, g), _gscale(vlo, vhi, G[j]))
                vlo, vhi = imul(vlo, vhi, wlo, whi)
            V[k] = (vlo, vhi)
        elif op == "pow":
            xlo, xhi = V[a[0]]
            q = nd.data
            if isinstance(q, int):
                V[k] = _ipow(xlo, xhi, q)
                if grad and G[a[0]] is not None:
                    dlo, dhi = imul(*_ipow(xlo, xhi, q - 1), np.array([float(q)]), np.array([float(q)]))
                    g = _gscale(dlo, dhi, G[a[0]])
            else:
                s = _isqrt(xlo, xhi)
                V[k] = s if q > 0 else _irecip(*s)
                if grad and G[a[0]] is not None:
                    # d sqrt = 1 / (2 sqrt x); d x^-1/2 = -1 / (2 x^3/2)
                    two_s = imul(*s, np.array([2.0]), np.array([2.0]))
                    d = _irecip(*two_s) if q > 0 else imul(*_irecip(*imul(*two_s, *_ipow(xlo, xhi, 1))),
                                                             np.array([-1.0]), np.array([-1.0]))
                    g = _gscale(*d, G[a[0]])
        elif op in ("sin", "cos"):
            xlo, xhi = V[a[0]]
            V[k] = isin(xlo, xhi) if op == "sin" else icos(xlo, xhi)
            if grad and G[a[0]] is not None:
                if op == "sin":
                    g = _gscale(*icos(xlo, xhi), G[a[0]])
                else:
                    slo, shi = isin(xlo, xhi)
                    g = _gscale(-shi, -slo, G[a[0]])
        elif op == "tan":
            xlo, xhi = V[a[0]]
            half = 0.5 * math.pi * (1 - 1e-12)
            V[k] = _imono(np.tan, xlo, xhi, -half, half)
            if grad and G[a[0]] is not None:
                g = _gscale(*iadd(*isq(*V[k]), np.array([1.0]), np.array([1.0])), G[a[0]])
        elif op == "atan":
            xlo, xhi = V[a[0]]
            V[k] = _imono(np.arctan, xlo, xhi)
            if grad and G[a[0]] is not None:
                g = _gscale(*_irecip(*iadd(*isq(xlo, xhi), np.array([1.0]), np.array([1.0]))), G[a[0]])
        elif op == "asin":
            xlo, xhi = V[a[0]]
            V[k] = _imono(np.arcsin, xlo, xhi, -1.0, 1.0)
            if grad and G[a[0]] is not None:
                slo, shi = isq(xlo, xhi)
                g = _gscale(*_irecip(*_isqrt(*iadd(-shi, -slo, np.array([1.0]), np.array([1.0])))), G[a[0]])
        elif op == "abs":
            xlo, xhi = V[a[0]]
            V[k] = (np.where((xlo <= 0) & (xhi >= 0), 0.0, np.minimum(np.abs(xlo), np.abs(xhi))),
                    np.maximum(np.abs(xlo), np.abs(xhi)))
            if grad and G[a[0]] is not None:
                slo = np.where(xlo > 0, 1.0, -1.0)
                shi = np.where(xhi < 0, -1.0, 1.0)
                g = _gscale(slo, shi, G[a[0]])
        elif op == "wrap":
            xlo, xhi = V[a[0]]
            ok = (xlo > -_PI_LO) & (xhi < _PI_LO)
            V[k] = (np.where(ok, xlo, -_PI_HI), np.where(ok, xhi, _PI_HI))
            if grad and G[a[0]] is not None:
                okb = ok[..., None] if np.ndim(ok) else ok
                g = (np.where(okb, G[a[0]][0], -_INF), np.where(okb, G[a[0]][1], _INF))
        elif op == "atan2":
            (ylo, yhi), (xlo, xhi) = V[a[0]], V[a[1]]
            ok = xlo > 0
            q = imul(ylo, yhi, *_irecip(np.where(ok, xlo, 1.0), np.where(ok, xhi, 1.0)))
            vlo, vhi = _imono(np.arctan, *q)
            V[k] = (np.where(ok, vlo, -_PI_HI), np.where(ok, vhi, _PI_HI))
            if grad and (G[a[0]] is not None or G[a[1]] is not None):
                den = _irecip(*iadd(*isq(xlo, xhi), *isq(ylo, yhi)))
                num = _gadd(_gscale(xlo, xhi, G[a[0]]), _gscale(-yhi, -ylo, G[a[1]]))
                glo, ghi = _gscale(*den, num)
                okb = ok[..., None] if np.ndim(ok) else ok
                g = (np.where(okb, glo, -_INF), np.where(okb, ghi, _INF))
        elif op in ("min", "max"):
            if force is not None and k in force:
                V[k], g = V[a[force[k]]], (G[a[force[k]]] if grad else None)
            else:
                V[k], g = _extremum([V[j] for j in a], [G[j] for j in a] if grad else [None] * len(a),
                                    op == "min", n, B)
                if kinks is not None and not nd.const:
                    kinks[k] = _ambiguous([V[j] for j in a], V[k], op == "min", B)
        else:  # pragma: no cover - build_tape admits only the ops above
            raise ValueError(f"unknown tape op {op}")
        if grad:
            G[k] = g
    out = []
    for o in tape.outputs:
        vlo, vhi = (np.broadcast_to(v, (B,)).copy() for v in V[o])
        if grad:
            gg = G[o]
            glo, ghi = (np.zeros((B, n)), np.zeros((B, n))) if gg is None else (
                np.broadcast_to(gg[0], (B, n)).copy(), np.broadcast_to(gg[1], (B, n)).copy())
            out.append((vlo, vhi, glo, ghi))
        else:
            out.append((vlo, vhi, None, None))
    return out
