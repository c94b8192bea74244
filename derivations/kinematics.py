"""On-axle chained kinematics of a tractor with N passive trailers, derived in sympy.

The model is *derived*, not transcribed: the only inputs are the rigid hitch geometry
(hitch ``i`` sits at the axle centre of body ``i-1``; the axle of trailer ``i`` lies ``L_i``
behind it along the trailer's heading) and the no-slip constraint of every axle (the axle-centre
velocity has no component along the axle). Solving the constraints for the heading rates gives
the paper's Eqs. (2)-(12) for N = 2 and, in general,

    v_i = v_{i-1} cos(psi_i),     theta_i' = (v_{i-1} / L_i) sin(psi_i),   psi_i = theta_{i-1} - theta_i.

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

__all__ = ["ChainKinematics", "derive_chain", "heading_unit", "normal_unit"]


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


@lru_cache(maxsize=None)
def derive_chain(N: int) -> ChainKinematics:
    """Derive the on-axle chain kinematics for ``N >= 1`` trailers from geometry and no-slip.

    Parameters
    ----------
    N : int
        Number of passive trailers, ``N >= 1``.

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
    t = sp.Symbol("t", real=True)
    v0 = sp.Symbol("v0", real=True)
    delta = sp.Symbol("delta", real=True)
    L = tuple(sp.Symbol(f"L{i}", positive=True) for i in range(N + 1))
    th_f = [sp.Function(f"theta{i}", real=True)(t) for i in range(N + 1)]
    x0_f = sp.Function("x0", real=True)(t)
    y0_f = sp.Function("y0", real=True)(t)

    # Rigid geometry: axle of body i is L_i behind hitch i, which is the axle of body i-1.
    pos_f = [sp.Matrix([x0_f, y0_f])]
    for i in range(1, N + 1):
        pos_f.append(pos_f[i - 1] - L[i] * heading_unit(th_f[i]))

    # Tractor: rear-axle no-slip plus the definition of v0 fixes its velocity; the front axle,
    # L0 ahead and steered by delta, has no slip along its own wheel normal.
    xd, yd = sp.symbols("xd yd", real=True)
    th_dots = [sp.Symbol(f"thd{i}", real=True) for i in range(N + 1)]
    vel_rear = sp.Matrix([xd, yd])
    sol = sp.solve(
        [vel_rear.dot(normal_unit(th_f[0])), vel_rear.dot(heading_unit(th_f[0])) - v0], [xd, yd], dict=True
    )[0]
    vel_rear = vel_rear.subs(sol)
    vel_front = vel_rear + L[0] * th_dots[0] * normal_unit(th_f[0])
    th0_dot = sp.solve(vel_front.dot(normal_unit(th_f[0] + delta)), th_dots[0])[0]

    subs_dot = {x0_f.diff(t): vel_rear[0], y0_f.diff(t): vel_rear[1], th_f[0].diff(t): th0_dot}
    rates_f = [th0_dot]
    vels_f = [vel_rear.dot(heading_unit(th_f[0]))]
    for i in range(1, N + 1):
        p_dot = pos_f[i].diff(t).subs(th_f[i].diff(t), th_dots[i]).subs(subs_dot)
        constraint = sp.expand(p_dot.dot(normal_unit(th_f[i])))  # linear in theta_i'
        coeff = sp.trigsimp(sp.factor(constraint.coeff(th_dots[i])))  # -L_i (sin^2 + cos^2)
        rate_i = sp.expand(-constraint.subs(th_dots[i], 0) / coeff)
        subs_dot[th_f[i].diff(t)] = rate_i
        p_dot = p_dot.subs(th_dots[i], rate_i)
        rates_f.append(rate_i)
        vels_f.append(p_dot.dot(heading_unit(th_f[i])))

    # Replace functions of time by plain symbols.
    x0s, y0s = sp.symbols("x0 y0", real=True)
    ths = tuple(sp.Symbol(f"theta{i}", real=True) for i in range(N + 1))
    to_sym = {x0_f: x0s, y0_f: y0s, **{th_f[i]: ths[i] for i in range(N + 1)}}

    pythagoras = {sp.cos(th) ** 2: 1 - sp.sin(th) ** 2 for th in ths}

    def plain(e):
        # Only sin^2 + cos^2 = 1 is applied; the recursive structure is left as derived.
        return sp.expand(sp.expand(sp.sympify(e).subs(to_sym)).subs(pythagoras))

    rates = tuple(plain(r) for r in rates_f)
    vels = tuple(plain(v) for v in vels_f)
    positions = tuple(sp.Matrix([plain(c) for c in p]) for p in pos_f)
    psi = tuple(ths[i - 1] - ths[i] for i in range(1, N + 1))
    rhs = sp.Matrix([vel_rear[0].subs(to_sym), vel_rear[1].subs(to_sym), *rates])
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
    )
