"""Hopf points of the closed loop: continuation of the slow pair in one parameter, and the first Lyapunov
coefficient from the model's derivatives up to third order (CasADi AD).

The continuation follows the equilibrium (:meth:`analysis.model.closed_loop.ClosedLoop.equilibrium`) and the
eigenvalues of the exact Jacobian of the saturation-free field (saturations are inactive at the equilibrium, so
the two fields agree in a neighbourhood) over a grid of one parameter (:data:`PARAMETERS`). A Hopf point is a
sign change of the real part of the rightmost complex pair between grid points, refined by Brent's method; it is
reported with its frequency, the crossing speed ``d Re(lambda) / d param`` (central difference) and the first
Lyapunov coefficient ``l1`` (Kuznetsov, *Elements of Applied Bifurcation Theory*, 3rd ed., Eq. (3.20)):

``l1 = Re[<p, C(q, q, qbar)> - 2 <p, B(q, A^-1 B(q, qbar))> + <p, B(qbar, (2 i w I - A)^-1 B(q, q))>] / (2 w)``

with ``A q = i w q``, ``A^T p = -i w p``, ``<p, q> = pbar^T q = 1`` and ``<q, q> = 1`` (MATCONT's normalisation),
``B`` and ``C`` the second and third derivatives of the field at the equilibrium as multilinear forms. ``l1 < 0``:
supercritical (a stable orbit is born where the equilibrium loses stability); ``l1 > 0``: subcritical (an
*unstable* orbit exists on the stable side and shrinks into the equilibrium at the Hopf point: the equilibrium's
basin is bounded by it).

The steering delay is not a parameter of the ODE model: the loop with a delay is a delay differential equation,
whose Hopf points and ``l1`` are :mod:`analysis.nonlinear.hopf_delay`.

Examples
--------
>>> import casadi as ca
>>> x = ca.SX.sym("x", 2)
>>> r2 = x[0] ** 2 + x[1] ** 2
>>> f = ca.vertcat(-x[1] + 0.5 * r2 * x[0], x[0] + 0.5 * r2 * x[1])  # z' = i z + 0.5 z |z|^2
>>> round(first_lyapunov(f, x, [0.0, 0.0]).l1, 12)  # 2 Re(c1) / w with <q, q> = 1
1.0
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.optimize import brentq

from analysis.config.params import Config
from analysis.errors import ConfigError
from analysis.model.closed_loop import ClosedLoop
from analysis.model.gains import gain_names, gain_overrides, gain_vector

__all__ = ["HopfPoint", "LyapunovCoefficient", "PARAMETERS", "branch", "configured", "critical_pair",
           "criticality", "first_lyapunov", "hopf_points", "sign_changes", "multilinear_forms", "normal_form_amplitude",
           "parameter_value", "parametric_field"]

#: Continuation parameters besides the gains (``K_ct``, ``K_soft``, ``K_head``, ``K_psi1`` ...): unit and meaning.
PARAMETERS = {"v0": ("m/s", "tractor speed (negative: reversing)"),
              "kappa": ("1/m", "path curvature of the steady turn"),
              "delay": ("s", "steering delay (a delay differential equation: analysis.nonlinear.hopf_delay)")}


@dataclass(frozen=True)
class LyapunovCoefficient:
    """First Lyapunov coefficient at a Hopf point (or at a weakly damped focus: the value of the formula there).

    Attributes
    ----------
    l1 : float
        First Lyapunov coefficient (units of 1/(s * state^2) for ``<q, q> = 1``).
    omega_rad_s : float
        Frequency of the critical pair used.
    q : numpy.ndarray
        Critical eigenvector, ``<q, q> = 1`` (complex, state order of the model).
    p : numpy.ndarray
        Adjoint eigenvector, ``<p, q> = 1``.
    """

    l1: float
    omega_rad_s: float
    q: np.ndarray
    p: np.ndarray

    @property
    def criticality(self) -> str:
        """See :func:`criticality`."""
        return criticality(self.l1)


def criticality(l1: float) -> str:
    """``subcritical`` (l1 > 0), ``supercritical`` (l1 < 0) or ``degenerate`` (|l1| <= 1e-12)."""
    if abs(l1) <= 1e-12:
        return "degenerate"
    return "subcritical" if l1 > 0 else "supercritical"


def multilinear_forms(f: ca.SX, x: ca.SX, x0: np.ndarray) -> tuple[Callable, Callable]:
    """``B(a, b)`` and ``C(a, b, c)``: the second and third derivatives of ``f`` at ``x0`` as multilinear forms on
    complex directions (CasADi AD on the real and imaginary parts)."""
    n = x.shape[0]
    u, v, w = ca.SX.sym("u", n), ca.SX.sym("v", n), ca.SX.sym("w", n)
    d1 = ca.jtimes(f, x, u)
    d2 = ca.jtimes(d1, x, v)
    d3 = ca.jtimes(d2, x, w)
    B = ca.Function("B", [x, u, v], [d2])
    C = ca.Function("C", [x, u, v, w], [d3])
    x0 = ca.DM(x0)

    def bilinear(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        ar, ai, br, bi = a.real, a.imag, b.real, b.imag
        ev = lambda s, t: np.array(B(x0, s, t)).ravel()  # noqa: E731
        return ev(ar, br) - ev(ai, bi) + 1j * (ev(ar, bi) + ev(ai, br))

    def trilinear(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
        out = np.zeros(f.shape[0], dtype=complex)
        for pa, sa in ((a.real, 1), (a.imag, 1j)):
            for pb, sb in ((b.real, 1), (b.imag, 1j)):
                for pc, sc in ((c.real, 1), (c.imag, 1j)):
                    out += sa * sb * sc * np.array(C(x0, pa, pb, pc)).ravel()
        return out

    return bilinear, trilinear


def first_lyapunov(f: ca.SX, x: ca.SX, x0, A: np.ndarray | None = None) -> LyapunovCoefficient:
    """First Lyapunov coefficient of ``x' = f(x)`` at the equilibrium ``x0`` for its rightmost complex pair.

    Parameters
    ----------
    f, x : casadi.SX
        The field and its state symbol (parameters already substituted).
    x0 : array
        The equilibrium.
    A : array, optional
        The Jacobian at ``x0`` (default: by AD).

    Raises
    ------
    ConfigError
        If the Jacobian has no complex pair.
    """
    x0 = np.asarray(x0, dtype=float)
    if A is None:
        A = np.array(ca.Function("J", [x], [ca.jacobian(f, x)])(x0))
    ev, vec = np.linalg.eig(A)
    cplx = np.flatnonzero(ev.imag > 1e-9)
    if cplx.size == 0:
        raise ConfigError("first Lyapunov coefficient: the Jacobian has no complex pair (no Hopf point here)")
    k = cplx[np.argmax(ev[cplx].real)]
    lam = ev[k]
    omega = float(lam.imag)
    q = vec[:, k] / np.linalg.norm(vec[:, k])
    evT, vecT = np.linalg.eig(A.T)
    p = vecT[:, np.argmin(np.abs(evT - np.conj(lam)))]  # A^T p = conj(lam) p, i.e. -i w p at a Hopf point
    p = p / np.conj(np.vdot(p, q))  # <p, q> = pbar^T q = 1
    B, C = multilinear_forms(f, x, x0)
    n = A.shape[0]
    # at a weakly damped focus the same formula with A - Re(lam) I, whose pair is exactly +-i w (the coefficient of
    # the normal form the nearby Hopf point has, to first order in the distance)
    A0 = A - lam.real * np.eye(n)
    h11 = np.linalg.solve(A0, B(q, np.conj(q)))
    h20 = np.linalg.solve(2j * omega * np.eye(n) - A0, B(q, q))
    val = (np.vdot(p, C(q, q, np.conj(q))) - 2 * np.vdot(p, B(q, h11)) + np.vdot(p, B(np.conj(q), h20)))
    return LyapunovCoefficient(l1=float(val.real / (2 * omega)), omega_rad_s=omega, q=q, p=p)


# ----------------------------------------------------------------------------- the parameter


def parameter_value(cfg: Config, name: str) -> float:
    """The configuration's value of continuation parameter ``name`` (a gain name or :data:`PARAMETERS`)."""
    if name in gain_names(cfg.N):
        return float(dict(zip(gain_names(cfg.N), gain_vector(cfg)))[name])
    if name == "v0":
        return float(cfg.run.v0_m_s)
    if name == "kappa":
        return 0.0
    if name == "delay":
        return float(cfg.actuator.steering_delay_s)
    raise ConfigError(f"--param {name}: unknown; choose one of {', '.join([*gain_names(cfg.N), *PARAMETERS])}")


