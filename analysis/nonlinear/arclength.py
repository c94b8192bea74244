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
from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from scipy.optimize import brentq

from analysis.config.params import Config
from analysis.errors import ConfigError
from analysis.model.closed_loop import ClosedLoop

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
        The period (s).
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
    """The result of :func:`continue_orbits`.

    Attributes
    ----------
    points : list of ArclengthPoint
        In the order of travel.
    folds : list of ArclengthPoint
        Turning points of ``mu`` where ``dmu/ds`` vanishes (to 1e-3 of its size on either side): folds of cycles.
    corners : list of ArclengthPoint
        Turning points where ``dmu/ds`` changes sign without vanishing: a corner of the curve, where the
        piecewise-smooth field's orbit meets a switching surface.
    stop_reason : str
        ``max_steps``, ``stop_amplitude``, ``min_amplitude``, ``left_range`` or ``step_too_small`` (the corrector
        failed for steps down to 1e-6).
    """

    points: list[ArclengthPoint]
    folds: list[ArclengthPoint]
    corners: list[ArclengthPoint] = field(default_factory=list)
    stop_reason: str = ""

    def to_dict(self) -> dict:
        return dict(points=[p.to_dict() for p in self.points], folds=[p.to_dict() for p in self.folds],
                    corners=[p.to_dict() for p in self.corners], stop_reason=self.stop_reason)


class _CorrectorFailed(Exception):
    """The corrector did not converge inside the fold search."""


def _system(F: ca.Function, n: int, tol: float, x_eq: np.ndarray) -> tuple[ca.Function, Callable]:
    """``(RJ, amplitudes)``: the shooting residual with its Jacobian in ``z = (x0, T, mu)``, and the largest
    ``|x_k - x_eq_k|`` of each state over the orbit from ``z`` (200 samples)."""
    x, T, mu = ca.SX.sym("x", n), ca.SX.sym("T"), ca.SX.sym("mu")
    opts = {"abstol": tol, "reltol": tol, "max_num_steps": 200000, "disable_internal_warnings": True}
    dae = {"x": x, "p": ca.vertcat(T, mu), "ode": T * F(x, mu)}
    flow = ca.integrator("flow", "cvodes", dae, 0.0, 1.0, opts)
    grid = ca.integrator("grid", "cvodes", dae, 0.0, list(np.linspace(0.0, 1.0, 201)[1:]), opts)
    z = ca.SX.sym("z", n + 2)
    xf = flow(x0=z[:n], p=z[n:])["xf"]
    res = ca.vertcat(xf - z[:n], F(z[:n], z[n + 1])[0])
    RJ = ca.Function("RJ", [z], [res, ca.jacobian(res, z)])

    def amplitudes(zk: np.ndarray) -> np.ndarray:
        xs = np.array(grid(x0=zk[:n], p=zk[n:])["xf"])
        return np.maximum(np.abs(zk[:n] - x_eq), np.max(np.abs(xs - x_eq[:, None]), axis=1))

    return RJ, amplitudes


