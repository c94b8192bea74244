"""Quadratic Lyapunov candidates ``V = |W (x - x*)|^2`` for a :class:`~analysis.roa.interval.problem.Problem`.

The decrease ``V' <= -2 alpha V + O(|x|^3)`` of a quadratic ``V`` cannot beat the slowest mode, and
with ``Q = I`` the guaranteed rate is tiny: at the paper's gains (N = 2, kappa = 1/15.5) the
slow pair decays at 0.026 1/s but ``lambda_min(Q) / lambda_max(P)`` is 2.35e-5 1/s, so cubic terms win
at millimetres. The candidates here trade that off:

- ``lyap`` (``A^T P + P A = -Q``, ``Q = I``): the textbook choice, and today's optimised estimate;
- ``shift s`` (``(A + a I)^T P + P (A + a I) = -I`` with ``a = s * |max Re lambda(A)|``): ``V`` decays at
  least at ``2 a`` in the linearisation, for ``s`` in (0, 1);
- for the Euler map, the discrete equations ``P - A_d^T P A_d = Q`` and the shifted
  ``P - (A_d / r)^T P (A_d / r) = I`` with ``r = rho(A_d)^s``.

:func:`sampled_level` scores a candidate by its sampled critical level (the smallest ``V`` of a sampled
point with ``V' >= 0``, an *upper* bound of what can be proved) and the sampled set's volume; the
prover then proves the best one. Only a proof grades a set.

Examples
--------
>>> from analysis.config.params import load_config
>>> from analysis.roa.interval.problem import build_problem
>>> pb = build_problem(load_config(), "ct", 0.0)
>>> [q.label for q in candidates(pb)][:2]
['lyap Q=I', 'shift 0.5']
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cholesky, solve_continuous_lyapunov, solve_discrete_lyapunov

from analysis.errors import ConfigError

from .problem import Problem

__all__ = ["Quadratic", "candidates", "quadratic", "sampled_level"]

#: Shift fractions ``s`` tried by :func:`candidates`.
SHIFTS = (0.5, 0.8, 0.95)


@dataclass(frozen=True, eq=False)
class Quadratic:
    """``V(x) = |W (x - x_eq)|^2``; ``label`` says how ``W`` was chosen."""

    W: np.ndarray
    label: str

    @property
    def P(self) -> np.ndarray:
        """``W^T W`` (rounded): the matrix of ``V``."""
        return self.W.T @ self.W

    def log_volume(self, level: float, axes: int | None = None) -> float:
        """Log of the volume of ``{V <= level}`` up to the unit ball's constant: ``n/2 log c - log|det W|``;
        with ``axes = k``, of its section through ``x_eq`` in the first ``k`` coordinates (the error states
        without the steering angle: ``k/2 log c - 1/2 log det P[:k, :k]``)."""
        n = self.W.shape[0]
        if axes is None or axes >= n:
            return 0.5 * n * math.log(level) - float(np.linalg.slogdet(self.W)[1])
        return 0.5 * axes * math.log(level) - 0.5 * float(np.linalg.slogdet(self.P[:axes, :axes])[1])

    def extents(self, level: float) -> np.ndarray:
        """Half-width of ``{V <= level}`` along each state axis (m, rad): ``sqrt(level / P_kk)``."""
        return np.sqrt(level / np.diag(self.P))


def quadratic(P: np.ndarray, label: str, A: np.ndarray | None = None, discrete: bool = False) -> Quadratic:
    """The :class:`Quadratic` of a symmetric positive definite ``P``.

    ``W`` is the upper Cholesky factor of ``P``, rotated (``W -> U^T W``, ``U`` orthogonal, so ``V`` is
    unchanged) to make the quadratic part of the decrease diagonal in ``z = W (x - x*)``: ``M = W A W^-1
    + (.)^T`` (or ``Ã^T Ã - I`` for a map) becomes ``diag(mu)``, whose bound over a box is exact.
    """
    P = 0.5 * (P + P.T)
    try:
        W = cholesky(P, lower=False)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ConfigError(f"Lyapunov matrix ({label}) is not positive definite") from exc
    if A is not None:
        At = W @ A @ np.linalg.inv(W)
        M = At.T @ At - np.eye(A.shape[0]) if discrete else At + At.T
        _, U = np.linalg.eigh(0.5 * (M + M.T))
        W = U.T @ W
    return Quadratic(W=np.ascontiguousarray(W), label=label)


def candidates(pb: Problem) -> list[Quadratic]:
    """The candidates of the module docstring, Q = I first.

    Raises
    ------
    ConfigError
        If the linearisation is not stable (Hurwitz, or Schur for the Euler map).
    """
    n = pb.n
    A = pb.A
    ev = np.linalg.eigvals(A)
    out = []
    if pb.discrete:
        rho = float(np.max(np.abs(ev)))
        if rho >= 1.0:
            raise ConfigError(f"the Euler map's linearisation has spectral radius {rho:.6g} >= 1: no Lyapunov set")
        out.append(quadratic(solve_discrete_lyapunov(A.T, np.eye(n)), "dlyap Q=I", A, True))
        for s in SHIFTS:
            r = rho ** s
            out.append(quadratic(solve_discrete_lyapunov((A / r).T, np.eye(n)), f"shift {s:g}", A, True))
    else:
        a = float(np.max(ev.real))
        if a >= 0.0:
            raise ConfigError(f"the linearisation is not Hurwitz (max Re lambda = {a:.6g} 1/s): no Lyapunov set")
        out.append(quadratic(solve_continuous_lyapunov(A.T, -np.eye(n)), "lyap Q=I", A))
        for s in SHIFTS:
            As = A + s * abs(a) * np.eye(n)
            out.append(quadratic(solve_continuous_lyapunov(As.T, -np.eye(n)), f"shift {s:g}", A))
    return out


def decrease_at(pb: Problem, q: Quadratic, X: np.ndarray) -> np.ndarray:
    """``V'(x)`` (continuous) or ``V(F(x)) - V(x)`` (Euler) at points (B, n), float estimate."""
    lo, hi = pb.point(X)
    f = 0.5 * (lo + hi)
    z = (X - pb.x_eq) @ q.W.T
    if pb.discrete:
        zn = (f - pb.x_eq) @ q.W.T
        return np.sum(zn * zn, axis=1) - np.sum(z * z, axis=1)
    return 2.0 * np.sum(z * (f @ q.W.T), axis=1)


