"""Hopf point of the closed loop in the steering delay: the first Lyapunov coefficient of a delay equation.

With a steering delay ``T`` the loop is the retarded functional differential equation

``x'(t) = G(x(t), x(t - T))``,  ``G(x, y) = f_open(x, delta_cmd_free(y))``,

the plant driven by the law evaluated on the state ``T`` seconds ago (the simulator's command FIFO). Its spectrum is
infinite, the roots of ``det Delta(lambda) = 0`` with the characteristic matrix

``Delta(lambda) = lambda I - A - B_d exp(-lambda T)``,  ``A = G_x``, ``B_d = G_y``  (``B_d = b k^T``, rank one).

At the delay margin a pair ``+-i w`` crosses (``Delta(i w) q = 0``). The centre-manifold reduction of a DDE (the
sun-star calculus; Kuznetsov, *Elements of Applied Bifurcation Theory*, 4th ed., Sec. 10.1; Janssens, *On a
normalization technique for codimension two bifurcations of equilibria of delay differential equations*, 2010,
Sec. 3.3) gives the Hopf normal-form coefficient in the same shape as for an ODE, with ``(lambda I - A)^-1`` replaced
by ``Delta(lambda)^-1`` and the multilinear forms acting on functions of ``theta in [-T, 0]``:

- ``phi(theta) = exp(i w theta) q``, evaluated at ``theta = 0`` and ``-T``;
- ``h20(theta) = exp(2 i w theta) Delta(2 i w)^-1 B(phi, phi)``,  ``h11 = Delta(0)^-1 B(phi, phibar)``;
- ``c1 = 1/2 p^H [C(phi, phi, phibar) + B(phibar, h20) + 2 B(phi, h11)]``,  ``l1 = Re(c1) / w``,

with ``B`` and ``C`` the second and third derivatives of ``G`` in the stacked argument ``(x, y)``, ``<q, q> = 1`` and
``p^H Delta'(i w) q = 1``, ``Delta'(lambda) = I + T B_d exp(-lambda T)``. At ``T = 0`` this is
:func:`analysis.nonlinear.hopf.first_lyapunov` of ``G(x, x)`` (a test). The crossing speed is implicit
differentiation of ``Delta(lambda, T) q = 0``:
``d lambda / dT = -p^H (lambda B_d e^{-lambda T}) q / p^H Delta'(lambda) q``.

Examples
--------
Wright's equation ``x' = -a x(t - 1) (1 + x)``: a supercritical Hopf point at ``a = pi / 2``, ``w = pi / 2``
(Chow and Mallet-Paret 1977: the cycle ``eps cos(pi t / 2)`` at ``a = pi/2 + eps^2 (3 pi - 2) / 40``).

>>> import casadi as ca, math
>>> x, y = ca.SX.sym("x"), ca.SX.sym("y")
>>> r = delay_lyapunov(-math.pi / 2 * y * (1 + x), x, y, [0.0], 1.0, math.pi / 2)
>>> round(r.omega_rad_s, 12), r.criticality, round(r.l1, 6)
(1.570796326795, 'supercritical', -0.214131)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.optimize import fsolve

from analysis.errors import ConfigError
from analysis.model.closed_loop import ClosedLoop
from analysis.nonlinear.hopf import LyapunovCoefficient, multilinear_forms, normal_form_amplitude

__all__ = ["DelayHopf", "characteristic_roots", "closed_loop_delay_field", "delay_branch", "delay_hopf",
           "delay_lyapunov", "linear_parts"]


@dataclass(frozen=True)
class DelayHopf(LyapunovCoefficient):
    """A Hopf point of ``x' = G(x(t), x(t - T))`` in the delay ``T``.

    Attributes
    ----------
    l1, omega_rad_s, q : float, float, numpy.ndarray
        As :class:`analysis.nonlinear.hopf.LyapunovCoefficient`: ``l1 = Re(c1) / w`` (1/(s * state^2)), the crossing
        frequency (rad/s) and the critical eigenvector, ``<q, q> = 1``.
    p : numpy.ndarray
        Adjoint vector, ``p^H Delta'(i w) q = 1``.
    delay_s : float
        The delay at the crossing (s).
    c1 : complex
        Normal-form coefficient of ``z' = (i w + lambda'(T) dT) z + c1 z |z|^2``.
    crossing_speed : complex
        ``d lambda / dT`` at the crossing (1/s^2); its real part must be nonzero.
    """

    delay_s: float
    c1: complex
    crossing_speed: complex

    def amplitude(self, d_delay_s: float) -> np.ndarray | None:
        """Amplitude of each state on the cycle of the normal form at ``T = delay_s + d_delay_s`` (state units).

        ``|z|^2 = -Re(lambda') dT / Re(c1)`` and ``x = 2 Re(z q)``, so the amplitude is ``2 |z| |q_k|``; None on the
        side where the normal form has no cycle.
        """
        return normal_form_amplitude(self.crossing_speed.real, self.c1.real, self.q, d_delay_s)


def _characteristic(A: np.ndarray, Bd: np.ndarray, T: float) -> Callable[[complex], np.ndarray]:
    n = A.shape[0]
    return lambda lam: lam * np.eye(n) - A - Bd * np.exp(-lam * T)


def _null(M: np.ndarray) -> np.ndarray:
    """Unit vector spanning the (numerical) null space of ``M``, from its smallest singular value."""
    v = np.linalg.svd(M)[2][-1].conj()
    return v / np.linalg.norm(v)


def _cheb(M: int) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev points ``cos(j pi / M)`` and their differentiation matrix (Trefethen, *Spectral Methods in MATLAB*)."""
    xs = np.cos(np.pi * np.arange(M + 1) / M)
    c = np.r_[2.0, np.ones(M - 1), 2.0] * (-1.0) ** np.arange(M + 1)
    dX = xs[:, None] - xs[None, :]
    D = np.outer(c, 1 / c) / (dX + np.eye(M + 1))
    return xs, D - np.diag(D.sum(axis=1))


def _polish(chi, A: np.ndarray, Bd: np.ndarray, T: float, lam: complex) -> complex | None:
    """Newton's method on ``det Delta`` from ``lam`` (the derivative by Jacobi's formula); None unless it converges
    to a root (smallest singular value of ``Delta`` at most 1e-10 of the largest)."""
    n = A.shape[0]
    for _ in range(40):
        try:
            step = 1.0 / np.trace(np.linalg.solve(chi(lam), np.eye(n) + T * Bd * np.exp(-lam * T)))
        except (np.linalg.LinAlgError, ZeroDivisionError):
            break
        lam = lam - step
        if not np.isfinite(lam):
            return None
        if abs(step) <= 1e-14 * max(1.0, abs(lam)):
            break
    s = np.linalg.svd(chi(lam), compute_uv=False)
    return complex(lam) if s[-1] <= 1e-10 * max(1.0, s[0]) else None


def characteristic_roots(A: np.ndarray, Bd: np.ndarray, T: float, M: int = 24, count: int = 6) -> np.ndarray:
    """The ``count`` rightmost roots of ``det(lambda I - A - B_d exp(-lambda T)) = 0``, rightmost first (1/s).

    Parameters
    ----------
    A, Bd : numpy.ndarray
        ``(n, n)`` Jacobians of the field in the present and in the delayed state.
    T : float
        The delay (s); at ``T = 0`` the roots are the eigenvalues of ``A + B_d``.
    M : int
        Chebyshev collocation degree (``M + 1`` nodes on ``[-T, 0]``).
    count : int
        How many roots to return (at ``T = 0``, at most ``n``).

    Notes
    -----
    The infinitesimal generator of the delay equation is discretised by Chebyshev collocation on ``[-T, 0]``
    (Breda, Maset and Vermiglio, SIAM J. Sci. Comput. 27, 2005): the derivative at the nodes ``theta_1 ...
    theta_M`` (``theta_M = -T``) and the equation ``phi'(0) = A phi(0) + B_d phi(-T)`` at ``theta_0 = 0``. Its
    rightmost eigenvalues converge spectrally in ``M``. The ``2 count + 4`` rightmost eigenvalues at degree ``M``
    and at ``2 M`` are each polished by Newton's method on ``det Delta``; only those that converge to a root
    (smallest singular value of ``Delta`` at most 1e-10 of the largest) are kept, once each (1e-8 relative).

    Raises
    ------
    ConfigError
        If fewer than ``count`` roots survive (the collocation is too coarse for this delay).
    """
    n = A.shape[0]
    if T <= 0.0:
        ev = np.linalg.eigvals(A + Bd)
        return ev[np.argsort(-ev.real)][:count]
    chi = _characteristic(A, Bd, T)
    roots: list[complex] = []
    for m in (M, 2 * M):
        _xs, D = _cheb(m)
        Dt = np.kron(D * (2.0 / T), np.eye(n))  # theta = T (x - 1) / 2: node 0 is theta = 0, node m is -T
        Dt[:n, :] = 0.0
        Dt[:n, :n] = A
        Dt[:n, m * n:] = Bd
        ev = np.linalg.eigvals(Dt)
        for lam in ev[np.argsort(-ev.real)][:2 * count + 4]:
            r = _polish(chi, A, Bd, T, lam)
            if r is not None and all(abs(r - q) > 1e-8 * max(1.0, abs(q)) for q in roots):
                roots.append(r)
    if len(roots) < count:
        raise ConfigError(f"characteristic roots at T = {T:.6g} s: {len(roots)} of {count} found; raise M = {M}")
    out = np.array(roots)
    return out[np.argsort(-out.real)][:count]


def linear_parts(G: ca.SX, x: ca.SX, y: ca.SX, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B_d) = (dG/dx, dG/dy)`` at ``x = y = x0`` (``G`` in the present state ``x`` and the delayed ``y``)."""
    x0 = np.asarray(x0, dtype=float).ravel()
    z = ca.vertcat(x, y)
    Jz = np.array(ca.Function("J", [z], [ca.jacobian(G, z)])(np.concatenate([x0, x0])))
    return Jz[:, :x0.size], Jz[:, x0.size:]


def delay_branch(A: np.ndarray, Bd: np.ndarray, values: np.ndarray) -> dict:
    """Rightmost complex root (``re``, ``im``, 1/s) and spectral abscissa at each delay of ``values`` (s).

    The arrays are keyed like :func:`analysis.nonlinear.hopf.branch`; the rightmost complex root may belong to
    different pairs at different delays (a pair entering from the left can overtake the slow one).
    """
    re, im, absc = [], [], []
    for T in np.asarray(values, dtype=float):
        r = characteristic_roots(A, Bd, float(T))
        c = r[r.imag > 1e-9]
        re.append(c[0].real if c.size else math.nan)
        im.append(c[0].imag if c.size else math.nan)
        absc.append(float(r[0].real))
    return dict(values=np.asarray(values, dtype=float), re=np.array(re), im=np.array(im),
                spectral_abscissa=np.array(absc))


def _sampled(v: np.ndarray, mu: complex, T: float) -> np.ndarray:
    """The function ``theta -> exp(mu theta) v`` on ``[-T, 0]`` at the two points ``G`` reads: ``(v, exp(-mu T) v)``."""
    return np.concatenate([v, v * np.exp(-mu * T)])


def delay_lyapunov(G: ca.SX, x: ca.SX, y: ca.SX, x0, T: float, omega: float) -> DelayHopf:
    """First Lyapunov coefficient of ``x' = G(x(t), x(t - T))`` at the equilibrium ``x0``, with ``+-i omega`` critical.

    Parameters
    ----------
    G : casadi.SX
        The field, an expression in ``x`` (the present state) and ``y`` (the delayed state), parameters substituted.
    x, y : casadi.SX
        Symbols of the same length ``n``.
    x0 : array
        The equilibrium (``G(x0, x0) = 0``).
    T, omega : float
        The delay (s) and the crossing frequency (rad/s), a root of ``det Delta(i omega) = 0``.

    Raises
    ------
    ConfigError
        If ``i omega`` is not a characteristic root to 1e-8 (relative to ``|Delta|``).
    """
    x0 = np.asarray(x0, dtype=float).ravel()
    n = x0.size
    z = ca.vertcat(x, y)
    A, Bd = linear_parts(G, x, y, x0)
    D = _characteristic(A, Bd, T)
    lam = 1j * omega
    M = D(lam)
    s = np.linalg.svd(M, compute_uv=False)
    if s[-1] > 1e-8 * max(1.0, s[0]):
        raise ConfigError(f"delay Hopf point: i*{omega:.6g} is not a characteristic root at T = {T:.6g} s "
                          f"(smallest singular value {s[-1]:.3g})")
    q = _null(M)
    p = _null(M.conj().T)  # p^H Delta(i w) = 0
    dD = np.eye(n) + T * Bd * np.exp(-lam * T)
    p = p / np.conj(np.vdot(p, dD @ q))  # p^H Delta'(i w) q = 1
    B, C = multilinear_forms(G, z, np.concatenate([x0, x0]))

    phi, phib = _sampled(q, lam, T), _sampled(np.conj(q), -lam, T)
    h20 = np.linalg.solve(D(2 * lam), B(phi, phi))
    h11 = np.linalg.solve(D(0.0), B(phi, phib))
    c1 = 0.5 * np.vdot(p, C(phi, phi, phib) + B(phib, _sampled(h20, 2 * lam, T)) + 2 * B(phi, _sampled(h11, 0.0, T)))
    speed = -np.vdot(p, lam * Bd @ q * np.exp(-lam * T)) / np.vdot(p, dD @ q)
    return DelayHopf(delay_s=float(T), omega_rad_s=float(omega), l1=float(c1.real / omega), c1=complex(c1),
                     crossing_speed=complex(speed), q=q, p=p)


def delay_hopf(G: ca.SX, x: ca.SX, y: ca.SX, x0, T0: float, omega0: float) -> DelayHopf:
    """The Hopf point in the delay nearest ``(T0, omega0)``: ``det Delta(i w; T) = 0`` solved for ``(T, w)``, with l1.

    The two real equations are ``Re`` and ``Im`` of ``det Delta(i w; T) / det(i w I - A)``: for the rank-one
    ``B_d = b k^T`` of a single-input loop this is the return difference ``1 + L(i w) exp(-i w T)``.
    """
    x0 = np.asarray(x0, dtype=float).ravel()
    n = x0.size
    A, Bd = linear_parts(G, x, y, x0)

    def eq(v):
        T, w = v
        lam = 1j * w
        r = np.linalg.det(_characteristic(A, Bd, T)(lam)) / np.linalg.det(lam * np.eye(n) - A)
        return [r.real, r.imag]

    (T, w), _info, _ok, msg = fsolve(eq, [T0, omega0], full_output=True, xtol=1e-13)
    if not (T >= 0 and w > 0 and np.hypot(*eq([T, w])) <= 1e-10):
        raise ConfigError(f"delay Hopf point: no crossing found near T = {T0:.4g} s, w = {omega0:.4g} rad/s ({msg})")
    return delay_lyapunov(G, x, y, x0, float(T), float(w))


def closed_loop_delay_field(model: ClosedLoop, kappa: float = 0.0) -> tuple[ca.SX, ca.SX, ca.SX, np.ndarray]:
    """``(G, x, y, x_eq)`` of the closed loop with a steering delay: ``G = f_open(x, delta_cmd_free(y))``.

    ``model`` is an :class:`analysis.model.closed_loop.ClosedLoop`; the law is the saturation-free command (the
    saturations are inactive at the equilibrium, so the fields agree in a neighbourhood of it).
    """
    c = model.functions
    y = ca.SX.sym("y", model.n_states)
    u = c.D_free(y, kappa, model.p)
    G = c.open_loop(model.x, u, kappa, model.p)
    return G, model.x, y, np.array(model.equilibrium(kappa).x, dtype=float)
