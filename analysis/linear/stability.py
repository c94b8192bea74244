"""Three-valued Hurwitz verdicts with their evidence: eigenvalues and Routh-Hurwitz conditions.

A verdict is ``"stable"`` when every continuous-time eigenvalue has ``Re < -tol``, ``"unstable"``
when one has ``Re > tol`` and ``"undetermined"`` otherwise (too close to the imaginary axis to
call at floating-point accuracy). The Routh first column is evaluated alongside: symbolically
derived (:func:`derivations.error_dynamics.full_chain_charpoly`, lambdified) on the straight path, and
from the numeric characteristic polynomial of ``A`` at a curvature equilibrium. Both must agree.

Examples
--------
>>> from analysis.config.params import load_config
>>> from analysis.linear.linearize import linearize
>>> v = assess(linearize(load_config()))
>>> v.verdict, v.routh_hurwitz
('stable', True)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import sympy as sp

from derivations.error_dynamics import error_dynamics, full_chain_charpoly, hurwitz_conditions

from analysis.linear.linearize import Linearization
from analysis.model.gains import gain_names, gain_vector
from analysis.config.params import Config
from analysis.errors import ConfigError

__all__ = ["HURWITZ_TOL", "SYMBOLIC_ROUTH_MAX_N", "StabilityVerdict", "assess", "hurwitz_verdict", "routh_first_column",
           "straight_routh"]

#: |max Re lambda| (1/s) below which no verdict is given.
HURWITZ_TOL = 1e-9


@dataclass(frozen=True)
class StabilityVerdict:
    """Verdict and evidence for one linearisation.

    Attributes
    ----------
    verdict : str
        ``"stable"``, ``"unstable"`` or ``"undetermined"``.
    max_real_part : float
        Largest real part of the CT eigenvalues, 1/s.
    tolerance : float
        Band around 0 (1/s) inside which the verdict is ``"undetermined"``.
    eigenvalues : list
        ``[re, im]`` pairs, 1/s.
    charpoly : list
        Characteristic-polynomial coefficients, highest power first.
    routh_first_column : list
        Routh first column; Hurwitz iff every entry is > 0.
    routh_hurwitz : bool
        All Routh entries > 0.
    routh_source : str
        ``"symbolic"`` (straight-path conditions derived in sympy) or ``"numeric"`` (``np.poly(A)``).
    spectral_radius_dt : float
        Largest ``|z|`` of the Euler map; < 1 iff the discrete loop at ``dt`` is stable.
    """

    verdict: str
    max_real_part: float
    tolerance: float
    eigenvalues: list
    charpoly: list
    routh_first_column: list
    routh_hurwitz: bool
    routh_source: str
    spectral_radius_dt: float

    @property
    def agree(self) -> bool:
        """Routh and eigenvalues tell the same story (vacuous when undetermined)."""
        return self.verdict == "undetermined" or (self.verdict == "stable") == self.routh_hurwitz

    def to_dict(self) -> dict:
        return dict(verdict=self.verdict, max_real_part=self.max_real_part, tolerance=self.tolerance,
                    eigenvalues=self.eigenvalues, charpoly=self.charpoly, routh_first_column=self.routh_first_column,
                    routh_hurwitz=self.routh_hurwitz, routh_source=self.routh_source, agree=self.agree,
                    spectral_radius_dt=self.spectral_radius_dt)


def hurwitz_verdict(eigenvalues, tol: float = HURWITZ_TOL) -> tuple[str, float]:
    """``(verdict, max Re)`` of continuous-time eigenvalues (1/s): the one three-valued Hurwitz rule.

    Examples
    --------
    >>> hurwitz_verdict([-1.0, -2e-10 + 1j])
    ('undetermined', -2e-10)
    """
    mr = float(np.max(np.real(np.asarray(eigenvalues))))
    return ("stable" if mr < -tol else "unstable" if mr > tol else "undetermined"), mr


def routh_first_column(coeffs) -> np.ndarray:
    """Numeric Routh first column of a real polynomial (highest power first), in floating point.

    Same recursion as :func:`derivations.error_dynamics.routh_array`, vectorised over a row; a zero
    pivot gives ``inf``/``nan`` entries (read as "not strictly Hurwitz") instead of raising.

    Examples
    --------
    >>> routh_first_column([1.0, 2.0, 3.0, 10.0]).tolist()
    [1.0, 2.0, -2.0, 10.0]
    """
    c = np.asarray(coeffs, dtype=float)
    n = c.size - 1
    rows = np.zeros((n + 1, n // 2 + 2))
    rows[0, :c[0::2].size] = c[0::2]
    rows[1, :c[1::2].size] = c[1::2]
    with np.errstate(divide="ignore", invalid="ignore"):
        for k in range(2, n + 1):
            a, b = rows[k - 2], rows[k - 1]
            rows[k, :-1] = (b[0] * a[1:] - a[0] * b[1:]) / b[0]
    return rows[:, 0].copy()


@lru_cache(maxsize=None)
def _straight_routh_fn(N: int):
    ed = error_dynamics(N)
    coeffs = full_chain_charpoly(N)
    conds = hurwitz_conditions(coeffs)
    u0 = sp.Symbol("u0", positive=True)
    args = (u0, *ed.law.kin.L, *ed.law.gains)
    return sp.lambdify(args, coeffs, modules="numpy"), sp.lambdify(args, conds, modules="numpy")


#: Largest N for which the straight-path Routh conditions are derived symbolically (N = 3 takes minutes).
SYMBOLIC_ROUTH_MAX_N = 2


def straight_routh(cfg: Config, gains: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Symbolic straight-path charpoly and Routh first column of ``cfg``, evaluated (arrays broadcast).

    ``gains`` overrides gains by name and may hold arrays (a grid). Returns ``(coeffs, routh)`` with
    the polynomial/Routh index first. Only for ``N <= SYMBOLIC_ROUTH_MAX_N``.
    """
    if cfg.N > SYMBOLIC_ROUTH_MAX_N:
        raise ValueError(f"N = {cfg.N}: symbolic Routh conditions are derived for N <= {SYMBOLIC_ROUTH_MAX_N}")
    coef_fn, routh_fn = _straight_routh_fn(cfg.N)
    names = gain_names(cfg.N)
    values = dict(zip(names, gain_vector(cfg)))
    for k, v in (gains or {}).items():
        if k not in values:
            raise ConfigError(f"gain {k!r}: unknown; choose one of {', '.join(names)}")
        values[k] = v
    args = (-cfg.run.v0_m_s, cfg.vehicle.L0_m, *cfg.vehicle.L_m, *values.values())  # u0 = -v0, L0..LN, gains
    shape = np.broadcast(*[np.asarray(a, dtype=float) for a in args]).shape
    with np.errstate(divide="ignore", invalid="ignore"):
        coeffs = np.array([np.broadcast_to(np.asarray(c, dtype=float), shape) for c in coef_fn(*args)])
        routh = np.array([np.broadcast_to(np.asarray(c, dtype=float), shape) for c in routh_fn(*args)])
    return coeffs, routh


