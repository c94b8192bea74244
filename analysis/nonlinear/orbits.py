"""Periodic orbits of the closed loop by single shooting (CasADi CVODES), with their Floquet multipliers.

Unknowns: the start state ``x0`` and the period ``T``. Equations: ``phi_T(x0) - x0 = 0`` (the flow over one
period, integrated in scaled time ``s = t / T`` over ``[0, 1]``) and the phase condition ``e_y'(x0) = 0``, which
puts the start at an extremum of ``e_y`` (so ``|x0[0] - x*[0]|`` is near the orbit's e_y amplitude). Newton with
the integrator's forward sensitivities, damped. The Floquet multipliers are the eigenvalues of the monodromy matrix
``d phi_T / d x0``; one is 1 (the flow direction), and the orbit is stable when all the others lie inside the unit
circle. An orbit with a multiplier outside it is unstable: for the orbit that surrounds a stable equilibrium, its
stable manifold separates the equilibrium's basin from the starts that escape.

The field is the model's saturated right-hand side (:class:`analysis.model.closed_loop.ClosedLoop`): for the
ideal actuator, ``delta = sat(delta_cmd)`` (angle limit); with the steering state, also the lag and the rate
limit. The field is only piecewise smooth there; CVODES is run with tight tolerances and the Newton residual is
reported.

Examples
--------
>>> import casadi as ca
>>> x = ca.SX.sym("x", 2)
>>> r2 = x[0] ** 2 + x[1] ** 2
>>> f = ca.vertcat(x[0] * (1 - r2) - x[1], x[1] * (1 - r2) + x[0])  # a stable unit circle, period 2 pi
>>> orb = shoot(ca.Function("f", [x], [f]), [1.1, 0.0], 6.0)
>>> round(orb.period_s, 6), round(orb.amplitude(0), 6), orb.stable
(6.283185, 1.0, True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from analysis.errors import ConfigError

__all__ = ["PeriodicOrbit", "shoot"]


@dataclass(frozen=True)
class PeriodicOrbit:
    """A periodic orbit found by :func:`shoot`.

    Attributes
    ----------
    x0 : numpy.ndarray
        Start state (an extremum of the first state), model order (m, rad).
    period_s : float
    multipliers : numpy.ndarray
        Floquet multipliers (complex), sorted by modulus, largest first.
    residual : float
        ``max |phi_T(x0) - x0|`` at the solution.
    samples : numpy.ndarray
        The orbit sampled at ``n`` equal time steps over one period, (n, states).
    """

    x0: np.ndarray
    period_s: float
    multipliers: np.ndarray
    residual: float
    samples: np.ndarray

    @property
    def nontrivial_multipliers(self) -> np.ndarray:
        """The multipliers without the one nearest 1 (the flow direction)."""
        k = int(np.argmin(np.abs(self.multipliers - 1.0)))
        return np.delete(self.multipliers, k)

    @property
    def stable(self) -> bool:
        """All nontrivial multipliers inside the unit circle."""
        return bool(np.all(np.abs(self.nontrivial_multipliers) < 1.0))

    def amplitude(self, k: int = 0, centre: float = 0.0) -> float:
        """Largest ``|x_k - centre|`` along the sampled orbit."""
        return float(np.max(np.abs(self.samples[:, k] - centre)))

    def to_dict(self, names: tuple | None = None) -> dict:
        out = dict(period_s=self.period_s, x0=self.x0.tolist(),
                   multipliers=[[float(m.real), float(m.imag)] for m in self.multipliers],
                   stable=self.stable, residual=self.residual)
        if names is not None:
            out["amplitudes"] = {n: self.amplitude(k) for k, n in enumerate(names)}
        return out


def _flow(F: ca.Function, n: int, tol: float):
    x = ca.SX.sym("x", n)
    T = ca.SX.sym("T")
    ode = T * F(x)
    return ca.integrator("flow", "cvodes", {"x": x, "p": T, "ode": ode}, 0.0, 1.0,
                         {"abstol": tol, "reltol": tol, "max_num_steps": 200000, "disable_internal_warnings": True})


def shoot(F: ca.Function, x_guess, T_guess: float, x_eq=None, tol: float = 1e-10, max_iter: int = 40,
          n_samples: int = 400) -> PeriodicOrbit:
    """The periodic orbit of ``x' = F(x)`` near ``(x_guess, T_guess)`` by damped Newton single shooting.

    Parameters
    ----------
    F : casadi.Function
        ``x -> x'`` (parameters bound).
    x_guess : array
        A state near the orbit.
    T_guess : float
        Period guess, s.
    x_eq : array, optional
        The equilibrium inside the orbit: a solution that collapses onto it is rejected.
    tol : float
        CVODES tolerance; Newton stops at a residual of ``100 tol``.

    Raises
    ------
    ConfigError
        If Newton does not converge, or converges to the equilibrium.
    """
    x_guess = np.asarray(x_guess, dtype=float)
    n = x_guess.size
    if not (math.isfinite(T_guess) and T_guess > 0):
        raise ConfigError(f"period guess {T_guess!r}: must be a positive finite number")
    flow = _flow(F, n, tol)
    z = ca.SX.sym("z", n + 1)
    xf = flow(x0=z[:n], p=z[n])["xf"]
    res = ca.vertcat(xf - z[:n], F(z[:n])[0])
    R = ca.Function("R", [z], [res])
    JR = ca.Function("JR", [z], [ca.jacobian(res, z)])
    M = ca.Function("M", [z], [ca.jacobian(xf, z[:n])])
    zk = np.r_[x_guess, T_guess]
    try:
        r = np.array(R(zk)).ravel()
    except RuntimeError:
        raise ConfigError("periodic orbit: the integrator failed from the guess") from None
    for _ in range(max_iter):
        norm = float(np.max(np.abs(r)))
        if norm <= 100 * tol:
            break
        try:
            step = np.linalg.solve(np.array(JR(zk)), r)
        except np.linalg.LinAlgError as exc:
            raise ConfigError(f"periodic orbit: singular shooting Jacobian ({exc})") from None
        except RuntimeError:
            raise ConfigError(f"periodic orbit: the integrator's sensitivities failed at residual {norm:.3g}") from None
        t = 1.0
        for _h in range(20):
            trial = zk - t * step
            if trial[n] > 0:
                try:
                    r_trial = np.array(R(trial)).ravel()
                except RuntimeError:  # CVODES failed on the trial
                    r_trial = np.full_like(r, np.inf)
                if np.all(np.isfinite(r_trial)) and np.max(np.abs(r_trial)) < norm:
                    break
            t *= 0.5
        else:
            raise ConfigError(f"periodic orbit: Newton stalled at residual {norm:.3g}")
        zk, r = trial, r_trial
    norm = float(np.max(np.abs(r)))
    if norm > 1e3 * tol:
        raise ConfigError(f"periodic orbit: no convergence (residual {norm:.3g})")
    x0, T = zk[:n], float(zk[n])
    if x_eq is not None and np.max(np.abs(x0 - np.asarray(x_eq, dtype=float))) < 1e-7:
        raise ConfigError("periodic orbit: Newton converged to the equilibrium")
    try:
        mult = np.linalg.eigvals(np.array(M(zk)))
    except RuntimeError:
        raise ConfigError("periodic orbit: the integrator failed on the monodromy matrix") from None
    mult = mult[np.argsort(-np.abs(mult))]
    y = ca.SX.sym("y", n)
    opts = {"abstol": tol, "reltol": tol, "max_num_steps": 200000, "disable_internal_warnings": True}
    step_flow = ca.integrator("step", "cvodes", {"x": y, "ode": (T / n_samples) * F(y)}, 0.0, 1.0, opts)
    xs, cur = [x0], x0
    try:
        for _ in range(n_samples - 1):
            cur = np.array(step_flow(x0=cur)["xf"]).ravel()
            xs.append(cur)
    except RuntimeError:
        raise ConfigError("periodic orbit: the integrator failed while sampling the orbit") from None
    return PeriodicOrbit(x0=x0, period_s=T, multipliers=mult, residual=norm, samples=np.array(xs))
