"""``sympy.expand`` for polynomial expressions, by sparse polynomial arithmetic instead of tree rewriting.

The chain kinematics (:mod:`derivations.kinematics`) are polynomials in the sines and cosines of the headings,
the speed, the lengths and their inverses, and ``tan(delta)``. ``sympy.expand`` distributes them by rebuilding
and re-sorting ``Mul`` and ``Add`` trees at every product, which is what made the N = 8 chain cost 132 s of CPU.
:func:`expand_polynomial` reads the tree once into a dictionary ``{exponent tuple: rational coefficient}`` over
its non-arithmetic atoms (the *generators*: symbols, functions, and powers that are not integer powers of a
sum), multiplies and adds those dictionaries, and writes the canonical sum of products back. Integer exponents
may be negative on a generator (``1/L1``), so ``L1 * (x / L1)`` cancels as ``Mul`` does. On such
polynomials the result is structurally equal (``==``) to ``sympy.expand`` of the same expression
(``tests/test_expansion.py``, fuzzed).

A negative power of a sum (the tractor's ``1 / (sin^2 + cos^2)`` from ``sympy.solve``) is kept as one factor,
``sum**-k`` with the sum expanded; ``sympy.expand`` would instead merge it with the term's other denominators
and expand the product. The value is the same, and :func:`replace_even_powers` reduces such a sum as the
``xreplace`` it replaces does, so the chain's fields are the same trees as with sympy's expansion (tested for
N = 1-3, with offsets and slip).

Where the expression is outside that class (a non-integer power, a float, a function whose argument is not
already expanded, ``exp``), the functions fall back to sympy: the same answer, at sympy's speed.

Examples
--------
>>> import sympy as sp
>>> x, y, L = sp.symbols("x y L")
>>> expand_polynomial((x + y) ** 2 * (L + 1) / L)
x**2 + 2*x*y + y**2 + x**2/L + 2*x*y/L + y**2/L
>>> expand_polynomial((x + y) ** 2 * (L + 1) / L) == sp.expand((x + y) ** 2 * (L + 1) / L)
True
"""

from __future__ import annotations

from fractions import Fraction

import sympy as sp

__all__ = ["expand_polynomial", "replace_even_powers", "replace_even_powers_by_sympy"]


class _Outside(Exception):
    """The expression is not a polynomial of the supported kind: fall back to ``sympy.expand``."""


def _generator_ok(g: sp.Basic) -> bool:
    # sympy.expand also expands inside function arguments (deep=True) and splits exp(a + b): accept a function
    # only if its arguments are already expanded, and no exp at all
    if isinstance(g, sp.exp) or g.has(sp.exp):
        return False
    return all(not isinstance(a, sp.Expr) or a.is_Atom or sp.expand(a) == a for a in g.args)


class _Reader:
    """Reads sympy trees into sparse polynomials over a growing list of generators."""

    def __init__(self, rename: dict | None = None):
        self.rename = rename or {}  # applied to each generator as it is read (cheaper than to the whole tree)
        self.index: dict = {}
        self.gens: list = []
        self.memo: dict = {}
        self.denominators: dict = {}  # generator index of a 1/sum -> the sum's polynomial

    def gen(self, g: sp.Basic) -> int:
        if self.rename:
            g = g.xreplace(self.rename)
        i = self.index.get(g)
        if i is None:
            if not _generator_ok(g):
                raise _Outside(g)
            i = self.index[g] = len(self.gens)
            self.gens.append(g)
        return i

    def read(self, e: sp.Basic) -> dict:
        """``{((gen, exp), ...): coefficient}`` (an int or a Fraction), the pairs sorted by generator index."""
        hit = self.memo.get(e)
        if hit is not None:
            return hit
        if e.is_Rational:
            out = ({(): int(e.p) if e.q == 1 else Fraction(int(e.p), int(e.q))} if e != 0 else {})
        elif e.is_Number:  # a float or a complex number: leave it to sympy
            raise _Outside(e)
        elif e.is_Add:
            out = {}
            for a in e.args:
                _add_into(out, self.read(a))
        elif e.is_Mul:
            out = {(): 1}
            for a in e.args:
                out = _mul(out, self.read(a))
        elif e.is_Pow and e.exp.is_Integer:
            n = int(e.exp)
            base = e.base
            if not (base.is_Add or base.is_Mul):
                out = {((self.gen(base), n),): 1}
            elif n > 0:
                out = _power(self.read(base), n)
            else:
                out = self.inverse(self.read(base), -n)
        elif e.is_Pow:
            raise _Outside(e)  # sqrt(x) and x**(3/2) combine with x: not a free generator
        else:
            out = {((self.gen(e), 1),): 1}
        self.memo[e] = out
        return out

    def inverse(self, p: dict, n: int) -> dict:
        """``p**-n``: a monomial inverted (negative exponents), or a sum kept whole as the generator ``sum**-1``."""
        if len(p) == 1:
            (mono, c), = p.items()
            inv = Fraction(1, c) if isinstance(c, int) else 1 / c
            inv = int(inv) if inv.denominator == 1 else inv
            return _power({tuple((i, -k) for i, k in mono): inv}, n)
        if not p:
            raise _Outside(p)  # 1/0
        base = self.write(p)
        i = self.index.get(base ** -1)
        if i is None:
            i = self.index[base ** -1] = len(self.gens)
            self.gens.append(base ** -1)
            self.denominators[i] = p
        return {((i, n),): 1}

    def write(self, poly: dict) -> sp.Expr:
        """The canonical ``Add`` of ``Mul`` terms, as ``sympy.expand`` writes it."""
        terms = []
        for mono, c in poly.items():
            factors = [self.gens[i] ** k for i, k in mono]
            coeff = sp.Integer(c.numerator) if c.denominator == 1 else sp.Rational(c.numerator, c.denominator)
            terms.append(sp.Mul(coeff, *factors))
        return sp.Add(*terms)