def configured(cfg: Config, name: str, value: float) -> tuple[Config, float]:
    """``(configuration, curvature)`` with parameter ``name`` set to ``value`` (SI units)."""
    parameter_value(cfg, name)  # validates the name
    if not math.isfinite(value):
        raise ConfigError(f"{name} = {value!r}: must be a finite number")
    if name == "kappa":
        return cfg, float(value)
    if name == "v0":
        return cfg.with_overrides({"run": {"v0_m_s": float(value)}}), 0.0
    if name == "delay":
        raise ConfigError("delay: not a parameter of the ODE model; see analysis.nonlinear.hopf_delay")
    return cfg.with_overrides(gain_overrides(cfg, {name: float(value)})), 0.0


def parametric_field(cfg: Config, name: str, values: np.ndarray) -> ca.Function:
    """``(x, mu) -> x'`` of the saturated closed loop (straight path) with parameter ``name`` set to ``mu``.

    For the gains and ``v0`` the model's parameter vector is affine in the parameter: it is interpolated between
    the ends of ``values`` (checked at the midpoint, to 1e-12). Raises :class:`ConfigError` for ``kappa`` and
    ``delay`` (not entries of the parameter vector), or where the model's structure changes over the range.
    """
    if name in ("kappa", "delay"):
        raise ConfigError(f"{name}: not an entry of the model's parameter vector")
    a, b = float(values[0]), float(values[-1])
    ma, mb, mm = (ClosedLoop(configured(cfg, name, v)[0]) for v in (a, b, 0.5 * (a + b)))
    affine = np.allclose(mm.p, 0.5 * (ma.p + mb.p), rtol=1e-12, atol=1e-15)
    if not (ma.functions is mb.functions is mm.functions) or not affine:
        raise ConfigError(f"{name}: the model is not affine in it over [{a:g}, {b:g}]")
    mu = ca.SX.sym("mu")
    p = ca.DM(ma.p) + (mu - a) / (b - a) * ca.DM(mb.p - ma.p)
    return ca.Function("F_mu", [ma.x, mu], [ma.functions.F(ma.x, 0.0, p)])


