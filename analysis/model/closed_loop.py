"""The one compiled closed-loop model: plant, actuator and law from derivations/, behind every analysis.

:class:`ClosedLoop` is built from a :class:`~analysis.config.params.Config` (geometry, gains,
limits, speed, actuator). Its symbolic source is :func:`derivations.closed_loop.closed_loop`; the
compile step (pydy style, explicit) turns it into CasADi functions *once per* ``(N, reverse,
actuator, feedforward)``, with the numeric parameters as a function input (do-mpc style), so that a model for
other gains costs a parameter vector, not a rebuild. It offers, in error coordinates
``x = (e_y, e_theta, psi_N, ..., psi_1[, delta])`` (m, rad; :attr:`ClosedLoop.names`):

- the right-hand side, saturated and saturation-free, and its AD Jacobian (numpy and CasADi);
- the Euler map the simulator iterates (:meth:`ClosedLoop.euler`);
- the plant with its input and the feedback row (the pieces of a linearisation);
- :meth:`ClosedLoop.equilibrium`: the closed-form steady turn (Newton in
  :meth:`ClosedLoop.newton_equilibrium` is its test oracle);
- :meth:`ClosedLoop.linearize`: continuous and Euler-discrete linearisations with python-control
  ``StateSpace`` objects whose states are named;
- the gain names and gain vector (:mod:`analysis.model.gains`).

Examples
--------
>>> from analysis.config.params import load_config
>>> m = ClosedLoop(load_config())
>>> m.names
('e_y', 'e_theta', 'psi_2', 'psi_1')
>>> float(abs(m.f([0.0, 0.0, 0.0, 0.0], 0.0)).max())
0.0
>>> m.linearize().hurwitz
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np
import sympy as sp

from analysis.config.params import Config
from analysis.errors import ConfigError
from analysis.model.coordinates import absolute_from_error, arc_pose, error_from_absolute, project
from analysis.model.gains import gain_names, gain_overrides, gain_vector
from derivations.closed_loop import SymbolicClosedLoop, closed_loop
from derivations.export import to_casadi

__all__ = ["ClosedLoop", "absolute_from_error", "arc_pose", "error_from_absolute", "project"]


@dataclass(frozen=True, eq=False)
class _Compiled:
    """CasADi functions of one symbolic loop; every function takes the parameter vector ``p`` last."""

    sym: SymbolicClosedLoop
    x: ca.SX
    kappa: ca.SX
    p: ca.SX
    f_sat: ca.SX
    F: ca.Function  # (x, kappa, p) -> x'
    F_free: ca.Function
    J: ca.Function  # (x, kappa, p) -> dF/dx
    J_free: ca.Function
    plant: ca.Function  # (x, u, kappa, p) -> (A_ol, B) of the saturation-free plant
    open_loop: ca.Function  # (x, u, kappa, p) -> x' of the plant under the input u
    K: ca.Function  # (x, kappa, p) -> d delta_cmd_free / dx (1 x n)
    R: ca.Function  # (x, kappa, p) -> saturation ratios
    D: ca.Function  # (x, kappa, p) -> delta_cmd (rad)
    D_free: ca.Function  # (x, kappa, p) -> delta_cmd_free (rad): the law before the saturations
    step: ca.Function  # (x, kappa, p, dt) -> Euler map
    J_step: ca.Function  # (x, kappa, p, dt) -> d(Euler map)/dx
    ratios_sx: ca.SX


#: The Euler step symbol of :meth:`derivations.closed_loop.SymbolicClosedLoop.euler_map` (s).
_DT = sp.Symbol("dt", positive=True)


@lru_cache(maxsize=None)
def _compile(N: int, reverse: bool, actuator: str, feedforward: bool = False, offsets: bool = False,
             offset_aware: bool = False, speed_mismatch: bool = False, slip: bool = False) -> _Compiled:
    sym = closed_loop(N, reverse, actuator, feedforward, offsets, offset_aware, speed_mismatch, slip)
    n = len(sym.state)
    x = ca.SX.sym("x", n)
    kappa = ca.SX.sym("kappa")
    p = ca.SX.sym("p", len(sym.params))
    u = ca.SX.sym("u")
    smap = {s: x[k] for k, s in enumerate(sym.state)}
    smap[sym.kappa] = kappa
    smap[sym.u] = u
    smap.update({s: p[k] for k, s in enumerate(sym.params)})
    memo: dict = {}
    cas = lambda e: to_casadi(e, smap, memo)  # noqa: E731
    f_sat, f_free, f_open = cas(sym.f_sat), cas(sym.f_free), cas(sym.f_open)
    d_free = cas(sym.delta_cmd_free)
    dts = ca.SX.sym("dts")
    step = to_casadi(sym.euler_map(_DT), {**smap, _DT: dts}, memo)
    args, names = [x, kappa, p], ["x", "kappa", "p"]
    return _Compiled(
        sym=sym, x=x, kappa=kappa, p=p, f_sat=f_sat,
        F=ca.Function("f_sat", args, [f_sat], names, ["xdot"]),
        F_free=ca.Function("f_free", args, [f_free], names, ["xdot"]),
        J=ca.Function("jac_sat", args, [ca.jacobian(f_sat, x)]),
        J_free=ca.Function("jac_free", args, [ca.jacobian(f_free, x)]),
        plant=ca.Function("plant", [x, u, kappa, p], [ca.jacobian(f_open, x), ca.jacobian(f_open, u)]),
        open_loop=ca.Function("f_open", [x, u, kappa, p], [f_open]),
        K=ca.Function("feedback_row", [x, kappa, p], [ca.jacobian(d_free, x)]),
        R=ca.Function("sat_ratios", [x, kappa, p], [cas(sym.ratios)]), ratios_sx=cas(sym.ratios),
        D=ca.Function("delta_cmd", [x, kappa, p], [cas(sym.delta_cmd)]),
        D_free=ca.Function("delta_cmd_free", [x, kappa, p], [d_free]),
        step=ca.Function("euler_map", [x, kappa, p, dts], [step]),
        J_step=ca.Function("euler_jac", [x, kappa, p, dts], [ca.jacobian(step, x)]),
    )


def parameter_values(cfg: Config, sym: SymbolicClosedLoop) -> np.ndarray:
    """Numeric values of ``sym.params`` from a configuration (SI units, rad)."""
    v, lim, run = cfg.vehicle, cfg.limits, cfg.run
    vals = {"v0": run.v0_m_s, "L0": v.L0_m, **{f"L{i}": L for i, L in enumerate(v.L_m, start=1)},
            **{f"a{i}": a for i, a in enumerate(v.hitch_offsets_m, start=1)},
            **{f"alpha{i}": math.radians(x) for i, x in enumerate(cfg.slip.angle_deg)},
            **dict(zip(gain_names(cfg.N), gain_vector(cfg))),
            **{f"psi_max{i}": math.radians(a) for i, a in enumerate(lim.psi_cmd_max_deg, start=1)},
            "delta_max": math.radians(lim.delta_max_deg), "v_ratio": cfg.speed.law_speed_ratio,
            "tau_delta": (cfg.actuator.steering_lag_s or run.dt_s), "delta_rate_max": math.radians(
                lim.delta_rate_max_deg_s)}
    return np.array([float(vals[k]) for k in sym.param_names], dtype=np.float64)


class ClosedLoop:
    """The compiled closed loop of one configuration (module docstring).

    Parameters
    ----------
    cfg : Config
        Geometry, gains, limits, speed and actuator; ``cfg.run.reverse`` selects Eq. (14)'s travel heading and
        ``cfg.bsrvh.feedforward`` the law (the paper's, or ``bsrvh-ff``). Nonzero ``vehicle.hitch_offsets_m`` (or
        ``bsrvh.offset_aware``) compile the off-axle plant, with the law's recursion on-axle or offset-aware.
    steering_state : bool, optional
        Make the steering angle a state. Default: only when ``cfg.actuator.steering_lag_s > 0``. With
        ``steering_lag_s = 0`` and ``steering_state=True`` the lag is ``tau = dt``, whose Euler map is
        Eq. (28) exactly (the simulator's loop with its rate limit).

    Attributes
    ----------
    cfg : Config
    N : int
    feedforward : bool
        The ``bsrvh-ff`` law (curvature feed-forward).
    offsets, offset_aware : bool
        The off-axle plant is compiled (some ``a_i != 0``), and the law knows the offsets.
    sym : derivations.closed_loop.SymbolicClosedLoop
        The symbolic source.
    x, kappa : casadi.SX
        Error state and reference curvature (1/m) of the CasADi functions.
    f_expr : casadi.SX
        Saturated right-hand side with this configuration's parameters substituted (for NLPs).
    F, F_free, J : casadi.Function
        ``(x, kappa) -> x'`` saturated and saturation-free, and the AD Jacobian of ``F``, with this
        configuration's parameters bound.
    R : casadi.Function
        ``(x, kappa) -> saturation ratios`` with the parameters bound (``kappa`` enters only ``bsrvh-ff``).
    p : numpy.ndarray
        Parameter vector (``sym.param_names`` order) of this configuration.
    """

    def __init__(self, cfg: Config, steering_state: bool | None = None):
        if steering_state is None:
            steering_state = cfg.actuator.steering_lag_s > 0.0
        self.cfg = cfg
        self.N = cfg.N
        self.reverse = bool(cfg.run.reverse)
        self.actuator = "lag" if steering_state else "ideal"
        self.feedforward = bool(cfg.bsrvh.feedforward)
        self.offset_aware = bool(cfg.bsrvh.offset_aware)
        self.offsets = self.offset_aware or any(a != 0.0 for a in cfg.vehicle.hitch_offsets_m)
        self.speed_mismatch = cfg.speed.law_speed_ratio != 1.0
        self.slip = any(x != 0.0 for x in cfg.slip.angle_deg)  # the model's slip: the constant angles
        self._c = _compile(self.N, self.reverse, self.actuator, self.feedforward, self.offsets, self.offset_aware,
                           self.speed_mismatch, self.slip)
        self.sym = self._c.sym
        self.p = parameter_values(cfg, self.sym)
        self.x, self.kappa = self._c.x, self._c.kappa
        self.f_expr = ca.substitute(self._c.f_sat, self._c.p, ca.DM(self.p))
        bind = lambda fun, name: ca.Function(name, [self.x, self.kappa], [fun(self.x, self.kappa, self.p)],  # noqa: E731
                                             ["x", "kappa"], ["out"])
        self.F = bind(self._c.F, "f_sat")
        self.F_free = bind(self._c.F_free, "f_free")
        self.J = bind(self._c.J, "jac_sat")
        self.R = ca.Function("sat_ratios", [self.x, self.kappa],
                             [ca.substitute(self._c.ratios_sx, self._c.p, ca.DM(self.p))])

    @property
    def functions(self) -> _Compiled:
        """The compiled CasADi functions of this model structure with the parameter vector as an input (``F``,
        ``open_loop``, ``D_free``, ...: ``(x, [u,] kappa, p)``); pass :attr:`p` to evaluate this configuration.
        Configurations of the same structure share one object."""
        return self._c

    # --- names -----------------------------------------------------------------------------------------
    @property
    def names(self) -> tuple[str, ...]:
        """State names in order: ``e_y, e_theta, psi_N, ..., psi_1`` (and ``delta`` with a steering state)."""
        return self.sym.names

    @property
    def n_states(self) -> int:
        """Number of error states, ``N + 2`` (``N + 3`` with a steering state)."""
        return len(self.sym.state)

    @property
    def steering_state(self) -> bool:
        return self.sym.steering_state

    @property
    def gain_names(self) -> list[str]:
        """BS-RVH gain names, :func:`analysis.model.gains.gain_names`."""
        return gain_names(self.N)

    @property
    def gains(self) -> np.ndarray:
        """Gain vector in :attr:`gain_names` order (1/s, m/s)."""
        return gain_vector(self.cfg)

    def with_gains(self, **gains: float) -> "ClosedLoop":
        """The same model with gains overridden by name (``K_head=2.0``); the compiled functions are shared."""
        return ClosedLoop(self.cfg.with_overrides(gain_overrides(self.cfg, gains)), self.steering_state)

    # --- numeric evaluation -------------------------------------------------------------------------------
    def f(self, x, kappa: float, saturated: bool = True) -> np.ndarray:
        """``x'`` at one state (n,) or many (B, n) (m/s, rad/s)."""
        return _call_rows(self._c.F if saturated else self._c.F_free, x, kappa, self.p)

    def jacobian(self, x, kappa: float, saturated: bool = True) -> np.ndarray:
        """AD Jacobian ``df/dx`` at one state, (n, n)."""
        fun = self._c.J if saturated else self._c.J_free
        return np.array(fun(np.asarray(x, dtype=float), kappa, self.p))

    def euler(self, x, kappa: float, dt: float | None = None) -> np.ndarray:
        """One step of the Euler map the simulator iterates (``dt`` default ``cfg.run.dt_s``), (n,) or (B, n)."""
        h = self.cfg.run.dt_s if dt is None else float(dt)
        a = np.asarray(x, dtype=float)
        if a.ndim == 1:
            return np.array(self._c.step(a, kappa, self.p, h)).ravel()
        return np.array(self._c.step.map(a.shape[0])(a.T, kappa, self.p, h)).T

    def euler_jacobian(self, x, kappa: float, dt: float | None = None) -> np.ndarray:
        """AD Jacobian of the Euler map (:meth:`euler`) at one state, (n, n): the simulator's own linearisation."""
        h = self.cfg.run.dt_s if dt is None else float(dt)
        return np.array(self._c.J_step(np.asarray(x, dtype=float), kappa, self.p, h))

    def euler_function(self, kappa: float = 0.0, dt: float | None = None) -> ca.Function:
        """CasADi ``x -> (Phi(x), dPhi/dx)``: the Euler map (:meth:`euler`) and its AD Jacobian, parameters bound."""
        h = self.cfg.run.dt_s if dt is None else float(dt)
        return ca.Function("euler_map_jac", [self.x], [self._c.step(self.x, kappa, self.p, h),
                                                       self._c.J_step(self.x, kappa, self.p, h)])

    def parameter_batch(self, **gains) -> np.ndarray:
        """Parameter vectors (B, P) with gains set by name to arrays of one shape (a gain grid), flattened."""
        arrays = {k: np.asarray(v, dtype=float) for k, v in gains.items()}
        shape = np.broadcast(*arrays.values()).shape if arrays else ()
        P = np.repeat(self.p[None, :], int(np.prod(shape)), axis=0)
        for k, v in arrays.items():
            if k not in self.sym.param_names:
                raise ConfigError(f"gain {k!r}: unknown; choose one of {', '.join(self.gain_names)}")
            P[:, self.sym.param_names.index(k)] = np.broadcast_to(v, shape).ravel()
        return P

    def jacobian_batch(self, x, kappa: float, params: np.ndarray, saturated: bool = False) -> np.ndarray:
        """AD Jacobians (B, n, n) at one state for many parameter vectors (:meth:`parameter_batch`)."""
        fun = self._c.J if saturated else self._c.J_free
        P = np.atleast_2d(params)
        out = np.array(fun.map(P.shape[0])(np.asarray(x, dtype=float), kappa, P.T))
        n = self.n_states
        return out.reshape(n, P.shape[0], n).transpose(1, 0, 2)

    def plant_jacobians(self, x, u: float, kappa: float) -> tuple[np.ndarray, np.ndarray]:
        """``(A_ol, B)`` of the saturation-free plant at state ``x`` and input ``u`` (steering or command, rad)."""
        A, B = self._c.plant(np.asarray(x, dtype=float), float(u), kappa, self.p)
        return np.array(A), np.array(B).reshape(-1, 1)

    def open_loop(self, x, u: float, kappa: float) -> np.ndarray:
        """``x'`` of the plant alone under the input ``u`` (steering, or steering command with a steering state)."""
        return np.array(self._c.open_loop(np.asarray(x, dtype=float), float(u), kappa, self.p)).ravel()

    def plant_steady_turn(self, kappa: float) -> tuple[np.ndarray, float]:
        """The plant's steady turn with the last axle *on* the path of curvature ``kappa`` (1/m): ``e_y = e_theta =
        0`` and the hitch angles and steering that hold it, ``(x*, delta*)``, by Newton on the open-loop field.

        Independent of the law (the equilibrium an LQR or any path-exact law regulates to). With a steering state,
        ``delta`` is also the state's value.

        Raises
        ------
        ConfigError
            If Newton does not converge (a turn beyond the chain's reach).
        """
        n, N = self.n_states, self.N
        x = np.zeros(n)
        u = 0.0
        free = list(range(2, 2 + N))  # psi_N .. psi_1
        for _ in range(60):
            if self.steering_state:
                x[-1] = u
            r = self.open_loop(x, u, kappa)[1:]
            if not np.all(np.isfinite(r)):
                break
            if np.max(np.abs(r)) < 1e-13:
                return x, u
            A, B = self.plant_jacobians(x, u, kappa)
            cols = A[1:, free]
            bu = B[1:, 0] + (A[1:, -1] if self.steering_state else 0.0)
            J = np.column_stack([cols, bu])
            if self.steering_state:
                r, J = r[:-1], J[:-1]  # the actuator row is satisfied by delta = u
            try:
                step = np.linalg.solve(J, r)
            except np.linalg.LinAlgError:
                break
            x[free] -= step[:N]
            u -= step[N]
        raise ConfigError(f"kappa = {kappa:g} 1/m: no steady turn of the chain with the last axle on the path")

    def feedback_row(self, x, kappa: float) -> np.ndarray:
        """``K = d delta_cmd / dx`` of the saturation-free law at curvature ``kappa`` (1/m), (1 x n), rad per unit."""
        return np.atleast_2d(np.array(self._c.K(np.asarray(x, dtype=float), float(kappa), self.p)))

    def ratios(self, x, kappa: float) -> np.ndarray:
        """Saturation ratios at one state (N+1,) or many (B, N+1), reference curvature ``kappa`` (1/m)."""
        a = np.asarray(x, dtype=float)
        if a.ndim == 1:
            return np.array(self._c.R(a, float(kappa), self.p)).ravel()
        return np.array(self._c.R.map(a.shape[0])(a.T, float(kappa), self.p)).T

    def delta_cmd(self, x, kappa: float) -> np.ndarray:
        """Steering command (rad) at many states (B, n) -> (B,), reference curvature ``kappa`` (1/m)."""
        a = np.atleast_2d(np.asarray(x, dtype=float))
        return np.array(self._c.D.map(a.shape[0])(a.T, float(kappa), self.p)).ravel()

    # --- equilibria and linearisation -------------------------------------------------------------------
    def equilibrium(self, kappa: float = 0.0):
        """The unsaturated steady turn at curvature ``kappa`` (1/m), closed form (:mod:`analysis.model.equilibrium`)."""
        from analysis.model.equilibrium import steady_state

        return steady_state(self, kappa)

    def newton_equilibrium(self, kappa: float, guess: np.ndarray | None = None) -> np.ndarray:
        """Equilibrium by Newton on the saturated field with its AD Jacobian (residual 1e-14): the oracle.

        Raises
        ------
        ConfigError
            If Newton does not converge from the guess (curvature beyond the reachable range).
        """
        x = np.zeros(self.n_states) if guess is None else np.asarray(guess, dtype=float).copy()
        if not np.all(np.isfinite(x)):
            raise ConfigError(f"kappa = {kappa:g} 1/m: no closed-loop equilibrium (no finite start for Newton)")
        # damped Newton with the AD Jacobian, at most 100 steps of at most 30 halvings each (CasADi's rootfinder
        # did not return near a fold of the turn, a = 1.35 m)
        r = self.f(x, kappa)
        for _ in range(100):
            norm = float(np.max(np.abs(r)))
            if not math.isfinite(norm) or norm <= 1e-14:
                break
            try:
                step = np.linalg.solve(self.jacobian(x, kappa), r)
            except np.linalg.LinAlgError:
                break
            t = 1.0
            for _h in range(30):
                trial = x - t * step
                r_trial = self.f(trial, kappa)
                if np.all(np.isfinite(r_trial)) and np.max(np.abs(r_trial)) < norm:
                    break
                t *= 0.5
            else:
                break
            x, r = trial, r_trial
        sol = x
        if not np.all(np.isfinite(sol)) or np.max(np.abs(self.f(sol, kappa))) > 1e-10:
            raise ConfigError(f"kappa = {kappa:g} 1/m: no closed-loop equilibrium found by Newton")
        return sol

    def linearize(self, kappa: float = 0.0):
        """Linearisation about the steady turn at ``kappa`` (:func:`analysis.linear.linearize.linearize`)."""
        from analysis.linear.linearize import linearize

        return linearize(self, kappa)


def _call_rows(fun: ca.Function, x, kappa: float, p: np.ndarray) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        return np.array(fun(a, kappa, p)).ravel()
    return np.array(fun.map(a.shape[0])(a.T, kappa, p)).T


# kept importable from here: the simulator-side helpers of the error coordinates
_ = (absolute_from_error, arc_pose, error_from_absolute, project)
