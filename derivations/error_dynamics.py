"""Closed-loop BS-RVH error dynamics on a constant-curvature reference, its Jacobian, Eq. (23), Routh.

Error coordinates (the order used everywhere): ``x = (e_y, e_theta, psi_N, ..., psi_1)`` with
``e_y`` (m, Eq. 13, positive to the left of the path), ``e_theta = theta_ref - beta_N`` (rad,
Eq. 14) and the hitch angles ``psi_i = theta_{i-1} - theta_i`` (rad). The along-track position
``s`` and the absolute orientation drop out (the dynamics are invariant under translation along a
circle/line and under rotation), which removes the zero eigenvalue of the absolute-state model.

Path-frame kinematics are *derived*, not typed in: the reference point is the orthogonal
projection of the last axle ``p_N`` onto a path of constant curvature ``kappa`` (1/m, positive to
the left), ``theta_ref' = kappa s'``. Writing ``p_N - p_ref = e_y n + xi t`` with ``xi = 0`` and
differentiating gives

    e_y' = n . p_N',        s' = t . p_N' / (1 - kappa e_y),        e_theta' = kappa s' - theta_N',

with ``p_N'`` from the chain kinematics of :func:`derivations.kinematics.derive_chain`. In reverse
``p_N' = u_N (cos beta_N, sin beta_N)`` with ``u_N = -v_N = |v_N|``, so ``e_y' = -u_N sin e_theta``.

The controller is :func:`derivations.bsrvh.bsrvh_law` with every ``sat`` and ``wrap`` replaced by
the identity (the *unsaturated* region of Section 2.5; wrapping is the identity for angles in
(-pi, pi)). The steering-rate limit of Eq. (28) is then inactive too, so the steering is not a state:
``theta_0' = v0 tan(delta_cmd) / L0 = theta_{0,d}'`` exactly.

Examples
--------
>>> ed = error_dynamics(1)
>>> [str(s) for s in ed.state]
['e_y', 'e_theta', 'psi1']
>>> import sympy as sp
>>> sp.simplify(ed.f_closed[2] - ed.law.K_psi[1] * (sp.asin(ed.z[1]) - ed.psi[1]))  # psi_1' = K_psi1 e_psi1
0
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import sympy as sp

from .bsrvh import BSRVHLaw, bsrvh_law
from .cache import disk_cached
from .kinematics import heading_unit, normal_unit

__all__ = ["ErrorDynamics", "ReducedModel", "error_dynamics", "full_chain_charpoly", "hurwitz_conditions",
           "reduced_terminal_model", "routh_array", "straight_jacobian", "strip_sat_wrap", "trig_canonical"]

LAM = sp.Symbol("lambda")


def strip_sat_wrap(expr: sp.Expr, sat: bool = True, wrap: bool = True) -> sp.Expr:
    """Replace ``sat`` (``Min(Max(z, a), b)``) by ``z`` and ``wrap`` (``atan2(sin a, cos a)``) by ``a``.

    ``sat`` and ``wrap`` select which of the two is stripped. Stripping a wrap chooses the branch
    ``a`` in which sympy has written the angle, so substitute the angles first when the branch
    matters (as :func:`error_dynamics` does).

    Examples
    --------
    >>> from derivations.bsrvh import sat, wrap
    >>> z, a = sp.symbols("z a")
    >>> strip_sat_wrap(sp.asin(sat(z, -1, 1)) + wrap(a + 1))
    a + asin(z) + 1
    """

    def trig_node(e, f):
        """``(sign, arg)`` if ``e`` is ``+-f(arg)``, else ``None``."""
        if isinstance(e, f):
            return 1, e.args[0]
        if e.is_Mul and len(e.args) == 2 and e.args[0] == -1 and isinstance(e.args[1], f):
            return -1, e.args[1].args[0]
        return None

    def unwrap(e):
        # sympy normalises sin(-b) to -sin(b), so wrap(a) reads atan2(+-sin(b), +-cos(b)) with
        # a = +-b (+pi); the first candidate that reproduces both arguments is the unwrapped angle.
        ys, xs = trig_node(e.args[0], sp.sin), trig_node(e.args[1], sp.cos)
        if ys is None or xs is None:
            return None
        b = xs[1]
        for a in (b, -b, b + sp.pi, -b + sp.pi):
            if sp.expand(sp.sin(a) - e.args[0]) == 0 and sp.expand(sp.cos(a) - e.args[1]) == 0:
                return a
        return None

    def is_limit(x):
        return all(str(s).startswith(("psi_max", "delta_max")) for s in x.free_symbols)

    memo: dict = {}

    def rec(e):
        if not e.args:
            return e
        if e in memo:
            return memo[e]
        if sat and isinstance(e, (sp.Min, sp.Max)):  # sat(z, a, b) = Min(Max(z, a), b): keep the non-limit argument
            inner = [a for a in e.args if not is_limit(a)]
            out = rec(inner[0]) if len(inner) == 1 else e.func(*[rec(a) for a in e.args])
        else:
            out = e.func(*[rec(a) for a in e.args])
            if wrap and isinstance(out, sp.atan2):
                a = unwrap(out)
                out = out if a is None else a
        memo[e] = out
        return out

    return rec(sp.sympify(expr))


def trig_canonical(expr: sp.Expr, angles: tuple) -> sp.Expr:
    """Canonical form of a trigonometric rational expression in the symbols ``angles``.

    ``sin``/``cos`` of sums are expanded, then numerator and denominator are reduced modulo
    ``cos(a)^2 + sin(a)^2 - 1`` (a unique normal form: at most linear in each ``cos(a)``). Arguments of
    other functions (``asin``, ``atan``, ``atan2``, ``Abs``, roots) are canonicalised recursively and
    kept whole. A quantity that is invariant under a rotation ``a -> a + c`` therefore comes out free
    of ``a``, which is how the reference heading ``theta_ref`` drops out of the error dynamics.

    Examples
    --------
    >>> a, b = sp.symbols("a b", real=True)
    >>> trig_canonical(sp.sin(a + b) * sp.cos(b) - sp.cos(a + b) * sp.sin(b), (a, b))
    sin(a)
    """
    angles = tuple(angles)
    key = (sp.sympify(expr), angles)
    if key in _CANON_CACHE:
        return _CANON_CACHE[key]
    S = {a: sp.Dummy(f"S_{a}") for a in angles}
    C = {a: sp.Dummy(f"C_{a}") for a in angles}

    def rec(x):
        if not x.args:
            return x
        if isinstance(x, (sp.sin, sp.cos)):
            if x.args[0] in S:
                return (S if isinstance(x, sp.sin) else C)[x.args[0]]
            if x.args[0].is_Add or (x.args[0].is_Mul and x.args[0].args[0].is_Integer):
                expanded = sp.expand_trig(x)
                if expanded != x:
                    return rec(expanded)
        if x.is_Add or x.is_Mul or (x.is_Pow and x.exp.is_Integer):
            return x.func(*[rec(y) for y in x.args])
        return x.func(*[trig_canonical(y, angles) for y in x.args])

    num, den = sp.fraction(sp.together(rec(key[0])))
    back = {**{S[a]: sp.sin(a) for a in angles}, **{C[a]: sp.cos(a) for a in angles}}
    parts = []
    for p in (num, den):
        p = sp.expand(p)
        for a in angles:
            if p.has(C[a]):
                p = sp.rem(p, C[a] ** 2 + S[a] ** 2 - 1, C[a])
        parts.append(sp.factor_terms(sp.expand(p).subs(back)))
    out = parts[0] / parts[1]
    _CANON_CACHE[key] = out
    return out


_CANON_CACHE: dict = {}


@dataclass(frozen=True)
class ErrorDynamics:
    """Symbolic error dynamics of the chain with ``N`` trailers under unsaturated BS-RVH.

    Attributes
    ----------
    N : int
    reverse : bool
    law : BSRVHLaw
        The law the dynamics are built from (its gain and length symbols are the ones used here).
    e_y, e_theta, kappa : sympy.Symbol
        Lateral error (m), heading error (rad), path curvature (1/m).
    psi : tuple
        ``(None, psi1, ..., psiN)`` hitch-angle symbols, rad.
    state : tuple
        ``(e_y, e_theta, psi_N, ..., psi_1)``.
    delta : sympy.Symbol
        Steering angle (rad), the plant input.
    f_open : sympy.Matrix
        ``x'`` of the plant with input ``delta`` (m/s, rad/s).
    delta_law : sympy.Expr
        Unsaturated Eq. (18) in error coordinates, rad.
    f_closed : sympy.Matrix
        ``x'`` with ``delta = delta_law``.
    u_N, s_dot : sympy.Expr
        Speed of the last axle along its travel heading (m/s) and reference-point speed (m/s).
    theta_dot_d, z : tuple
        Eq. (17) commands in error coordinates (``theta_dot_d[i]`` rad/s; ``z[i]`` (Eq. 24) is the
        argument ``z_i`` of the arcsine, dimensionless).
    """

    N: int
    reverse: bool
    law: BSRVHLaw
    e_y: sp.Symbol
    e_theta: sp.Symbol
    kappa: sp.Symbol
    psi: tuple
    state: tuple
    delta: sp.Symbol
    f_open: sp.Matrix
    delta_law: sp.Expr
    f_closed: sp.Matrix
    u_N: sp.Expr
    s_dot: sp.Expr
    theta_dot_d: tuple
    z: tuple

    @property
    def params(self) -> tuple:
        """Parameters of every expression, in order: ``kappa, v0, L0..LN, K_ct, K_soft, K_head, K_psi1..N``."""
        k = self.law.kin
        return (self.kappa, k.v0, *k.L, *self.law.gains)

    def jacobian(self) -> sp.Matrix:
        """Closed-loop Jacobian ``d f_closed / d x`` (1/s, mixed units by row/column)."""
        return self.f_closed.jacobian(sp.Matrix(self.state))

    def plant_jacobians(self) -> tuple[sp.Matrix, sp.Matrix]:
        """Open-loop ``(A, B)``: ``d f_open / d x`` and ``d f_open / d delta``."""
        x = sp.Matrix(self.state)
        return self.f_open.jacobian(x), self.f_open.jacobian(sp.Matrix([self.delta]))

    def feedback_row(self) -> sp.Matrix:
        """``K = d delta_law / d x`` (1 x (N+2)), so that the linear loop is ``A + B K``."""
        return sp.Matrix([self.delta_law]).jacobian(sp.Matrix(self.state))


@lru_cache(maxsize=None)
@disk_cached
def error_dynamics(N: int, reverse: bool = True) -> ErrorDynamics:
    """Derive the path-frame error dynamics of the ``N``-trailer chain under unsaturated BS-RVH.

    Parameters
    ----------
    N : int
        Number of trailers, ``N >= 1``.
    reverse : bool
        Travel direction (Eq. 14): ``beta_N = theta_N + pi`` in reverse, ``theta_N`` forward.

    Returns
    -------
    ErrorDynamics
    """
    law = bsrvh_law(N, reverse)
    kin = law.kin
    thr = law.thr
    e_y, e_th = sp.symbols("e_y e_theta", real=True)
    kappa = sp.Symbol("kappa", real=True)
    psi = (None, *(sp.Symbol(f"psi{i}", real=True) for i in range(1, N + 1)))

    # --- path-frame kinematics from the projection condition --------------------------------
    xi, sd = sp.symbols("xi s_dot", real=True)
    t_r, n_r = heading_unit(thr), normal_unit(thr)
    d_vec = e_y * n_r + xi * t_r  # p_N - p_ref
    q = sp.Matrix(kin.state)
    p_dot = kin.positions[N].jacobian(q) * kin.rhs  # chain rule through the state derivative
    thr_dot = kappa * sd
    e_y_dot = (n_r.diff(thr) * thr_dot).dot(d_vec) + n_r.dot(p_dot - sd * t_r)
    xi_dot = (t_r.diff(thr) * thr_dot).dot(d_vec) + t_r.dot(p_dot - sd * t_r)
    xi_dot = sp.expand(xi_dot.subs(xi, 0))  # linear in s'
    s_dot = -xi_dot.subs(sd, 0) / xi_dot.diff(sd)
    e_y_dot = e_y_dot.subs(xi, 0).subs(sd, s_dot)

    # --- absolute headings in terms of the error coordinates --------------------------------
    # Everything is invariant under rotating the path and the chain together (checked below for
    # the kinematic pieces), so we may rotate by -theta_N: theta_N -> 0, theta_{i-1} -> psi_i + ...
    # + psi_N and theta_ref -> theta_ref - theta_N = e_theta (+ pi in reverse, Eq. 14).
    gauge = {kin.theta[N]: sp.Integer(0), thr: e_th + (sp.pi if reverse else 0)}
    acc = sp.Integer(0)
    for i in range(N, 0, -1):
        acc = acc + psi[i]
        gauge[kin.theta[i - 1]] = acc
    rot_angles = (thr, *kin.theta)
    angles = (e_th, *psi[1:])

    def err(e):
        e = sp.sympify(e)
        spin = sum((e.diff(a) for a in rot_angles), sp.Integer(0))  # d/dc e(angles + c)
        if trig_canonical(spin, rot_angles) != 0:
            raise RuntimeError(f"not rotation invariant: {e}")
        return trig_canonical(e.subs(gauge), angles)

    rates = [err(r) for r in kin.heading_rates]  # theta_i'; theta_0' contains delta
    vels = [err(v) for v in kin.velocities]
    e_y_dot = err(e_y_dot)
    s_dot = err(s_dot)
    u_N = -vels[N] if reverse else vels[N]
    e_th_dot = kappa * s_dot - rates[N]
    f_open = sp.Matrix([e_y_dot, e_th_dot, *[rates[i - 1] - rates[i] for i in range(N, 0, -1)]])

    # --- the controller in error coordinates: substitute first, so that every wrap reads
    # atan2(sin a, cos a) of the unwrapped angle, then strip sat/wrap. The law is rotation
    # invariant by construction (e_y is a symbol, e_theta a heading difference, the rest are the
    # kinematic pieces checked above); tests/test_error_dynamics.py checks it numerically.
    def ctrl(e):
        # sat first: rebuilding Min/Max (in xreplace/subs) is what sympy is slow at
        e = strip_sat_wrap(sp.sympify(e), wrap=False).xreplace({law.e_y: e_y}).subs(gauge)
        return trig_canonical(strip_sat_wrap(e, sat=False), angles)

    delta_law = ctrl(law.delta_cmd)
    thd = tuple(None if e is None else ctrl(e) for e in law.theta_dot_d)
    zs = tuple(None if e is None else ctrl(e) for e in law.z)
    f_closed = sp.Matrix([trig_canonical(e, angles) for e in f_open.subs(kin.delta, delta_law)])
    return ErrorDynamics(N=N, reverse=reverse, law=law, e_y=e_y, e_theta=e_th, kappa=kappa, psi=psi,
                         state=(e_y, e_th, *[psi[i] for i in range(N, 0, -1)]), delta=kin.delta, f_open=f_open,
                         delta_law=delta_law, f_closed=f_closed, u_N=u_N, s_dot=s_dot, theta_dot_d=thd,
                         z=zs)


# --- straight-path Jacobian, Eq. (23), Routh-Hurwitz ----------------------------------------------

def straight_jacobian(N: int) -> tuple[sp.Matrix, sp.Symbol]:
    """Closed-loop Jacobian at the straight-path equilibrium (all errors and hitch angles 0, kappa 0).

    Reverse driving is written with the speed ``u0 = -v0 > 0`` (m/s), so ``|v0| = u0``.

    Returns
    -------
    (A, u0) : (sympy.Matrix, sympy.Symbol)
    """
    ed = error_dynamics(N)
    u0 = sp.Symbol("u0", positive=True)
    at = {**{x: 0 for x in ed.state}, ed.kappa: 0}
    A = ed.jacobian().subs(at).subs(ed.law.kin.v0, -u0)
    return A.applyfunc(sp.cancel), u0


def full_chain_charpoly(N: int) -> list:
    """Coefficients (highest power first) of ``det(lambda I - A)`` at the straight equilibrium.

    Symbolic in the gains, ``L_i`` and ``u0 = |v0|``. Practical symbolically up to N = 3.

    Examples
    --------
    >>> c = full_chain_charpoly(1)
    >>> len(c), c[0]
    (4, 1)
    """
    A, _ = straight_jacobian(N)
    return [sp.factor(c) for c in A.charpoly(LAM).all_coeffs()]


def routh_array(coeffs: list) -> list[list]:
    """Routh array of a polynomial with coefficients ``coeffs`` (highest power first).

    Entries are simplified with ``sympy.cancel``; a zero leading entry (a marginal case) is left
    as a division by zero, i.e. ``zoo``/``nan``, which callers read as "not strictly Hurwitz".

    Examples
    --------
    >>> a1, a2 = sp.symbols("a1 a2", positive=True)
    >>> [r[0] for r in routh_array([1, a1, a2])]
    [1, a1, a2]
    >>> [r[0] for r in routh_array([1, 2, 3, 10])]  # s^3 + 2 s^2 + 3 s + 10: two RHP roots
    [1, 2, -2, 10]
    """
    c = [sp.sympify(x) for x in coeffs]
    n = len(c) - 1
    width = n // 2 + 1
    rows = [c[0::2] + [sp.Integer(0)] * (width - len(c[0::2])), c[1::2] + [sp.Integer(0)] * (width - len(c[1::2]))]
    for _ in range(2, n + 1):
        a, b = rows[-2], rows[-1]
        rows.append([sp.cancel((b[0] * a[j + 1] - a[0] * b[j + 1]) / b[0]) for j in range(width - 1)] + [sp.Integer(0)])
    return rows[: n + 1]


def hurwitz_conditions(coeffs: list) -> list:
    """Routh first column: the polynomial (leading coefficient > 0) is Hurwitz iff every entry is > 0."""
    return [sp.factor(r[0]) for r in routh_array(coeffs)]


@dataclass(frozen=True)
class ReducedModel:
    """Terminal-trailer model of Section 2.5: the hitch stages are assumed to track exactly.

    Attributes
    ----------
    f : sympy.Matrix
        ``(e_y', e_theta')`` with ``theta_N' = theta_{N,d}' = K_head e_h`` and the last-axle speed ``u_N``.
    A : sympy.Matrix
        Its Jacobian at ``e_y = e_theta = 0`` on the straight path.
    u_N, lam : sympy.Symbol
        Speed symbol (m/s) and the Laplace variable.
    K_ct, K_soft, K_head, v0 : sympy.Symbol
        The law's symbols (for substitution).
    c : sympy.Expr
        ``K_ct / (K_soft + |v0|)`` (1/m).
    charpoly, eq23 : sympy.Expr
        ``det(lam I - A)`` and Eq. (23) as printed, ``lam^2 + K_head lam + u_N K_head c``.
    coefficients : list
        Coefficients of ``charpoly``, highest power first.
    routh : list
        Routh first column of ``charpoly`` (Hurwitz iff all > 0).
    """

    f: sp.Matrix
    A: sp.Matrix
    u_N: sp.Symbol
    lam: sp.Symbol
    K_ct: sp.Symbol
    K_soft: sp.Symbol
    K_head: sp.Symbol
    v0: sp.Symbol
    c: sp.Expr
    charpoly: sp.Expr
    eq23: sp.Expr
    coefficients: list
    routh: list


def reduced_terminal_model(N: int = 2) -> ReducedModel:
    """Derive Eq. (23) from the full error dynamics by replacing ``theta_N'`` with its command.

    The last-axle kinematics are taken from :func:`error_dynamics` (``e_y' = -u_N sin e_theta`` and
    ``s' = u_N cos e_theta / (1 - kappa e_y)`` are *shown* by dividing by ``u_N``), and
    ``theta_N'`` is replaced by ``theta_{N,d}' = K_head e_h`` (Eq. 16), i.e. every hitch stage
    is assumed to track its command instantly.

    Examples
    --------
    >>> red = reduced_terminal_model(2)
    >>> sp.simplify(red.charpoly - red.eq23)
    0
    >>> red.routh
    [1, K_head, K_ct*K_head*u_N/(K_soft + Abs(v0))]
    """
    ed = error_dynamics(N)
    law = ed.law
    u = sp.Symbol("u_N", positive=True)
    per_u_y = trig_canonical(ed.f_open[0] / ed.u_N, (ed.e_theta, *ed.psi[1:]))
    per_u_s = trig_canonical(ed.s_dot / ed.u_N, (ed.e_theta, *ed.psi[1:]))
    if per_u_y.free_symbols & set(ed.psi[1:]) or per_u_s.free_symbols & set(ed.psi[1:]):
        raise RuntimeError("last-axle kinematics do not factor through u_N")
    f = sp.Matrix([u * per_u_y, ed.kappa * u * per_u_s - ed.theta_dot_d[N]])
    x = sp.Matrix([ed.e_y, ed.e_theta])
    A = f.jacobian(x).subs({ed.e_y: 0, ed.e_theta: 0, ed.kappa: 0})
    c = law.K_ct / (law.K_soft + sp.Abs(law.kin.v0))
    coeffs = [sp.simplify(k) for k in A.charpoly(LAM).all_coeffs()]
    charpoly = sp.Add(*[k * LAM ** (len(coeffs) - 1 - j) for j, k in enumerate(coeffs)])
    return ReducedModel(f=f, A=A, u_N=u, lam=LAM, K_ct=law.K_ct, K_soft=law.K_soft, K_head=law.K_head, v0=law.kin.v0,
                        c=c, charpoly=charpoly, eq23=LAM**2 + law.K_head * LAM + u * law.K_head * c,
                        coefficients=coeffs, routh=hurwitz_conditions(coeffs))
