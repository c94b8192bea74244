"""``bsrvh check``: every analytic claim of Section 2.5 as a pass/fail gate for CI.

Checks (each a :class:`Check` with ``name, passed, value, limit, evidence``):

- ``symbolic.*`` — Eq. (20) for every stage, Eqs. (21)-(22), Eq. (26) for every stage, derived for
  the configured N and verified with ``sympy.simplify(expr) == 0``; Eq. (23) from the reduced model.
- ``hurwitz.*`` — the full-chain linearisation at the configured gains is Hurwitz on the straight
  path and at each curved path's maximum curvature, both turn directions (three-valued verdict:
  stable passes; unstable and undetermined fail, with the eigenvalues as evidence).
- ``bounds.<path>.stage<i>`` — on the nominal BS-RVH run of every built-in path, Eq. (20) holds on
  the trajectory, the windowed bound holds, and Eq. (22)'s limsup form holds over the final window.
- ``saturation.<path>`` — the desired hitch-angle saturation is inactive (Eq. 26 residual zero), as
  Section 4.3 states for the nominal runs.
- ``completion.<path>`` — the nominal run completes without jackknifing.
- ``roa.proved.straight`` — a region of attraction about the straight equilibrium is *proved*
  (:mod:`analysis.roa.interval`, model ``ct``, the best-scored ``V``, a budget of :data:`ROA_CHECK_BOXES`
  boxes, so the gate is the same on any machine): passes when the
  proof's grade is ``proved-interval``; the proved level and its extents are the evidence.

Examples
--------
>>> from analysis.config.params import load_config
>>> c = Check("demo", True, 0.5, 1.0, {"note": "x"})
>>> c.to_dict()["passed"]
True
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from analysis.config.params import Config
from analysis.errors import ConfigError
from analysis.model.controllers import law_of
from analysis.outputs import jsonable

__all__ = ["Check", "CheckReport", "run_checks"]


@dataclass(frozen=True)
class Check:
    """One gate: ``passed`` iff ``value`` meets ``limit`` (the comparison is named in ``evidence``)."""

    name: str
    passed: bool
    value: object
    limit: object
    evidence: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return dict(name=self.name, passed=bool(self.passed), value=jsonable(self.value),
                    limit=jsonable(self.limit), evidence=jsonable(self.evidence))


@dataclass(frozen=True)
class CheckReport:
    """All checks of one configuration."""

    trailers: int
    checks: list
    law: str = "bsrvh"  # "bsrvh" (the paper's) or "bsrvh-ff" (curvature feed-forward)

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    @property
    def failing(self) -> list:
        return [c.name for c in self.checks if not c.passed]

    def to_dict(self) -> dict:
        return dict(passed=self.passed, law=self.law, trailers=self.trailers, checks=[c.to_dict() for c in self.checks])

    def to_text(self) -> str:
        lines = [f"bsrvh check, {self.law}, N = {self.trailers}: {'PASSED' if self.passed else 'FAILED'} "
                 f"({sum(c.passed for c in self.checks)}/{len(self.checks)} checks)"]
        for c in self.checks:
            lines.append(f"  [{'ok' if c.passed else 'FAIL'}] {c.name}: value {_short(c.value)}, limit {_short(c.limit)}")
        if not self.passed:
            lines.append("failing: " + ", ".join(self.failing))
        return "\n".join(lines)


def _short(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_short(x) for x in v) + "]"
    return str(v)


def _symbolic_checks(N: int) -> list:
    import sympy as sp

    from derivations.bounds import hitch_error_identities, lyapunov_bound, saturation_residual_identities

    out = []
    for i, e in enumerate(hitch_error_identities(N), start=1):
        r = sp.simplify(e)
        out.append(Check(f"symbolic.eq20.stage{i}", r == 0, str(r), "0", {"method": "sympy.simplify(lhs - rhs)"}))
    lb = lyapunov_bound()
    r21 = sp.simplify(lb.V_dot - (-lb.K * lb.e ** 2 + lb.e * lb.w))
    r22 = sp.simplify(lb.ultimate_bound - lb.w_bar / lb.K)
    out.append(Check("symbolic.eq21", r21 == 0, str(r21), "0", {"V": str(lb.V), "V_dot": str(lb.V_dot)}))
    out.append(Check("symbolic.eq22", r22 == 0, str(lb.ultimate_bound), "w_bar/K", {}))
    res26 = saturation_residual_identities(N)
    ok26 = all(e == 0 for e in res26)
    out.append(Check("symbolic.eq26", ok26, [str(e) for e in res26], "all 0", {"stages": N}))
    out += _eq23_checks()
    return out


def _eq23_checks() -> list:
    """Eq. (23) from the reduced terminal-trailer model, if the linearisation module provides it."""
    try:
        from derivations.error_dynamics import reduced_terminal_model
    except ImportError:  # pragma: no cover - present once issue #4 lands
        return []
    import sympy as sp

    red = reduced_terminal_model(2)
    r = sp.simplify(sp.expand(red.charpoly - red.eq23))
    return [Check("symbolic.eq23", r == 0, str(red.charpoly), str(red.eq23), {"model": "reduced terminal trailer"})]


_MODELS: dict = {}


def _model(cfg: Config):
    from analysis.model.closed_loop import ClosedLoop

    key = cfg.to_toml()
    if key not in _MODELS:
        _MODELS[key] = ClosedLoop(cfg)
    return _MODELS[key]


def _hurwitz_checks(cfg: Config) -> list:
    """Full-chain Hurwitz verdicts (eigenvalues and Routh) of the model's linearisation at every path curvature.

    Cross-check: the eigenvalues of the *saturated* field's AD Jacobian at the same equilibrium (the
    saturations are inactive there, so both must give the same verdict)."""
    from analysis.linear.linearize import linearize
    from analysis.config.paths import BUILTIN_PATHS, builtin_path
    from analysis.linear.stability import assess, hurwitz_verdict

    curvatures = [("straight", 0.0)]
    for name in BUILTIN_PATHS:
        k = float(np.max(np.abs(builtin_path(name, cfg.run.path_ds_m).kappa)))
        if k > 0:
            curvatures += [(f"{name}.kappa_max_left", k), (f"{name}.kappa_max_right", -k)]
    out = []
    for label, kappa in curvatures:
        model = _model(cfg)
        try:
            lin = linearize(model, kappa)
        except ConfigError as exc:  # the design itself fails here: no unsaturated steady turn to linearise
            out.append(Check(f"hurwitz.{label}", False, None, "an unsaturated equilibrium",
                             {"kappa_inv_m": kappa, "verdict": "no unsaturated equilibrium", "reason": str(exc)}))
            continue
        v = assess(lin, cfg=cfg)
        ad_verdict, ad_max = hurwitz_verdict(np.linalg.eigvals(model.jacobian(np.array(lin.equilibrium.x), kappa)))
        ok = v.verdict == "stable" and v.agree and ad_verdict == v.verdict
        out.append(Check(f"hurwitz.{label}", ok, v.max_real_part, f"< -{v.tolerance:g}",
                         {"kappa_inv_m": kappa, "verdict": v.verdict, "eigenvalues": v.eigenvalues,
                          "routh_first_column": v.routh_first_column, "routh_source": v.routh_source,
                          "routh_agrees": v.agree, "spectral_radius_dt": v.spectral_radius_dt,
                          "casadi_max_real_part": ad_max}))
    return out


def _trajectory_checks(cfg: Config) -> list:
    from analysis.bounds.trajectory import trajectory_bounds
    from analysis.config.paths import BUILTIN_PATHS, builtin_path
    from analysis.sim.simulate import simulate

    out = []
    for name in BUILTIN_PATHS:
        res = simulate(cfg, builtin_path(name, cfg.run.path_ds_m))
        m = res.metrics
        out.append(Check(f"completion.{name}", m.status == "completed", m.completion_pct, f">= {cfg.run.c_succ_pct}",
                         {"status": m.status, "psi_max_deg": list(m.psi_max_deg), "rmse_y_m": m.rmse_y_m}))
        sat = max(m.saturation_residual_max)
        out.append(Check(f"saturation.{name}", sat == 0.0, sat, 0.0,
                         {"saturation_residual_max_rad_s": list(m.saturation_residual_max)}))
        rep = trajectory_bounds(res)
        for s in rep.stages:
            ok = s.bound_holds and s.tightness_ratio_final <= 1.0
            out.append(Check(f"bounds.{name}.stage{s.i}", ok, s.tightness_ratio_final, "<= 1 (limsup form)", s.to_dict()))
    return out


#: Box-count budget of the region-of-attraction proof in ``bsrvh check``: the gate's verdict does not
#: depend on the machine's load (about 10 s for N = 2 and 22 s for N = 3 on an idle 2-core machine).
ROA_CHECK_BOXES = 60_000
#: Safety limit of that proof (s); a proof it cuts short is reported as not reproducible.
ROA_CHECK_SAFETY_S = 600.0


def _roa_checks(cfg: Config) -> list:
    from analysis.config.methods import ProofSettings
    from analysis.roa.interval.certify import certify

    try:
        cert = certify(cfg, "ct", 0.0, settings=ProofSettings(max_boxes=ROA_CHECK_BOXES, budget_s=ROA_CHECK_SAFETY_S))
    except ConfigError as exc:  # e.g. a loop that is not Hurwitz: nothing can be proved
        return [Check("roa.proved.straight", False, 0.0, "> 0 (proved-interval)", {"error": str(exc)})]
    d = cert.to_dict()
    return [Check("roa.proved.straight", cert.grade == "proved-interval", cert.level, "> 0 (proved-interval)",
                  {k: d[k] for k in ("grade", "model", "lyapunov", "verdict", "reason", "bracket", "rho", "extents",
                                     "boxes_proved", "wall_s", "budget")})]


def run_checks(cfg: Config, progress=None) -> CheckReport:
    """Run every check for ``cfg``; ``progress(label)`` is called after each group."""
    checks = []
    for label, fn in (("symbolic identities", lambda: _symbolic_checks(cfg.N)),
                      ("Hurwitz conditions", lambda: _hurwitz_checks(cfg)),
                      ("bounds on nominal runs", lambda: _trajectory_checks(cfg)),
                      ("region-of-attraction proof", lambda: _roa_checks(cfg))):
        checks += fn()
        if progress is not None:
            progress(label)
    return CheckReport(trailers=cfg.N, checks=checks, law=law_of(cfg))