def _mono_mul(m1: tuple, m2: tuple) -> tuple:
    if not m1:
        return m2
    if not m2:
        return m1
    d = dict(m1)
    for i, k in m2:
        k2 = d.get(i, 0) + k
        if k2:
            d[i] = k2
        else:
            del d[i]
    return tuple(sorted(d.items()))


def _add_into(acc: dict, p: dict, scale=1) -> None:
    for m, c in p.items():
        c2 = acc.get(m, 0) + c * scale
        if c2:
            acc[m] = c2
        else:
            acc.pop(m, None)


def _mul(p: dict, q: dict) -> dict:
    if len(p) < len(q):
        p, q = q, p
    out: dict = {}
    for m2, c2 in q.items():
        for m1, c1 in p.items():
            m = _mono_mul(m1, m2)
            c = out.get(m, 0) + c1 * c2
            if c:
                out[m] = c
            else:
                out.pop(m, None)
    return out


def _power(p: dict, n: int) -> dict:
    out = {(): 1}
    for _ in range(n):
        out = _mul(out, p)
    return out


def expand_polynomial(expr) -> sp.Expr:
    """``sympy.expand(expr)``, computed by sparse polynomial arithmetic where ``expr`` allows it (module docstring).

    Parameters
    ----------
    expr : sympy expression
        Any expression; a polynomial (integer powers, negative ones on atoms only) in its atoms is fast.

    Returns
    -------
    sympy.Expr
        Structurally equal to ``sympy.expand(expr)`` without negative powers of sums; with them, equal in value
        (module docstring).

    Examples
    --------
    >>> import sympy as sp
    >>> a, b = sp.symbols("a b")
    >>> expand_polynomial(sp.sin(a) * (sp.cos(b) + 1) ** 2)
    sin(a)*cos(b)**2 + 2*sin(a)*cos(b) + sin(a)
    """
    expr = sp.sympify(expr)
    reader = _Reader()
    try:
        return reader.write(reader.read(expr))
    except _Outside:
        return sp.expand(expr)


def replace_even_powers(expr, bases: dict, rename: dict | None = None) -> sp.Expr:
    """Expand ``expr``, replace every even power ``b**(2k)`` of a key ``b`` of ``bases`` by ``bases[b]**k``, expand.

    ``rename`` (a dict for ``xreplace``) is applied first, as ``expr.xreplace(rename)`` would be; the keys of
    ``bases`` are in the renamed expression's terms.

    This is the chain's ``cos**2 -> 1 - sin**2`` (``bases = {cos(theta_i): 1 - sin(theta_i)**2}``), applied to
    even powers only, odd powers left as they are, and inside denominators too; equal to the
    ``xreplace``-then-``expand`` it replaces (:func:`replace_even_powers_by_sympy`).

    Examples
    --------
    >>> import sympy as sp
    >>> t = sp.Symbol("t")
    >>> replace_even_powers(sp.cos(t) ** 3 + sp.cos(t) ** 2, {sp.cos(t): 1 - sp.sin(t) ** 2})
    -sin(t)**2 + cos(t)**3 + 1
    """
    expr = sp.sympify(expr)
    reader = _Reader(rename)
    try:
        subst = {reader.gen(b): reader.read(r) for b, r in bases.items()}

        def reduce(p: dict) -> dict:
            out: dict = {}
            for mono, c in p.items():
                rest, extra = [], {(): 1}
                for i, k in mono:
                    if i in subst and k % 2 == 0:
                        if k < 0:
                            raise _Outside(i)  # (1 - sin**2)**-1 in a denominator of its own
                        extra = _mul(extra, _power(subst[i], k // 2))
                    elif i in reader.denominators:  # (1/sum)**k: reduce the sum, then invert it again
                        base = reduce(reader.denominators[i])
                        extra = _mul(extra, reader.inverse(base, k) if k > 0 else _power(base, -k))
                    else:
                        rest.append((i, k))
                _add_into(out, _mul({tuple(rest): 1}, extra), c)
            return out

        return reader.write(reduce(reader.read(expr)))
    except _Outside:
        return replace_even_powers_by_sympy(expr.xreplace(rename) if rename else expr, bases)


def replace_even_powers_by_sympy(expr, bases: dict) -> sp.Expr:
    """:func:`replace_even_powers` by ``sympy.expand`` and ``xreplace``: the reference, and the fallback.

    Examples
    --------
    >>> import sympy as sp
    >>> t = sp.Symbol("t")
    >>> replace_even_powers_by_sympy(sp.cos(t) ** 3 + sp.cos(t) ** 2, {sp.cos(t): 1 - sp.sin(t) ** 2})
    -sin(t)**2 + cos(t)**3 + 1
    """
    e = sp.expand(sp.sympify(expr))
    even = {q: bases[q.base] ** (q.exp // 2) for q in e.atoms(sp.Pow)
            if q.base in bases and q.exp.is_Integer and q.exp % 2 == 0}
    return sp.expand(e.xreplace(even))
