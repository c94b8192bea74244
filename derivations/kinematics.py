"""Chained kinematics of a tractor with N passive trailers, on- or off-axle, derived in sympy.

The model is *derived*, not transcribed: the only inputs are the rigid hitch geometry
(hitch ``i`` sits ``a_i`` behind the axle centre of body ``i-1`` along that body's heading; the axle
of trailer ``i`` lies ``L_i`` behind the hitch along the trailer's heading) and the no-slip constraint
of every axle (the axle-centre velocity has no component along the axle). ``a_i = 0`` is the paper's
on-axle chain; ``a_i > 0`` a tow hitch behind the axle, ``a_i < 0`` a fifth wheel or king pin ahead of
it. Solving the constraints for the heading rates gives the paper's Eqs. (2)-(12) for N = 2 and, in
general (:func:`derive_hitch_step`),

    v_i = v_{i-1} cos(psi_i) + a_i theta_{i-1}' sin(psi_i),
    theta_i' = (v_{i-1} sin(psi_i) - a_i theta_{i-1}' cos(psi_i)) / L_i,   psi_i = theta_{i-1} - theta_i.

On-axle (``offsets=False``) the velocities and heading rates depend on the state only; off-axle they
also depend on the tractor's rate ``v0 tan(delta) / L0``, through ``theta_{i-1}'``.

Kinematic lateral slip (``slip=True``): the velocity of axle ``i`` (the tractor's rear axle, ``i = 0``, and each
trailer axle) makes the angle ``alpha_i`` with the body's heading, ``n_i . p_i' = tan(alpha_i) h_i . p_i'``
instead of 0; the steered front axle keeps no slip (its slip is a steering-angle offset). With slip the
tractor turns at ``v0 (tan(delta) - tan(alpha_0)) / L0``. A tyre-force model is left out: it needs masses,
inertias and cornering stiffnesses the paper does not give, and at the paper's 0.25-0.4 m/s the lateral
accelerations (under 0.01 g on its paths) keep every slip angle far below a degree; a constant or random slip
angle is the kinematic stand-in for terrain, load and tyre wear.

Units: lengths in m, angles in rad, velocities in m/s, rates in rad/s.

Examples
--------
>>> kin = derive_chain(2)
>>> kin.N, len(kin.state)
(2, 5)
>>> import sympy as sp
>>> sp.simplify(kin.heading_rates[1] - kin.v0 / kin.L[1] * sp.sin(kin.theta[0] - kin.theta[1]))
0
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import sympy as sp

from .cache import memoised
from .expansion import expand_polynomial, replace_even_powers

__all__ = ["ChainKinematics", "HitchStep", "chain_symbols", "derive_chain", "derive_hitch_step", "heading_unit", "normal_unit"]


def heading_unit(theta: sp.Expr) -> sp.Matrix:
    """Unit vector along heading ``theta`` (rad)."""
    return sp.Matrix([sp.cos(theta), sp.sin(theta)])


def normal_unit(theta: sp.Expr) -> sp.Matrix:
    """Unit vector normal (to the left) of heading ``theta`` (rad); also Eq. (13)'s path normal."""
    return sp.Matrix([-sp.sin(theta), sp.cos(theta)])


