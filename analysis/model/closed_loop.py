"""The BS-RVH closed loop in path-error coordinates, with every saturation, in sympy and CasADi.

Error coordinates ``x = (e_y, e_theta, psi_N, ..., psi_1)`` (m, rad, rad...) on a reference of
constant curvature ``kappa`` (1/m, positive to the left), the order of
``derivations/error_dynamics.py``. The loop is built from :func:`derivations.bsrvh.bsrvh_law`
*as is* (``sat`` = Min/Max, ``wrap`` = atan2(sin, cos) kept) and the chain kinematics of
:func:`derivations.kinematics.derive_chain`; by invariance the reference point is put at the
origin with tangent 0 (centre of curvature at ``(0, 1/kappa)``), and the path-frame kinematics are

    e_y' = n . p_N',    s' = t . p_N' / (1 - kappa e_y),    e_theta' = kappa s' - theta_N',
    psi_i' = theta_{i-1}' - theta_i'.

No simplification is done, so the build takes well under a second (``error_dynamics(N)`` calls
``sympy.simplify`` and is slower by orders of magnitude; this module does not need it).

Steering: ``delta = delta_BS-RVH`` (Eq. 18, angle limit included). The *rate* limit of Eq. (28) is
omitted here: it acts on the discrete sequence ``delta(k)`` and would make the steering angle a
state; the simulator keeps it, and every estimate below is checked against that simulator.

Examples
--------
>>> from analysis.config.params import load_config
>>> m = ClosedLoop(load_config())
>>> float(abs(m.f([0.0, 0.0, 0.0, 0.0], 0.0)).max())
0.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np
import sympy as sp
from numba import njit

from derivations.bsrvh import BSRVHLaw, bsrvh_law, xreplace_keep_sat
from derivations.export import lambdify_matrix, to_casadi

from analysis.config.params import Config

from analysis.errors import ConfigError

__all__ = ["ClosedLoop", "SympyLoop", "absolute_from_error", "arc_pose", "error_from_absolute", "lambdified_jacobian",
           "project", "sympy_loop"]


@dataclass(frozen=True)
class SympyLoop:
    """Symbolic closed loop in error coordinates (saturated and saturation-free), for ``N`` trailers.

    ``f_sat`` keeps every Min/Max of the law; ``f_free`` replaces each saturation node
    ``sat(z, a, b)`` by ``z`` (exact node replacement). ``ratios`` are the saturation ratios
    ``z_i / sin psi_max_i`` (i = 1..N) and ``L0 theta_0d' / (v0 tan delta_max)``: the loop is
    saturation-free iff every ``|ratio| <= 1``. ``delta`` is Eq. (18) in error coordinates. ``params`` lists the numeric parameters in the order
    expected by :meth:`values`.
    """

    N: int
    law: BSRVHLaw
    state: tuple
    kappa: sp.Symbol
    f_sat: sp.Matrix
    f_free: sp.Matrix
    ratios: sp.Matrix
    delta: sp.Expr
    params: tuple

    def values(self, cfg: Config) -> list[float]:
        """Numeric values of :attr:`params` from a configuration (SI units, rad)."""
        g, v, lim = cfg.bsrvh, cfg.vehicle, cfg.limits
        return [float(cfg.run.v0_m_s), float(v.L0_m), *map(float, v.L_m), float(g.K_ct), float(g.K_soft),
                float(g.K_head), *map(float, g.K_psi), *(math.radians(a) for a in lim.psi_cmd_max_deg),
                math.radians(lim.delta_max_deg)]


@lru_cache(maxsize=None)
def sympy_loop(N: int, reverse: bool = True) -> SympyLoop:
    """Build the error-coordinate closed loop from the law and the chain kinematics (module docstring)."""
    law = bsrvh_law(N, reverse)
    kin = law.kin
    e_y, e_th = sp.symbols("e_y e_theta", real=True)
    kappa = sp.Symbol("kappa", real=True)
    psi = {i: sp.Symbol(f"psi{i}", real=True) for i in range(1, N + 1)}
    th = [None] * (N + 1)
    th[N] = -e_th - (sp.pi if reverse else 0)
    for i in range(N, 0, -1):
        th[i - 1] = th[i] + psi[i]
    reach = sum((kin.L[i] * sp.Matrix([sp.cos(th[i]), sp.sin(th[i])]) for i in range(1, N + 1)), sp.zeros(2, 1))
    p0 = sp.Matrix([0, e_y]) + reach
    to_err = {kin.x0: p0[0], kin.y0: p0[1], **{kin.theta[i]: th[i] for i in range(N + 1)},
              law.xr: 0, law.yr: 0, law.thr: 0}

    u0 = kin.L[0] * law.theta_dot_d[0] / kin.v0
    free: dict = {}  # z_bar[i] -> z[i] with every inner stage's z_bar already replaced (rear to front)
    for i in range(N, 0, -1):
        free[law.z_bar[i]] = xreplace_keep_sat(law.z[i], free)
    delta_sat = law.delta_cmd
    delta_free = sp.atan(xreplace_keep_sat(u0, free))

    q = sp.Matrix(kin.state)
    p_dot = kin.positions[N].jacobian(q) * kin.rhs

    def loop(delta):
        rhs = xreplace_keep_sat(kin.rhs, {kin.delta: delta})
        pd = xreplace_keep_sat(p_dot, {kin.delta: delta})
        s_dot = pd[0] / (1 - kappa * e_y)
        f = [pd[1], kappa * s_dot - rhs[2 + N], *[rhs[2 + i - 1] - rhs[2 + i] for i in range(N, 0, -1)]]
        return xreplace_keep_sat(sp.Matrix(f), to_err)

    ratios = [law.z[i] / sp.sin(law.psi_max[i]) for i in range(1, N + 1)]
    ratios.append(u0 / sp.tan(law.delta_max))
    params = (kin.v0, *kin.L, *law.gains, *law.psi_max[1:], law.delta_max)
    return SympyLoop(N=N, law=law, state=(e_y, e_th, *[psi[i] for i in range(N, 0, -1)]), kappa=kappa,
                     f_sat=loop(delta_sat), f_free=loop(delta_free),
                     ratios=xreplace_keep_sat(sp.Matrix(ratios), to_err), delta=xreplace_keep_sat(delta_sat, to_err),
                     params=params)


class ClosedLoop:
    """CasADi model of the saturated closed loop, built once at construction (do-mpc style).

    Parameters
    ----------
    cfg : Config
        Geometry, gains, limits and speed; ``cfg.run.reverse`` selects Eq. (14)'s travel heading.

    Attributes
    ----------
    x : casadi.SX
        Error state (N+2).
    kappa : casadi.SX
        Reference curvature, 1/m (a parameter of every function).
    F : casadi.Function
        ``(x, kappa) -> x'`` with every saturation.
    F_free : casadi.Function
        The same loop with the saturations removed (equal to ``F`` where every ``|ratio| <= 1``).
    J : casadi.Function
        ``(x, kappa) -> dF/dx`` by algorithmic differentiation.
    R : casadi.Function
        ``x -> ratios`` (N+1), see :class:`SympyLoop`.
    D : casadi.Function
        ``x -> delta_BS-RVH`` (rad), Eq. (18) with the angle limit.
    """

    def __init__(self, cfg: Config):
        self.cfg = cfg
        self.N = cfg.N
        self.reverse = bool(cfg.run.reverse)
        self.sym = sympy_loop(self.N, self.reverse)
        n = self.N + 2
        self.x = ca.SX.sym("x", n)
        self.kappa = ca.SX.sym("kappa")
        smap = {s: self.x[k] for k, s in enumerate(self.sym.state)}
        smap[self.sym.kappa] = self.kappa
        smap.update(zip(self.sym.params, self.sym.values(cfg)))
        memo: dict = {}
        self.f_expr = to_casadi(self.sym.f_sat, smap, memo)
        self.f_free_expr = to_casadi(self.sym.f_free, smap, memo)
        ratios = to_casadi(self.sym.ratios, smap, memo)
        delta = to_casadi(self.sym.delta, smap, memo)
        self.F = ca.Function("f_sat", [self.x, self.kappa], [self.f_expr], ["x", "kappa"], ["xdot"])
        self.F_free = ca.Function("f_free", [self.x, self.kappa], [self.f_free_expr], ["x", "kappa"], ["xdot"])
        self.J = ca.Function("jac_sat", [self.x, self.kappa], [ca.jacobian(self.f_expr, self.x)])
        self.R = ca.Function("sat_ratios", [self.x], [ratios])
        self.D = ca.Function("delta_cmd", [self.x], [delta])

    @property
    def names(self) -> list[str]:
        """State names in order: ``e_y, e_theta, psi_N, ..., psi_1``."""
        return [str(s) for s in self.sym.state]

    def f(self, x, kappa: float) -> np.ndarray:
        """``x'`` at one state (N+2,) or many (B, N+2) (m/s, rad/s)."""
        return _call_rows(self.F, x, kappa)

    def jacobian(self, x, kappa: float) -> np.ndarray:
        """AD Jacobian ``dF/dx`` at one state, (N+2, N+2)."""
        return np.array(self.J(np.asarray(x, dtype=float), kappa))

    def ratios(self, x) -> np.ndarray:
        """Saturation ratios at one state (N+1,) or many (B, N+1)."""
        a = np.asarray(x, dtype=float)
        if a.ndim == 1:
            return np.array(self.R(a)).ravel()
        return np.array(self.R.map(a.shape[0])(a.T)).T

    def delta_cmd(self, x) -> np.ndarray:
        """Steering command (rad) at many states (B, N+2) -> (B,)."""
        a = np.atleast_2d(np.asarray(x, dtype=float))
        return np.array(self.D.map(a.shape[0])(a.T)).ravel()

    def equilibrium(self, kappa: float, guess: np.ndarray | None = None) -> np.ndarray:
        """Equilibrium at curvature ``kappa`` from CasADi's Newton ``rootfinder`` (tolerance 1e-14).

        Raises
        ------
        ConfigError
            If Newton does not converge from the guess (curvature beyond the reachable range).
        """
        n = self.N + 2
        g = ca.Function("g", [self.x, self.kappa], [self.f_expr])
        G = ca.rootfinder("G", "newton", g, {"abstol": 1e-14, "max_iter": 100, "error_on_fail": False})
        x0 = np.zeros(n) if guess is None else np.asarray(guess, dtype=float)
        sol = np.array(G(x0, kappa)).ravel()
        if not np.all(np.isfinite(sol)) or np.max(np.abs(self.f(sol, kappa))) > 1e-10:
            raise ConfigError(f"kappa = {kappa:g} 1/m: no closed-loop equilibrium found by Newton")
        return sol