def continue_orbits(F: ca.Function, x_a: np.ndarray, T_a: float, mu_a: float, x_b: np.ndarray, mu_b: float,
                    mu_range: tuple[float, float], *, T_b: float | None = None, x_eq: np.ndarray | None = None,
                    max_steps: int = 80, tol: float = 1e-10, stop_amplitude: float | None = None,
                    min_amplitude: float = 0.0) -> ArclengthCurve:
    """Orbits of ``x' = F(x, mu)`` along their solution curve from the orbit at ``mu_a`` past the one at ``mu_b``.

    Parameters
    ----------
    F : casadi.Function
        ``(x, mu) -> x'``.
    x_a, T_a, mu_a : array, float, float
        A point on the curve (or near it: it is corrected at fixed ``mu_a`` first): start state, period (s), parameter.
    x_b, mu_b : array, float
        A second nearby point, which sets the direction of travel and the parameter's scale (``mu_b != mu_a``).
    T_b : float, optional
        Its period (s; default ``T_a``).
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
        If ``mu_a == mu_b``, or the first point cannot be corrected onto the curve.
    """
    x_a, x_b = np.asarray(x_a, float), np.asarray(x_b, float)
    n = x_a.size
    x_eq = np.zeros(n) if x_eq is None else np.asarray(x_eq, float)
    if not (math.isfinite(mu_a) and math.isfinite(mu_b)) or mu_a == mu_b:
        raise ConfigError(f"arclength continuation: the two start points need distinct parameters ({mu_a}, {mu_b})")
    RJ, amplitudes = _system(F, n, tol, x_eq)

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

    pin = np.zeros(n + 2)
    pin[n + 1] = 1.0
    z, J, _ = newton(np.r_[x_a, T_a, mu_a], pin, mu_a, iters=20)
    if z is None:
        raise ConfigError(f"arclength continuation: no orbit at the first point (mu = {mu_a:.6g})")
    # scaled coordinates: each state by its amplitude on the first orbit, the period by itself, the parameter by
    # MU_SCALE times the spacing of the two start points
    amp0 = amplitudes(z)
    D = np.r_[np.maximum(amp0, 1e-3 * amp0.max()), z[n], MU_SCALE * abs(mu_b - mu_a)]

    def tangent(Jk, ref):
        t = np.linalg.svd(Jk * D[None, :])[2][-1]  # the null vector of dR/dz, in scaled coordinates
        return t if t @ ref > 0 else -t

    def corrected(zk, tk, sigma):
        zp = zk + sigma * D * tk
        return newton(zp, tk / D, (tk / D) @ zp)

    def point(zk, Jk) -> ArclengthPoint:
        ev = np.linalg.eigvals(Jk[:n, :n] + np.eye(n))  # d phi / d x0, the monodromy matrix
        return ArclengthPoint(param_value=float(zk[n + 1]), x0=zk[:n].copy(), period_s=float(zk[n]),
                              multipliers=ev[np.argsort(-np.abs(ev))], amplitude=float(amplitudes(zk)[0]))

    def turn_between(zk, tk, sigma_hi) -> tuple[ArclengthPoint | None, bool]:
        """The point between ``zk`` and the next accepted one where ``dmu/ds`` changes sign (Brent on the step),
        and whether it vanishes there (a smooth fold) rather than jumps (a corner of the piecewise-smooth field)."""
        def dmu(sigma):
            zc, Jc, _ = corrected(zk, tk, sigma)
            if zc is None:
                raise _CorrectorFailed
            return tangent(Jc, tk)[n + 1]
        try:
            ends = abs(dmu(0.0)), abs(dmu(sigma_hi))
            sig = brentq(dmu, 0.0, sigma_hi, xtol=1e-9 * sigma_hi)
            at = abs(dmu(sig))
        except (_CorrectorFailed, ValueError, RuntimeError):
            return None, False
        zc, Jc, _ = corrected(zk, tk, sig)
        return point(zc, Jc), at <= 1e-3 * max(ends)

    t = tangent(J, (np.r_[x_b, T_a if T_b is None else T_b, mu_b] - z) / D)
    h, h_max, h_min = 0.5 / MU_SCALE, 0.5, 1e-6
    curve = ArclengthCurve(points=[point(z, J)], folds=[])
    while True:
        if len(curve.points) >= max_steps:
            curve.stop_reason = "max_steps"
            break
        a = curve.points[-1].amplitude
        if stop_amplitude is not None and a > stop_amplitude:
            curve.stop_reason = "stop_amplitude"
            break
        if a < min_amplitude:
            curve.stop_reason = "min_amplitude"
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
            curve.stop_reason = "step_too_small"  # the corrector failed even for tiny steps
            break
        if not (mu_range[0] <= zn[n + 1] <= mu_range[1]):
            curve.stop_reason = "left_range"
            break
        if t[n + 1] * tn[n + 1] < 0:
            turn, smooth = turn_between(z, t, h)
            if turn is not None:
                (curve.folds if smooth else curve.corners).append(turn)
        h = min(h_max, h * (1.5 if its <= 3 and tn @ t > _COS_EASY else 1.0))
        z, J, t = zn, Jn, tn
        curve.points.append(point(z, J))
    return curve