def assess(lin: Linearization, tol: float = HURWITZ_TOL, cfg: Config | None = None) -> StabilityVerdict:
    """Three-valued verdict for ``lin`` with eigenvalue and Routh evidence.

    On the straight path, pass ``cfg`` to evaluate the *symbolic* Routh conditions; otherwise the
    Routh array of ``np.poly(A)`` is used.
    """
    eig = lin.eigenvalues_ct
    verdict, mr = hurwitz_verdict(eig, tol)
    if cfg is not None and lin.cfg is not None:
        cfg = lin.cfg  # the gains actually linearised (``linearize(..., gains=...)``), not the caller's
    if cfg is not None and lin.kappa == 0.0 and cfg.N <= SYMBOLIC_ROUTH_MAX_N:
        coeffs, routh = straight_routh(cfg)
        coeffs, routh, src = coeffs.ravel(), routh.ravel(), "symbolic"
    else:
        coeffs = np.real(np.poly(lin.A))
        routh, src = routh_first_column(coeffs), "numeric"
    return StabilityVerdict(verdict=verdict, max_real_part=mr, tolerance=tol,
                            eigenvalues=[[float(z.real), float(z.imag)] for z in eig], charpoly=coeffs.tolist(),
                            routh_first_column=routh.tolist(), routh_hurwitz=bool(np.all(routh > 0)), routh_source=src,
                            spectral_radius_dt=float(np.max(np.abs(lin.eigenvalues_dt))))
