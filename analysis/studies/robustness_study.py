"""The robustness study of one factor for the paper's and the robust gains: the result behind ``bsrvh robustness``.

:func:`robustness_study` runs, for every gain set (``"bsrvh"``: the configuration, by default the paper's;
``"bsrvh-ff-robust"``: the shipped robust point of :mod:`analysis.data`), the linear envelope at the straight
line and at ``kappa = +-1/15.5`` (:func:`analysis.studies.robustness.linear_envelope`), the simulated limit on
the straight line (:func:`analysis.studies.robustness.simulated_limit`) and the Monte Carlo on the curved
paths (:func:`analysis.studies.montecarlo.monte_carlo`). :class:`RobustnessResult` holds them, with
``to_dict()`` (the JSON of the CLI) and ``plot()`` (the envelope and Monte Carlo figures).

Examples
--------
>>> from analysis.config.params import load_config
>>> res = robustness_study({"bsrvh": load_config()}, "delay", monte_carlo_runs=0, curves=False)
>>> round(res.controllers["bsrvh"]["linear_limit"]["upper"], 3)
0.469
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

from analysis.config.methods import RobustnessSettings
from analysis.config.params import Config, load_config
from analysis.errors import ConfigError
from analysis.studies.robustness import FACTORS, agreement, linear_envelope, simulated_limit

__all__ = ["OFFAXLE_OFFSETS_M", "RobustnessResult", "gain_sets", "mc_label", "offaxle_comparison", "robustness_study"]

#: Hitch offsets (m, the same on every hitch) of the on-axle against offset-aware comparison.
OFFAXLE_OFFSETS_M = (-0.6, -0.3, 0.3, 0.6)

#: The curvature of the paper's circle, 1/m: the curved operating points of the envelope.
KAPPA_C = 1.0 / 15.5


def gain_sets(cfg: Config, which: str = "both") -> dict[str, Config]:
    """The gain sets compared: ``"bsrvh"`` (``cfg``) and ``"bsrvh-ff-robust"`` (the shipped robust point, N = 2, 3).

    Raises
    ------
    ConfigError
        For an unknown ``which``, or ``"robust"`` for an N without shipped robust gains.
    """
    from analysis.data import robust_config_path

    if which not in ("bsrvh", "robust", "both"):
        raise ConfigError(f"--controller {which!r}: choose bsrvh (the configuration's gains), robust or both")
    out = {}
    if which in ("bsrvh", "both"):
        out["bsrvh"] = cfg
    if which in ("robust", "both"):
        if cfg.N not in (2, 3):
            if which == "robust":
                raise ConfigError(f"--controller robust: robust gains are shipped for N = 2 and 3, not {cfg.N}")
        else:
            out["bsrvh-ff-robust"] = load_config(robust_config_path(cfg.N))
    return out


def mc_label(row: dict) -> str:
    """The factor value of a Monte Carlo row as text: ``"value 0.2"``, ``"sigma_psi_deg 0.5, sigma_pos_m 0"``."""
    return ", ".join(f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}" for k, v in row.items()
                     if k not in ("paths", "error"))


@dataclass(frozen=True)
class RobustnessResult:
    """The study of one factor (module docstring); ``controllers[name]`` is the JSON entry of a gain set."""

    factor: str
    unit: str
    trailers: int
    controllers: dict
    settings: RobustnessSettings

    def to_dict(self) -> dict:
        """``{"factor", "unit", "trailers", "controllers": {NAME: {"linear_limit", "simulated_limit", ...}}}``."""
        return dict(factor=self.factor, unit=self.unit, meaning=FACTORS[self.factor].meaning, trailers=self.trailers,
                    settings=self.settings.__dict__, controllers=self.controllers)

    def to_text(self) -> list[str]:
        """One line per gain set and limit, and the Monte Carlo completion rates."""
        lines = [f"factor {self.factor} ({FACTORS[self.factor].meaning}), N = {self.trailers}"]
        fmt = lambda v: "none in range" if v is None else f"{v:.4g} {self.unit}"  # noqa: E731
        for name, c in self.controllers.items():
            if FACTORS[self.factor].envelope:
                for side in ("lower", "upper"):
                    if c["linear_limit"][side] is None and c["simulated_limit"][side] is None and side == "lower" \
                            and not FACTORS[self.factor].two_sided:
                        continue
                    lines.append(f"  {name} {side} limit, straight: linear {fmt(c['linear_limit'][side])}, "
                                 f"Euler map {fmt(c['euler_limit'][side])}, simulated {fmt(c['simulated_limit'][side])}"
                                 + (f" ({c['notes'][side]})" if c["notes"].get(side) else ""))
                for key, cur in c.get("curves", {}).items():
                    lim, eu = cur["linear_limit"], cur["euler_limit"]
                    sides = ("lower", "upper") if FACTORS[self.factor].two_sided else ("upper",)
                    lines.append(f"  {name} at kappa = {key} 1/m: " + "; ".join(
                        f"{side} linear {fmt(lim[side])}, Euler map {fmt(eu[side])}" for side in sides))
            for row in c.get("offaxle_comparison", []):
                cells = ", ".join(f"{p} {r['status']} {r['completion_pct']:.1f} % RMSE {r['rmse_y_m'] * 1e3:.3g} mm"
                                  for p, r in row["paths"].items())
                lines.append(f"  {name} a = {row['a_m']:+g} m, {row['law']}: {cells}")
            for row in c.get("monte_carlo", []):
                label = mc_label(row)
                if "error" in row:
                    lines.append(f"  {name} MC {label}: {row['error']}")
                    continue
                rates = ", ".join(f"{p} {r['completion_rate'] * 100:.1f} %" for p, r in row["paths"].items())
                lines.append(f"  {name} MC {label}: completion {rates}")
        return lines

    def plot(self):
        """``(envelope_figure or None, monte_carlo_figure or None)``; the backend is the caller's."""
        from analysis.studies.robustness_plot import envelope_figure, monte_carlo_figure

        return envelope_figure(self), monte_carlo_figure(self)