def _call_rows(fun: ca.Function, x, kappa: float) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        return np.array(fun(a, kappa)).ravel()
    return np.array(fun.map(a.shape[0])(a.T, kappa)).T


# --- exact projection onto a line / circle and the error <-> absolute maps -------------------------------


@njit(cache=True, error_model="numpy")
def project(px: float, py: float, kappa: float) -> tuple:
    """Exact nearest point ``(xr, yr, thr)`` on the reference through the origin with tangent 0.

    ``kappa = 0``: the x axis; otherwise the circle of centre ``(0, 1/kappa)`` travelled
    counter-clockwise for ``kappa > 0`` (clockwise for ``kappa < 0``). ``thr`` is in (-pi, pi].
    """
    if kappa == 0.0:
        return px, 0.0, 0.0
    r = 1.0 / abs(kappa)
    cy = 1.0 / kappa
    phi = math.atan2(py - cy, px)
    xr = r * math.cos(phi)
    yr = cy + r * math.sin(phi)
    thr = phi + math.copysign(0.5 * math.pi, kappa)
    return xr, yr, math.atan2(math.sin(thr), math.cos(thr))


def arc_pose(kappa: float, s: float) -> tuple[float, float, float]:
    """Pose ``(x (m), y (m), theta (rad))`` at arc length ``s`` of the reference of :func:`project`.

    Examples
    --------
    >>> arc_pose(0.0, 2.0)
    (2.0, 0.0, 0.0)
    >>> [round(v, 12) for v in arc_pose(0.5, math.pi)]  # a quarter of the circle of radius 2 about (0, 2)
    [2.0, 2.0, 1.570796326795]
    """
    if kappa == 0.0:
        return float(s), 0.0, 0.0
    return math.sin(kappa * s) / kappa, (1.0 - math.cos(kappa * s)) / kappa, kappa * s