def round_fold(cfg: Config, name: str, values: np.ndarray, rows: list[dict], fold: dict, min_amplitude_m: float,
               max_steps: int, tol: float) -> tuple[dict, list[dict], str]:
    """Continue the closed loop's orbit family through the fold of cycles that natural continuation bisected.

    Parameters
    ----------
    cfg : Config
        The configuration (straight path).
    name : str
        The continuation parameter (a gain or ``v0``; see :func:`analysis.nonlinear.hopf.parametric_field`).
    values : numpy.ndarray
        The parameter's grid; the curve stops where it leaves ``[values[0], values[-1]]``.
    rows : list of dict
        The family's orbits from :func:`analysis.nonlinear.bifurcation._continue` (with their ``orbit``); the two
        nearest ``fold`` set the start and the direction of travel.
    fold : dict
        The family's bisected end (``param_value``, ``multiplier``, ``amplitude_e_y_m``).
    min_amplitude_m : float
        The curve stops once its e_y amplitude falls below this (towards the Hopf point), m.
    max_steps : int
        Points at most.
    tol : float
        CVODES tolerance.

    Returns
    -------
    (dict, list of dict, str)
        The fold: from the curve's turning point where it passed one (``method`` ``pseudo-arclength``, or
        ``pseudo-arclength (corner)`` where ``dmu/ds`` jumps sign there), otherwise the bisected one unchanged;
        the curve's orbits in the order of travel (``family = "arclength"``; empty if it turned nowhere); and a
        sentence on how the curve ended.
    """
    from analysis.nonlinear.hopf import parametric_field

    near = sorted((r for r in rows if not r.get("end") and "orbit" in r),
                  key=lambda r: abs(r["param_value"] - fold["param_value"]))[:2]
    if len(near) < 2:
        return fold, [], "pseudo-arclength not run: fewer than two orbits next to the fold"
    b, a = near
    F = parametric_field(cfg, name, values)
    x_eq = np.array(ClosedLoop(cfg).equilibrium(0.0).x, dtype=float)
    curve = continue_orbits(F, a["orbit"].x0, a["orbit"].period_s, a["param_value"], b["orbit"].x0, b["param_value"],
                            (float(values[0]), float(values[-1])), T_b=b["orbit"].period_s, x_eq=x_eq,
                            max_steps=max_steps, tol=tol, min_amplitude=min_amplitude_m)
    how = (f"the pseudo-arclength curve took {len(curve.points)} points and stopped: {curve.stop_reason}"
           f"{'' if curve.folds else ' (' + str(len(curve.corners)) + ' corner(s))' if curve.corners else ''}")
    turns = curve.folds or curve.corners
    if not turns:
        return fold, [], how + "; it passed no turning point, so its orbits are not shown"
    f = turns[0]
    k = int(np.argmin(np.abs(f.multipliers - 1.0)))
    mu = float(np.max(np.abs(np.delete(f.multipliers, k))))
    fold = dict(param_value=f.param_value, multiplier=mu, amplitude_e_y_m=f.amplitude,
                method="pseudo-arclength" if curve.folds else "pseudo-arclength (corner)",
                bisected_param_value=fold["param_value"])
    out = [dict(param_value=p.param_value, family="arclength", amplitude_e_y_m=p.amplitude, period_s=p.period_s,
                multipliers=[[float(m.real), float(m.imag)] for m in p.multipliers], stable=p.stable)
           for p in curve.points]
    return fold, out, how
