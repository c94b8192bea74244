"""Numeric equilibria and linearisations of the unsaturated BS-RVH closed loop (from the sympy derivation).

The symbolic error dynamics (:mod:`derivations.error_dynamics`) and steady turns
(:mod:`derivations.equilibria`) are lambdified once per ``N``; this module evaluates them for a
:class:`~analysis.config.params.Config`:

- :func:`find_equilibrium` solves the one transcendental equation of a steady turn,
  ``path_radius(R_N) = 1 / |kappa|`` (monotone, bracketed, ``scipy.optimize.brentq``), and checks
  that the turn is unsaturated (otherwise :class:`~analysis.errors.ConfigError`);
- :func:`linearize` gives the continuous-time closed loop ``A``, the open-loop plant ``(A_ol, B)``
  with input ``delta``, the feedback row ``K`` (``A = A_ol + B K``), the Euler map
  ``A_d = I + dt A`` at the configured step, eigenvalues, damping ratios, time constants,
  ``control.StateSpace`` objects and the reduced Eq. (23) at the same operating point.

State order: ``x = (e_y [m], e_theta [rad], psi_N, ..., psi_1 [rad])``.

Examples
--------
>>> from analysis.config.params import load_config
>>> lin = linearize(load_config())
>>> lin.hurwitz, lin.A.shape
(True, (4, 4))
>>> [round(float(abs(z)), 3) for z in lin.reduced.eigenvalues]
[0.667, 0.667]
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import sympy as sp
from scipy.optimize import brentq

from derivations.equilibria import steady_turn
from derivations.error_dynamics import error_dynamics, reduced_terminal_model

from analysis.config.params import Config

from analysis.errors import ConfigError

__all__ = ["Equilibrium", "Linearization", "ReducedEq23", "find_equilibrium", "linearize", "mode_table",
           "param_vector", "state_names"]


def state_names(N: int) -> list[str]:
    """``["e_y", "e_theta", "psi_N", ..., "psi_1"]``."""
    return ["e_y", "e_theta", *[f"psi_{i}" for i in range(N, 0, -1)]]


def param_vector(cfg: Config, kappa: float = 0.0, gains: dict | None = None) -> np.ndarray:
    """Numeric values of :attr:`ErrorDynamics.params`: ``kappa, v0, L0..LN, K_ct, K_soft, K_head, K_psi1..N``.

    ``gains`` overrides gains by name (``"K_ct"``, ``"K_psi2"``, ...); values may be arrays (a grid).
    """
    g = cfg.bsrvh
    vals = {"K_ct": g.K_ct, "K_soft": g.K_soft, "K_head": g.K_head,
            **{f"K_psi{i + 1}": k for i, k in enumerate(g.K_psi)}}
    for k, v in (gains or {}).items():
        if k not in vals:
            raise ConfigError(f"gain {k!r}: unknown; choose one of {', '.join(vals)}")
        vals[k] = v
    return np.array([kappa, cfg.run.v0_m_s, cfg.vehicle.L0_m, *cfg.vehicle.L_m, *vals.values()], dtype=object)


@dataclass(frozen=True, eq=False)
class _Compiled:
    """Lambdified pieces for one ``N``.

    Arguments: ``*x, *params``; the plant ``A_ol, B``: ``*x, delta, *params``; steady turn: ``R_N, *params``.
    """

    N: int
    f: object
    A: object
    A_ol: object
    B: object
    K: object
    path_radius: object
    turn: dict  # sigma -> lambdified (R_0..R_N, psi_1..N, delta, omega, u_N, e_y, e_h)
    reduced_A: object  # (u_N, *params) -> 2x2


@lru_cache(maxsize=None)
def _compiled(N: int) -> _Compiled:
    ed = error_dynamics(N)
    args = (*ed.state, *ed.params)
    lam = lambda e, a=args: sp.lambdify(a, e, modules="numpy", cse=True)  # noqa: E731
    A_ol, B = ed.plant_jacobians()
    turn = {}
    path_r = None
    for sigma in (1, -1):
        st = steady_turn(N, sigma)
        targs = (st.R_N, *ed.params)
        turn[sigma] = sp.lambdify(targs, [list(st.R), list(st.psi[1:]), st.delta, st.omega, st.u_N, st.e_y, st.e_h],
                                  modules="numpy")
        if sigma == 1:
            path_r = sp.lambdify(targs, sigma * st.path_radius, modules="numpy")  # |R| for sigma = +1
    red = reduced_terminal_model(N)
    args_d = (*ed.state, ed.delta, *ed.params)  # the plant Jacobians depend on the steering angle too
    return _Compiled(N=N, f=lam(ed.f_closed), A=lam(ed.jacobian()), A_ol=lam(A_ol, args_d), B=lam(B, args_d),
                     K=lam(ed.feedback_row()),
                     path_radius=path_r, turn=turn,
                     reduced_A=sp.lambdify((red.u_N, *ed.params), red.A, modules="numpy"))


@dataclass(frozen=True)
class Equilibrium:
    """A steady turn (or the straight-path equilibrium) of the unsaturated closed loop.

    Attributes
    ----------
    kappa : float
        Path curvature, 1/m (0: straight).
    x : tuple
        Error state ``(e_y, e_theta, psi_N..psi_1)``, m and rad.
    psi_rad : tuple
        ``psi_1 .. psi_N``, rad.
    delta_rad, omega_rad_s, e_y_m, e_theta_rad, e_h_rad, u_N_m_s : float
        Steering angle, common turn rate, BS-RVH steady offsets, last-axle speed.
    radii_m : tuple
        Axle radii ``R_0..R_N`` (m); empty on the straight path.
    """

    kappa: float
    x: tuple
    psi_rad: tuple
    delta_rad: float
    omega_rad_s: float
    e_y_m: float
    e_theta_rad: float
    e_h_rad: float
    u_N_m_s: float
    radii_m: tuple = ()

    def to_dict(self) -> dict:
        """JSON-ready; angles in degrees."""
        return dict(kappa_inv_m=self.kappa, path_radius_m=(1.0 / abs(self.kappa) if self.kappa else None),
                    psi_deg=[math.degrees(p) for p in self.psi_rad], delta_deg=math.degrees(self.delta_rad),
                    e_y_m=self.e_y_m, e_theta_deg=math.degrees(self.e_theta_rad), e_h_deg=math.degrees(self.e_h_rad),
                    omega_rad_s=self.omega_rad_s, u_N_m_s=self.u_N_m_s, radii_m=list(self.radii_m))


def find_equilibrium(cfg: Config, kappa: float = 0.0) -> Equilibrium:
    """The unique steady turn at curvature ``kappa`` (1/m, signed), checked to be unsaturated.

    Raises
    ------
    ConfigError
        If ``kappa`` is not finite, or the steady turn needs a steering angle beyond
        ``delta_max`` or a hitch command beyond ``psi_cmd_max`` (no unsaturated equilibrium).
    """
    N = cfg.N
    if not isinstance(kappa, (int, float)) or not math.isfinite(kappa):
        raise ConfigError(f"--curvature {kappa!r}: must be a finite number (1/m)")
    v0 = cfg.run.v0_m_s
    if not cfg.run.reverse or v0 >= 0:
        raise ConfigError("run.reverse: the linearisation covers reverse driving (v0 < 0) only")
    if kappa == 0.0:
        return Equilibrium(kappa=0.0, x=tuple([0.0] * (N + 2)), psi_rad=tuple([0.0] * N), delta_rad=0.0,
                           omega_rad_s=0.0, e_y_m=0.0, e_theta_rad=0.0, e_h_rad=0.0, u_N_m_s=abs(v0))
    comp = _compiled(N)
    p = [float(v) for v in param_vector(cfg, kappa)]
    target = 1.0 / abs(kappa)
    reach = math.sqrt(sum(x * x for x in cfg.vehicle.L_m))
    if abs(v0) / (cfg.bsrvh.K_head * reach) >= math.pi / 2:
        raise ConfigError(f"bsrvh.K_head = {cfg.bsrvh.K_head}: too small for a steady turn (|v0| / (K_head R_0) "
                          f"would exceed pi/2)")
    hi = target + (cfg.bsrvh.K_soft + abs(v0)) / cfg.bsrvh.K_ct * math.tan(abs(v0) / (cfg.bsrvh.K_head * reach)) + 1.0
    R_N = brentq(lambda r: comp.path_radius(r, *p) - target, 1e-12, hi, xtol=1e-14, rtol=1e-15, maxiter=500)
    sigma = 1 if kappa > 0 else -1
    R, psi, delta, omega, u_N, e_y, e_h = comp.turn[sigma](R_N, *p)
    psi = [float(v) for v in psi]
    lim = cfg.limits
    if abs(delta) > math.radians(lim.delta_max_deg):
        raise ConfigError(f"--curvature {kappa:g}: no unsaturated equilibrium; the steady turn needs "
                          f"|delta| = {math.degrees(abs(delta)):.1f} deg > delta_max = {lim.delta_max_deg:g} deg "
                          f"(|kappa| must be smaller)")
    for i, (ps, pmax) in enumerate(zip(psi, lim.psi_cmd_max_deg), start=1):
        if abs(ps) > math.radians(min(pmax, lim.psi_jackknife_deg)):
            raise ConfigError(f"--curvature {kappa:g}: no unsaturated equilibrium; the steady turn needs "
                              f"|psi_{i}| = {math.degrees(abs(ps)):.1f} deg > psi_cmd_max = {pmax:g} deg")
    x = (float(e_y), 0.0, *psi[::-1])
    res = np.asarray(comp.f(*x, *p), dtype=float).ravel()
    if not np.all(np.abs(res) < 1e-9):
        raise RuntimeError(f"steady turn residual {res} (derivation inconsistent)")
    return Equilibrium(kappa=float(kappa), x=x, psi_rad=tuple(psi), delta_rad=float(delta), omega_rad_s=float(omega),
                       e_y_m=float(e_y), e_theta_rad=0.0, e_h_rad=float(e_h), u_N_m_s=float(u_N),
                       radii_m=tuple(float(r) for r in R))


def mode_table(eig: np.ndarray) -> list[dict]:
    """Per eigenvalue (1/s): damping ratio ``-Re/|lambda|``, time constant ``-1/Re`` (s), |Im| (rad/s)."""
    out = []
    for lam in eig:
        mag = abs(lam)
        out.append(dict(re=float(lam.real), im=float(lam.imag),
                        damping=float(-lam.real / mag) if mag > 0 else float("nan"),
                        time_constant_s=float(-1.0 / lam.real) if lam.real != 0 else float("inf"),
                        omega_d_rad_s=float(abs(lam.imag))))
    return out


def _sorted_eig(M: np.ndarray) -> np.ndarray:
    e = np.linalg.eigvals(M)
    return e[np.lexsort((e.imag, e.real))]


@dataclass(frozen=True, eq=False)
class ReducedEq23:
    """Eq. (23) evaluated at the operating point: ``lambda^2 + K_head lambda + u_N K_head c``."""

    coefficients: tuple
    eigenvalues: np.ndarray
    u_N_m_s: float
    c_inv_m: float

    def to_dict(self) -> dict:
        modes = mode_table(self.eigenvalues)
        return dict(coefficients=list(self.coefficients), eigenvalues=[[m["re"], m["im"]] for m in modes],
                    damping=[m["damping"] for m in modes], u_N_m_s=self.u_N_m_s, c_inv_m=self.c_inv_m)


@dataclass(frozen=True, eq=False)
class Linearization:
    """Linearised unsaturated closed loop about an :class:`Equilibrium` (state order :func:`state_names`).

    Attributes
    ----------
    A : numpy.ndarray
        Continuous-time closed loop, ``x' = A x``.
    A_ol, B : numpy.ndarray
        Open-loop plant ``x' = A_ol x + B delta``.
    K : numpy.ndarray
        Feedback row (1 x n), rad per state unit: ``delta = delta* + K (x - x*)``, ``A = A_ol + B K``.
    dt : float
        Euler step, s; ``A_d = I + dt A``.
    """

    N: int
    kappa: float
    equilibrium: Equilibrium
    A: np.ndarray
    A_ol: np.ndarray
    B: np.ndarray
    K: np.ndarray
    dt: float
    reduced: ReducedEq23
    eigenvalues_ct: np.ndarray = field(init=False)
    eigenvalues_dt: np.ndarray = field(init=False)

    def __post_init__(self):
        object.__setattr__(self, "eigenvalues_ct", _sorted_eig(self.A))
        object.__setattr__(self, "eigenvalues_dt", _sorted_eig(self.A_d))

    @property
    def A_d(self) -> np.ndarray:
        """Euler discrete-time map ``I + dt A``."""
        return np.eye(self.A.shape[0]) + self.dt * self.A

    @property
    def hurwitz(self) -> bool:
        """All continuous-time eigenvalues strictly in the left half-plane."""
        return bool(np.max(self.eigenvalues_ct.real) < 0)

    @property
    def modes(self) -> list[dict]:
        return mode_table(self.eigenvalues_ct)

    def ss_open(self, dt: bool = False):
        """``control.StateSpace`` of the plant: input ``delta`` (rad), outputs the full error state."""
        import control

        n = self.A.shape[0]
        if dt:
            return control.ss(np.eye(n) + self.dt * self.A_ol, self.dt * self.B, np.eye(n), np.zeros((n, 1)), self.dt)
        return control.ss(self.A_ol, self.B, np.eye(n), np.zeros((n, 1)))

    def ss_closed(self, dt: bool = False):
        """Closed loop with an additive steering disturbance ``w`` (rad) as input, the state as output."""
        import control

        n = self.A.shape[0]
        if dt:
            return control.ss(self.A_d, self.dt * self.B, np.eye(n), np.zeros((n, 1)), self.dt)
        return control.ss(self.A, self.B, np.eye(n), np.zeros((n, 1)))

    def loop(self, dt: bool = False):
        """Loop transfer broken at the steering input, ``L = -K (sI - A_ol)^-1 B`` (negative feedback)."""
        import control

        n = self.A.shape[0]
        if dt:
            return control.ss(np.eye(n) + self.dt * self.A_ol, self.dt * self.B, -self.K, np.zeros((1, 1)), self.dt)
        return control.ss(self.A_ol, self.B, -self.K, np.zeros((1, 1)))

    def to_dict(self) -> dict:
        return dict(trailers=self.N, state=state_names(self.N), kappa_inv_m=self.kappa, dt_s=self.dt,
                    eigenvalues_ct=[[float(z.real), float(z.imag)] for z in self.eigenvalues_ct],
                    eigenvalues_dt=[[float(z.real), float(z.imag)] for z in self.eigenvalues_dt],
                    spectral_radius_dt=float(np.max(np.abs(self.eigenvalues_dt))), hurwitz=self.hurwitz,
                    modes=self.modes, equilibrium=self.equilibrium.to_dict(), reduced_eq23=self.reduced.to_dict(),
                    A=self.A.tolist(), B=self.B.ravel().tolist(), K=self.K.ravel().tolist())

    def plot(self, out_png: str | None = None):
        """Pole map: full chain (CT) against the reduced Eq. (23)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(4.6, 3.4), dpi=110)
        e, r = self.eigenvalues_ct, self.reduced.eigenvalues
        ax.plot(e.real, e.imag, "x", ms=9, mew=2, label=f"full chain, N = {self.N}")
        ax.plot(r.real, r.imag, "o", mfc="none", ms=9, label="reduced model, Eq. (23)")
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_xlabel("Re $\\lambda$ [1/s]")
        ax.set_ylabel("Im $\\lambda$ [rad/s]")
        ax.set_title(f"Closed-loop poles, $\\kappa$ = {self.kappa:.4g} 1/m", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
        fig.tight_layout()
        if out_png:
            from analysis.plotting import savefig

            savefig(fig, out_png)  # checks the extension, always closes
        return fig


def linearize(cfg: Config, kappa: float = 0.0, gains: dict | None = None) -> Linearization:
    """Linearise the unsaturated closed loop of ``cfg`` about its equilibrium at curvature ``kappa``.

    Parameters
    ----------
    cfg : Config
    kappa : float
        Path curvature, 1/m (signed; 0 for the straight path).
    gains : dict, optional
        Gain overrides by name (e.g. ``{"K_head": 2.0}``), applied to equilibrium and Jacobian.
    """
    if gains:
        cfg = cfg.with_overrides({"bsrvh": _gain_overrides(cfg, gains)})
    eq = find_equilibrium(cfg, kappa)
    comp = _compiled(cfg.N)
    p = [float(v) for v in param_vector(cfg, kappa)]
    ev = lambda fn: np.atleast_2d(np.asarray(fn(*eq.x, *p), dtype=float))  # noqa: E731
    evd = lambda fn: np.atleast_2d(np.asarray(fn(*eq.x, eq.delta_rad, *p), dtype=float))  # noqa: E731
    A, A_ol, B, K = ev(comp.A), evd(comp.A_ol), evd(comp.B), ev(comp.K)
    B = B.reshape(-1, 1)
    Ar = np.asarray(comp.reduced_A(eq.u_N_m_s, *p), dtype=float)
    g = cfg.bsrvh
    c = g.K_ct / (g.K_soft + abs(cfg.run.v0_m_s))
    coeffs = (1.0, g.K_head, eq.u_N_m_s * g.K_head * c)
    red = ReducedEq23(coefficients=coeffs, eigenvalues=_sorted_eig(Ar), u_N_m_s=eq.u_N_m_s, c_inv_m=c)
    return Linearization(N=cfg.N, kappa=float(kappa), equilibrium=eq, A=A, A_ol=A_ol, B=B, K=K, dt=cfg.run.dt_s,
                         reduced=red)


def _gain_overrides(cfg: Config, gains: dict) -> dict:
    """``{"K_psi2": 3.0}`` -> the ``bsrvh`` TOML table with the K_psi list updated."""
    out: dict = {}
    kpsi = list(cfg.bsrvh.K_psi)
    for k, v in gains.items():
        if k.startswith("K_psi") and k[5:].isdigit() and 1 <= int(k[5:]) <= cfg.N:
            kpsi[int(k[5:]) - 1] = float(v)
        elif k in ("K_ct", "K_soft", "K_head"):
            out[k] = float(v)
        else:
            raise ConfigError(f"gain {k!r}: unknown; choose K_ct, K_soft, K_head or K_psi1..K_psi{cfg.N}")
    out["K_psi"] = kpsi
    return out