def robustness_study(gain_cfgs: dict[str, Config], factor: str, settings: RobustnessSettings | None = None,
                     monte_carlo_runs: int | None = None, curves: bool = True, client=None,
                     progress: Callable[[str], None] | None = None) -> RobustnessResult:
    """Run the study of ``factor`` for each named configuration (module docstring).

    ``monte_carlo_runs`` overrides ``settings.runs`` (0: no Monte Carlo); ``curves=False`` skips the curved
    operating points; ``progress(message)`` is called as each stage finishes.
    """
    from analysis.studies.montecarlo import monte_carlo

    if factor not in FACTORS:
        raise ConfigError(f"--factor {factor!r}: unknown factor; choose one of {', '.join(FACTORS)}")
    s = settings or RobustnessSettings()
    runs = s.runs if monte_carlo_runs is None else int(monte_carlo_runs)
    f = FACTORS[factor]
    say = progress or (lambda msg: None)
    out: dict = {}
    N = next(iter(gain_cfgs.values())).N
    for name, cfg in gain_cfgs.items():
        entry: dict = {}
        if f.envelope:
            env = linear_envelope(cfg, factor, 0.0, s)
            say(f"{name}: linear envelope, straight")
            sim = simulated_limit(cfg, factor, env, s)
            say(f"{name}: simulated limit, straight ({sim.runs} runs)")
            entry.update(linear_limit=env.limit, euler_limit=env.euler_limits, simulated_limit=sim.limits,
                         agreement={k: agreement(env.euler_limits.get(k), sim.limits[k], env.nominal)
                                    for k in ("lower", "upper")},
                         agreement_ct={k: agreement(env.limit[k], sim.limits[k], env.nominal)
                                       for k in ("lower", "upper")},
                         notes={k: "; ".join(x for x in (env.notes.get(k, ""), sim.notes.get(k, "")) if x)
                                for k in ("lower", "upper")},
                         nominal=env.nominal, envelope=env.points, simulated_runs=sim.verdicts)
            if factor == "delay":
                entry["pade"] = dict(order=env.pade_order, limit=env.limits)
            if curves:
                entry["curves"] = {}
                for kappa in (KAPPA_C, -KAPPA_C):
                    ce = linear_envelope(cfg, factor, kappa, s)
                    entry["curves"][f"{kappa:+.5f}"] = dict(linear_limit=ce.limit, euler_limit=ce.euler_limits,
                                                            notes=ce.notes, envelope=ce.points)
                say(f"{name}: linear envelope, kappa = +-1/15.5")
            entry["equilibrium"] = _equilibria(cfg, curves)
        if factor == "offset":
            entry["offaxle_comparison"] = offaxle_comparison(cfg)
            say(f"{name}: on-axle against offset-aware law")
        if runs > 0:
            entry["monte_carlo"] = monte_carlo(cfg, factor, replace(s, runs=runs), client=client,
                                               progress=lambda k, n: say(f"{name}: Monte Carlo batch {k}/{n}"))
        out[name] = entry
    return RobustnessResult(factor=factor, unit=f.unit, trailers=N, controllers=out, settings=replace(s, runs=runs))


def offaxle_comparison(cfg: Config, offsets_m: tuple = OFFAXLE_OFFSETS_M) -> list[dict]:
    """The published (on-axle) recursion against the offset-aware law on off-axle plants, on the curved paths.

    One row per offset and law: ``{"a_m", "law", "paths": {path: {"status", "completion_pct", "rmse_y_m",
    "psi_max_deg"}}}``, each path one nominal run from its start (:func:`analysis.sim.simulate.simulate`).
    """
    from analysis.sim.simulate import simulate
    from analysis.studies.montecarlo import CURVED_PATHS
    from analysis.studies.robustness import factor_config

    rows = []
    for a in offsets_m:
        for aware in (False, True):
            c = factor_config(cfg, "offset", a).with_overrides({"bsrvh": {"offset_aware": aware}})
            row = dict(a_m=float(a), law="offset-aware" if aware else "on-axle (published Eq. 17)", paths={})
            for p in CURVED_PATHS:
                m = simulate(c, p).metrics.to_dict()
                row["paths"][p] = dict(status=m["status"], completion_pct=m["completion_pct"],
                                       rmse_y_m=m["rmse_y_m"], psi_max_deg=max(m["psi_max_deg"]))
            rows.append(row)
    return rows


def _equilibria(cfg: Config, curves: bool) -> dict:
    """The nominal equilibria the envelopes start from (``to_dict`` of each, or the reason there is none)."""
    from analysis.model.closed_loop import ClosedLoop

    model = ClosedLoop(cfg)
    out = {}
    for key, kappa in [("straight", 0.0)] + ([(f"{KAPPA_C:+.5f}", KAPPA_C), (f"{-KAPPA_C:+.5f}", -KAPPA_C)]
                                             if curves else []):
        try:
            out[key] = model.equilibrium(kappa).to_dict()
        except ConfigError as exc:
            out[key] = dict(error=str(exc))
    return out