@dataclass(frozen=True)
class ChainKinematics:
    """Symbolic kinematics of the chain with ``N`` trailers.

    Attributes
    ----------
    N : int
        Number of trailers.
    x0, y0 : sympy.Symbol
        Tractor rear-axle centre, m.
    theta : tuple of sympy.Symbol
        Headings theta_0 ... theta_N, rad.
    v0, delta : sympy.Symbol
        Tractor signed longitudinal velocity (m/s, negative in reverse) and steering angle (rad).
    L : tuple of sympy.Symbol
        L_0 (tractor wheelbase) and L_1 ... L_N (hitch-to-axle lengths), m.
    a : tuple
        ``(0, a_1, ..., a_N)``: hitch offsets behind the axle of the body in front, m (symbols ``a1..aN``
        when ``offsets``, else zeros).
    alpha : tuple
        ``(alpha_0, ..., alpha_N)``: lateral slip angles of the axles, rad (symbols ``alpha0..alphaN`` when
        ``slip``, else zeros).
    positions : tuple of sympy.Matrix
        Axle-centre position of each body, m, as functions of ``x0, y0, theta``.
    velocities : tuple of sympy.Expr
        Signed longitudinal velocity v_i of each body, m/s.
    heading_rates : tuple of sympy.Expr
        theta_i' of each body, rad/s.
    psi : tuple of sympy.Expr
        Hitch angles psi_1 ... psi_N = theta_{i-1} - theta_i (unwrapped), rad.
    state : tuple of sympy.Symbol
        ``(x0, y0, theta_0, ..., theta_N)``, the simulator's state vector.
    rhs : sympy.Matrix
        Time derivative of ``state``.
    """

    N: int
    x0: sp.Symbol
    y0: sp.Symbol
    theta: tuple
    v0: sp.Symbol
    delta: sp.Symbol
    L: tuple
    positions: tuple
    velocities: tuple
    heading_rates: tuple
    psi: tuple
    state: tuple
    rhs: sp.Matrix
    a: tuple = ()
    alpha: tuple = ()

    @property
    def offsets(self) -> bool:
        """Whether the hitch offsets ``a_i`` are symbols (off-axle geometry)."""
        return any(isinstance(x, sp.Symbol) for x in self.a)

    @property
    def slip(self) -> bool:
        """Whether the slip angles ``alpha_i`` are symbols."""
        return any(isinstance(x, sp.Symbol) for x in self.alpha)


@dataclass(frozen=True)
class HitchStep:
    """One hitch of the chain: body ``i``'s motion from the motion of body ``i-1`` (:func:`derive_hitch_step`).

    ``v_prev`` (m/s) and ``w_prev`` (rad/s) are the speed and heading rate of body ``i-1``, ``psi`` the hitch
    angle, ``L`` and ``a`` the trailer length and hitch offset (m); ``v`` and ``w`` body ``i``'s speed and rate.
    With ``slip``: ``l_prev`` (m/s) is the lateral velocity of body ``i-1``'s axle and ``alpha`` the slip angle
    of trailer ``i``'s axle (rad), whose lateral velocity is then ``v tan(alpha)``.
    """

    v_prev: sp.Symbol
    w_prev: sp.Symbol
    psi: sp.Symbol
    L: sp.Symbol
    a: sp.Symbol
    v: sp.Expr
    w: sp.Expr
    l_prev: sp.Symbol | None = None
    alpha: sp.Symbol | None = None

    def at(self, v_prev, w_prev, psi, L, a, l_prev=0, alpha=0) -> tuple:
        """``(v_i, theta_i')`` with the step's symbols replaced by the given expressions."""
        rule = {self.v_prev: v_prev, self.w_prev: w_prev, self.psi: psi, self.L: L, self.a: a}
        if self.l_prev is not None:
            rule.update({self.l_prev: l_prev, self.alpha: alpha})
        return self.v.xreplace(rule), self.w.xreplace(rule)


