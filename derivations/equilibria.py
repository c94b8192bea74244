"""Steady turns of the chain under unsaturated BS-RVH on a path of constant curvature (sympy).

At a steady turn every body rotates at the same rate ``omega`` about one centre, so every
``psi_i' = 0`` and, in the error coordinates of :mod:`derivations.error_dynamics`, ``e_y' = 0``
forces ``e_theta* = 0`` (the last trailer runs tangent to a circle concentric with the path).
Let ``R_i`` be the radius of axle ``i``. On-axle geometry gives, closed form in ``R_N``:

    R_{i-1}^2 = R_i^2 + L_i^2,      |psi_i| = atan(L_i / R_i),      |delta| = atan(L_0 / R_0),
    omega = sigma |v0| / R_0,       e_h* = omega / K_head,
    e_y*  = -((K_soft + |v0|) / K_ct) tan(omega / K_head),

with ``sigma = sign(kappa)``. The hitch and steering angles turn against ``sigma`` in reverse
(``theta_i' = v_{i-1} sin(psi_i) / L_i`` with ``v_{i-1} < 0``). ``e_h* = omega / K_head`` because
every hitch stage settles (``e_psi_i = 0``) and then ``theta_N' = theta_{N,d}' = K_head e_h``.
The law has no curvature feed-forward, so the heading rate can only be commanded by a standing
error: ``e_y*`` is nonzero and points *outward* (``sigma e_y* < 0``).

Off-axle hitches (hitch ``i`` a distance ``a_i`` behind axle ``i-1``, ``offsets=True``): the hitch point
is at ``sqrt(R_{i-1}^2 + a_i^2)`` and at ``sqrt(R_i^2 + L_i^2)`` from the centre, so

    R_{i-1}^2 = R_i^2 + L_i^2 - a_i^2,      |psi_i| = atan(L_i / R_i) + atan(a_i / R_{i-1})

(signed as above); the rest is unchanged. This is the steady turn of the *offset-aware* law, which
inverts the off-axle hitch exactly on a steady turn (:func:`derivations.bsrvh.bsrvh_law`); under the
published recursion on an off-axle plant the hitch stages settle with ``e_psi_i != 0`` and the turn has
no closed form (:mod:`analysis.model.equilibrium` solves it by Newton).

With the curvature feed-forward of ``bsrvh-ff`` (``theta_N,d' = kappa u_N + K_head e_h``) the
heading rate is commanded by the reference itself: ``omega = kappa u_N`` on the path, so
``e_h* = 0`` and ``e_y* = 0``, and the path radius is ``R_N`` exactly (``feedforward=True``).

The path radius is then ``R = 1/|kappa| = R_N + sigma e_y*(R_N)``; this is strictly increasing in
``R_N`` (see :attr:`SteadyTurn.dpath_dRN`), so for every curvature there is exactly one steady turn,
but it is the root of a transcendental equation (``tan`` of ``1/sqrt``) and is solved numerically
in :mod:`analysis.linear.linearize`. Whether it is *unsaturated* (``|delta*| <= delta_max``,
``|psi_i*| <= psi_i,max``) is a separate check.

Examples
--------
>>> st = steady_turn(2, +1)
>>> st.R[0]
sqrt(L1**2 + L2**2 + R_N**2)
>>> st.psi[2]
-atan(L2/R_N)
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .cache import disk_cached, memoised

from .bsrvh import bsrvh_law
from .error_dynamics import error_dynamics

__all__ = ["SteadyTurn", "steady_turn"]


@dataclass(frozen=True)
class SteadyTurn:
    """Closed-form steady turn, parametrised by the last axle's radius ``R_N`` (m).

    Attributes
    ----------
    N, sigma : int
        Number of trailers and turn direction ``sign(kappa)`` (+1 left, -1 right).
    R_N : sympy.Symbol
        Radius of the last axle's circle, m.
    R : tuple
        Axle radii ``R_0 .. R_N``, m.
    psi : tuple
        ``(None, psi_1*, ..., psi_N*)``, rad.
    delta, omega, u_N : sympy.Expr
        Steering angle (rad), turn rate (rad/s), last-axle speed (m/s).
    e_y, e_theta, e_h : sympy.Expr
        BS-RVH steady offsets: m, rad, rad.
    path_radius, kappa : sympy.Expr
        Reference radius ``R_N + sigma e_y*`` (m) and curvature ``sigma / path_radius`` (1/m).
    dpath_dRN : sympy.Expr
        ``d path_radius / d R_N`` (dimensionless), written as 1 + (a sum of positive terms).
    """

    N: int
    sigma: int
    R_N: sp.Symbol
    R: tuple
    psi: tuple
    delta: sp.Expr
    omega: sp.Expr
    u_N: sp.Expr
    e_y: sp.Expr
    e_theta: sp.Expr
    e_h: sp.Expr
    path_radius: sp.Expr
    kappa: sp.Expr
    dpath_dRN: sp.Expr

    def error_state(self) -> dict:
        """Substitution ``{e_y, e_theta, psi_i, kappa: value}`` for :func:`error_dynamics` expressions."""
        ed = error_dynamics(self.N)
        sub = {ed.e_y: self.e_y, ed.e_theta: self.e_theta, ed.kappa: self.kappa}
        sub.update({ed.psi[i]: self.psi[i] for i in range(1, self.N + 1)})
        return sub


@memoised
@disk_cached
def steady_turn(N: int, sigma: int, reverse: bool = True, feedforward: bool = False,
                offsets: bool = False) -> SteadyTurn:
    """Closed-form steady turn of the ``N``-trailer chain in direction ``sigma`` (+1 or -1).

    Parameters
    ----------
    N : int
        Number of trailers.
    sigma : int
        ``sign(kappa)``: +1 for a left-turning path (in the travel direction), -1 for right.
    reverse : bool
        Travel direction; in reverse ``v0 < 0``.
    feedforward : bool
        The ``bsrvh-ff`` law: ``e_h* = e_y* = 0`` and ``path_radius = R_N``. The turn geometry is the same.
    offsets : bool
        Off-axle hitches with offsets ``a1..aN`` (m) under the offset-aware law.

    Examples
    --------
    >>> st = steady_turn(1, -1)
    >>> st.e_h
    -Abs(v0)/(K_head*sqrt(L1**2 + R_N**2))
    >>> steady_turn(1, -1, feedforward=True).path_radius
    R_N
    """
    if sigma not in (1, -1):
        raise ValueError(f"sigma = {sigma!r}: must be +1 or -1")
    law = bsrvh_law(N, reverse, feedforward, offsets, offsets)  # its symbols are those of closed_loop(N)
    L, a_off = law.kin.L, law.kin.a
    v0 = law.kin.v0
    R_N = sp.Symbol("R_N", positive=True)
    R = [None] * (N + 1)
    R[N] = R_N
    for i in range(N, 0, -1):
        R[i - 1] = sp.sqrt(R[i] ** 2 + L[i] ** 2 - a_off[i] ** 2)
    R = [sp.sqrt(sp.expand(r**2)) for r in R]
    s_v = -1 if reverse else 1  # sign(v0)
    psi = (None, *(sigma * s_v * (sp.atan(L[i] / R[i]) + sp.atan(a_off[i] / R[i - 1])) for i in range(1, N + 1)))
    delta = sigma * s_v * sp.atan(L[0] / R[0])
    speed = sp.Abs(v0)
    omega = sigma * speed / R[0]
    u_N = speed * R_N / R[0]
    if feedforward:  # omega = kappa u_N with kappa = sigma / R_N: nothing is left for K_head e_h
        e_h = e_y = sp.Integer(0)
        dpath = sp.Integer(1)
    else:
        e_h = omega / law.K_head
        e_y = -(law.K_soft + speed) / law.K_ct * sp.tan(e_h)
        a = (law.K_soft + speed) / law.K_ct
        dpath = 1 + a * (1 + sp.tan(e_h) ** 2) * speed / law.K_head * R_N / R[0] ** 3
    path_radius = R_N + sigma * e_y
    if sp.simplify(sp.diff(path_radius, R_N) - dpath) != 0:
        raise RuntimeError("dpath_dRN does not match the derivative of the path radius")
    return SteadyTurn(N=N, sigma=sigma, R_N=R_N, R=tuple(R), psi=psi, delta=delta, omega=omega, u_N=u_N,
                      e_y=e_y, e_theta=sp.Integer(0), e_h=e_h, path_radius=path_radius,
                      kappa=sigma / path_radius, dpath_dRN=dpath)