def absolute_from_error(x: np.ndarray, L: np.ndarray, ref: tuple[float, float, float],
                        reverse: bool = True) -> np.ndarray:
    """Simulator states ``[x0, y0, theta_0..theta_N]`` from error states (B, N+2) at reference ``ref``.

    ``ref = (xr, yr, thr)`` is the reference point (m) and tangent (rad) the last axle projects to;
    ``p_N = p_ref + e_y n``, ``theta_N = thr - e_theta + pi`` (reverse), ``theta_{i-1} = theta_i + psi_i``.
    """
    a = np.atleast_2d(np.asarray(x, dtype=float))
    N = L.shape[0] - 1
    xr, yr, thr = ref
    th = np.empty((a.shape[0], N + 1))
    th[:, N] = thr - a[:, 1] + (math.pi if reverse else 0.0)
    for i in range(N, 0, -1):
        th[:, i - 1] = th[:, i] + a[:, 2 + N - i]
    px = xr - math.sin(thr) * a[:, 0]
    py = yr + math.cos(thr) * a[:, 0]
    x0 = px + (L[1:] * np.cos(th[:, 1:])).sum(axis=1)
    y0 = py + (L[1:] * np.sin(th[:, 1:])).sum(axis=1)
    return np.column_stack([x0, y0, th])


