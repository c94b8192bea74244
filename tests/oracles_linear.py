"""Independent implementations kept as test oracles of the one closed-loop model (analysis.model.closed_loop).

- :func:`error_dynamics_functions`: the *simplified* symbolic error dynamics of
  :func:`derivations.error_dynamics.error_dynamics` (trig-canonical form, unsaturated), lambdified; the
  package's linearisation used it before the model existed.
- :func:`closed_form_equilibrium`: the steady turn reduced to one scalar equation in the turn rate
  ``omega`` (Brent), a second closed form beside the model's (which solves for the last axle's radius).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import sympy as sp
from scipy.optimize import brentq

from analysis.config.params import Config
from analysis.errors import ConfigError
from analysis.model.gains import gain_vector
from derivations.error_dynamics import error_dynamics


@lru_cache(maxsize=None)
def error_dynamics_functions(N: int):
    """``(f, A)``: lambdified ``f_closed`` and its Jacobian, arguments ``(*x, kappa, v0, L0..LN, gains)``."""
    ed = error_dynamics(N)
    args = (*ed.state, *ed.params)
    lam = lambda e: sp.lambdify(args, e, modules="numpy", cse=True)  # noqa: E731
    return lam(ed.f_closed), lam(ed.jacobian())


def error_dynamics_params(cfg: Config, kappa: float) -> list[float]:
    """Numeric ``ErrorDynamics.params``: ``kappa, v0, L0..LN`` and the gains."""
    return [float(kappa), cfg.run.v0_m_s, cfg.vehicle.L0_m, *cfg.vehicle.L_m, *map(float, gain_vector(cfg))]


def closed_form_equilibrium(cfg: Config, kappa: float) -> np.ndarray:
    """Equilibrium ``(e_y, e_theta, psi_N, ..., psi_1)`` (m, rad) of the saturation-free loop at ``kappa`` (1/m).

    Every stage at rest: ``e_psi_i = 0``, ``e_theta = 0`` and ``omega = K_head e_h = -K_head atan(c e_y)`` with
    ``c = K_ct / (K_soft + |v0|)``; ``sin psi_i = L_i omega / v_{i-1}``, ``v_i = v_{i-1} cos psi_i`` and
    ``omega = kappa u_N / (1 - kappa e_y)``: one equation in ``omega``, bracketed where every asin is defined.
    """
    if kappa == 0.0:
        return np.zeros(cfg.N + 2)
    v0 = float(cfg.run.v0_m_s)
    L = np.array(cfg.vehicle.L_m, dtype=float)
    g = cfg.bsrvh
    c = g.K_ct / (g.K_soft + abs(v0))

    def chain(om: float) -> tuple[np.ndarray, float]:
        v = v0
        psi = np.empty(L.size)
        for i, Li in enumerate(L):
            psi[i] = math.asin(Li * om / v)
            v *= math.cos(psi[i])
        return psi, abs(v)

    def residual(om: float) -> float:
        _, uN = chain(om)
        e_y = -math.tan(om / g.K_head) / c
        return om * (1.0 - kappa * e_y) - kappa * uN

    om_max = min(abs(v0) / float(np.sum(L)) * 0.999, 0.5 * math.pi * g.K_head * 0.999)
    lo, hi = (0.0, om_max) if kappa > 0 else (-om_max, 0.0)
    if residual(lo) * residual(hi) > 0:
        raise ConfigError(f"kappa = {kappa:g} 1/m: no steady turn of the saturation-free loop")
    om = brentq(residual, lo, hi, xtol=1e-16, rtol=1e-15, maxiter=200)
    psi, _ = chain(om)
    return np.array([-math.tan(om / g.K_head) / c, 0.0, *psi[::-1]])
