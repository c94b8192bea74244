"""The one symbolic closed loop: plant (chain kinematics + steering actuator) under a law, every view.

Built for any ``N`` from :func:`derivations.kinematics.derive_chain` (the plant) and
:func:`derivations.bsrvh.bsrvh_law` (the law) *as they are*: ``sat`` stays ``Min/Max`` and
``wrap`` stays ``atan2(sin, cos)``; no simplification is done, so the build takes well under a second
for every N (:func:`derivations.error_dynamics.error_dynamics`, the simplified unsaturated form used
by the symbolic Routh analysis, is slower by orders of magnitude).

Views (:class:`SymbolicClosedLoop`):

- **error coordinates** ``x = (e_y, e_theta, psi_N, ..., psi_1[, delta])`` (m, rad) on a reference of
  constant curvature ``kappa`` (1/m, positive to the left). By invariance the reference point is put at
  the origin with tangent 0 (centre of curvature at ``(0, 1/kappa)``) and the path-frame kinematics are

      e_y' = n . p_N',    s' = t . p_N' / (1 - kappa e_y),    e_theta' = kappa s' - theta_N',
      psi_i' = theta_{i-1}' - theta_i';

  saturated (``f_sat``, every Min/Max of the law kept) and saturation-free (``f_free``, each
  ``sat(z, a, b)`` node replaced by ``z``), the plant with its input (``f_open``: steering angle, or
  the steering command when the actuator has a state), the command ``delta_cmd`` and the saturation
  ``ratios``;
- **absolute coordinates**: the simulator's state ``(x0, y0, theta_0..theta_N)`` with its right-hand
  side ``absolute_rhs`` (input ``delta``) and the law ``law.delta_cmd`` against a reference pose
  ``(xr, yr, thr)``;
- **the Euler map** :meth:`SymbolicClosedLoop.euler_map` in the order the simulator runs it.

Hitches (``offsets``, ``offset_aware``): on-axle (the paper), or off-axle with offsets ``a_i`` (m) in the
plant (:func:`derivations.kinematics.derive_chain`), the law's recursion either unaware of them (Eq. 17 as
published) or inverting the off-axle hitch (:func:`derivations.bsrvh.bsrvh_law`).

Law (``feedforward``): the paper's BS-RVH, or ``bsrvh-ff`` whose Eq. (16) adds the heading rate
``kappa u_N`` of the reference arc (:func:`derivations.bsrvh.bsrvh_law`), so that arcs are equilibria
with ``e_y = 0``.

Steering actuator (``actuator``):

- ``"ideal"``: ``delta = delta_cmd`` (Eq. 18, angle limit included); the steering angle is not a state.
- ``"lag"``: first-order lag ``tau_delta`` (s) with the rate limit, the steering angle is the last state:
  ``delta' = sat((delta_cmd - delta) / tau_delta, -delta_rate_max, delta_rate_max)``.
  Its Euler map, in the simulator's order (command from the state at step k, then the actuator, then the
  chain with the new angle), is ``delta(k) = delta(k-1) + sat((dt / tau) (delta_cmd(k) - delta(k-1)),
  +-delta_rate_max dt)``: Eq. (28) exactly when ``tau = dt``.

Examples
--------
>>> cl = closed_loop(2)
>>> [str(s) for s in cl.state]
['e_y', 'e_theta', 'psi2', 'psi1']
>>> [str(s) for s in closed_loop(1, actuator="lag").state]
['e_y', 'e_theta', 'psi1', 'delta']
>>> cl.param_names[:3]
('v0', 'L0', 'L1')
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .cache import disk_cached, memoised

from .bsrvh import BSRVHLaw, bsrvh_law, sat, xreplace_keep_sat

__all__ = ["ACTUATORS", "SymbolicClosedLoop", "closed_loop", "error_state_names"]

#: Steering-actuator models of the plant description.
ACTUATORS = ("ideal", "lag")


def error_state_names(N: int, steering_state: bool = False) -> tuple[str, ...]:
    """``("e_y", "e_theta", "psi_N", ..., "psi_1"[, "delta"])``: the error-state order used everywhere.

    Examples
    --------
    >>> error_state_names(2)
    ('e_y', 'e_theta', 'psi_2', 'psi_1')
    """
    return ("e_y", "e_theta", *[f"psi_{i}" for i in range(N, 0, -1)], *(("delta",) if steering_state else ()))


@dataclass(frozen=True)
class SymbolicClosedLoop:
    """The closed loop of ``N`` trailers under ``law`` with a steering ``actuator`` (module docstring).

    Attributes
    ----------
    N : int
    reverse : bool
        Travel direction of Eq. (14).
    actuator : str
        One of :data:`ACTUATORS`.
    law : BSRVHLaw
        The law (its ``kin`` is the plant's chain kinematics).
    state : tuple of sympy.Symbol
        Error state, :func:`error_state_names` order.
    kappa : sympy.Symbol
        Reference curvature, 1/m.
    u : sympy.Symbol
        Plant input of ``f_open``: the steering angle ``delta`` (ideal actuator) or the command
        ``delta_cmd`` (lag actuator), rad.
    f_sat, f_free : sympy.Matrix
        ``x'`` with every saturation, and with each ``sat`` node replaced by its argument.
    f_open : sympy.Matrix
        ``x'`` of the plant with input ``u`` (saturation-free actuator).
    delta_cmd : sympy.Expr
        Eq. (18) in error coordinates (angle limit included), rad.
    delta_cmd_free : sympy.Expr
        The same command with every saturation removed.
    ratios : sympy.Matrix
        ``z_i / sin psi_max_i`` (i = 1..N) and ``L0 theta_0d' / (v0 tan delta_max)``: the law is
        saturation-free iff every ``|ratio| <= 1``.
    params : tuple of sympy.Symbol
        Numeric parameters of every expression, named by :attr:`param_names`.
    param_names : tuple of str
        ``v0, L0..LN[, a1..aN][, alpha0..alphaN], K_ct, K_soft, K_head, K_psi1..K_psiN, psi_max1..psi_maxN,
        delta_max[, v_ratio]`` and, with the lag actuator, ``tau_delta, delta_rate_max`` (the offsets with
        ``offsets``, the slip angles with ``slip``, the speed ratio with ``speed_mismatch`` only).
    absolute_state, absolute_rhs : tuple, sympy.Matrix
        The simulator's state and its time derivative for steering angle ``law.kin.delta``.
    """

    N: int
    reverse: bool
    actuator: str
    law: BSRVHLaw
    state: tuple
    kappa: sp.Symbol
    u: sp.Symbol
    f_sat: sp.Matrix
    f_free: sp.Matrix
    f_open: sp.Matrix
    delta_cmd: sp.Expr
    delta_cmd_free: sp.Expr
    ratios: sp.Matrix
    params: tuple
    param_names: tuple
    absolute_state: tuple
    absolute_rhs: sp.Matrix
    offsets: bool = False
    speed_mismatch: bool = False
    slip: bool = False

    @property
    def offset_aware(self) -> bool:
        """Whether the law's recursion knows the hitch offsets."""
        return self.law.offset_aware

    @property
    def feedforward(self) -> bool:
        """Whether the law is ``bsrvh-ff`` (curvature feed-forward in Eq. 16)."""
        return self.law.feedforward

    @property
    def steering_state(self) -> bool:
        """Whether the steering angle is the last state."""
        return self.actuator != "ideal"

    @property
    def names(self) -> tuple[str, ...]:
        """State names, :func:`error_state_names`."""
        return error_state_names(self.N, self.steering_state)

    def euler_map(self, dt: sp.Expr, saturated: bool = True) -> sp.Matrix:
        """One step of the discrete loop the simulator iterates (explicit Euler at step ``dt``, s).

        Ideal actuator: ``x + dt f(x)``. Lag actuator: the new steering angle first (module docstring),
        then the chain advanced with it. ``saturated=False`` removes the law's and the actuator's
        saturations.
        """
        x = sp.Matrix(self.state)
        if not self.steering_state:
            return x + dt * (self.f_sat if saturated else self.f_free)
        tau, rate = self.params[-2], self.params[-1]
        d_prev = self.state[-1]
        cmd = self.delta_cmd if saturated else self.delta_cmd_free
        inc = dt / tau * (cmd - d_prev)
        d_new = d_prev + (sat(inc, -rate * dt, rate * dt) if saturated else inc)
        chain = xreplace_keep_sat(self.f_open[:-1, :], {self.state[-1]: d_new})
        return sp.Matrix([*(x[:-1, :] + dt * chain), d_new])


@memoised
@disk_cached
def closed_loop(N: int, reverse: bool = True, actuator: str = "ideal", feedforward: bool = False,
                offsets: bool = False, offset_aware: bool = False, speed_mismatch: bool = False,
                slip: bool = False) -> SymbolicClosedLoop:
    """Build the closed loop of ``N`` trailers under BS-RVH or ``bsrvh-ff`` (module docstring).

    Parameters
    ----------
    N : int
        Number of trailers, ``N >= 1``.
    reverse : bool
        Travel direction (Eq. 14).
    actuator : str
        ``"ideal"`` or ``"lag"`` (:data:`ACTUATORS`).
    feedforward : bool
        The law's curvature feed-forward (:func:`derivations.bsrvh.bsrvh_law`); its reference curvature
        ``kr`` is the path's, ``kappa``.
    offsets, offset_aware : bool
        Off-axle hitches in the plant, and a law that knows them (:func:`derivations.bsrvh.bsrvh_law`).
    speed_mismatch : bool
        The law assumes the speed ``v_ratio v0`` (parameter ``v_ratio``, after ``delta_max``): every ``v0`` of the
        law is replaced by it, the plant keeps ``v0``.
    slip : bool
        Kinematic lateral slip ``alpha0..alphaN`` (rad) in the plant (:func:`derivations.kinematics.derive_chain`);
        the law does not know it. Parameters after the offsets.

    Raises
    ------
    ValueError
        For an unknown actuator.
    """
    if actuator not in ACTUATORS:
        raise ValueError(f"actuator = {actuator!r}: choose one of {', '.join(ACTUATORS)}")
    law = bsrvh_law(N, reverse, feedforward, offsets, offset_aware)
    kin = law.kin
    e_y, e_th = sp.symbols("e_y e_theta", real=True)
    kappa = sp.Symbol("kappa", real=True)
    psi = {i: sp.Symbol(f"psi{i}", real=True) for i in range(1, N + 1)}
    th = [None] * (N + 1)
    th[N] = -e_th - (sp.pi if reverse else 0)
    for i in range(N, 0, -1):
        th[i - 1] = th[i] + psi[i]
    reach = sum((kin.L[i] * sp.Matrix([sp.cos(th[i]), sp.sin(th[i])])
                 + kin.a[i] * sp.Matrix([sp.cos(th[i - 1]), sp.sin(th[i - 1])]) for i in range(1, N + 1)),
                sp.zeros(2, 1))
    p0 = sp.Matrix([0, e_y]) + reach
    to_err = {kin.x0: p0[0], kin.y0: p0[1], **{kin.theta[i]: th[i] for i in range(N + 1)},
              law.xr: 0, law.yr: 0, law.thr: 0, **({law.kr: kappa} if feedforward else {})}

    v_ratio = sp.Symbol("v_ratio", positive=True)
    assumed = {kin.v0: v_ratio * kin.v0} if speed_mismatch else {}
    u0 = kin.L[0] * law.theta_dot_d[0] / kin.v0
    free: dict = {}  # z_bar[i] -> z[i] with every inner stage's z_bar already replaced (rear to front)
    for i in range(N, 0, -1):
        free[law.z_bar[i]] = xreplace_keep_sat(law.z[i], free)
    delta_free_abs = xreplace_keep_sat(sp.atan(xreplace_keep_sat(u0, free)), assumed)
    delta_cmd_abs = xreplace_keep_sat(law.delta_cmd, assumed)

    from .kinematics import derive_chain

    plant = derive_chain(N, offsets, True) if slip else kin  # the same state, positions and symbols as the law's
    q = sp.Matrix(kin.state)
    p_dot = kin.positions[N].jacobian(q) * plant.rhs

    def chain(delta):
        """Error-coordinate chain kinematics for steering angle ``delta`` (absolute coordinates or a symbol)."""
        rhs = xreplace_keep_sat(plant.rhs, {kin.delta: delta})
        pd = xreplace_keep_sat(p_dot, {kin.delta: delta})
        s_dot = pd[0] / (1 - kappa * e_y)
        f = [pd[1], kappa * s_dot - rhs[2 + N], *[rhs[2 + i - 1] - rhs[2 + i] for i in range(N, 0, -1)]]
        return list(xreplace_keep_sat(sp.Matrix(f), to_err))

    delta_sat = xreplace_keep_sat(delta_cmd_abs, to_err)
    delta_free = xreplace_keep_sat(delta_free_abs, to_err)

    ratios = [xreplace_keep_sat(law.z[i] / sp.sin(law.psi_max[i]), assumed) for i in range(1, N + 1)]
    ratios.append(xreplace_keep_sat(u0 / sp.tan(law.delta_max), assumed))
    params = [kin.v0, *kin.L, *(kin.a[1:] if offsets else ()), *(plant.alpha if slip else ()), *law.gains,
              *law.psi_max[1:], law.delta_max,
              *((v_ratio,) if speed_mismatch else ())]
    state = [e_y, e_th, *[psi[i] for i in range(N, 0, -1)]]
    if actuator == "ideal":
        u = kin.delta
        f_sat, f_free, f_open = chain(delta_cmd_abs), chain(delta_free_abs), chain(u)
    else:
        d = sp.Symbol("delta", real=True)
        tau, rate = sp.Symbol("tau_delta", positive=True), sp.Symbol("delta_rate_max", positive=True)
        u = sp.Symbol("delta_cmd", real=True)
        state.append(d)
        params += [tau, rate]
        body = chain(d)
        f_sat = [*body, sat((delta_sat - d) / tau, -rate, rate)]
        f_free = [*body, (delta_free - d) / tau]
        f_open = [*body, (u - d) / tau]
    names = tuple(str(p) for p in params)
    return SymbolicClosedLoop(N=N, reverse=reverse, actuator=actuator, law=law, state=tuple(state), kappa=kappa, u=u,
                              f_sat=sp.Matrix(f_sat), f_free=sp.Matrix(f_free), f_open=sp.Matrix(f_open),
                              delta_cmd=delta_sat, delta_cmd_free=delta_free,
                              ratios=xreplace_keep_sat(sp.Matrix(ratios), to_err), params=tuple(params),
                              param_names=names, absolute_state=kin.state, absolute_rhs=plant.rhs,
                              offsets=bool(offsets), speed_mismatch=bool(speed_mismatch), slip=bool(slip))