def error_from_absolute(states: np.ndarray, L: np.ndarray, kappa: float, reverse: bool = True) -> np.ndarray:
    """Error states (B, N+2) of simulator states (B, N+3), by exact projection (:func:`project`)."""
    s = np.atleast_2d(np.asarray(states, dtype=float))
    N = L.shape[0] - 1
    th = s[:, 2:]
    px = s[:, 0] - (L[1:] * np.cos(th[:, 1:])).sum(axis=1)
    py = s[:, 1] - (L[1:] * np.sin(th[:, 1:])).sum(axis=1)
    out = np.empty((s.shape[0], N + 2))
    for b in range(s.shape[0]):
        xr, yr, thr = project(px[b], py[b], kappa)
        out[b, 0] = -math.sin(thr) * (px[b] - xr) + math.cos(thr) * (py[b] - yr)
        beta = th[b, N] + (math.pi if reverse else 0.0)
        out[b, 1] = math.atan2(math.sin(thr - beta), math.cos(thr - beta))
    for i in range(N, 0, -1):
        d = th[:, i - 1] - th[:, i]
        out[:, 2 + N - i] = np.arctan2(np.sin(d), np.cos(d))
    return out


def lambdified_jacobian(N: int, reverse: bool = True):
    """``(x, kappa, params) -> d f_free / dx`` from *sympy* differentiation (numpy, (N+2, N+2))."""
    sl = sympy_loop(N, reverse)
    J = sl.f_free.jacobian(sp.Matrix(sl.state))
    return lambdify_matrix((*sl.state, sl.kappa, *sl.params), J)
