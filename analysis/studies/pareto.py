"""Gains on the Pareto front of accuracy against basin (NSGA-II), for ``bsrvh`` and ``bsrvh-ff``.

Method (docs/robust.md has the measurements):

1. **Space.** ``log10`` of ``K_ct`` (1/s), ``K_soft`` (m/s), ``K_head`` (1/s), ``K_psi1..K_psiN`` (1/s) in
   :data:`analysis.studies.tune.DEFAULT_BOUNDS`, and for ``bsrvh-ff`` the curvature preview
   ``bsrvh.kappa_preview_m`` in ``[0, preview_max_m]`` (linear); the law (``bsrvh.feedforward``) is fixed.
2. **Constraints** (``g <= 0`` feasible, pymoo's convention), from the one closed-loop model:
   - every mode's damping ratio ``>= zeta_min`` at the straight line and at the paper's circle (1/15.5 m);
   - the delay margin at the steering input ``>= delay_margin_min_s`` (straight line);
   - on the three curved paths: completed, no rate-limited step (Eq. 28 never binds), no command beyond
     ``delta_max`` and no saturated Eq. (17) stage (``d_sat = 0``);
   - with ``stress``: the circle entered with a curvature step and the start shifted 0.25 m sideways
     complete (:mod:`analysis.studies.stress`).
3. **Objectives** (both minimised):
   - accuracy ``max_p RMSE_y(p) / RMSE_paper(p)`` over the S-curve, circle and figure-eight, against
     Table 2 (N = 2) or Table 3 (N = 3);
   - ``-log10`` of the simulated e_y basin: the largest sideways shift of the straight chain on the straight
     line from which both ``+-`` runs converge (:func:`simulated_basin`).
4. **Search.** pymoo's NSGA-II by ask and tell, seeded; the configuration's gains are in the first
   population. Sets that fail the linear constraints are not simulated.
5. **Proofs.** The proved e_y extent (interval arithmetic, :func:`analysis.roa.interval.certify.certify`,
   model ``ct``, straight line) is the third objective, but at 20 s a set it is computed for ``prove``
   front points only, spread along the front points at the paper's accuracy or better, for the widest point
   and for the start.
6. **Choice.** ``robust``: among the front points at the paper's accuracy or better, the largest proved e_y
   extent (the widest simulated basin when nothing was proved); ``widest``: the widest basin of the front.

The nominal paths run with the configuration's reference rule. With the paper's nearest-sample rule the
reference heading steps by kappa ds, and Eq. (28) binds on 40-70 % of the steps at the paper's gains and on
11-19 % at ``K_ct = K_head = 0.3``; the rate-limit constraint then favours softer gains
(``run.interpolate_reference = true`` removes that chatter; docs/robust.md).

Examples
--------
>>> from analysis.config.params import load_config
>>> cfg = load_config()
>>> b = simulated_basin(cfg, gain_vector(cfg)[None, :], ParetoSettings(scan=6, bisect=2))
>>> bool(0.001 < b[0] < 0.01)  # the paper's gains: millimetres
True
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, replace
from typing import Callable

import numpy as np

from analysis.config.methods import ParetoSettings, ProofSettings, ROASettings
from analysis.config.params import Config
from analysis.config.paths import Segment, from_profile
from analysis.errors import ConfigError
from analysis.linear.margins import delay_margin
from analysis.model.closed_loop import ClosedLoop
from analysis.model.controllers import law_of
from analysis.model.coordinates import absolute_from_error, arc_pose, error_from_absolute, hitch_offsets
from analysis.model.gains import gain_names, gain_vector, gains_to_overrides
from analysis.roa.estimate import CONVERGED, classify
from analysis.studies.paper import paper_row
from analysis.studies.tune import DEFAULT_BOUNDS

__all__ = ["CURVED", "LAW_COLOURS", "accuracy", "linear_figures", "ParetoPoint", "ParetoResult", "evaluate_point", "pareto_front", "plot_fronts",
           "simulated_basin"]

#: The paths of the accuracy objective.
CURVED = ("s-curve", "circular", "figure-eight")
#: Nominal-path violation of a set that fails the linear constraints and is not simulated (the worst simulated
#: set scores at most 3 x (1 + 100 + 1 + 1)).
NOT_SIMULATED = 1000.0
#: The paper's circle (1/m), the second linearisation of the damping constraint.
KAPPA_CIRCLE = 1.0 / 15.5


def accuracy(rmse_y_m: dict, N: int) -> float:
    """The accuracy objective: ``max_p RMSE_y(p) / RMSE_paper(p)`` over the paths given (Table 2 for N = 2,
    Table 3 for N = 3); ``inf`` for none.

    Examples
    --------
    >>> accuracy({"s-curve": 0.015, "circular": 0.0105}, 2)
    1.0
    """
    return max((v / paper_row("bsrvh", p, N)["rmse_y_m"] for p, v in rmse_y_m.items()), default=math.inf)


def simulated_basin(cfg: Config, rows: np.ndarray, settings: ParetoSettings | None = None,
                    roa: ROASettings | None = None) -> np.ndarray:
    """Simulated e_y basin (m) of each gain row: the largest sideways shift ``a`` of the straight chain on the
    straight line from which the runs from ``+a`` and ``-a`` both converge (min over the two signs).

    A geometric scan of ``settings.scan`` offsets from 1 mm to ``basin_max_m``, then ``bisect`` halvings of
    the bracket below the first failure; all rows and offsets of a stage run in one batch (numba threads).
    Runs, path and convergence test are those of ``bsrvh roa`` (:class:`ROASettings`).
    """
    from analysis.sim.simulate import simulate_batch

    s = settings or ParetoSettings()
    r = roa or ROASettings()
    run_cfg = cfg.with_overrides({"run": {"path_ds_m": r.path_ds_m, "window_points": r.window_points}})
    rows = np.atleast_2d(np.asarray(rows, dtype=float))
    B, N = rows.shape[0], cfg.N
    path = from_profile("basin", [Segment(r.path_length_m, 0.0, 0.0)], r.path_ds_m)
    L = np.array([cfg.vehicle.L0_m, *cfg.vehicle.L_m], dtype=float)
    ref = arc_pose(0.0, r.start_s_m)
    x_end = np.zeros(N + 2)

    def converged(offsets: np.ndarray) -> np.ndarray:
        """(B, K) offsets -> (B, K) bool: both signs converge."""
        K = offsets.shape[1]
        X = np.zeros((B * K * 2, N + 2))
        X[:, 0] = np.concatenate([offsets.ravel(), -offsets.ravel()])
        cp = np.tile(np.repeat(rows, K, axis=0), (2, 1))
        res = simulate_batch(run_cfg, path, absolute_from_error(X, L, ref, cfg.run.reverse, hitch_offsets(cfg)), cparams=cp)
        final = error_from_absolute(res.final_state, L, 0.0, cfg.run.reverse, hitch_offsets(cfg))
        ok = classify(res.status, final, x_end, (r.converged_tol_m, r.converged_tol_rad)) == CONVERGED
        return (ok[: B * K] & ok[B * K:]).reshape(B, K)

    grid = np.geomspace(1e-3, s.basin_max_m, s.scan)
    conv = converged(np.repeat(grid[None, :], B, axis=0))
    lo, hi = np.zeros(B), np.empty(B)
    for b in range(B):
        fail = np.flatnonzero(~conv[b])
        if fail.size == 0:
            lo[b] = hi[b] = grid[-1]
        else:
            lo[b] = 0.0 if fail[0] == 0 else grid[fail[0] - 1]
            hi[b] = grid[fail[0]]
    for _ in range(s.bisect):
        open_ = hi > lo
        if not np.any(open_):
            break
        mid = np.where(lo > 0, np.sqrt(np.maximum(lo, 1e-12) * hi), 0.5 * hi)
        c = converged(mid[:, None])[:, 0]
        lo = np.where(open_ & c, mid, lo)
        hi = np.where(open_ & ~c, mid, hi)
    return lo


@dataclass(frozen=True)
class ParetoPoint:
    """One evaluated gain set.

    Attributes
    ----------
    gains : dict
        Name -> value (1/s, K_soft m/s).
    feasible : bool
        Every constraint met.
    violations : dict
        Constraint name -> amount (> 0 violated).
    accuracy : float
        ``max_p RMSE_y / RMSE_paper`` over :data:`CURVED` (inf if not simulated).
    rmse_y_m : dict
        Path -> RMSE_y (m).
    basin_m : float
        Simulated e_y basin (m; 0 if not simulated).
    zeta_min : float
        Least damping ratio (straight line and circle).
    delay_margin_s : float or None
    proved_e_y_m : float or None
        Proved e_y extent (m), when proved; ``proof_grade`` says how.
    """

    gains: dict
    feasible: bool
    violations: dict
    accuracy: float
    rmse_y_m: dict
    basin_m: float
    zeta_min: float
    delay_margin_s: float | None
    proved_e_y_m: float | None = None
    proof_grade: str | None = None
    rate_limited_pct: dict = field(default_factory=dict)
    preview_m: float = 0.0
    stress: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        fin = lambda v: None if v is None or not math.isfinite(v) else float(v)  # noqa: E731
        return dict(gains=self.gains, feasible=self.feasible, violations={k: fin(v) for k, v in self.violations.items()},
                    accuracy=fin(self.accuracy), rmse_y_m={k: fin(v) for k, v in self.rmse_y_m.items()},
                    simulated_basin_e_y_m=fin(self.basin_m), zeta_min=fin(self.zeta_min),
                    delay_margin_s=fin(self.delay_margin_s), proved_e_y_m=fin(self.proved_e_y_m),
                    proof_grade=self.proof_grade, rate_limited_pct=self.rate_limited_pct,
                    kappa_preview_m=self.preview_m, stress=self.stress)


def linear_figures(cfg: Config) -> tuple[float, float | None, dict]:
    """The linear constraints' figures of ``cfg``: the least damping ratio over the straight line and the paper's
    circle, the straight-line delay margin (s; None if not Hurwitz), and ``{"equilibrium": 1.0}`` when a steady
    turn does not exist unsaturated (else ``{}``)."""
    from analysis.studies.tune import linear_summary

    m = ClosedLoop(cfg)
    zetas, dm = [], None
    for k in (0.0, KAPPA_CIRCLE):
        try:
            lin = m.linearize(k)
        except ConfigError:
            return -1.0, None, {"equilibrium": 1.0}
        zetas.append(linear_summary(lin)["min_damping"])
        if k == 0.0:
            dm = delay_margin(lin) if lin.hurwitz else None
    return min(zetas), dm, {}


def evaluate_point(cfg: Config, row: np.ndarray, settings: ParetoSettings | None = None,
                   basin: float | None = None, force: bool = False, preview_m: float | None = None) -> ParetoPoint:
    """Constraints and objectives of one gain row (:func:`gain_names` order) under ``cfg``'s law and limits.

    ``basin`` (m) skips the basin bisection when it is known (:func:`simulated_basin` runs it in batches).
    ``force`` simulates even a set that fails the linear constraints (the start, to mark it on the front).
    ``preview_m`` sets ``bsrvh.kappa_preview_m`` (default: the configuration's).
    """
    from analysis.sim.simulate import simulate
    from analysis.studies.stress import stress_cases

    s = settings or ParetoSettings()
    preview = float(cfg.bsrvh.kappa_preview_m if preview_m is None else preview_m)
    c = cfg.with_overrides({"bsrvh": {**gains_to_overrides(row)["bsrvh"], "kappa_preview_m": preview}})
    gains = dict(zip(gain_names(cfg.N), (float(v) for v in row)))
    zeta, dm, viol = linear_figures(c)
    viol.update(zeta=s.zeta_min - zeta, delay_margin=s.delay_margin_min_s - (dm if dm is not None else -1.0))
    rmse, rl = {}, {}
    linear_ok = all(v <= 0 for v in viol.values())
    if not (force or linear_ok):
        # not simulated: counted as failing every nominal and stress run, so that NSGA-II's summed constraint
        # violation ranks a linear failure behind any simulated set (it was 0 and pulled the search away from them)
        viol["nominal_paths"] = NOT_SIMULATED
        if s.stress:
            viol["stress"] = 2.0
    if force or linear_ok:
        dmax = math.radians(c.limits.delta_max_deg)
        bad = 0.0
        for p in CURVED:
            res = simulate(c, p, "bsrvh")
            m = res.metrics
            rmse[p] = float(m.rmse_y_m) if m.status == "completed" else math.inf
            rl[p] = float(res.chatter.rate_limited_pct)
            bad += (m.status != "completed") + rl[p] + float(np.max(np.abs(res.delta_cmd)) > dmax)
            bad += float(np.max(m.saturation_residual_max) > 0.0)
        viol["nominal_paths"] = bad
    stress = {}
    if s.stress and (force or all(v <= 0 for v in viol.values())):  # nominal runs passed (or forced)
        for r in stress_cases(c, cases=("curvature step", "offset 0.25 m")).rows:
            stress[r["case"]] = dict(status=r["status"], completion_pct=r["completion_pct"], rmse_y_m=r["rmse_y_m"])
        viol["stress"] = float(sum(v["status"] != "completed" for v in stress.values()))
    acc = accuracy(rmse, cfg.N)
    feasible = all(v <= 0 for v in viol.values())
    if basin is None:
        basin = float(simulated_basin(c, np.asarray(row)[None, :], s)[0]) if feasible or force else 0.0
    return ParetoPoint(gains=gains, feasible=feasible, violations=viol, accuracy=acc, rmse_y_m=rmse,
                       basin_m=float(basin), zeta_min=zeta, delay_margin_s=dm, rate_limited_pct=rl,
                       preview_m=preview, stress=stress)


@dataclass(frozen=True, eq=False)
class ParetoResult:
    """The evaluated sets, the non-dominated feasible front, the start and the chosen points."""

    cfg: Config
    settings: ParetoSettings
    law: str
    start: ParetoPoint
    points: list
    front: list
    chosen: dict
    wall_s: float

    def to_dict(self) -> dict:
        return dict(law=self.law, trailers=self.cfg.N, settings=asdict(self.settings), wall_s=self.wall_s,
                    evaluated=len(self.points), feasible=sum(p.feasible for p in self.points),
                    start=self.start.to_dict(), front=[p.to_dict() for p in self.front],
                    chosen={k: p.to_dict() for k, p in self.chosen.items()},
                    evaluated_points=[[p.basin_m, p.accuracy if math.isfinite(p.accuracy) else None, p.feasible]
                                      for p in self.points],
                    paper_rmse_y_m={p: paper_row("bsrvh", p, self.cfg.N)["rmse_y_m"] for p in CURVED})

    def config(self, name: str) -> Config:
        """The configuration of chosen point ``name`` (``"robust"``, ...)."""
        p = self.chosen[name]
        g = gains_to_overrides([p.gains[k] for k in gain_names(self.cfg.N)])["bsrvh"]
        return self.cfg.with_overrides({"bsrvh": {**g, "kappa_preview_m": p.preview_m}})

    def to_toml(self, name: str) -> str:
        """Chosen point ``name`` as a full configuration, with a header saying how it was found."""
        p = self.chosen[name]
        head = [f"# {self.law} gains, point {name!r} of the Pareto front (bsrvh tune --objective pareto)",
                f"# NSGA-II (pymoo), population {self.settings.population}, {self.settings.generations} generations, "
                f"seed {self.settings.seed}; {len(self.points)} sets evaluated",
                f"# accuracy {p.accuracy:.3g} x the paper's RMSE_y, simulated e_y basin {p.basin_m:.3g} m, "
                f"min damping {p.zeta_min:.3f}, delay margin {p.delay_margin_s or float('nan'):.3g} s"
                + (f", proved e_y {p.proved_e_y_m:.3g} m" if p.proved_e_y_m else ""),
                f"# constraints: damping >= {self.settings.zeta_min:g}, delay margin >= "
                f"{self.settings.delay_margin_min_s:g} s, nominal paths clean, stress cases "
                f"{'required' if self.settings.stress else 'not required'}; reference rule: "
                f"{'interpolated' if self.cfg.run.interpolate_reference else 'nearest sample (the paper)'}",
                f"# curvature preview {p.preview_m:.3g} m; stress: "
                + (", ".join(f"{k} {v['status']}" for k, v in p.stress.items()) or "not run"), ""]
        return "\n".join(head) + self.config(name).to_toml()

    def plot(self):
        """Accuracy against the simulated basin (log-log): evaluated sets, the front, the start and the chosen."""
        return plot_fronts([self.to_dict()])


#: The simulated-basin targets of the robust design (m), by N (docs/robust.md).
BASIN_TARGET_M = {2: 0.25, 3: 0.1}
#: Okabe-Ito colours per law.
LAW_COLOURS = {"bsrvh": "#E69F00", "bsrvh-ff": "#0072B2"}


def plot_fronts(searches: list):
    """One figure for one or more searches (``ParetoResult.to_dict()``, e.g. both laws of one N): the feasible
    sets evaluated, each front, the paper's gains and the chosen points; log-log, grade sampled."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 5.4), layout="constrained")
    ax = fig.add_subplot()
    for d in searches:
        col = LAW_COLOURS.get(d["law"], "k")
        pts = [(b, a) for b, a, ok in d.get("evaluated_points", []) if ok and b and a]
        if pts:
            ax.scatter(*zip(*pts), s=8, color=col, alpha=0.18, lw=0)
        fr = sorted((p["simulated_basin_e_y_m"], p["accuracy"]) for p in d["front"])
        if fr:
            ax.plot(*zip(*fr), "o-", color=col, ms=4, lw=1.2,
                    label=f"{d['law']} front ({d['evaluated']} sets, {d['feasible']} feasible)")
        for name, p in d["chosen"].items():
            ax.scatter([p["simulated_basin_e_y_m"]], [p["accuracy"]], marker="D", s=60, color=col,
                       edgecolor="k", zorder=6)
            ax.annotate(f"{d['law']} {name}", (p["simulated_basin_e_y_m"], p["accuracy"]),
                        textcoords="offset points", xytext=(6, -12), fontsize=8)
    for d in searches:  # each search's start: the configuration's gains under that law
        st = d["start"]
        if st["simulated_basin_e_y_m"] and st["accuracy"]:
            ax.scatter([st["simulated_basin_e_y_m"]], [st["accuracy"]], marker="*", s=220, zorder=7,
                       color=LAW_COLOURS.get(d["law"], "k"), edgecolor="#D55E00", linewidth=1.5,
                       label=f"start of the {d['law']} search" + ("" if st["feasible"] else " (violates a constraint)"))
    ax.axhline(1.0, color="k", lw=0.8, ls="--", label="the paper's RMSE_y (accuracy 1)")
    n = searches[0]["trailers"]
    target = BASIN_TARGET_M.get(n)
    if target is not None:
        ax.axvline(target, color="0.4", lw=0.8, ls=":", label=f"basin target {target:g} m (N = {n})")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("simulated e_y basin [m] (shifted straight chain, both signs converge; grade: sampled)")
    ax.set_ylabel("accuracy: max over the curved paths of RMSE_y / the paper's")
    ax.set_title(f"N = {searches[0]['trailers']}: accuracy against basin (lower right is better)")
    ax.legend(fontsize=8, loc="upper left")
    return fig


def _front(points: list) -> list:
    """Non-dominated feasible points (minimise accuracy, maximise basin)."""
    fe = [p for p in points if p.feasible and math.isfinite(p.accuracy)]
    return [p for p in fe if not any((q.accuracy <= p.accuracy and q.basin_m >= p.basin_m)
                                     and (q.accuracy < p.accuracy or q.basin_m > p.basin_m) for q in fe)]


def _prove(cfg: Config, p: ParetoPoint, budget_s: float) -> ParetoPoint:
    from analysis.roa.interval.certify import certify

    g = gains_to_overrides([p.gains[k] for k in gain_names(cfg.N)])["bsrvh"]
    c = cfg.with_overrides({"bsrvh": {**g, "kappa_preview_m": p.preview_m}})
    try:
        cert = certify(c, "ct", 0.0, settings=ProofSettings(budget_s=budget_s))
    except ConfigError:
        return replace(p, proof_grade="not proved")
    e = cert.extents()["e_y_m"] if cert.level > 0 else 0.0
    return replace(p, proved_e_y_m=float(e), proof_grade=cert.grade)


def _evaluate_task(cfg: Config, row: np.ndarray, settings: ParetoSettings, preview_m: float) -> ParetoPoint:
    """One candidate on a Dask worker (the basin is bisected afterwards, in one batch)."""
    return evaluate_point(cfg, row, settings, basin=0.0, preview_m=preview_m)


def pareto_front(cfg: Config, settings: ParetoSettings | None = None,
                 progress: Callable[[int, int, int], None] | None = None, client=None) -> ParetoResult:
    """NSGA-II over the log-gains of ``cfg``'s law (module docstring); ``progress(gen, generations, n_feasible)``.

    ``client`` (a :class:`distributed.Client`) evaluates the candidates of a generation in parallel, one task
    each; results are placed by candidate, so the front does not depend on the cluster. The basin batch and
    the proofs run in this process.
    """
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.evaluator import Evaluator
    from pymoo.core.population import Population
    from pymoo.core.problem import Problem
    from pymoo.problems.static import StaticProblem

    s = settings or ParetoSettings()
    t0 = time.perf_counter()
    names = gain_names(cfg.N)
    box = np.log10(np.array([DEFAULT_BOUNDS["K_psi" if k.startswith("K_psi") else k] for k in names]))
    start_row = gain_vector(cfg)
    start_x = np.log10(start_row)
    search_preview = bool(cfg.bsrvh.feedforward) and s.preview_max_m > 0.0
    if search_preview:  # the preview is searched on a linear scale, in metres
        box = np.vstack([box, [0.0, s.preview_max_m]])
        start_x = np.append(start_x, min(cfg.bsrvh.kappa_preview_m, s.preview_max_m))
    problem = Problem(n_var=box.shape[0], n_obj=2, n_ieq_constr=4, xl=box[:, 0], xu=box[:, 1])
    algo = NSGA2(pop_size=s.population, eliminate_duplicates=True)
    algo.setup(problem, termination=("n_gen", s.generations), seed=s.seed, verbose=False)
    points: list = []
    for gen in range(s.generations):
        pop = algo.ask()
        X = pop.get("X")
        if gen == 0:  # the start is a candidate (clipped into the box)
            X[0] = np.clip(start_x, box[:, 0], box[:, 1])
            pop = Population.new("X", X)
        rows = 10.0 ** X[:, : len(names)]
        previews = X[:, -1] if search_preview else np.full(X.shape[0], cfg.bsrvh.kappa_preview_m)
        if client is None:
            evals = [_evaluate_task(cfg, r, s, float(pv)) for r, pv in zip(rows, previews)]
        else:
            n = rows.shape[0]
            evals = client.gather(client.map(_evaluate_task, [cfg] * n, list(rows), [s] * n,
                                             [float(pv) for pv in previews], pure=False))
        ok = [k for k, e in enumerate(evals) if e.feasible]
        if ok:  # the basin runs on the straight line, where the preview is zero: one batch for all rows
            bas = simulated_basin(cfg, rows[ok], s)
            for k, b in zip(ok, bas):
                evals[k] = replace(evals[k], basin_m=float(b))
        points += evals
        F = np.array([[min(e.accuracy, 1e6), -math.log10(max(e.basin_m, 1e-6))] for e in evals])
        G = np.array([[max(e.violations.get("zeta", 0.0), e.violations.get("equilibrium", 0.0)),
                       e.violations.get("delay_margin", 0.0), e.violations.get("nominal_paths", 0.0),
                       e.violations.get("stress", 0.0)] for e in evals])
        Evaluator().eval(StaticProblem(problem, F=F, G=G), pop)
        algo.tell(infills=pop)
        if progress is not None:
            progress(gen + 1, s.generations, sum(p.feasible for p in points))
    start = evaluate_point(cfg, start_row, s, force=True)  # simulated even when it violates a constraint
    front = sorted(_front(points), key=lambda p: p.basin_m)
    # proofs (the third objective, 20 s a set): spread over the front points at the paper's accuracy or better
    # (over the whole front if there are none), and the widest point
    accurate = [p for p in front if p.accuracy <= 1.0]
    pool = accurate or front
    picks: list = []
    if s.prove and pool:
        idx = np.unique(np.round(np.linspace(0, len(pool) - 1, min(s.prove, len(pool)))).astype(int))
        picks = [pool[k] for k in idx[::-1]]  # widest basins first
        if not any(front[-1] is q for q in picks):
            picks.append(front[-1])
    proved = {id(p): _prove(cfg, p, s.proof_budget_s) for p in picks}
    front = [proved.get(id(p), p) for p in front]
    accurate = [p for p in front if p.accuracy <= 1.0]
    chosen = {}
    if accurate:  # the largest proved extent, else (no proofs) the widest simulated basin
        chosen["robust"] = max(accurate, key=lambda p: (p.proved_e_y_m or 0.0, p.basin_m))
    if front:
        chosen["widest"] = front[-1]
    if s.prove:
        start = _prove(cfg, start, s.proof_budget_s)
    law = law_of(cfg)
    return ParetoResult(cfg=cfg, settings=s, law=law, start=start, points=points, front=front, chosen=chosen,
                        wall_s=time.perf_counter() - t0)
