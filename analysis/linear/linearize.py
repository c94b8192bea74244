"""Linearisations of the unsaturated BS-RVH closed loop about its steady turns, from the one model.

:func:`linearize` takes a :class:`~analysis.model.closed_loop.ClosedLoop` (or a configuration, for
which it builds one) and returns a :class:`Linearization`: the continuous-time closed loop ``A`` (the
model's AD Jacobian), the open-loop plant ``(A_ol, B)`` with input ``delta`` (the steering command when
the actuator has a state), the feedback row ``K`` (``A = A_ol + B K``), the Euler map ``A_d = I + dt A``
at the configured step, eigenvalues, damping ratios, time constants, python-control ``StateSpace``
objects with named states, and the reduced Eq. (23) at the same operating point. The equilibrium is
the model's closed-form steady turn (:mod:`analysis.model.equilibrium`).

State order: ``x = (e_y [m], e_theta [rad], psi_N, ..., psi_1 [rad][, delta [rad]])``.

Examples
--------
>>> from analysis.config.params import load_config
>>> lin = linearize(load_config())
>>> lin.hurwitz, lin.A.shape
(True, (4, 4))
>>> [round(float(abs(z)), 3) for z in lin.reduced.eigenvalues]
[0.667, 0.667]
>>> lin.ss_closed().state_labels
['e_y', 'e_theta', 'psi_2', 'psi_1']
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import sympy as sp

from analysis.config.params import Config
from analysis.model.closed_loop import ClosedLoop
from analysis.model.controllers import law_of
from analysis.model.equilibrium import Equilibrium
from derivations.closed_loop import error_state_names
from derivations.error_dynamics import reduced_terminal_model

__all__ = ["Linearization", "ReducedEq23", "find_equilibrium", "linearize", "mode_table", "state_names"]


def state_names(N: int, steering_state: bool = False) -> list[str]:
    """``["e_y", "e_theta", "psi_N", ..., "psi_1"(, "delta")]``."""
    return list(error_state_names(N, steering_state))


def find_equilibrium(cfg: Config, kappa: float = 0.0) -> Equilibrium:
    """The model's closed-form steady turn at ``kappa`` (1/m): ``ClosedLoop(cfg).equilibrium(kappa)``."""
    return ClosedLoop(cfg).equilibrium(kappa)


@lru_cache(maxsize=None)
def _reduced_A():
    """Eq. (23)'s 2x2 Jacobian, lambdified in ``(u_N, K_ct, K_soft, K_head, v0)`` (it does not depend on N)."""
    red = reduced_terminal_model(1)
    return sp.lambdify((red.u_N, red.K_ct, red.K_soft, red.K_head, red.v0), red.A, modules="numpy")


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
    names: tuple
    A: np.ndarray
    A_ol: np.ndarray
    B: np.ndarray
    K: np.ndarray
    dt: float
    reduced: ReducedEq23
    cfg: Config | None = field(default=None, repr=False)  # the configuration linearised (gain overrides applied)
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
        n = self.A.shape[0]
        if dt:
            return self._ss(np.eye(n) + self.dt * self.A_ol, self.dt * self.B, np.eye(n), self.dt, "plant")
        return self._ss(self.A_ol, self.B, np.eye(n), 0, "plant")

    def ss_closed(self, dt: bool = False):
        """Closed loop with an additive steering disturbance ``w`` (rad) as input, the state as output."""
        n = self.A.shape[0]
        if dt:
            return self._ss(self.A_d, self.dt * self.B, np.eye(n), self.dt, "closed_loop", inputs=["w"])
        return self._ss(self.A, self.B, np.eye(n), 0, "closed_loop", inputs=["w"])

    def loop(self, dt: bool = False):
        """Loop transfer broken at the steering input, ``L = -K (sI - A_ol)^-1 B`` (negative feedback)."""
        n = self.A.shape[0]
        if dt:
            return self._ss(np.eye(n) + self.dt * self.A_ol, self.dt * self.B, -self.K, self.dt, "loop",
                            outputs=["-delta_cmd"])
        return self._ss(self.A_ol, self.B, -self.K, 0, "loop", outputs=["-delta_cmd"])

    def _ss(self, A, B, C, dt, name: str, inputs=None, outputs=None):
        """python-control ``StateSpace`` with the states named in the model's order."""
        import control

        return control.ss(A, B, C, np.zeros((C.shape[0], 1)), dt, states=list(self.names),
                          inputs=inputs or [self.input_name], outputs=outputs or list(self.names), name=name)

    @property
    def input_name(self) -> str:
        """``"delta"`` (steering angle), or ``"delta_cmd"`` when the actuator has a state."""
        return "delta_cmd" if "delta" in self.names else "delta"

    def to_dict(self) -> dict:
        return dict(trailers=self.N, law=(law_of(self.cfg) if self.cfg is not None else "bsrvh"),
                    state=list(self.names), kappa_inv_m=self.kappa, dt_s=self.dt,
                    eigenvalues_ct=[[float(z.real), float(z.imag)] for z in self.eigenvalues_ct],
                    eigenvalues_dt=[[float(z.real), float(z.imag)] for z in self.eigenvalues_dt],
                    spectral_radius_dt=float(np.max(np.abs(self.eigenvalues_dt))), hurwitz=self.hurwitz,
                    modes=self.modes, equilibrium=self.equilibrium.to_dict(), reduced_eq23=self.reduced.to_dict(),
                    A=self.A.tolist(), B=self.B.ravel().tolist(), K=self.K.ravel().tolist())

    def plot(self, out_png: str | None = None):
        """Pole map: full chain (CT) against the reduced Eq. (23)."""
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


def linearize(model: ClosedLoop | Config, kappa: float = 0.0, gains: dict | None = None) -> Linearization:
    """Linearise the unsaturated closed loop about its equilibrium at curvature ``kappa``.

    Parameters
    ----------
    model : ClosedLoop or Config
        The model (a configuration builds its default model).
    kappa : float
        Path curvature, 1/m (signed; 0 for the straight path).
    gains : dict, optional
        Gain overrides by name (e.g. ``{"K_head": 2.0}``), applied to equilibrium and Jacobian.
    """
    if not isinstance(model, ClosedLoop):
        model = ClosedLoop(model)
    if gains:
        model = model.with_gains(**gains)
    cfg = model.cfg
    eq = model.equilibrium(kappa)
    x = np.array(eq.x, dtype=float)
    A = model.jacobian(x, kappa, saturated=False)
    A_ol, B = model.plant_jacobians(x, eq.delta_rad, kappa)
    K = model.feedback_row(x, kappa)
    g = cfg.bsrvh
    Ar = np.asarray(_reduced_A()(eq.u_N_m_s, g.K_ct, g.K_soft, g.K_head, cfg.run.v0_m_s), dtype=float)
    c = g.K_ct / (g.K_soft + abs(cfg.run.v0_m_s))
    coeffs = (1.0, g.K_head, eq.u_N_m_s * g.K_head * c)
    red = ReducedEq23(coefficients=coeffs, eigenvalues=_sorted_eig(Ar), u_N_m_s=eq.u_N_m_s, c_inv_m=c)
    return Linearization(N=cfg.N, kappa=float(kappa), equilibrium=eq, names=model.names, A=A, A_ol=A_ol, B=B, K=K,
                         dt=cfg.run.dt_s, reduced=red, cfg=cfg)