def sampled_level(pb: Problem, q: Quadratic, samples: int = 20000, seed: int = 0,
                  max_level: float = 1.0) -> tuple[float, np.ndarray | None]:
    """Smallest sampled ``V`` with a non-negative decrease, over log-spaced shells up to ``max_level``.

    Returns
    -------
    (level, x)
        ``level = max_level`` and ``x = None`` when no sample violates.
    """
    rng = np.random.default_rng(seed)
    n = pb.n
    u = rng.standard_normal((samples, n))
    # half the directions within narrow cones about the slow axes of the decrease's quadratic part
    # (the last two z-axes, W being rotated so that it is diagonal): the thin regions where cubic
    # terms beat a slow decay lie there, and uniform directions rarely meet them
    half = samples // 2
    axis = np.zeros((half, n))
    pick = rng.integers(max(n - 2, 0), n, half)
    axis[np.arange(half), pick] = rng.choice([-1.0, 1.0], half)
    spread = np.exp(rng.uniform(math.log(1e-4), 0.0, half))[:, None]
    u[:half] = axis + spread * u[:half] / np.linalg.norm(u[:half], axis=1, keepdims=True)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    r = np.exp(rng.uniform(math.log(1e-6), 0.5 * math.log(max_level), samples))
    Z = u * r[:, None]
    X = pb.x_eq + np.linalg.solve(q.W, Z.T).T
    with np.errstate(all="ignore"):
        d = decrease_at(pb, q, X)
    bad = ~(d < 0.0)
    if not np.any(bad):
        return max_level, None
    V = r * r
    k = int(np.argmin(np.where(bad, V, np.inf)))
    return float(V[k]), X[k]
