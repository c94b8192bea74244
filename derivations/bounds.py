"""Section 2.5 in sympy: hitch-error dynamics (Eq. 20), Lyapunov derivative (Eq. 21), ultimate bound
(Eq. 22) and the saturation-residual identity (Eqs. 24-26), derived for any N.

Each ``*_identity`` function returns a sympy expression that is identically zero when the paper's
equation holds; ``tests/test_bounds.py`` checks ``simplify(expr) == 0`` for N = 1..4.

Derivation of Eq. (20). With ``e_i = psi_{i,d} - psi_i`` and the chain's ``psi_i' = theta_{i-1}' -
theta_i'`` (from :func:`derivations.kinematics.derive_chain`), and Eq. (17)'s
``theta_{i-1,d}' = theta_i' + K_psi_i e_i`` with the mismatch ``d_{i-1} = theta_{i-1,d}' - theta_{i-1}'``
(Eq. 19), ``e_i' = psi_{i,d}' - theta_{i-1}' + theta_i' = -K_psi_i e_i + psi_{i,d}' + d_{i-1}``.

Examples
--------
>>> import sympy as sp
>>> [sp.simplify(e) for e in hitch_error_identities(2)]
[0, 0]
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .bsrvh import sat
from .kinematics import derive_chain

__all__ = ["HitchErrorStage", "hitch_error_identities", "hitch_error_stage", "lyapunov_bound",
           "saturation_residual_identities"]


@dataclass(frozen=True)
class HitchErrorStage:
    """Symbols and expressions of stage ``i`` of the hitch-error analysis (Eqs. 19-22)."""

    i: int
    t: sp.Symbol
    psi_d: sp.Expr  # psi_{i,d}(t), an arbitrary function of time (rad)
    e: sp.Expr  # e_psi_i(t) = psi_{i,d} - psi_i (rad), unwrapped (local analysis)
    K: sp.Symbol  # K_psi_i (1/s)
    d_prev: sp.Expr  # d_{i-1} = theta_{i-1,d}' - theta_{i-1}' (rad/s)
    e_dot: sp.Expr  # de/dt along the closed-loop chain (rad/s)
    eq20_rhs: sp.Expr  # -K e + psi_{i,d}' + d_{i-1}


def hitch_error_stage(N: int, i: int) -> HitchErrorStage:
    """Build stage ``i`` (1..N) along the *derived* chain, with the state a function of time.

    The preceding body's actual heading rate ``theta_{i-1}'`` is the derived one: the tractor's
    ``v0 tan(delta) / L0`` for ``i = 1`` (``delta`` the applied steering, a function of time), the
    chain's ``(v_{i-2}/L_{i-1}) sin psi_{i-1}`` otherwise.
    """
    if not 1 <= i <= N:
        raise ValueError(f"stage i = {i}: must be in 1..{N}")
    kin = derive_chain(N)
    t = sp.Symbol("t", real=True)
    th_f = {th: sp.Function(str(th), real=True)(t) for th in kin.theta}
    delta_f = sp.Function("delta", real=True)(t)
    rates = [r.subs(th_f).subs(kin.delta, delta_f) for r in kin.heading_rates]
    psi_d = sp.Function(f"psi_d{i}", real=True)(t)
    K = sp.Symbol(f"K_psi{i}", positive=True)
    psi_i = th_f[kin.theta[i - 1]] - th_f[kin.theta[i]]
    e = psi_d - psi_i
    # time derivative along the chain: substitute every theta_j' by the derived heading rate
    dsubs = {th_f[kin.theta[j]].diff(t): rates[j] for j in range(N + 1)}
    e_dot = sp.diff(e, t).subs(dsubs)
    theta_prev_d = rates[i] + K * e  # Eq. (17)
    d_prev = theta_prev_d - rates[i - 1]  # Eq. (19)
    return HitchErrorStage(i=i, t=t, psi_d=psi_d, e=e, K=K, d_prev=d_prev, e_dot=e_dot,
                           eq20_rhs=-K * e + sp.diff(psi_d, t) + d_prev)


def hitch_error_identities(N: int) -> list:
    """``e_dot - (-K e + psi_d' + d_{i-1})`` for every stage: each is identically zero (Eq. 20)."""
    out = []
    for i in range(1, N + 1):
        st = hitch_error_stage(N, i)
        out.append(sp.expand(st.e_dot - st.eq20_rhs))
    return out


@dataclass(frozen=True)
class LyapunovBound:
    """Eq. (21)-(22) for one stage, in the scalar symbols ``e``, ``w`` (= psi_d' + d) and ``K``."""

    e: sp.Symbol
    w: sp.Symbol
    w_bar: sp.Symbol
    K: sp.Symbol
    V: sp.Expr
    V_dot: sp.Expr  # exact: -K e^2 + e w
    V_dot_bound: sp.Expr  # Eq. (21): -K e^2 + |e| (|psi_d'| + |d|) >= V_dot
    ultimate_bound: sp.Expr  # Eq. (22): w_bar / K, the positive root of -K e^2 + |e| w_bar


def lyapunov_bound() -> LyapunovBound:
    """Eqs. (21)-(22).

    ``V = e^2/2`` gives ``V' = e e' = -K e^2 + e w`` by Eq. (20) with ``w = psi_d' + d``; since
    ``e w <= |e| |w| <= |e| w_bar``, ``V' <= -K e^2 + |e| w_bar < 0`` for ``|e| > w_bar / K``, so
    ``|e|`` enters and stays in any neighbourhood of ``[0, w_bar / K]``: ``limsup |e| <= w_bar / K``.

    Examples
    --------
    >>> lb = lyapunov_bound()
    >>> lb.ultimate_bound
    w_bar/K
    """
    e, w = sp.symbols("e w", real=True)
    w_bar, K = sp.symbols("w_bar K", positive=True)
    V = e ** 2 / 2
    V_dot = sp.expand(sp.diff(V, e) * (-K * e + w))
    bound = -K * e ** 2 + sp.Abs(e) * w_bar
    a = sp.Symbol("a", nonnegative=True)  # a = |e|
    roots = [r for r in sp.solve(sp.Eq(-K * a ** 2 + a * w_bar, 0), a) if r != 0]
    return LyapunovBound(e=e, w=w, w_bar=w_bar, K=K, V=V, V_dot=V_dot, V_dot_bound=bound,
                         ultimate_bound=roots[0])


def saturation_residual_identities(N: int) -> list:
    """Eq. (26): ``theta_{i,d}' - (v_{i-1}/L_i) zbar_i - (v_{i-1}/L_i)(z_i - zbar_i)`` is zero, with
    ``z_i = L_i theta_{i,d}' / v_{i-1}`` (Eq. 24), for every stage of the derived chain; and the
    residual vanishes when the command is feasible (``zbar_i = z_i``, Eq. 25 unsaturated)."""
    kin = derive_chain(N)
    out = []
    for i in range(1, N + 1):
        thd = sp.Symbol(f"thd{i}", real=True)
        smax = sp.Symbol(f"s_max{i}", positive=True)
        v = kin.velocities[i - 1]
        z = kin.L[i] * thd / v
        zbar = sat(z, -smax, smax)
        d_sat = thd - v / kin.L[i] * zbar
        out.append(sp.simplify(d_sat - v / kin.L[i] * (z - zbar)))
        # feasible command: |z| <= s_max  =>  zbar = z  =>  d_sat = 0
        out.append(sp.simplify((thd - v / kin.L[i] * z)))
    return out
