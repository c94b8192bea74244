"""The one equilibrium solver: the closed-form steady turn of the unsaturated closed loop.

The steady turn is closed form in the last axle's radius ``R_N`` (:func:`derivations.equilibria.steady_turn`);
the one transcendental equation left, ``path_radius(R_N) = 1 / |kappa|``, is monotone and solved on a
bracket by Brent's method. The result is checked to be unsaturated and to be a zero of the model's
right-hand side (:class:`analysis.model.closed_loop.ClosedLoop`); CasADi's Newton
(:meth:`~analysis.model.closed_loop.ClosedLoop.newton_equilibrium`) is the test oracle.

Examples
--------
>>> from analysis.config.params import load_config
>>> from analysis.model.closed_loop import ClosedLoop
>>> eq = ClosedLoop(load_config()).equilibrium(1 / 15.5)
>>> round(eq.e_y_m, 5), round(math.degrees(eq.delta_rad), 3)
(-0.02262, -9.451)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import sympy as sp
from scipy.optimize import brentq

from analysis.config.params import Config
from analysis.errors import ConfigError
from analysis.model.gains import gain_vector
from derivations.bsrvh import bsrvh_law
from derivations.equilibria import steady_turn

__all__ = ["Equilibrium", "steady_state", "turn_parameters"]


@dataclass(frozen=True)
class Equilibrium:
    """A steady turn (or the straight-path equilibrium) of the unsaturated closed loop.

    Attributes
    ----------
    kappa : float
        Path curvature, 1/m (0: straight).
    x : tuple
        Error state ``(e_y, e_theta, psi_N..psi_1[, delta])``, m and rad (the model's state order).
    psi_rad : tuple
        ``psi_1 .. psi_N``, rad.
    delta_rad, omega_rad_s, e_y_m, e_theta_rad, e_h_rad, u_N_m_s : float
        Steering angle, common turn rate, BS-RVH steady offsets, last-axle speed.
    radii_m : tuple
        Axle radii ``R_0..R_N`` (m); empty on the straight path.
    """

    kappa: float
    x: tuple
    psi_rad: tuple
    delta_rad: float
    omega_rad_s: float
    e_y_m: float
    e_theta_rad: float
    e_h_rad: float
    u_N_m_s: float
    radii_m: tuple = ()

    def to_dict(self) -> dict:
        """JSON-ready; angles in degrees."""
        return dict(kappa_inv_m=self.kappa, path_radius_m=(1.0 / abs(self.kappa) if self.kappa else None),
                    psi_deg=[math.degrees(p) for p in self.psi_rad], delta_deg=math.degrees(self.delta_rad),
                    e_y_m=self.e_y_m, e_theta_deg=math.degrees(self.e_theta_rad), e_h_deg=math.degrees(self.e_h_rad),
                    omega_rad_s=self.omega_rad_s, u_N_m_s=self.u_N_m_s, radii_m=list(self.radii_m))


def turn_parameters(cfg: Config, kappa: float = 0.0, offsets: bool = False) -> list[float]:
    """Arguments after ``R_N`` of the lambdified steady turn: ``kappa, v0, L0..LN[, a1..aN]`` and the gains."""
    offs = [float(a) for a in cfg.vehicle.hitch_offsets_m] if offsets else []
    return [float(kappa), float(cfg.run.v0_m_s), float(cfg.vehicle.L0_m), *map(float, cfg.vehicle.L_m), *offs,
            *map(float, gain_vector(cfg))]


@lru_cache(maxsize=None)
def _turn_functions(N: int, reverse: bool, feedforward: bool = False, offsets: bool = False) -> tuple:
    law = bsrvh_law(N, reverse, feedforward, offsets, offsets)
    kin = law.kin
    args_tail = (sp.Symbol("kappa", real=True), kin.v0, *kin.L, *(kin.a[1:] if offsets else ()), *law.gains)
    turn, path_r = {}, None
    for sigma in (1, -1):
        st = steady_turn(N, sigma, reverse, feedforward, offsets)
        targs = (st.R_N, *args_tail)
        turn[sigma] = sp.lambdify(targs, [list(st.R), list(st.psi[1:]), st.delta, st.omega, st.u_N, st.e_y, st.e_h],
                                  modules="numpy")
        if sigma == 1:
            path_r = sp.lambdify(targs, sigma * st.path_radius, modules="numpy")  # |R| for sigma = +1
    return turn, path_r


def _corrected_heading_error(cfg: Config, e_y: float, e_theta: float) -> float:
    """Eq. (15) at a steady state found by Newton: ``e_theta - atan(K_ct e_y / (K_soft + |v0|))`` (rad)."""
    g = cfg.bsrvh
    return e_theta - math.atan(g.K_ct * e_y / (g.K_soft + abs(cfg.run.v0_m_s)))


def _turn_rate_speed(cfg: Config, kappa: float, delta: float, e_y: float) -> tuple[float, float]:
    """Common turn rate (rad/s) and last-axle longitudinal speed (m/s) of a steady state found by Newton.

    The tractor turns at ``v0 (tan(delta) - tan(alpha_0)) / L0``; every axle circles the one centre, the last at
    ``R_N = 1 / |kappa| - sign(kappa) e_y`` from it, its velocity ``|omega| R_N`` at the slip angle ``alpha_N``
    to its heading. On the straight line all bodies move in parallel at ``|v0| / cos(alpha_0)``.
    """
    v0 = cfg.run.v0_m_s
    a0, aN = (math.radians(cfg.slip.angle_deg[0]), math.radians(cfg.slip.angle_deg[-1]))
    omega = v0 * (math.tan(delta) - math.tan(a0)) / cfg.vehicle.L0_m
    if kappa == 0.0:
        return 0.0, abs(v0) / math.cos(a0) * math.cos(aN)
    R_N = 1.0 / abs(kappa) - math.copysign(1.0, kappa) * e_y
    return float(omega), abs(omega) * R_N * math.cos(aN)


def steady_state(model, kappa: float = 0.0) -> Equilibrium:
    """The unique steady turn of ``model`` (a ClosedLoop) at curvature ``kappa`` (1/m), checked to be unsaturated.

    Raises
    ------
    ConfigError
        If ``kappa`` is not finite, the configuration is not reverse driving, or the steady turn needs a
        steering angle beyond ``delta_max`` or a hitch angle beyond ``psi_cmd_max`` (no unsaturated
        equilibrium).
    """
    cfg: Config = model.cfg
    N = cfg.N
    if not isinstance(kappa, (int, float)) or not math.isfinite(kappa):
        raise ConfigError(f"curvature kappa = {kappa!r}: must be a finite number (1/m)")
    v0 = cfg.run.v0_m_s
    if not cfg.run.reverse or v0 >= 0:
        raise ConfigError("run.reverse: the linearisation covers reverse driving (v0 < 0) only")
    extra = (0.0,) if model.steering_state else ()
    newton = (bool(getattr(model, "offsets", False)) and not model.offset_aware) or \
        getattr(model, "speed_mismatch", False) or getattr(model, "slip", False)
    if kappa == 0.0 and getattr(model, "slip", False):  # the chain crabs: the straight equilibrium moves
        x = tuple(float(v) for v in model.newton_equilibrium(0.0, np.zeros(N + 2 + len(extra))))
        delta = x[-1] if model.steering_state else float(model.delta_cmd(np.array(x), 0.0)[0])
        e_h = _corrected_heading_error(cfg, x[0], x[1])
        _, u_N = _turn_rate_speed(cfg, 0.0, delta, x[0])
        return Equilibrium(kappa=0.0, x=x, psi_rad=tuple(x[2 + N - i] for i in range(1, N + 1)), delta_rad=delta,
                           omega_rad_s=0.0, e_y_m=x[0], e_theta_rad=x[1], e_h_rad=e_h, u_N_m_s=u_N)
    if kappa == 0.0:
        return Equilibrium(kappa=0.0, x=tuple([0.0] * (N + 2)) + extra, psi_rad=tuple([0.0] * N), delta_rad=0.0,
                           omega_rad_s=0.0, e_y_m=0.0, e_theta_rad=0.0, e_h_rad=0.0, u_N_m_s=abs(v0))
    offsets = bool(getattr(model, "offsets", False))
    turn, path_radius = _turn_functions(N, bool(cfg.run.reverse), bool(cfg.bsrvh.feedforward), offsets)
    p = turn_parameters(cfg, kappa, offsets)
    target = 1.0 / abs(kappa)
    reach = math.sqrt(max(sum(x * x - a * a for x, a in zip(cfg.vehicle.L_m, cfg.vehicle.hitch_offsets_m)), 1e-12))
    a = (cfg.bsrvh.K_soft + abs(v0)) / cfg.bsrvh.K_ct
    if cfg.bsrvh.feedforward:  # bsrvh-ff: the path radius is R_N itself
        lo, hi = 0.5 * target, 2.0 * target
    elif abs(v0) / (cfg.bsrvh.K_head * reach) < math.pi / 2:
        lo = 1e-12
        hi = target + a * math.tan(abs(v0) / (cfg.bsrvh.K_head * reach)) + 1.0
    else:
        # e_h* = |v0| / (K_head R_0) must stay below pi/2: R_0 > R_0min. On (R_N,min, inf) the path radius
        # rises from -inf (e_h* -> pi/2) to +inf, so the root is bracketed there.
        r0min = abs(v0) / (cfg.bsrvh.K_head * math.pi / 2)
        lo = math.sqrt(max(r0min * r0min - reach * reach, 0.0)) * (1.0 + 1e-9) + 1e-9
        hi = max(2.0 * lo, target)
        for _ in range(200):
            if path_radius(hi, *p) > target:
                break
            hi *= 2.0
    R_N = brentq(lambda r: path_radius(r, *p) - target, lo, hi, xtol=1e-14, rtol=1e-15, maxiter=500)
    sigma = 1 if kappa > 0 else -1
    R, psi, delta, omega, u_N, e_y, e_h = turn[sigma](R_N, *p)
    psi = [float(v) for v in psi]
    lim = cfg.limits
    if abs(delta) > math.radians(lim.delta_max_deg):
        raise ConfigError(f"curvature kappa = {kappa:g} 1/m: no unsaturated equilibrium; the steady turn needs "
                          f"|delta| = {math.degrees(abs(delta)):.1f} deg > delta_max = {lim.delta_max_deg:g} deg "
                          f"(|kappa| must be smaller)")
    for i, (ps, pmax) in enumerate(zip(psi, lim.psi_cmd_max_deg), start=1):
        if abs(ps) > math.radians(min(pmax, lim.psi_jackknife_deg)):
            raise ConfigError(f"curvature kappa = {kappa:g} 1/m: no unsaturated equilibrium; the steady turn needs "
                              f"|psi_{i}| = {math.degrees(abs(ps)):.1f} deg > psi_cmd_max = {pmax:g} deg")
    x = (float(e_y), 0.0, *psi[::-1]) + ((float(delta),) if model.steering_state else ())
    if newton:
        # the published recursion on an off-axle plant, a law that assumes another speed, or slip: no closed
        # form; Newton from the matched law's turn
        # (the plant's turn geometry, R_{i-1}^2 = R_i^2 + L_i^2 - a_i^2, is checked in tests/test_offaxle.py)
        x = tuple(float(v) for v in model.newton_equilibrium(kappa, np.array(x)))
        ps = model.N + 2
        psi = [x[2 + model.N - i] for i in range(1, model.N + 1)]
        delta = float(model.delta_cmd(np.array(x), kappa)[0]) if not model.steering_state else x[ps]
        e_y = x[0]
        e_h = _corrected_heading_error(cfg, e_y, x[1])
        omega, u_N = _turn_rate_speed(cfg, kappa, delta, e_y)
        R = ()
        ratios = np.abs(model.ratios(np.array(x), kappa))
        if not np.max(ratios) <= 1.0:  # Newton's turn lies where the law saturates: no unsaturated equilibrium
            k = int(np.argmax(ratios))
            which = f"z_{k + 1} / sin psi_max" if k < N else "the steering command / tan delta_max"
            raise ConfigError(f"curvature kappa = {kappa:g} 1/m: no unsaturated equilibrium; the steady turn "
                              f"saturates the law ({which} = {ratios[k]:.3g} > 1)")
    res = model.f(np.array(x), kappa, saturated=False)
    if not np.all(np.abs(res) < 1e-9):
        raise RuntimeError(f"steady turn residual {res} (derivation inconsistent)")
    return Equilibrium(kappa=float(kappa), x=x, psi_rad=tuple(psi), delta_rad=float(delta), omega_rad_s=float(omega),
                       e_y_m=float(e_y), e_theta_rad=float(x[1]), e_h_rad=float(e_h), u_N_m_s=float(u_N),
                       radii_m=tuple(float(r) for r in R))