@lru_cache(maxsize=None)
def derive_hitch_step(slip: bool = False) -> HitchStep:
    """Derive one hitch from geometry and the trailer axle's no-slip constraint, in the front body's frame.

    The hitch point moves with ``v_prev h + l_prev n - a w_prev n`` (``h``, ``n``: heading and left normal of
    body ``i-1``; ``l_prev = 0`` without slip); the trailer axle ``L`` behind it along ``h_i`` has no velocity
    along ``n_i`` (with ``slip``: the velocity ``tan(alpha)`` times its longitudinal one).

    Examples
    --------
    >>> st = derive_hitch_step()
    >>> st.w
    -(a*w_prev*cos(psi) - v_prev*sin(psi))/L
    >>> st.v
    a*w_prev*sin(psi) + v_prev*cos(psi)
    """
    v_prev, w_prev, psi, w = sp.symbols("v_prev w_prev psi w", real=True)
    L = sp.Symbol("L", positive=True)
    a = sp.Symbol("a", real=True)
    l_prev, alpha = (sp.Symbol("l_prev", real=True), sp.Symbol("alpha", real=True)) if slip else (None, None)
    # body i-1 at heading 0 (its frame), trailer i at heading -psi
    hitch_vel = v_prev * heading_unit(sp.Integer(0)) - a * w_prev * normal_unit(sp.Integer(0))
    if slip:
        hitch_vel = hitch_vel + l_prev * normal_unit(sp.Integer(0))
    axle_vel = hitch_vel - L * w * normal_unit(-psi)  # d/dt of (hitch - L h(theta_i)), theta_i' = w
    lateral = axle_vel.dot(normal_unit(-psi)) - (sp.tan(alpha) * axle_vel.dot(heading_unit(-psi)) if slip else 0)
    rate = sp.solve(lateral, w)[0]
    speed = sp.simplify(axle_vel.dot(heading_unit(-psi)).subs(w, rate))
    return HitchStep(v_prev=v_prev, w_prev=w_prev, psi=psi, L=L, a=a, v=sp.expand(sp.trigsimp(speed)),
                     w=sp.factor(sp.expand(rate)), l_prev=l_prev, alpha=alpha)


def chain_symbols(N: int) -> tuple[sp.Symbol, tuple[sp.Symbol, ...]]:
    """``(v0, (L0, ..., LN))``: the speed (m/s) and lengths (m) symbols of every derivation, for code that needs
    them without deriving the chain (a lambdified cached result)."""
    return sp.Symbol("v0", real=True), tuple(sp.Symbol(f"L{i}", positive=True) for i in range(N + 1))


def derive_chain(N: int, offsets: bool = False, slip: bool = False) -> ChainKinematics:
    """Derive the chain kinematics for ``N >= 1`` trailers from geometry and no-slip.

    Parameters
    ----------
    N : int
        Number of passive trailers, ``N >= 1``.
    offsets : bool
        Off-axle hitches: hitch ``i`` is ``a_i`` behind the axle of body ``i-1`` (symbols ``a1..aN``, m, either
        sign). ``False`` is the paper's on-axle chain, ``a_i = 0``.
    slip : bool
        Kinematic lateral slip ``alpha_0..alpha_N`` (rad) of the tractor's rear axle and of every trailer axle
        (module docstring).

    Returns
    -------
    ChainKinematics
        Symbolic model; all expressions use plain symbols (no functions of time).

    Examples
    --------
    >>> kin = derive_chain(1)
    >>> kin.rhs[3]
    v0*sin(theta0)*cos(theta1)/L1 - v0*sin(theta1)*cos(theta0)/L1
    """
    if not isinstance(N, int) or N < 1:
        raise ValueError(f"N = {N!r}: the number of trailers must be an integer >= 1")
    return _derive_chain(N, bool(offsets), bool(slip))


