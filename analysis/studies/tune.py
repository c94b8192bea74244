"""Seeded BS-RVH gain search: a linear filter, then batched simulation on every built-in path.

Method (``docs/three_trailers.md`` has the measurements):

1. **Space.** ``K_ct`` (1/s), ``K_soft`` (m/s), ``K_head`` (1/s), ``K_psi1..K_psiN`` (1/s), searched in
   log-space within :data:`DEFAULT_BOUNDS` (or the caller's bounds).
2. **Cheap filter.** The closed loop of the one model (:class:`analysis.model.closed_loop.ClosedLoop`)
   linearised about the straight-path equilibrium (its AD Jacobian, error state
   ``(e_y, e_theta, psi_N..psi_1)``, ``N + 2`` eigenvalues; :class:`StraightPathFilter`) must be
   Hurwitz with a margin: :func:`analysis.linear.stability.hurwitz_verdict` says ``"stable"`` and
   ``max Re lambda <= -sigma``. The filter is pluggable (``eigenvalues=``).
3. **Global stage.** A Latin-hypercube sample in log-space, redrawn until ``ceil(global_fraction *
   budget)`` points pass the filter; each is simulated on every path (:func:`analysis.studies.sweep.sweep`).
4. **Local stage.** Rounds of log-normal perturbations (step halved each round) around the best
   ``n_parents`` so far, filtered, simulated, until the budget is spent.
5. **Criterion** (lexicographic): number of paths not completed (jackknife or timeout) first; then,
   among failures, the mean completion shortfall; then ``rmse_stat`` (max or mean) of RMSE_y over
   the curved paths; among the sets within ``rmse_tol`` (relative) of the best RMSE, the smallest
   max ``|psi_i|`` over every path and trailer wins.
6. **Output.** The winner rounded to 3 significant digits (re-simulated; kept if it passes the
   filter, fails no more paths and its RMSE stays within ``rmse_tol``), written as a full TOML
   configuration; the start and the chosen gains come with their straight-path linearisation and
   its margins (:func:`analysis.linear.margins.margins`).

``budget`` counts simulated gain sets (each on every path); filter evaluations are not counted.
Everything random comes from ``numpy.random.default_rng(seed)`` on the client, and results are
placed by row, so the same seed gives the same gains whatever the cluster.

Examples
--------
>>> from analysis.config.params import load_config
>>> lam = StraightPathFilter(load_config())(None)
>>> [round(float(x), 3) for x in sorted(lam.real)]
[-0.894, -0.894, -0.026, -0.026]
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import numpy as np

from analysis.config.methods import TuneSettings
from analysis.config.params import Config
from analysis.config.paths import BUILTIN_PATHS
from analysis.errors import ConfigError
from analysis.linear.linearize import Linearization
from analysis.linear.margins import Margins, margins
from analysis.linear.stability import hurwitz_verdict
from analysis.model.closed_loop import ClosedLoop
from analysis.model.gains import gain_names, gain_vector, gains_to_overrides
from analysis.studies.sweep import GainEvaluation, dask_client, sweep

__all__ = ["DEFAULT_BOUNDS", "StraightPathFilter", "TuneResult", "linear_summary", "rank", "score", "tune"]

#: Default search box per gain (lo, hi); K_psi entries apply to every trailer. Units 1/s, K_soft m/s.
DEFAULT_BOUNDS: dict[str, tuple[float, float]] = {"K_ct": (0.05, 5.0), "K_soft": (0.05, 5.0),
                                                  "K_head": (0.05, 5.0), "K_psi": (0.1, 10.0)}

#: A linear filter: gain row in :func:`~analysis.model.gains.gain_names` order -> CT eigenvalues (1/s).
EigenFn = Callable[[np.ndarray], np.ndarray]


# --------------------------------------------------------------------------- linear filter


class StraightPathFilter:
    """The default linear filter: straight-path closed-loop eigenvalues (1/s) of one model, per gain row.

    One :class:`~analysis.model.closed_loop.ClosedLoop` is built per instance (one per tuner run).
    The model's numeric parameters are an input of its compiled CasADi functions, so a gain row only
    replaces the gain entries of the parameter vector and a candidate costs one evaluation of the AD
    Jacobian (~0.1 ms), not a model (:meth:`ClosedLoop.with_gains` binds new functions, ~2 ms).
    The straight-path equilibrium is the origin whatever the gains. The result equals
    ``model.with_gains(...).linearize().eigenvalues_ct`` (tests/test_tune.py).

    Parameters
    ----------
    model : ClosedLoop or Config
        The loop (a configuration builds its default model); its gains are the default row.
    """

    def __init__(self, model: ClosedLoop | Config):
        self.model = model if isinstance(model, ClosedLoop) else ClosedLoop(model)
        self._slots = np.array([self.model.sym.param_names.index(k) for k in self.model.gain_names])
        self._x0 = np.asarray(self.model.equilibrium(0.0).x, dtype=np.float64)

    def parameters(self, row: np.ndarray | None = None) -> np.ndarray:
        """The model's parameter vector with the gains of ``row`` (``None``: the model's own gains)."""
        p = self.model.p.copy()
        if row is not None:
            p[self._slots] = np.asarray(row, dtype=np.float64)
        return p

    def jacobian(self, row: np.ndarray | None = None) -> np.ndarray:
        """Saturation-free closed-loop Jacobian at the straight-path equilibrium, (n, n), for gain ``row``."""
        # the compiled (x, kappa, p) -> df_free/dx of the model, parameters as an input: no rebuild per row
        return self.model.jacobian_batch(self._x0, 0.0, self.parameters(row))[0]

    def __call__(self, row: np.ndarray | None = None) -> np.ndarray:
        return np.linalg.eigvals(self.jacobian(row))

    def linearization(self, row: np.ndarray | None = None) -> Linearization:
        """The full straight-path :class:`~analysis.linear.linearize.Linearization` at gain ``row`` (one model each)."""
        m = self.model if row is None else self.model.with_gains(**dict(zip(self.model.gain_names, map(float, row))))
        return m.linearize(0.0)


def linear_summary(lin: Linearization) -> dict:
    """JSON-ready eigenvalues (``[re, im]`` pairs, 1/s), Hurwitz verdict, decay rate ``-max Re`` (1/s), min damping."""
    verdict, mr = hurwitz_verdict(lin.eigenvalues_ct)
    return dict(eigenvalues=[[float(z.real), float(z.imag)] for z in lin.eigenvalues_ct], verdict=verdict,
                decay_rate=-mr, min_damping=float(min(m["damping"] for m in lin.modes)))


# --------------------------------------------------------------------------- criterion


def score(ev: GainEvaluation, rmse_stat: str = "max") -> np.ndarray:
    """(B, 4) lexicographic keys, lower is better: failures, shortfall %, RMSE_y m, max |psi| deg."""
    curved = [k for k, p in enumerate(ev.paths) if p != "straight"] or list(range(len(ev.paths)))
    r = ev.rmse_y_m[:, curved]
    agg = r.max(axis=1) if rmse_stat == "max" else r.mean(axis=1)
    nf = ev.n_failed.astype(float)
    short = np.where(nf > 0, 100.0 - ev.completion_pct.mean(axis=1), 0.0)
    psi = ev.psi_max_deg.reshape(ev.psi_max_deg.shape[0], -1).max(axis=1)
    agg = np.where(np.isfinite(agg), agg, np.inf)
    return np.column_stack([nf, short, agg, psi])


def rank(keys: np.ndarray, rmse_tol: float = 0.01) -> np.ndarray:
    """Indices best-first: sort by (failures, shortfall, RMSE); the RMSE tie band goes by max |psi|."""
    order = np.lexsort((keys[:, 3], keys[:, 2], keys[:, 1], keys[:, 0]))
    if order.size == 0:
        return order
    b = order[0]
    band = [i for i in order if keys[i, 0] == keys[b, 0] and keys[i, 1] == keys[b, 1]
            and keys[i, 2] <= keys[b, 2] * (1.0 + rmse_tol)]
    band.sort(key=lambda i: (keys[i, 3], keys[i, 2]))
    rest = [i for i in order if i not in set(band)]
    return np.array(band + rest, dtype=np.int64)


# --------------------------------------------------------------------------- search


def _bounds_array(N: int, bounds: Mapping[str, tuple[float, float]]) -> np.ndarray:
    lo, hi = [], []
    for name in gain_names(N):
        key = "K_psi" if name.startswith("K_psi") and name not in bounds else name
        if key not in bounds:
            raise ConfigError(f"bounds: missing {name}")
        a, b = bounds[key]
        if not (0 < a <= b and math.isfinite(b)):
            raise ConfigError(f"bounds {key} = ({a}, {b}): need 0 < lo <= hi < inf")
        lo.append(math.log(a))
        hi.append(math.log(b))
    return np.array([lo, hi])


def _lhs(rng: np.random.Generator, n: int, box: np.ndarray) -> np.ndarray:
    d = box.shape[1]
    u = (np.argsort(rng.random((n, d)), axis=0) + rng.random((n, d))) / n
    return np.exp(box[0] + (box[1] - box[0]) * u)


def _round_sig(x: np.ndarray, sig: int = 3) -> np.ndarray:
    return np.array([float(f"{v:.{sig - 1}e}") for v in x])


@dataclass(frozen=True, eq=False)
class TuneResult:
    """Outcome of :func:`tune`: the chosen gains, their metrics, straight-path linearisation and margins, the
    same for the start gains, and the search history."""

    cfg: Config
    gains: np.ndarray
    metrics: dict
    linearization: Linearization
    margins: Margins
    baseline_gains: np.ndarray
    baseline_metrics: dict
    baseline_linearization: Linearization
    baseline_margins: Margins
    history: GainEvaluation = field(repr=False)
    history_keys: np.ndarray = field(repr=False)
    settings: dict = field(default_factory=dict)
    filter_stats: dict = field(default_factory=dict)
    wall_time_s: float = 0.0
    start_passed_filter: bool = True

    @property
    def improved(self) -> bool:
        """Whether the search found gains other than the start (the start is itself a candidate)."""
        return not np.array_equal(np.asarray(self.gains), np.asarray(self.baseline_gains))

    def comparison(self) -> dict:
        """Per path: ``(start, tuned)`` RMSE_y (m) and status, for the plain statement of what changed."""
        return {p: dict(rmse_y_m=(self.baseline_metrics[p]["rmse_y_m"], m["rmse_y_m"]),
                        status=(self.baseline_metrics[p]["status"], m["status"])) for p, m in self.metrics.items()}

    @property
    def completed_all(self) -> bool:
        return all(m["status"] == "completed" for m in self.metrics.values())

    def config(self) -> Config:
        """The input configuration with the chosen gains."""
        return self.cfg.with_overrides(gains_to_overrides(self.gains))

    def to_toml(self) -> str:
        """A full configuration that ``--config`` accepts, with a provenance header."""
        s = self.settings
        worst = max((m["rmse_y_m"] for p, m in self.metrics.items() if p != "straight"), default=float("nan"))
        head = [f"# BS-RVH gains from `bsrvh tune` (seed {s.get('seed')}, budget {s.get('budget')}, N = {self.cfg.N}).",
                f"# Every path completed: {self.completed_all}; max RMSE_y over curved paths {worst:.4f} m; "
                f"straight-path decay rate {linear_summary(self.linearization)['decay_rate']:.4f} 1/s.", ""]
        return "\n".join(head) + self.config().to_toml()

    def to_dict(self) -> dict:
        names = gain_names(self.cfg.N)
        return dict(trailers=self.cfg.N, gains=dict(zip(names, map(float, self.gains))), metrics=self.metrics,
                    completed_all=self.completed_all, linear=linear_summary(self.linearization),
                    margins=self.margins.to_dict(),
                    baseline=dict(gains=dict(zip(names, map(float, self.baseline_gains))),
                                  metrics=self.baseline_metrics, linear=linear_summary(self.baseline_linearization),
                                  margins=self.baseline_margins.to_dict()),
                    settings=self.settings, filter=self.filter_stats, evaluated=int(self.history.cparams.shape[0]),
                    improved=self.improved, start_passed_filter=self.start_passed_filter,
                    comparison=self.comparison(), wall_time_s=self.wall_time_s)

    def plot(self, out_png: str | None = None):
        """Search history (max curved RMSE_y per evaluation, best so far) and the eigenvalues."""
        from analysis.plotting import _plt, savefig

        plt = _plt()
        fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
        k = self.history_keys
        ok = k[:, 0] == 0
        idx = np.arange(k.shape[0])
        a.semilogy(idx[ok], k[ok, 2], ".", ms=4, label="completed every path")
        a.plot(idx[~ok], np.full((~ok).sum(), np.nan), ".", color="0.6", label=f"failed ({(~ok).sum()})")
        best = np.minimum.accumulate(np.where(ok, k[:, 2], np.inf))
        a.semilogy(idx, np.where(np.isfinite(best), best, np.nan), "k-", lw=1, label="best so far")
        a.set_xlabel("evaluation")
        a.set_ylabel(f"{self.settings.get('rmse_stat', 'max')} RMSE_y, curved paths [m]")
        a.legend(fontsize=8)
        a.grid(True, alpha=0.3)
        for lin, lab, mk in ((self.baseline_linearization, "start gains", "x"), (self.linearization, "tuned", "o")):
            ev = lin.eigenvalues_ct
            b.plot(ev.real, ev.imag, mk, label=lab)
        b.axvline(0, color="k", lw=0.8)
        b.axvline(-self.settings.get("sigma", 0.0), color="r", lw=0.8, ls="--", label="-sigma")
        b.set_xlabel("Re lambda [1/s]")
        b.set_ylabel("Im lambda [1/s]")
        b.legend(fontsize=8)
        b.grid(True, alpha=0.3)
        fig.tight_layout()
        if out_png:
            savefig(fig, out_png)
        return fig


def tune(cfg: Config, settings: TuneSettings | None = None, paths: Sequence[str] = BUILTIN_PATHS,
         bounds: Mapping[str, tuple[float, float]] | None = None, client=None, eigenvalues: EigenFn | None = None,
         progress: bool = True, **overrides) -> TuneResult:
    """Search BS-RVH gains for ``cfg``'s vehicle (see the module docstring for the method).

    Parameters
    ----------
    cfg : Config
        Vehicle, limits, run settings; its gains are the baseline.
    settings : TuneSettings, optional
        Budget, seed, sigma, ranking and stages (:class:`analysis.config.methods.TuneSettings`); keyword
        ``overrides`` (``budget=300, seed=0``) replace single fields and are validated.
    paths : sequence of str
        Built-in paths of the criterion.
    bounds : mapping, optional
        ``{name: (lo, hi)}`` as :data:`DEFAULT_BOUNDS`; ``K_psi`` covers every trailer unless
        ``K_psi1``... are given.
    client : distributed.Client, optional
        Where to simulate; ``None`` runs in this process.
    eigenvalues : callable, optional
        ``gain row -> eigenvalues`` (1/s); default :class:`StraightPathFilter` of ``cfg`` (one model per run).
    progress : bool
        tqdm progress bar on stderr.
    """
    s = TuneSettings.with_overrides(settings, **overrides)
    budget, seed, sigma, rmse_stat, rmse_tol = s.budget, s.seed, s.sigma, s.rmse_stat, s.rmse_tol
    global_fraction, rounds, n_parents = s.global_fraction, s.rounds, s.n_parents
    from tqdm import tqdm

    t0 = time.perf_counter()
    straight = StraightPathFilter(cfg)  # the one model of this run
    eig = eigenvalues or straight
    box = _bounds_array(cfg.N, {**DEFAULT_BOUNDS, **(bounds or {})})
    rng = np.random.default_rng(seed)
    stats = dict(drawn=0, passed=0, sigma=sigma)

    def passes(row: np.ndarray) -> bool:
        stats["drawn"] += 1
        verdict, max_re = hurwitz_verdict(eig(row))  # a NaN eigenvalue is "undetermined": rejected
        ok = verdict == "stable" and max_re <= -sigma
        stats["passed"] += ok
        return ok

    bar = tqdm(total=budget + 2, desc="tune", unit="gain set", disable=not progress, leave=False)
    evals: list[GainEvaluation] = []

    def run(rows: np.ndarray) -> GainEvaluation:
        ev = sweep(cfg, rows, paths, client=client, progress=bar.update)
        evals.append(ev)
        return ev

    base = straight.model.gains
    base_ev = sweep(cfg, base[None, :], paths, client=client, progress=bar.update)
    start_ok = passes(base)
    if start_ok:  # the start is a candidate: the result is never ranked below it
        evals.append(base_ev)
    n_global = min(budget, max(1, math.ceil(global_fraction * budget)))
    rows, tries = [], 0
    while len(rows) < n_global and tries < 200 * budget:
        for r in _lhs(rng, max(16, 2 * n_global), box):
            tries += 1
            if passes(r):
                rows.append(r)
                if len(rows) == n_global:
                    break
    if rows:
        run(np.array(rows))
    spent = len(rows)
    step = 0.35
    for rnd in range(rounds):
        if spent >= budget or not evals:
            break
        hist = GainEvaluation.concat(evals)
        keys = score(hist, rmse_stat)
        parents = hist.cparams[rank(keys, rmse_tol)[:n_parents]]
        want = math.ceil((budget - spent) / (rounds - rnd))
        new, tries = [], 0
        while len(new) < want and tries < 200 * want:
            p = parents[len(new) % len(parents)]
            cand = np.exp(np.clip(np.log(p) + step * rng.standard_normal(p.size), box[0], box[1]))
            tries += 1
            if passes(cand):
                new.append(cand)
        if new:
            run(np.array(new))
            spent += len(new)
        step *= 0.5
    if not evals:
        raise ConfigError(f"tune: no gain set in the bounds passed the linear filter (sigma = {sigma} 1/s); "
                          f"widen the bounds or lower sigma")
    hist = GainEvaluation.concat(evals)
    keys = score(hist, rmse_stat)
    b = int(rank(keys, rmse_tol)[0])
    best = hist.cparams[b]
    rounded = _round_sig(best)
    best_row = hist.row(b)
    if passes(rounded):  # keep the readable rounded gains if they fail no more paths and stay in the RMSE band
        rev = sweep(cfg, rounded[None, :], paths, client=client, progress=bar.update)
        rk = score(rev, rmse_stat)[0]
        if rk[0] <= keys[b, 0] and rk[1] <= keys[b, 1] and rk[2] <= keys[b, 2] * (1.0 + rmse_tol):
            best, best_row = rounded, rev.row(0)
    bar.close()
    settings = dict(seed=int(seed), budget=int(budget), paths=list(paths), sigma=sigma, rmse_stat=rmse_stat,
                    rmse_tol=rmse_tol, global_fraction=global_fraction, rounds=rounds, n_parents=n_parents,
                    bounds={n: [float(math.exp(box[0, k])), float(math.exp(box[1, k]))]
                            for k, n in enumerate(gain_names(cfg.N))},
                    linear_filter=getattr(eig, "__name__", type(eig).__name__))
    best = np.asarray(best, dtype=np.float64)
    lin, base_lin = straight.linearization(best), straight.linearization(None)
    return TuneResult(cfg=cfg, gains=best, metrics=best_row, linearization=lin, margins=margins(lin),
                      baseline_gains=base, baseline_metrics=base_ev.row(0), baseline_linearization=base_lin,
                      baseline_margins=margins(base_lin), history=hist, history_keys=keys, settings=settings,
                      filter_stats=stats, wall_time_s=time.perf_counter() - t0, start_passed_filter=start_ok)


def tune_on_cluster(cfg: Config, address: str | None = None, n_workers: int = 2, processes: bool | None = None,
                    **kw) -> TuneResult:
    """:func:`tune` on a local Dask cluster (``address=None``), an existing one, or in-process (``"off"``).

    ``processes`` as in :func:`analysis.studies.sweep.dask_client` (default: threads when numba allows).
    """
    from analysis.studies.sweep import evaluate_gains

    if address not in (None, "local", "off"):
        with dask_client(address, n_workers=n_workers) as client:
            return tune(cfg, client=client, **kw)
    evaluate_gains(cfg, gain_vector(cfg)[None, :], ("straight",))  # loads the compiled code, starts numba's threads
    with dask_client(address, n_workers=n_workers, processes=processes) as client:
        return tune(cfg, client=client, **kw)