def critical_pair(model: ClosedLoop, kappa: float) -> tuple[complex | None, np.ndarray, np.ndarray]:
    """``(rightmost complex eigenvalue or None, all eigenvalues, equilibrium)`` of the unsaturated loop at ``kappa``."""
    x = np.array(model.equilibrium(kappa).x, dtype=float)
    ev = np.linalg.eigvals(model.jacobian(x, kappa, saturated=False))
    c = ev[ev.imag > 1e-9]
    return (complex(c[np.argmax(c.real)]) if c.size else None), ev, x


def _state(cfg: Config, name: str, value: float):
    c, kappa = configured(cfg, name, value)
    model = ClosedLoop(c)
    lam, ev, x = critical_pair(model, kappa)
    return model, kappa, lam, ev, x


def branch(cfg: Config, name: str, values: np.ndarray) -> dict:
    """The equilibrium branch over ``values``: the critical pair, the spectral abscissa and the e_y of the equilibrium.

    Values without an unsaturated equilibrium (a turn beyond the steering limit) are NaN.
    """
    re, im, absc, e_y = [], [], [], []
    for v in np.asarray(values, dtype=float):
        try:
            _m, _k, lam, ev, x = _state(cfg, name, float(v))
        except ConfigError:
            re.append(math.nan), im.append(math.nan), absc.append(math.nan), e_y.append(math.nan)
            continue
        re.append(lam.real if lam is not None else math.nan)
        im.append(lam.imag if lam is not None else math.nan)
        absc.append(float(ev.real.max()))
        e_y.append(float(x[0]))
    return dict(values=np.asarray(values, dtype=float), re=np.array(re), im=np.array(im),
                spectral_abscissa=np.array(absc), e_y_m=np.array(e_y))


