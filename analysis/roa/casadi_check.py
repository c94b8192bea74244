"""CasADi validation of the closed loop: AD vs sympy Jacobians, CVODES vs Euler, rootfinder vs closed form.

Three checks of :class:`analysis.model.closed_loop.ClosedLoop` (the saturated closed loop in error
coordinates, built from the sympy law and kinematics; the steering rate limit is *not* modelled):

1. **Jacobians.** At the straight equilibrium and at the equilibrium on a circle, the CasADi AD
   Jacobian equals the Jacobian obtained by sympy differentiation of the saturation-free loop
   (the saturations are inactive at both equilibria), to 1e-10.
2. **Time integration.** CVODES (``casadi.integrator('F', 'cvodes', ...)``, tolerances 1e-12)
   integrates the continuous-time loop *with* the hitch-command and steering-angle saturations and
   *without* the rate limit. The reference Euler simulator is re-run with the same model: the
   simulator's own step loop (:func:`analysis.sim.loop.run`, via :func:`euler_run`: its kernels and
   the numba :func:`analysis.model.controllers.bsrvh.bsrvh_law`) with an *exact* projection onto the
   reference circle instead of the discrete nearest-point rule (whose O(ds) quantisation would otherwise
   floor the difference), and without the rate limit. The difference at a fixed horizon halves
   with the step: Euler's first order.
3. **Equilibria.** CasADi's Newton ``rootfinder`` on the vector field against the closed form
   (:meth:`analysis.model.closed_loop.ClosedLoop.equilibrium`).

Examples
--------
>>> from analysis.config.params import load_config
>>> v = validate(load_config(), dts=(0.02, 0.01))
>>> v.jacobian_max_abs_diff < 1e-10
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from analysis.model.closed_loop import ClosedLoop, absolute_from_error, error_from_absolute
from analysis.model.controllers.bsrvh import pack_bsrvh
from analysis.config.params import Config
from analysis.config.paths import C_RADIUS_M
from analysis.errors import ConfigError

__all__ = ["ValidationResult", "sympy_jacobian", "cvodes_run", "euler_run", "validate"]

#: Default step sizes of the convergence table, s.
DEFAULT_DTS = (0.04, 0.02, 0.01, 0.005, 0.0025)
#: Default horizon of the convergence study, s.
DEFAULT_HORIZON_S = 10.0
#: Default test curvature, 1/m (the circular path's arc radius, analysis/config/paths.py).
DEFAULT_KAPPA = 1.0 / C_RADIUS_M


def sympy_jacobian(N: int, reverse: bool = True, feedforward: bool = False):
    """The validator's independent Jacobian: ``(x, kappa, params) -> d f_free / dx`` by *sympy* differentiation.

    Lambdified (numpy) from :func:`derivations.closed_loop.closed_loop`; the model's Jacobian is CasADi's AD
    of the same expressions, so agreement checks the compile step.
    """
    import sympy as sp

    from derivations.closed_loop import closed_loop
    from derivations.export import lambdify_matrix

    sl = closed_loop(N, reverse, "ideal", feedforward)
    J = sl.f_free.jacobian(sp.Matrix(sl.state))
    return lambdify_matrix((*sl.state, sl.kappa, *sl.params), J)


def euler_run(cfg: Config, x0: np.ndarray, kappa: float, dt: float, horizon: float) -> np.ndarray:
    """Error state after ``horizon`` s of the Euler loop with step ``dt`` s, from error state ``x0``.

    The simulator's step loop (:func:`analysis.sim.loop.trace`) with BS-RVH, the exact projection onto the
    reference of curvature ``kappa`` (1/m), the command applied without Eq. (28) and no jackknife test.
    """
    from analysis.sim.loop import arc_reference, trace
    from analysis.sim.simulate import loop_model

    nsteps = int(round(horizon / dt))
    if abs(nsteps * dt - horizon) > 1e-9 * horizon:
        raise ConfigError(f"dt = {dt:g} s does not divide the horizon {horizon:g} s")
    model = loop_model(cfg, 0)._replace(dt=float(dt), rate_limited=False)
    s0 = absolute_from_error(x0, model.L, (0.0, 0.0, 0.0), cfg.run.reverse, model.a)[0]
    _, _, out = trace(model, arc_reference(kappa), pack_bsrvh(cfg), s0, nsteps)
    return error_from_absolute(out[None, :], model.L, kappa, cfg.run.reverse, model.a)[0]


def cvodes_run(model: ClosedLoop, x0: np.ndarray, kappa: float, horizon: float, tol: float = 1e-12) -> np.ndarray:
    """Error state after ``horizon`` s of the continuous loop (CVODES, abs/rel tolerance ``tol``)."""
    F = ca.integrator("F", "cvodes", {"x": model.x, "p": model.kappa, "ode": model.f_expr}, 0.0, float(horizon),
                      {"abstol": tol, "reltol": tol, "max_num_steps": 200000})
    return np.array(F(x0=np.asarray(x0, dtype=float), p=kappa)["xf"]).ravel()


@dataclass(frozen=True)
class ValidationResult:
    """The three CasADi checks (module docstring).

    Attributes
    ----------
    jacobians : list of dict
        Per equilibrium: ``kappa`` (1/m), ``max_abs_diff`` (AD vs sympy), ``max_abs_entry``.
    convergence : list of dict
        Rows ``dt`` (s), ``diff`` (max-norm of the final error-state difference, m/rad), ``ratio``
        to the previous row and ``order`` = log2(ratio).
    equilibria : list of dict
        Per curvature: ``rootfinder`` and ``closed_form`` states and their ``max_abs_diff``.
    x0, kappa, horizon_s : the convergence study's initial error state, curvature and horizon.
    """

    jacobians: list
    convergence: list
    equilibria: list
    x0: list
    kappa: float
    horizon_s: float

    @property
    def jacobian_max_abs_diff(self) -> float:
        return max(j["max_abs_diff"] for j in self.jacobians)

    @property
    def observed_order(self) -> float:
        """Order from the two finest steps."""
        return float(self.convergence[-1]["order"])

    @property
    def equilibrium_max_abs_diff(self) -> float:
        return max(e["max_abs_diff"] for e in self.equilibria)

    def to_dict(self) -> dict:
        return dict(jacobian_max_abs_diff=self.jacobian_max_abs_diff, jacobians=self.jacobians,
                    convergence=dict(x0=self.x0, kappa_inv_m=self.kappa, horizon_s=self.horizon_s,
                                     model="saturated (hitch command, steering angle), no steering-rate limit",
                                     rows=self.convergence, observed_order=self.observed_order),
                    equilibrium_max_abs_diff=self.equilibrium_max_abs_diff, equilibria=self.equilibria)

    def table(self) -> str:
        """The convergence table as text."""
        lines = [f"{'dt [s]':>8} {'|x_Euler - x_CVODES|_inf':>26} {'ratio':>7} {'order':>6}"]
        for r in self.convergence:
            ratio = "" if r["ratio"] is None else f"{r['ratio']:.3f}"
            order = "" if r["order"] is None else f"{r['order']:.3f}"
            lines.append(f"{r['dt']:>8.4g} {r['diff']:>26.4e} {ratio:>7} {order:>6}")
        return "\n".join(lines)

    def plot(self, out_png: str | None = None):
        """Log-log convergence plot (difference vs step) with a slope-1 guide."""
        import matplotlib.pyplot as plt
        import matplotlib.ticker

        dt = np.array([r["dt"] for r in self.convergence])
        d = np.array([r["diff"] for r in self.convergence])
        fig, ax = plt.subplots(figsize=(4.2, 3.2), dpi=110)
        ax.loglog(dt, d, "o-", label="Euler vs CVODES")
        ax.loglog(dt, d[-1] * dt / dt[-1], "k--", lw=0.8, label="slope 1")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xticks(dt, [f"{v:g}" for v in dt])
        ax.set_xlabel("Euler step dt [s]")
        ax.set_ylabel(f"max-norm difference at t = {self.horizon_s:g} s")
        ax.legend(fontsize=8)
        ax.grid(True, which="both", lw=0.3)
        fig.tight_layout()
        if out_png:
            from analysis.plotting import savefig

            savefig(fig, out_png)  # checks the extension, always closes
        return fig


def validate(cfg: Config, kappa: float = DEFAULT_KAPPA, dts: tuple = DEFAULT_DTS, horizon: float = DEFAULT_HORIZON_S,
             x0: np.ndarray | None = None, model: ClosedLoop | None = None) -> ValidationResult:
    """Run the three checks for the configuration's N (module docstring).

    Parameters
    ----------
    kappa : float
        Test curvature, 1/m; the Jacobian and rootfinder checks use ``0`` and ``kappa``.
    dts : tuple of float
        Euler steps (s), each dividing ``horizon``.
    horizon : float
        Convergence-study horizon, s.
    x0 : array, optional
        Initial error state; default: the equilibrium at ``kappa`` plus 2 mm in ``e_y`` and 0.002 rad
        in ``e_theta`` (recoverable, and no saturation is reached on the way).
    """
    if len(dts) < 2 or any(not (d > 0) for d in dts):
        raise ConfigError("dts: need at least two positive steps")
    m = ClosedLoop(cfg) if model is None else model
    jac = sympy_jacobian(cfg.N, cfg.run.reverse, bool(cfg.bsrvh.feedforward))
    pv = m.p
    jacobians, equilibria = [], []
    for k in (0.0, float(kappa)):
        xr = m.newton_equilibrium(k)  # Newton from the origin, independent of the closed form
        xc = np.array(m.equilibrium(k).x, dtype=float)
        A_ad = m.jacobian(xr, k)
        A_sym = jac(*xr, k, *pv)
        jacobians.append(dict(kappa=k, max_abs_diff=float(np.max(np.abs(A_ad - A_sym))),
                              max_abs_entry=float(np.max(np.abs(A_sym))),
                              saturation_ratios=m.ratios(xr, k).tolist()))
        equilibria.append(dict(kappa=k, rootfinder=xr.tolist(), closed_form=xc.tolist(),
                               max_abs_diff=float(np.max(np.abs(xr - xc)))))
    if x0 is None:
        x0 = np.asarray(equilibria[1]["rootfinder"]) + np.r_[0.002, 0.002, np.zeros(cfg.N)]
    x0 = np.asarray(x0, dtype=float)
    ref = cvodes_run(m, x0, kappa, horizon)
    rows, prev = [], None
    for dt in dts:
        d = float(np.max(np.abs(euler_run(cfg, x0, kappa, dt, horizon) - ref)))
        ratio = None if prev is None else prev / d
        rows.append(dict(dt=float(dt), diff=d, ratio=ratio, order=None if ratio is None else math.log2(ratio)))
        prev = d
    return ValidationResult(jacobians=jacobians, convergence=rows, equilibria=equilibria, x0=x0.tolist(),
                            kappa=float(kappa), horizon_s=float(horizon))