@memoised
def _derive_chain(N: int, offsets: bool, slip: bool) -> ChainKinematics:
    """:func:`derive_chain` after its argument check, memoised."""
    t = sp.Symbol("t", real=True)
    v0, L = chain_symbols(N)
    delta = sp.Symbol("delta", real=True)
    a = (sp.Integer(0), *((sp.Symbol(f"a{i}", real=True) if offsets else sp.Integer(0)) for i in range(1, N + 1)))
    alpha = tuple(sp.Symbol(f"alpha{i}", real=True) if slip else sp.Integer(0) for i in range(N + 1))
    th_f = [sp.Function(f"theta{i}", real=True)(t) for i in range(N + 1)]
    x0_f = sp.Function("x0", real=True)(t)
    y0_f = sp.Function("y0", real=True)(t)

    # Rigid geometry: axle of body i is L_i behind hitch i, which is a_i behind the axle of body i-1.
    pos_f = [sp.Matrix([x0_f, y0_f])]
    for i in range(1, N + 1):
        pos_f.append(pos_f[i - 1] - a[i] * heading_unit(th_f[i - 1]) - L[i] * heading_unit(th_f[i]))

    # Tractor: rear-axle no-slip plus the definition of v0 fixes its velocity; the front axle,
    # L0 ahead and steered by delta, has no slip along its own wheel normal.
    xd, yd = sp.symbols("xd yd", real=True)
    th_dots = [sp.Symbol(f"thd{i}", real=True) for i in range(N + 1)]
    vel_rear = sp.Matrix([xd, yd])
    sol = sp.solve(
        [vel_rear.dot(normal_unit(th_f[0])) - v0 * sp.tan(alpha[0]), vel_rear.dot(heading_unit(th_f[0])) - v0],
        [xd, yd], dict=True
    )[0]
    vel_rear = vel_rear.subs(sol)
    vel_front = vel_rear + L[0] * th_dots[0] * normal_unit(th_f[0])
    th0_dot = sp.solve(vel_front.dot(normal_unit(th_f[0] + delta)), th_dots[0])[0]

    subs_dot = {x0_f.diff(t): vel_rear[0], y0_f.diff(t): vel_rear[1], th_f[0].diff(t): th0_dot}
    rates_f = [th0_dot]
    vels_f = [vel_rear.dot(heading_unit(th_f[0]))]
    for i in range(1, N + 1):
        p_dot = pos_f[i].diff(t).xreplace({th_f[i].diff(t): th_dots[i], **subs_dot})  # structural, as subs here
        constraint = expand_polynomial(p_dot.dot(normal_unit(th_f[i]))  # linear in theta_i'
                                       - sp.tan(alpha[i]) * p_dot.dot(heading_unit(th_f[i])))
        coeff = sp.trigsimp(sp.factor(constraint.coeff(th_dots[i])))  # -L_i (sin^2 + cos^2)
        rate_i = expand_polynomial(-constraint.xreplace({th_dots[i]: 0}) / coeff)
        subs_dot[th_f[i].diff(t)] = rate_i
        p_dot = p_dot.xreplace({th_dots[i]: rate_i})
        rates_f.append(rate_i)
        vels_f.append(p_dot.dot(heading_unit(th_f[i])))

    # Replace functions of time by plain symbols.
    x0s, y0s = sp.symbols("x0 y0", real=True)
    ths = tuple(sp.Symbol(f"theta{i}", real=True) for i in range(N + 1))
    to_sym = {x0_f: x0s, y0_f: y0s, **{th_f[i]: ths[i] for i in range(N + 1)}}

    cosines = {sp.cos(th): 1 - sp.sin(th) ** 2 for th in ths}

    def plain(e):
        # Only sin^2 + cos^2 = 1 is applied, to even powers of the cosines (odd powers are left); the recursive
        # structure is left as derived. The expansions are sparse-polynomial arithmetic (derivations.expansion),
        # structurally equal to sympy.expand at a fraction of its cost (N = 7: 86 s -> see docs/performance.md).
        return replace_even_powers(e, cosines, rename=to_sym)

    rates = tuple(plain(r) for r in rates_f)
    vels = tuple(plain(v) for v in vels_f)
    positions = tuple(sp.Matrix([plain(c) for c in p]) for p in pos_f)
    psi = tuple(ths[i - 1] - ths[i] for i in range(1, N + 1))
    rhs = sp.Matrix([vel_rear[0].xreplace(to_sym), vel_rear[1].xreplace(to_sym), *rates])
    return ChainKinematics(
        N=N,
        x0=x0s,
        y0=y0s,
        theta=ths,
        v0=v0,
        delta=delta,
        L=L,
        positions=positions,
        velocities=vels,
        heading_rates=rates,
        psi=psi,
        state=(x0s, y0s, *ths),
        rhs=rhs,
        a=a,
        alpha=alpha,
    )
