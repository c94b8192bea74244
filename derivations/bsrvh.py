"""BS-RVH control law, Eqs. (13)-(18), and the common steering constraint, Eqs. (27)-(28), in sympy.

Everything is built for any ``N`` on top of :func:`derivations.kinematics.derive_chain`: the
velocities ``v_{i-1}`` and the *actual* heading rates ``theta_i'`` used by Eq. (17) are the derived
ones, not re-typed. ``sat`` is ``Min(Max(z, a), b)`` (Eq. 27) and ``wrap`` is ``atan2(sin, cos)``
(Eq. 1).

Symbols (units): path point ``xr, yr`` (m), tangent ``thr`` (rad, in the travel direction of the
last trailer) and, for the ``bsrvh-ff`` variant, curvature ``kr`` (1/m, positive to the left); gains ``K_ct`` (1/s), ``K_soft`` (m/s), ``K_head`` (1/s), ``K_psi1..N`` (1/s); limits
``psi_max1..N`` and ``delta_max`` (rad), ``delta_rate_max`` (rad/s), time step ``dt`` (s).

Examples
--------
>>> law = bsrvh_law(2)
>>> [str(s) for s in law.gains]
['K_ct', 'K_soft', 'K_head', 'K_psi1', 'K_psi2']
>>> law.e_y
-L1*sin(theta1)*cos(thr) + L1*sin(thr)*cos(theta1) - L2*sin(theta2)*cos(thr) + L2*sin(thr)*cos(theta2) - x0*sin(thr) + xr*sin(thr) + y0*cos(thr) - yr*cos(thr)
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .cache import memoised

from .kinematics import ChainKinematics, derive_chain, derive_hitch_step, normal_unit

__all__ = ["BSRVHLaw", "SteeringConstraint", "bsrvh_law", "sat", "steering_constraint", "wrap", "xreplace_keep_sat"]


def sat(z: sp.Expr, a: sp.Expr, b: sp.Expr) -> sp.Expr:
    """Eq. (27): ``min(max(z, a), b)``."""
    return sp.Min(sp.Max(z, a, evaluate=False), b, evaluate=False)


def xreplace_keep_sat(expr, rule: dict):
    """``expr.xreplace(rule)`` that rebuilds ``Min``/``Max`` unevaluated, as :func:`sat` builds them.

    A plain ``xreplace`` re-evaluates every rebuilt ``Min``/``Max``, and sympy's search for
    comparable arguments (``_find_localzeros``) dominates: for N = 3 it took ~30 s for the saturated
    closed loop. Every other node is rebuilt (and evaluated) as by ``xreplace``. Works on matrices
    elementwise.

    Examples
    --------
    >>> x, y = sp.symbols("x y")
    >>> e = sat(x + y, -1, 1)
    >>> xreplace_keep_sat(e, {y: 2 * x}) == sat(3 * x, -1, 1)
    True
    """
    memo: dict = {}  # one memo for all of a matrix's entries: they share sub-expressions (the chain's rates)
    counts: dict = {}  # node counts for the argument order of Min/Max

    def rec(e):
        if e in rule:
            return rule[e]
        if not e.args:
            return e
        hit = memo.get(e)
        if hit is not None:
            return hit
        args = [rec(a) for a in e.args]
        if all(a is b for a, b in zip(args, e.args)):
            out = e
        elif isinstance(e, (sp.Min, sp.Max)):
            out = _minmax_unevaluated(e.func, args, counts)
        else:
            out = e.func(*args)
        memo[e] = out
        return out

    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(rec)
    return rec(sp.sympify(expr))


def _node_count(e, counts: dict) -> float:
    """sympy's ``_node_count`` (tree nodes, a Float counts 1/2), memoised per node: shared sub-expressions are
    counted once instead of once per path to them (N = 6: 10 million visits for 80 Min/Max)."""
    hit = counts.get(e)
    if hit is None:
        hit = 0.5 if e.is_Float else 1 + sum(_node_count(a, counts) for a in e.args)
        counts[e] = hit
    return hit


def _minmax_unevaluated(func, args: list, counts: dict):
    """``func(*args, evaluate=False)`` with the same result, built in linear time.

    sympy orders an unevaluated ``Min``/``Max``'s arguments with ``ordered``, whose first key is the node count of
    each argument walked as a tree. When the counts are distinct that order is the counts' order, computed here
    with a memo; otherwise (ties, repeated or Derivative arguments) sympy builds it.
    """
    c = [_node_count(a, counts) for a in args]
    if len(set(c)) < len(args) or any(isinstance(a, sp.Derivative) for a in args):
        return func(*args, evaluate=False)
    obj = sp.Expr.__new__(func, *[a for _, a in sorted(zip(c, args), key=lambda t: t[0])])
    obj._argset = frozenset(args)
    return obj


def wrap(a: sp.Expr) -> sp.Expr:
    """Eq. (1): angle wrapped to ``[-pi, pi]`` as ``atan2(sin a, cos a)``."""
    return sp.atan2(sp.sin(a), sp.cos(a))


@dataclass(frozen=True)
class BSRVHLaw:
    """Symbolic BS-RVH law for ``N`` trailers.

    Lists indexed by body/stage use Python indices equal to the paper's ``i``: ``theta_dot_d[i]``
    is theta_{i,d}' for ``i = 0..N``; ``psi_d[i]``, ``z[i]``, ``z_bar[i]``, ``e_psi[i]`` and
    ``d_sat[i]`` are defined for ``i = 1..N`` (index 0 holds ``None``).
    """

    kin: ChainKinematics
    xr: sp.Symbol
    yr: sp.Symbol
    thr: sp.Symbol
    K_ct: sp.Symbol
    K_soft: sp.Symbol
    K_head: sp.Symbol
    K_psi: tuple
    psi_max: tuple
    delta_max: sp.Symbol
    e_y: sp.Expr
    beta: sp.Expr
    e_theta: sp.Expr
    e_h: sp.Expr
    theta_dot_d: tuple
    z: tuple
    z_bar: tuple
    psi_d: tuple
    e_psi: tuple
    d_sat: tuple
    delta_cmd: sp.Expr
    feedforward: bool = False
    kr: sp.Symbol | None = None
    offset_aware: bool = False

    @property
    def gains(self) -> tuple:
        """``(K_ct, K_soft, K_head, K_psi1, ..., K_psiN)``."""
        return (self.K_ct, self.K_soft, self.K_head, *self.K_psi[1:])

    @property
    def inputs(self) -> tuple:
        """Arguments of the compiled law, in order: state, path point, v0, lengths, gains, limits."""
        k = self.kin
        ref = (self.xr, self.yr, self.thr, *((self.kr,) if self.feedforward else ()))
        offs = k.a[1:] if k.offsets else ()
        return (*k.state, *ref, k.v0, *k.L, *offs, *self.gains, *self.psi_max[1:], self.delta_max)


@memoised
def bsrvh_law(N: int, reverse: bool = True, feedforward: bool = False, offsets: bool = False,
              offset_aware: bool = False) -> BSRVHLaw:
    """Build Eqs. (13)-(18) for ``N`` trailers, or the ``bsrvh-ff`` variant with curvature feed-forward.

    Parameters
    ----------
    N : int
        Number of trailers, ``N >= 1``.
    reverse : bool
        Travel direction. In reverse the travel heading of the last trailer is
        ``beta_N = wrap(theta_N + pi)`` (Eq. 14); forward it is ``theta_N``.
    feedforward : bool
        ``False``: the paper's Eq. (16), ``theta_N,d' = K_head e_h``. ``True`` (``bsrvh-ff``):
        ``theta_N,d' = kr u_N + K_head e_h`` with the last axle's travel speed ``u_N = sigma_v v_N``
        (``sigma_v = -1`` in reverse, ``v_N < 0``), i.e. the heading rate of a body that runs along the
        reference of curvature ``kr`` at its own speed. The rest of the recursion is Eqs. (17)-(18)
        unchanged; on an arc it then returns the steady hitch angles and steering with ``e_y = e_h = 0``
        (:func:`derivations.equilibria.steady_turn`, ``feedforward=True``).
    offsets : bool
        The plant has off-axle hitches (:func:`derivations.kinematics.derive_chain`): the tracking errors of
        Eqs. (13)-(14) are those of the true last axle (measured, not reconstructed by the law's model).
    offset_aware : bool
        The law's recursion knows the offsets (requires ``offsets``). ``False``: Eq. (17) as published, with
        the on-axle speeds ``v_{i-1} = v0 prod cos psi_j`` and rates ``v_{i-1} sin(psi_i) / L_i``. ``True``:
        Eq. (17) inverted through the derived hitch step (:func:`derivations.kinematics.derive_hitch_step`)
        under the steady hypothesis that the bodies ahead of trailer ``i`` turn at its desired rate
        ``w = theta_i,d'`` (exact on a steady turn): with ``c = a_i w / v_{i-1}``,

            psi_i,d = atan(c) + asin(sat(L_i w / (v_{i-1} sqrt(1 + c^2)), +-sin psi_i,max)),
            theta_{i-1},d' = (v_{i-1} sin(psi_i) / L_i + K_psi_i e_psi_i) / (1 + a_i cos(psi_i) / L_i),

        the second from ``psi_i' = theta_{i-1}' - theta_i' = K_psi_i e_psi_i`` with the derived ``theta_i'``;
        ``v_j`` are the hitch step's speeds with every rate ``w``. Both reduce to Eq. (17) at ``a_i = 0``.

    Returns
    -------
    BSRVHLaw

    Examples
    --------
    >>> law = bsrvh_law(1)
    >>> law.theta_dot_d[1] == law.K_head * law.e_h
    True
    >>> law.delta_cmd.has(sp.Min, sp.Max, sp.atan2)
    True
    >>> ff = bsrvh_law(1, feedforward=True)
    >>> ff.theta_dot_d[1] - ff.K_head * ff.e_h
    kr*(-v0*sin(theta0)*sin(theta1) - v0*cos(theta0)*cos(theta1))
    """
    if offset_aware and not offsets:
        raise ValueError("offset_aware: the offset-aware law needs the off-axle plant (offsets=True)")
    kin = derive_chain(N, offsets)
    on_axle = derive_chain(N)  # the published recursion's model: state-only speeds and rates
    xr, yr, thr = sp.symbols("xr yr thr", real=True)
    K_ct, K_soft, K_head = sp.symbols("K_ct K_soft K_head", positive=True)
    K_psi = (None, *(sp.Symbol(f"K_psi{i}", positive=True) for i in range(1, N + 1)))
    psi_max = (None, *(sp.Symbol(f"psi_max{i}", positive=True) for i in range(1, N + 1)))
    delta_max = sp.Symbol("delta_max", positive=True)
    v0 = kin.v0

    # Eq. (13): signed lateral error of the last trailer at the reference point.
    pN = kin.positions[N]
    e_y = sp.expand(normal_unit(thr).dot(pN - sp.Matrix([xr, yr])))
    # Eq. (14): travel heading and heading error.
    beta = wrap(kin.theta[N] + sp.pi) if reverse else wrap(kin.theta[N])
    e_theta = wrap(thr - beta)
    # Eq. (15)-(16): corrected heading error and desired heading rate of body N.
    e_h = wrap(e_theta - sp.atan(K_ct * e_y / (K_soft + sp.Abs(v0))))
    thd = [None] * (N + 1)
    kr = sp.Symbol("kr", real=True) if feedforward else None
    sigma_v = -1 if reverse else 1
    step = derive_hitch_step()

    def steady_speeds(i: int, w: sp.Expr) -> list:
        """The offset-aware law's speeds v_0..v_{i-1}, every body ahead of trailer i turning at ``w``."""
        v = [v0]
        for j in range(1, i):
            v.append(step.at(v[-1], w, kin.psi[j - 1], kin.L[j], kin.a[j])[0])
        return v

    if offset_aware and feedforward:  # w = kr u_N(w) + K_head e_h with u_N affine in w: solved for w
        w = sp.Symbol("w", real=True)
        u_N = sigma_v * step.at(steady_speeds(N, w)[N - 1], w, kin.psi[N - 1], kin.L[N], kin.a[N])[0]
        slope = sp.diff(u_N, w)
        thd[N] = (K_head * e_h + kr * u_N.subs(w, 0)) / (1 - kr * slope)
    else:
        thd[N] = K_head * e_h + (sigma_v * on_axle.velocities[N] * kr if feedforward else 0)
    z = [None] * (N + 1)
    z_bar = [None] * (N + 1)
    psi_d = [None] * (N + 1)
    e_psi = [None] * (N + 1)
    d_sat = [None] * (N + 1)
    # Eq. (17), rear to front; Eqs. (24)-(26) for the saturation residual.
    for i in range(N, 0, -1):
        lim = (-sp.sin(psi_max[i]), sp.sin(psi_max[i]))
        psi_i = kin.psi[i - 1]
        if offset_aware:
            v_prev = steady_speeds(i, thd[i])[i - 1]
            c = kin.a[i] * thd[i] / v_prev
            root = sp.sqrt(1 + c**2)
            z[i] = kin.L[i] * thd[i] / (v_prev * root)
            z_bar[i] = sat(z[i], *lim)
            psi_d[i] = sp.atan(c) + sp.asin(z_bar[i])
            e_psi[i] = wrap(psi_d[i] - psi_i)
            thd[i - 1] = (v_prev * sp.sin(psi_i) / kin.L[i] + K_psi[i] * e_psi[i]) / (1 + kin.a[i] * sp.cos(psi_i)
                                                                                      / kin.L[i])
            d_sat[i] = v_prev * root / kin.L[i] * (z[i] - z_bar[i])
            continue
        v_prev = on_axle.velocities[i - 1]
        z[i] = kin.L[i] * thd[i] / v_prev
        z_bar[i] = sat(z[i], *lim)
        psi_d[i] = sp.asin(z_bar[i])
        e_psi[i] = wrap(psi_d[i] - psi_i)
        thd[i - 1] = on_axle.heading_rates[i] + K_psi[i] * e_psi[i]
        d_sat[i] = v_prev / kin.L[i] * (z[i] - z_bar[i])  # Eq. (26), right-hand form
    # Eq. (18): invert the tractor kinematics under the steering-angle limit.
    delta_cmd = sp.atan(sat(kin.L[0] * thd[0] / v0, -sp.tan(delta_max), sp.tan(delta_max)))
    return BSRVHLaw(
        kin=kin,
        xr=xr,
        yr=yr,
        thr=thr,
        K_ct=K_ct,
        K_soft=K_soft,
        K_head=K_head,
        K_psi=K_psi,
        psi_max=psi_max,
        delta_max=delta_max,
        e_y=e_y,
        beta=beta,
        e_theta=e_theta,
        e_h=e_h,
        theta_dot_d=tuple(thd),
        z=tuple(z),
        z_bar=tuple(z_bar),
        psi_d=tuple(psi_d),
        e_psi=tuple(e_psi),
        d_sat=tuple(d_sat),
        delta_cmd=delta_cmd,
        feedforward=bool(feedforward),
        kr=kr,
        offset_aware=bool(offset_aware),
    )


@dataclass(frozen=True)
class SteeringConstraint:
    """Eq. (28): angle limit, then rate limit relative to the previous applied angle (rad)."""

    delta_cmd: sp.Symbol
    delta_prev: sp.Symbol
    delta_max: sp.Symbol
    delta_rate_max: sp.Symbol
    dt: sp.Symbol
    delta_lim: sp.Expr
    delta: sp.Expr


def steering_constraint() -> SteeringConstraint:
    """Build the common steering constraint of Eqs. (27)-(28).

    Examples
    --------
    >>> sc = steering_constraint()
    >>> float(sc.delta.subs({sc.delta_cmd: 1.0, sc.delta_prev: 0.0, sc.delta_max: 0.6,
    ...                      sc.delta_rate_max: 2.0, sc.dt: 0.02}))
    0.04
    """
    dc, dp, dm, drm, dt = sp.symbols("delta_cmd delta_prev delta_max delta_rate_max dt", real=True)
    delta_lim = sat(dc, -dm, dm)
    delta = dp + sat(delta_lim - dp, -drm * dt, drm * dt)
    return SteeringConstraint(dc, dp, dm, drm, dt, delta_lim, delta)