@dataclass(frozen=True)
class HopfPoint:
    """A Hopf point of the equilibrium branch in one parameter.

    Attributes
    ----------
    param : str
    value : float
        Parameter value at the crossing (SI units of the parameter).
    omega_rad_s : float
        Crossing frequency.
    crossing_speed : float
        ``d Re(lambda) / d param`` at the crossing (nonzero: a transversal crossing).
    l1 : float or None
        First Lyapunov coefficient (for the delay: of the delay equation, ``analysis.nonlinear.hopf_delay``).
    criticality : str
        ``subcritical``, ``supercritical``, ``degenerate`` or ``not computed``.
    q : numpy.ndarray or None
        The critical eigenvector (``<q, q> = 1``).
    """

    param: str
    value: float
    omega_rad_s: float
    crossing_speed: float
    l1: float | None
    criticality: str
    q: np.ndarray | None = None

    def normal_form_amplitude(self, d_param: float) -> np.ndarray | None:
        """Amplitude of each state on the normal form's cycle at ``value + d_param`` (state units; None: no cycle).

        See :func:`normal_form_amplitude`.
        """
        if self.l1 is None or self.q is None or not math.isfinite(self.l1):
            return None
        return normal_form_amplitude(self.crossing_speed, self.l1 * self.omega_rad_s, self.q, d_param)

    def to_dict(self) -> dict:
        return dict(param=self.param, value=self.value, omega_rad_s=self.omega_rad_s,
                    crossing_speed=self.crossing_speed, l1=self.l1, criticality=self.criticality)


def normal_form_amplitude(re_speed: float, re_c1: float, q: np.ndarray, d_param: float) -> np.ndarray | None:
    """Amplitudes ``2 |z| |q_k|`` of the cycle of ``z' = (i w + lambda' dp) z + c1 z |z|^2``, ``x = 2 Re(z q)``.

    ``|z|^2 = -Re(lambda') dp / Re(c1)`` (``re_speed = Re(lambda')`` per unit of the parameter, ``re_c1 = l1 w``);
    None on the side of the Hopf point where the normal form has no cycle, or where ``c1`` is degenerate.
    """
    if re_c1 == 0.0:
        return None
    r2 = -re_speed * d_param / re_c1
    return None if not r2 > 0 else 2.0 * math.sqrt(r2) * np.abs(np.asarray(q))


def _re(cfg: Config, name: str, v: float) -> float:
    lam = _state(cfg, name, v)[2]
    return math.nan if lam is None else lam.real


def hopf_at(cfg: Config, name: str, value: float) -> HopfPoint:
    """The Hopf point at ``value`` (a root of Re(lambda)): frequency, crossing speed and ``l1``."""
    model, kappa, lam, _ev, x = _state(cfg, name, value)
    h = 1e-6 * max(1.0, abs(value))
    speed = (_re(cfg, name, value + h) - _re(cfg, name, value - h)) / (2 * h)
    f = ca.substitute(model._c.f_sat, model._c.p, ca.DM(model.p))
    f = ca.substitute(f, model.kappa, ca.DM(kappa))
    lc = first_lyapunov(f, model.x, x, model.jacobian(x, kappa, saturated=False))
    return HopfPoint(name, float(value), lc.omega_rad_s, float(speed), lc.l1, lc.criticality, lc.q)


def sign_changes(re: np.ndarray) -> list[int]:
    """Indices ``k`` where ``re`` changes sign between ``re[k]`` and ``re[k + 1]`` (both finite). A value exactly 0
    on the grid is counted once, from the interval that starts there (the last value: the interval that ends there).
    """
    last = len(re) - 2
    return [k for k in range(len(re) - 1)
            if math.isfinite(re[k]) and math.isfinite(re[k + 1]) and re[k] * re[k + 1] <= 0
            and re[k] != re[k + 1] and (re[k + 1] != 0.0 or k == last)]


def hopf_points(cfg: Config, name: str, values: np.ndarray, data: dict | None = None) -> list[HopfPoint]:
    """Hopf points of the branch over the grid ``values`` (sign changes of Re of the critical pair, refined)."""
    data = branch(cfg, name, values) if data is None else data
    vals, re = data["values"], data["re"]
    out = []
    for k in sign_changes(re):
        root = brentq(lambda v: _re(cfg, name, v), vals[k], vals[k + 1], xtol=1e-12, rtol=1e-12)
        out.append(hopf_at(cfg, name, root))
    return out
