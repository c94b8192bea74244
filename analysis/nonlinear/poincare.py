"""Periodic orbits of a discrete map (the simulator's Euler map) as fixed points of a Poincare map.

A map ``x_{k+1} = Phi(x_k)`` whose fixed point has a lightly damped complex pair does not have periodic orbits in
the continuous-time sense: near a Hopf point of the flow, the Euler map has an invariant closed curve (a
Neimark-Sacker curve) on which the iterates rotate by a non-integer fraction of a turn. Its Poincare map is
defined here on the hyperplane ``Sigma = {x : c . (x - x_ref) = 0}``: iterate ``Phi`` from ``x`` on ``Sigma``
until the first crossing of ``Sigma`` in the direction of ``c`` after at least ``min_steps`` steps, between
``x_k`` and ``x_{k+1}``, and return the point of the segment ``[x_k, x_{k+1}]`` on ``Sigma`` (linear
interpolation, so the return time ``(k + s) dt`` is fractional). A fixed point of this map is a point of the
invariant curve up to the chord of one step (``O(dt^2)`` of the amplitude) divided by ``|1 - mu|`` (``mu`` the
section multiplier across the curve), and its return time is the curve's rotation period; the eigenvalues of the map's Jacobian on ``Sigma`` are the ``n - 1`` nontrivial multipliers.

The Jacobian is exact for the fixed crossing index ``k``: the products of the map's AD Jacobians along the
iterates and the derivative of the interpolation. Newton on coordinates of ``Sigma``, damped.

Examples
--------
The Euler map of the Hopf normal form ``r' = r (1 - r^2)``, ``theta' = 1`` with step ``h`` has an invariant
circle of radius ``sqrt(1 + (1 - sqrt(1 - h^2)) / h)``, rotated by ``asin h`` per step:

>>> import casadi as ca, math
>>> x = ca.SX.sym("x", 2); h = 0.05
>>> r2 = x[0] ** 2 + x[1] ** 2
>>> step = x + h * ca.vertcat(x[0] * (1 - r2) - x[1], x[1] * (1 - r2) + x[0])
>>> phi = ca.Function("phi", [x], [step, ca.jacobian(step, x)])
>>> orb = map_orbit(phi, [1.0, 0.0], [0.0, 1.0], dt=h, period_guess_s=2 * math.pi)
>>> round(orb.amplitude(0), 3), round(math.sqrt(1 + (1 - math.sqrt(1 - h * h)) / h), 3)
(1.012, 1.012)
>>> round(orb.period_s, 3), round(2 * math.pi * h / math.asin(h), 3)
(6.281, 6.281)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from analysis.errors import ConfigError

__all__ = ["MapOrbit", "map_orbit"]


@dataclass(frozen=True)
class MapOrbit:
    """A fixed point of the Poincare map of a discrete map (:func:`map_orbit`).

    Attributes
    ----------
    x0 : numpy.ndarray
        The fixed point on the section (model order, m and rad).
    period_s : float
        Return time ``(k + s) dt``, s.
    steps : int
        Whole map steps ``k`` before the crossing.
    multipliers : numpy.ndarray
        The ``n - 1`` eigenvalues of the Poincare map's Jacobian on the section (complex), largest modulus first.
    residual : float
        ``max |P(x0) - x0|`` at the solution.
    samples : numpy.ndarray
        The iterates ``x0, Phi(x0), ..., x_k`` over one return, (k + 1, n).
    dt_s : float
        The map's step.
    directions : numpy.ndarray
        The eigenvectors of :attr:`multipliers` in state coordinates (columns, complex), (n, n - 1).
    """

    x0: np.ndarray
    period_s: float
    steps: int
    multipliers: np.ndarray
    residual: float
    samples: np.ndarray
    dt_s: float
    directions: np.ndarray

    @property
    def stable(self) -> bool:
        """All section multipliers inside the unit circle."""
        return bool(np.all(np.abs(self.multipliers) < 1.0))

    def amplitude(self, k: int = 0, centre: float = 0.0) -> float:
        """Largest ``|x_k - centre|`` over the iterates of one return."""
        return float(np.max(np.abs(self.samples[:, k] - centre)))

    def to_dict(self, names: tuple | None = None) -> dict:
        out = dict(period_s=self.period_s, steps=self.steps, dt_s=self.dt_s, x0=self.x0.tolist(),
                   multipliers=[[float(m.real), float(m.imag)] for m in self.multipliers], stable=self.stable,
                   residual=self.residual)
        if names is not None:
            out["amplitudes"] = {n: self.amplitude(k) for k, n in enumerate(names)}
        return out


def _section_basis(c: np.ndarray) -> np.ndarray:
    """Orthonormal basis (n, n - 1) of the hyperplane normal to ``c``."""
    q, _r = np.linalg.qr(np.column_stack([c, np.eye(c.size)]))
    return q[:, 1:c.size]


def _return(phi: ca.Function, x: np.ndarray, c: np.ndarray, x_ref: np.ndarray, min_steps: int, max_steps: int):
    """Iterate to the first upward crossing of the section after ``min_steps``; the point, its Jacobian, k, s."""
    g = lambda z: float(c @ (z - x_ref))  # noqa: E731
    M = np.eye(x.size)
    xs = [x]
    cur = x
    for k in range(max_steps):
        out = phi(cur)
        nxt, J = np.array(out[0]).ravel(), np.array(out[1])
        if not np.all(np.isfinite(nxt)):
            raise ConfigError("Poincare map: the iterates left the finite range")
        M_next = J @ M
        if k + 1 >= min_steps and g(cur) < 0.0 <= g(nxt):
            d = nxt - cur
            cd = float(c @ d)
            s = -g(cur) / cd
            ds = -(c @ M) / cd + g(cur) * (c @ (M_next - M)) / cd ** 2
            P = cur + s * d
            DP = M + np.outer(d, ds) + s * (M_next - M)
            return P, DP, k, s, np.array(xs)
        xs.append(nxt)
        cur, M = nxt, M_next
    raise ConfigError(f"Poincare map: no return to the section within {max_steps} steps")


def map_orbit(phi: ca.Function, x_guess, direction, dt: float, period_guess_s: float, tol: float = 1e-11,
              max_iter: int = 30, x_eq=None) -> MapOrbit:
    """The fixed point of the Poincare map of ``phi`` near ``x_guess`` (module docstring).

    Parameters
    ----------
    phi : casadi.Function
        ``x -> (Phi(x), dPhi/dx)``: the map and its Jacobian.
    x_guess : array
        A point of the orbit; the section passes through it.
    direction : array
        The section's normal ``c`` (the flow direction at ``x_guess``); crossings count in its sense.
    dt : float
        The map's step, s.
    period_guess_s : float
        The rotation period guess, s; returns are sought after half of it and before three times it.
    tol : float
        Newton stops at ``max |P(x) - x| <= tol``.
    x_eq : array, optional
        The fixed point of ``phi`` inside the orbit: a solution that collapses onto it is rejected.

    Raises
    ------
    ConfigError
        No return to the section, no convergence, or convergence to the fixed point.
    """
    x_ref = np.asarray(x_guess, dtype=float)
    c = np.asarray(direction, dtype=float)
    if not (np.all(np.isfinite(c)) and np.linalg.norm(c) > 0):
        raise ConfigError("Poincare map: the section normal must be a finite nonzero vector")
    if not (math.isfinite(dt) and dt > 0 and math.isfinite(period_guess_s) and period_guess_s > 0):
        raise ConfigError("Poincare map: the step and the period guess must be positive finite numbers")
    c = c / np.linalg.norm(c)
    Q = _section_basis(c)
    n_min, n_max = max(2, int(0.5 * period_guess_s / dt)), int(3.0 * period_guess_s / dt) + 2
    y = np.zeros(Q.shape[1])
    norm = math.inf
    for _ in range(max_iter):
        x = x_ref + Q @ y
        P, DP, k, s, xs = _return(phi, x, c, x_ref, n_min, n_max)
        r = Q.T @ (P - x_ref) - y
        norm = float(np.max(np.abs(P - x)))
        if norm <= tol:
            break
        A = Q.T @ DP @ Q - np.eye(y.size)
        try:
            step = np.linalg.solve(A, r)
        except np.linalg.LinAlgError as exc:
            raise ConfigError(f"Poincare map: singular Newton matrix ({exc})") from None
        t = 1.0
        for _h in range(20):
            trial = y - t * step
            try:
                Pt = _return(phi, x_ref + Q @ trial, c, x_ref, n_min, n_max)[0]
                if np.max(np.abs(Pt - (x_ref + Q @ trial))) < norm:
                    break
            except ConfigError:
                pass
            t *= 0.5
        else:
            raise ConfigError(f"Poincare map: Newton stalled at residual {norm:.3g}")
        y = trial
    if norm > 1e3 * tol:
        raise ConfigError(f"Poincare map: no convergence (residual {norm:.3g})")
    if x_eq is not None and np.max(np.abs(x - np.asarray(x_eq, dtype=float))) < 1e-7:
        raise ConfigError("Poincare map: Newton converged to the fixed point")
    mult, vec = np.linalg.eig(Q.T @ DP @ Q)
    order = np.argsort(-np.abs(mult))
    return MapOrbit(x0=x, period_s=float((k + s) * dt), steps=int(k), multipliers=mult[order], residual=norm,
                    samples=xs, dt_s=float(dt), directions=Q @ vec[:, order])
