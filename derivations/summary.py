"""The derivation, equation by equation, as LaTeX generated from the sympy objects of ``derivations/``.

Used by ``bsrvh report`` (derivation summary), ``docs/gen_theory.py`` (the generated block of
docs/theory.md, kept in sync by ``tests/test_docs.py``) and ``notebooks/derivation.ipynb``.

Nothing here is typed in twice: every right-hand side is an expression of
:func:`derivations.kinematics.derive_chain`, :func:`derivations.bsrvh.bsrvh_law`,
:func:`derivations.bsrvh.steering_constraint` or :mod:`derivations.bounds`. To keep the recursion
readable, sub-expressions that an earlier equation already defines are replaced by that equation's
left-hand symbol (``sympy.subs``). The compact chain forms ``v_i = v_{i-1} cos psi_i`` and
``theta_i' = (v_{i-1}/L_i) sin psi_i`` are checked against the derived expressions at random points
(:func:`chain_form_residual`); Eq. (23) appears once the reduced terminal model of
:mod:`derivations.error_dynamics` provides it.

Examples
--------
>>> eqs = derivation_equations(2)
>>> [e.key for e in eqs][:3]
['chain.v1', 'chain.v2', 'chain.theta_dot0']
>>> next(e for e in eqs if e.key == "law.theta_dot_d2").latex
'\\\\dot{\\\\theta}_{2,d} = K_{head} e_{h}'
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import sympy as sp

from .bounds import hitch_error_stage, lyapunov_bound
from .bsrvh import bsrvh_law, steering_constraint
from .kinematics import derive_chain

__all__ = ["Equation", "chain_form_residual", "derivation_equations", "eq23_polynomial", "equations_markdown"]


@dataclass(frozen=True)
class Equation:
    """One displayed equation.

    Attributes
    ----------
    key : str
        Stable identifier, e.g. ``"law.psi_d2"``.
    label : str
        The paper's equation number(s), e.g. ``"Eq. (17)"``.
    title : str
        One-line meaning.
    latex : str
        ``lhs = rhs`` as LaTeX (``sympy.latex``).
    text : str
        The same in sympy's plain-text form (``str``), for renderers without LaTeX.
    source : str
        Where the right-hand side comes from.
    """

    key: str
    label: str
    title: str
    latex: str
    text: str
    source: str

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def _sym(name: str, latex: str) -> tuple[sp.Symbol, dict]:
    s = sp.Symbol(name, real=True)
    return s, {s: latex}


class _Builder:
    """Collects equations, rendering every named intermediate with its LaTeX name."""

    def __init__(self) -> None:
        self.eqs: list[Equation] = []
        self.names: dict = {}

    def sym(self, name: str, latex: str) -> sp.Symbol:
        s, m = _sym(name, latex)
        self.names.update(m)
        return s

    def add(self, key: str, label: str, title: str, lhs: sp.Expr, rhs: sp.Expr, source: str, rel: str = "=") -> None:
        tex = f"{sp.latex(lhs, symbol_names=self.names)} {rel.replace('<=', chr(92) + 'leq')} " \
              f"{sp.latex(rhs, symbol_names=self.names)}"
        self.eqs.append(Equation(key, label, title, tex, f"{lhs} {rel} {rhs}", source))


def chain_form_residual(N: int, n_points: int = 200, seed: int = 0) -> float:
    """Largest difference between the derived ``v_i``, ``theta_i'`` and the compact product forms.

    Evaluated at ``n_points`` random states (angles in [-pi, pi], lengths in [0.5, 5] m, v0 in
    [-2, 2] m/s); round-off level (< 1e-12) means the compact forms shown are the derived ones.
    """
    kin = derive_chain(N)
    rng = np.random.default_rng(seed)
    args = (kin.v0, *kin.theta, *kin.L)
    worst = 0.0
    compact_v = [kin.v0]
    for i in range(1, N + 1):
        compact_v.append(compact_v[i - 1] * sp.cos(kin.psi[i - 1]))
    pairs = [(kin.velocities[i], compact_v[i]) for i in range(1, N + 1)]
    pairs += [(kin.heading_rates[i], compact_v[i - 1] / kin.L[i] * sp.sin(kin.psi[i - 1])) for i in range(1, N + 1)]
    for derived, compact in pairs:
        f = sp.lambdify(args, derived - compact, "numpy")
        vals = [rng.uniform(-2, 2, n_points), *[rng.uniform(-np.pi, np.pi, n_points) for _ in kin.theta],
                *[rng.uniform(0.5, 5.0, n_points) for _ in kin.L]]
        worst = max(worst, float(np.max(np.abs(np.broadcast_to(f(*vals), (n_points,))))))
    return worst


def _chain(b: _Builder, N: int) -> None:
    kin = derive_chain(N)
    psi_s = [None, *(b.sym(f"psi{i}", rf"\psi_{{{i}}}") for i in range(1, N + 1))]
    v_s = [b.sym(f"v{i}", rf"v_{{{i}}}") for i in range(N + 1)]
    for i in range(1, N + 1):
        b.add(f"chain.v{i}", "Eqs. (5)-(6)", f"longitudinal velocity of trailer {i} (derived from no-slip)",
              v_s[i], v_s[i - 1] * sp.cos(psi_s[i]), "derive_chain(N).velocities, compact form")
    for i in range(N + 1):
        rhs = kin.heading_rates[0] if i == 0 else v_s[i - 1] / kin.L[i] * sp.sin(psi_s[i])
        title = "tractor heading rate" if i == 0 else f"heading rate of trailer {i}"
        b.add(f"chain.theta_dot{i}", "Eq. (4)" if i == 0 else "Eqs. (7)-(8)", title,
              b.sym(f"thetadot{i}", rf"\dot{{\theta}}_{{{i}}}"), rhs, "derive_chain(N).heading_rates, compact form")
    b.add(f"chain.v{N}.derived", "Eqs. (5)-(6)", f"v_{N} exactly as derived, in absolute headings (equal to the "
          "compact form: chain_form_residual)", v_s[N], kin.velocities[N], f"derive_chain({N}).velocities[{N}]")


def _law(b: _Builder, N: int) -> None:
    law = bsrvh_law(N)
    kin = law.kin
    sc = steering_constraint()
    b.names.update({law.thr: r"\theta_{ref}", law.xr: "x_{ref}", law.yr: "y_{ref}", sc.delta_rate_max: r"\dot{\delta}_{max}",
                    sc.dt: r"\Delta t", **{law.K_psi[i]: rf"K_{{\psi_{{{i}}}}}" for i in range(1, N + 1)},
                    **{law.psi_max[i]: rf"\psi_{{{i},max}}" for i in range(1, N + 1)}})
    # the chain equations above define v_i and theta_i': show them by name inside the law
    chain = {kin.velocities[j]: b.sym(f"v{j}", rf"v_{{{j}}}") for j in range(1, N + 1)}
    rate = [b.sym(f"thetadot{j}", rf"\dot{{\theta}}_{{{j}}}") for j in range(N + 1)]
    e_y, e_th, e_h = b.sym("e_y", "e_{y}"), b.sym("e_theta", r"e_{\theta}"), b.sym("e_h", "e_{h}")
    beta = b.sym(f"beta{N}", rf"\beta_{{{N}}}")
    b.add("law.e_y", "Eq. (13)", f"signed lateral error of trailer {N} at the reference point", e_y, law.e_y,
          "bsrvh_law(N).e_y")
    b.add("law.beta", "Eq. (14)", f"travel heading of trailer {N} in reverse", beta, law.beta, "bsrvh_law(N).beta")
    b.add("law.e_theta", "Eq. (14)", "heading error", e_th, law.e_theta.xreplace({law.beta: beta}),
          "bsrvh_law(N).e_theta")
    b.add("law.e_h", "Eq. (15)", "corrected heading error", e_h, law.e_h.xreplace({law.e_theta: e_th, law.e_y: e_y}),
          "bsrvh_law(N).e_h")
    thd = [b.sym(f"thetadot_{i}d", rf"\dot{{\theta}}_{{{i},d}}") for i in range(N + 1)]
    b.add(f"law.theta_dot_d{N}", "Eq. (16)", f"desired heading rate of trailer {N}", thd[N],
          law.theta_dot_d[N].xreplace({law.e_h: e_h}), "bsrvh_law(N).theta_dot_d[N]")
    for i in range(N, 0, -1):
        z, psid, epsi = (b.sym(f"z{i}", rf"z_{{{i}}}"), b.sym(f"psi_{i}d", rf"\psi_{{{i},d}}"),
                         b.sym(f"e_psi{i}", rf"e_{{\psi_{{{i}}}}}"))
        zi = law.z[i].xreplace({**chain, law.theta_dot_d[i]: thd[i], law.e_h: e_h})
        b.add(f"law.z{i}", "Eq. (24)", f"stage {i}: normalised hitch command", z,
              zi.subs(law.K_head * e_h, thd[N]) if i == N else zi, "bsrvh_law(N).z[i]")
        b.add(f"law.psi_d{i}", "Eqs. (17), (25)", f"stage {i}: desired hitch angle, saturated", psid,
              law.psi_d[i].xreplace({law.z[i]: z}), "bsrvh_law(N).psi_d[i]")
        b.add(f"law.e_psi{i}", "Eq. (17)", f"stage {i}: hitch-angle error", epsi,
              law.e_psi[i].xreplace({law.psi_d[i]: psid}), "bsrvh_law(N).e_psi[i]")
        feedback = (law.theta_dot_d[i - 1] - kin.heading_rates[i]).xreplace({law.e_psi[i]: epsi})
        b.add(f"law.theta_dot_d{i - 1}", "Eq. (17)", f"stage {i}: desired heading rate of body {i - 1}",
              thd[i - 1], rate[i] + feedback, "bsrvh_law(N).theta_dot_d[i-1] - derive_chain(N).heading_rates[i]")
        zb = b.sym(f"zbar{i}", rf"\bar{{z}}_{{{i}}}")
        b.add(f"law.d_sat{i}", "Eq. (26)", f"stage {i}: saturation residual", b.sym(f"d_{i}sat", rf"d_{{{i},sat}}"),
              law.d_sat[i].xreplace({law.z_bar[i]: zb, law.z[i]: z, **chain}), "bsrvh_law(N).d_sat[i]")
    b.add("law.delta_cmd", "Eq. (18)", "steering command", b.sym("delta_cmd", r"\delta_{cmd}"),
          law.delta_cmd.xreplace({law.theta_dot_d[0]: thd[0]}), "bsrvh_law(N).delta_cmd")
    b.add("law.delta", "Eqs. (27)-(28)", "applied steering: angle limit, then rate limit",
          b.sym("delta_k", r"\delta(k)"), sc.delta.xreplace({sc.delta_prev: b.sym("delta_km1", r"\delta(k-1)")}),
          "steering_constraint().delta")


def _bounds(b: _Builder, N: int) -> None:
    for i in range(1, N + 1):
        st = hitch_error_stage(N, i)
        e, d = b.sym(f"e_psi{i}", rf"e_{{\psi_{{{i}}}}}"), b.sym(f"d_{i - 1}", rf"d_{{{i - 1}}}")
        psid_dot = b.sym(f"psidot_{i}d", rf"\dot{{\psi}}_{{{i},d}}")
        rhs = st.eq20_rhs.xreplace({sp.Derivative(st.psi_d, st.t): psid_dot})
        rhs = (rhs - st.d_prev).xreplace({st.e: e}) + d
        b.add(f"bounds.eq20.stage{i}", "Eq. (20)", f"stage {i}: hitch-error dynamics; sympy.simplify(e' - rhs) = 0 "
              "along the derived chain (bsrvh check)", b.sym(f"edot_psi{i}", rf"\dot{{e}}_{{\psi_{{{i}}}}}"),
              rhs, "hitch_error_stage(N, i).eq20_rhs")
    lb = lyapunov_bound()
    b.names.update({lb.w_bar: r"\bar{w}", lb.K: "K_{\\psi_i}", lb.e: r"e_{\psi_i}"})
    b.add("bounds.eq21", "Eq. (21)", "Lyapunov derivative bound, V = e^2/2", b.sym("Vdot", r"\dot{V}_i"),
          lb.V_dot_bound, "lyapunov_bound().V_dot_bound", rel="<=")
    b.add("bounds.eq22", "Eq. (22)", "ultimate bound: positive root of the Eq. (21) bound",
          b.sym("limsup", r"\limsup_{t \to \infty} |e_{\psi_i}|"), lb.ultimate_bound, "lyapunov_bound().ultimate_bound")


def eq23_polynomial(N: int = 2) -> sp.Expr | None:
    """Eq. (23) as derived by :func:`derivations.error_dynamics.reduced_terminal_model`, or ``None``.

    The reduced model is that of the last trailer alone, so it does not depend on ``N``; it is
    derived from the chain with ``min(N, 2)`` trailers (the N = 3 derivation costs ~10 s more).
    ``None`` if :mod:`derivations.error_dynamics` cannot be imported.
    """
    try:
        from .error_dynamics import reduced_terminal_model
    except ImportError:  # error_dynamics missing: no Eq. (23) line in the summary
        return None
    red = reduced_terminal_model(min(N, 2))
    cp = red.charpoly
    if isinstance(cp, (list, tuple)):
        lam = sp.Symbol("lambda")
        return sp.Add(*[c * lam ** (len(cp) - 1 - k) for k, c in enumerate(cp)])
    return sp.sympify(cp)


def _eq23(b: _Builder, N: int) -> None:
    poly = eq23_polynomial(N)
    if poly is not None:
        b.names.update({s: "u_{N}" for s in poly.free_symbols if str(s) == "u_N"})
        b.add("hurwitz.eq23", "Eq. (23)", "reduced terminal-trailer characteristic polynomial, derived by replacing "
              "theta_N' with its command", b.sym("p_lambda", r"p(\lambda)"), poly,
              "error_dynamics.reduced_terminal_model")


@lru_cache(maxsize=None)
def _equations(N: int) -> tuple:
    b = _Builder()
    _chain(b, N)
    _law(b, N)
    _bounds(b, N)
    _eq23(b, N)
    return tuple(b.eqs)


def derivation_equations(N: int) -> list[Equation]:
    """Every displayed equation of the derivation for ``N`` trailers, in reading order.

    Parameters
    ----------
    N : int
        Number of trailers, ``N >= 1``.

    Returns
    -------
    list of Equation
    """
    return list(_equations(N))


def equations_markdown(N: int, exclude: tuple = ()) -> str:
    """The equations as Markdown: a heading line per equation and a ``$$ ... $$`` LaTeX block.

    ``exclude`` lists key prefixes to leave out (e.g. ``("hurwitz.",)``).
    """
    out = []
    for e in derivation_equations(N):
        if not e.key.startswith(tuple(exclude)):
            out.append(f"**{e.label}** — {e.title} (`{e.key}`, from `{e.source}`)\n\n$$\n{e.latex}\n$$\n")
    return "\n".join(out)
