"""Pseudo-arclength continuation of periodic orbits in one parameter: round a fold of cycles instead of stopping.

Natural continuation (:func:`analysis.nonlinear.bifurcation._continue`) fixes the parameter ``mu`` and shoots; at
a fold of cycles the family turns back in ``mu``, the shooting Jacobian becomes singular and the family ends. Here
``mu`` is an unknown: ``z = (x0, T, mu)``, with the shooting equations of :mod:`analysis.nonlinear.orbits`

``R(z) = (phi_T(x0; mu) - x0, e_y'(x0; mu)) = 0``   (``n + 1`` equations in ``n + 2`` unknowns),

so the solutions form a curve. Keller's pseudo-arclength method (Keller 1977; Kuznetsov, *Elements of Applied
Bifurcation Theory*, Sec. 10.2) follows it: the tangent ``t`` is the null vector of ``dR/dz``, the predictor steps
``h`` along it, and Newton corrects on ``R(z) = 0`` together with ``t . (z - z_pred) = 0``, the hyperplane normal to
the tangent. The curve is parametrised by its arclength in scaled coordinates (each unknown over a typical size),
so it passes the fold, where ``dmu/ds`` changes sign, like any other point. The step grows after quick corrections
and halves after failed ones. Each point carries its Floquet multipliers (the monodromy block of the Jacobian).

Examples
--------
The cycles of ``r' = r (mu + 2 r^2 - r^4)``, ``theta' = 1`` have ``mu = r^4 - 2 r^2``: a fold at ``r = 1``,
``mu = -1``, between the unstable small cycles and the stable large ones.

>>> import casadi as ca
>>> x, mu = ca.SX.sym("x", 2), ca.SX.sym("mu")
>>> r2 = x[0] ** 2 + x[1] ** 2
>>> g = mu + 2 * r2 - r2 ** 2
>>> F = ca.Function("F", [x, mu], [ca.vertcat(g * x[0] - x[1], g * x[1] + x[0])])
>>> c = continue_orbits(F, [0.6, 0.0], 2 * 3.141592653589793, 0.6 ** 4 - 2 * 0.6 ** 2,
...                     [0.62, 0.0], 0.62 ** 4 - 2 * 0.62 ** 2, (-2.0, 0.0), max_steps=40, stop_amplitude=1.3)
>>> round(c.folds[0].param_value, 6), round(c.folds[0].amplitude, 4)
(-1.0, 1.0)
>>> c.points[0].stable, c.points[-1].stable
(False, True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.optimize import brentq

from analysis.errors import ConfigError

__all__ = ["ArclengthCurve", "ArclengthPoint", "continue_orbits"]

MU_SCALE = 30.0  # the parameter's scale, in units of |mu_b - mu_a| (large: the arclength is mostly the orbit's)
_COS_TURN = math.cos(math.radians(10.0))  # the largest turn of the tangent over one accepted step
_COS_EASY = math.cos(math.radians(3.0))  # below this turn (and with a quick corrector) the step grows by 1.5


@dataclass(frozen=True)
class ArclengthPoint:
    """One orbit on the continued curve.

    Attributes
    ----------
    param_value : float
        The parameter ``mu`` (its SI unit).
    x0 : numpy.ndarray
        Start state, an extremum of the first state (model units).
    period_s : float
    multipliers : numpy.ndarray
        Floquet multipliers, largest modulus first.
    amplitude : float
        Largest ``|x_0 - x0_eq|`` of the first state over the orbit (sampled at 200 points), model units.
    """

    param_value: float
    x0: np.ndarray
    period_s: float
    multipliers: np.ndarray
    amplitude: float

    @property
    def stable(self) -> bool:
        """All multipliers but the one nearest 1 inside the unit circle."""
        k = int(np.argmin(np.abs(self.multipliers - 1.0)))
        return bool(np.all(np.abs(np.delete(self.multipliers, k)) < 1.0))

    def to_dict(self) -> dict:
        return dict(param_value=self.param_value, period_s=self.period_s, amplitude=self.amplitude,
                    multipliers=[[float(m.real), float(m.imag)] for m in self.multipliers], stable=self.stable)


@dataclass
class ArclengthCurve:
    """The result of :func:`continue_orbits`: ``points`` in the order of travel and the ``folds`` passed."""

    points: list[ArclengthPoint]
    folds: list[ArclengthPoint]

    def to_dict(self) -> dict:
        return dict(points=[p.to_dict() for p in self.points], folds=[p.to_dict() for p in self.folds])


def _system(F: ca.Function, n: int, tol: float, x_eq0: float):
    x, T, mu = ca.SX.sym("x", n), ca.SX.sym("T"), ca.SX.sym("mu")
    opts = {"abstol": tol, "reltol": tol, "max_num_steps": 200000, "disable_internal_warnings": True}
    dae = {"x": x, "p": ca.vertcat(T, mu), "ode": T * F(x, mu)}
    flow = ca.integrator("flow", "cvodes", dae, 0.0, 1.0, opts)
    grid = ca.integrator("grid", "cvodes", dae, 0.0, list(np.linspace(0.0, 1.0, 201)[1:]), opts)
    z = ca.SX.sym("z", n + 2)
    xf = flow(x0=z[:n], p=z[n:])["xf"]
    res = ca.vertcat(xf - z[:n], F(z[:n], z[n + 1])[0])
    RJ = ca.Function("RJ", [z], [res, ca.jacobian(res, z)])

    def amplitude(zk: np.ndarray) -> float:
        xs = np.array(grid(x0=zk[:n], p=zk[n:])["xf"])
        return float(max(abs(zk[0] - x_eq0), np.max(np.abs(xs[0] - x_eq0))))

    return RJ, amplitude


def continue_orbits(F: ca.Function, x_a, T_a: float, mu_a: float, x_b, mu_b: float, mu_range: tuple[float, float],
                    *, T_b: float | None = None, x_eq=None, max_steps: int = 80, tol: float = 1e-10,
                    stop_amplitude: float | None = None, min_amplitude: float = 0.0) -> "ArclengthCurve":
    """Orbits of ``x' = F(x, mu)`` along their solution curve from the orbit at ``mu_a`` past the one at ``mu_b``.

    Parameters
    ----------
    F : casadi.Function
        ``(x, mu) -> x'``.
    x_a, T_a, mu_a : array, float, float
        A point on the curve (or near it: it is corrected at fixed ``mu_a`` first): start state, period (s), parameter.
    x_b, mu_b : array, float
        A second nearby point, which sets the direction of travel (its period defaults to ``T_a``).
    mu_range : (float, float)
        The continuation stops when ``mu`` leaves it.
    x_eq : array, optional
        The equilibrium inside the orbits (default: the origin); amplitudes are measured from it.
    max_steps : int
        Accepted points at most.
    tol : float
        CVODES tolerance; Newton stops at a residual of ``100 tol``.
    stop_amplitude, min_amplitude : float
        Stop once the amplitude exceeds the first or falls below the second (model units of the first state).

    Returns
    -------
    ArclengthCurve
        The points in the order of travel, from the corrected first point, and the folds passed (``dmu/ds = 0``,
        located by Brent's method on the step that crosses it).

    Raises
    ------
    ConfigError
        If the first point cannot be corrected onto the curve.
    """
    x_a, x_b = np.asarray(x_a, float), np.asarray(x_b, float)
    n = x_a.size
    x_eq = np.zeros(n) if x_eq is None else np.asarray(x_eq, float)
    RJ, amplitude = _system(F, n, tol, float(x_eq[0]))

    def evaluate(z):
        try:
            r, J = RJ(z)
        except RuntimeError:
            return None, None
        r, J = np.array(r).ravel(), np.array(J)
        return (r, J) if np.all(np.isfinite(r)) and np.all(np.isfinite(J)) else (None, None)

    def newton(z, row, rhs, iters=10):
        for k in range(iters):
            r, J = evaluate(z)
            if r is None:
                return None, None, k
            g = np.r_[r, row @ z - rhs]
            if np.max(np.abs(g)) <= 100 * tol:
                return z, J, k
            try:
                z = z - np.linalg.solve(np.vstack([J, row]), g)
            except np.linalg.LinAlgError:
                return None, None, k
            if not z[n] > 0:
                return None, None, k
        return None, None, iters

    # scaled coordinates: the states by the size of the orbit, the period by itself, the parameter by its span
    span = max(abs(mu_b - mu_a), 1e-9)
    D = np.r_[np.maximum(np.abs(x_a - x_eq), 1e-3 * np.max(np.abs(x_a - x_eq))), T_a, MU_SCALE * span]
    pin = np.zeros(n + 2)
    pin[n + 1] = 1.0
    z, J, _ = newton(np.r_[x_a, T_a, mu_a], pin, mu_a, iters=20)
    if z is None:
        raise ConfigError(f"arclength continuation: no orbit at the first point (mu = {mu_a:.6g})")

    def tangent(Jk, ref):
        t = np.linalg.svd(Jk * D[None, :])[2][-1]  # the null vector of dR/dz, in scaled coordinates
        return t if t @ ref > 0 else -t

    def corrected(zk, tk, sigma):
        zp = zk + sigma * D * tk
        return newton(zp, tk / D, (tk / D) @ zp)

    def point(zk, Jk) -> ArclengthPoint:
        ev = np.linalg.eigvals(Jk[:n, :n] + np.eye(n))  # d phi / d x0, the monodromy matrix
        return ArclengthPoint(param_value=float(zk[n + 1]), x0=zk[:n].copy(), period_s=float(zk[n]),
                              multipliers=ev[np.argsort(-np.abs(ev))], amplitude=amplitude(zk))

    def fold_between(zk, tk, sigma_hi) -> ArclengthPoint | None:
        """The point between ``zk`` and the next accepted one where ``dmu/ds`` vanishes (Brent on the step)."""
        def dmu(sigma):
            zc, Jc, _ = corrected(zk, tk, sigma)
            if zc is None:
                raise ConfigError("corrector failed")
            return tangent(Jc, tk)[n + 1]
        try:
            sig = brentq(dmu, 0.0, sigma_hi, xtol=1e-9 * sigma_hi)
        except (ConfigError, ValueError):
            return None
        zc, Jc, _ = corrected(zk, tk, sig)
        return point(zc, Jc)

    t = tangent(J, (np.r_[x_b, T_a if T_b is None else T_b, mu_b] - z) / D)
    h, h_max, h_min = 0.5 / MU_SCALE, 0.5, 1e-6
    curve = ArclengthCurve(points=[point(z, J)], folds=[])
    while len(curve.points) < max_steps:
        a = curve.points[-1].amplitude
        if (stop_amplitude is not None and a > stop_amplitude) or a < min_amplitude:
            break
        size = np.max(np.abs(z[:n] - x_eq))
        while h >= h_min:
            # accept a step whose corrector converges, whose tangent turns by 10 degrees at most, and whose orbit
            # keeps its size within a factor 2 (the equilibrium, x0 = x_eq with any T and mu, also solves R = 0)
            zn, Jn, its = corrected(z, t, h)
            if zn is not None and 0.5 <= np.max(np.abs(zn[:n] - x_eq)) / size <= 2.0:
                tn = tangent(Jn, t)
                if tn @ t >= _COS_TURN:
                    break
            h *= 0.5
        else:
            break  # the curve could not be followed further
        if t[n + 1] * tn[n + 1] < 0:
            fold = fold_between(z, t, h)
            if fold is not None:
                curve.folds.append(fold)
        h = min(h_max, h * (1.5 if its <= 3 and tn @ t > _COS_EASY else 1.0))
        z, J, t = zn, Jn, tn
        curve.points.append(point(z, J))
        if not (mu_range[0] <= z[n + 1] <= mu_range[1]):
            break
    return curve


def round_fold(cfg, name: str, values: np.ndarray, rows: list[dict], fold: dict, min_amplitude_m: float,
               max_steps: int, tol: float) -> tuple[dict, list[dict]]:
    """Continue the closed loop's orbit family through the fold of cycles that natural continuation bisected.

    ``rows`` are the family's orbits from :func:`analysis.nonlinear.bifurcation._continue` (with their ``orbit``),
    ``fold`` its bisected end. The two orbits nearest the fold set the start and the direction; the curve is
    followed past the fold onto the other branch until its e_y amplitude falls below ``min_amplitude_m`` (towards
    the Hopf point), ``mu`` leaves the range or ``max_steps`` points are taken.

    Returns
    -------
    (dict, list of dict)
        The fold (``param_value``, ``multiplier``, ``amplitude_e_y_m``, ``method``), from the turning point of the
        curve where one was passed and otherwise the bisected one; and the curve's orbits in the order of travel
        (``family = "arclength"``).
    """
    from analysis.nonlinear.hopf import parametric_field

    near = sorted((r for r in rows if not r.get("end") and "orbit" in r),
                  key=lambda r: abs(r["param_value"] - fold["param_value"]))[:2]
    if len(near) < 2:
        return fold, []
    b, a = near
    F = parametric_field(cfg, name, values)
    curve = continue_orbits(F, a["orbit"].x0, a["orbit"].period_s, a["param_value"], b["orbit"].x0, b["param_value"],
                            (float(values[0]), float(values[-1])), T_b=b["orbit"].period_s, max_steps=max_steps,
                            tol=tol, min_amplitude=min_amplitude_m)
    out = [dict(param_value=p.param_value, family="arclength", amplitude_e_y_m=p.amplitude, period_s=p.period_s,
                multipliers=[[float(m.real), float(m.imag)] for m in p.multipliers], stable=p.stable)
           for p in curve.points]
    if curve.folds:
        f = curve.folds[0]
        k = int(np.argmin(np.abs(f.multipliers - 1.0)))
        mu = float(np.max(np.abs(np.delete(f.multipliers, k))))
        fold = dict(param_value=f.param_value, multiplier=mu, amplitude_e_y_m=f.amplitude, method="pseudo-arclength",
                    bisected_param_value=fold["param_value"])
    return fold, out
