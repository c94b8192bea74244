"""Seeded BS-RVH gain search: a linear filter, then batched simulation on every built-in path.

Method (``docs/three_trailers.md`` has the measurements):

1. **Space.** ``K_ct`` (1/s), ``K_soft`` (m/s), ``K_head`` (1/s), ``K_psi1..K_psiN`` (1/s), searched in
   log-space within :data:`DEFAULT_BOUNDS` (or the caller's bounds).
2. **Cheap filter.** The closed loop linearised about the straight-path equilibrium (central finite
   differences of the compiled kinematics and :func:`analysis.model.controllers.bsrvh.bsrvh_law`, error
   state ``(y_0, theta_0..theta_N)``, ``N + 2`` eigenvalues) must be Hurwitz with a margin:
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
   configuration.

``budget`` counts simulated gain sets (each on every path); filter evaluations are not counted.
Everything random comes from ``numpy.random.default_rng(seed)`` on the client, and results are
placed by row, so the same seed gives the same gains whatever the cluster.

Examples
--------
>>> from analysis.config.params import load_config
>>> lam = straight_eigenvalues(load_config(), None)
>>> [round(float(x), 3) for x in sorted(lam.real)]
[-0.894, -0.894, -0.026, -0.026]
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import numpy as np

from analysis.config.params import Config

from analysis.errors import ConfigError
from analysis.config.paths import BUILTIN_PATHS
from analysis.studies.sweep import GainEvaluation, dask_client, gain_names, gains_to_overrides, sweep

__all__ = ["DEFAULT_BOUNDS", "TuneResult", "closed_loop_eigenvalues", "linear_margins", "rank", "score",
           "straight_eigenvalues", "straight_linearization", "tune"]

#: Default search box per gain (lo, hi); K_psi entries apply to every trailer. Units 1/s, K_soft m/s.
DEFAULT_BOUNDS: dict[str, tuple[float, float]] = {"K_ct": (0.05, 5.0), "K_soft": (0.05, 5.0),
                                                  "K_head": (0.05, 5.0), "K_psi": (0.1, 10.0)}

EigenFn = Callable[[Config, np.ndarray | None], np.ndarray]


# --------------------------------------------------------------------------- linear filter


def _vectors(cfg: Config):
    import math as m

    L = np.array([cfg.vehicle.L0_m, *cfg.vehicle.L_m], dtype=np.float64)
    spm = np.array([0.0, *np.sin(np.radians(cfg.limits.psi_cmd_max_deg))])
    return L, spm, m.tan(m.radians(cfg.limits.delta_max_deg))


def _rates(q: np.ndarray, delta: float | None, cp: np.ndarray, cfg: Config) -> tuple[np.ndarray, float]:
    """``(y_0', theta_0'..theta_N')`` on the straight path along +x and the steering used (rad).

    ``q = (y_0, theta_0..theta_N)``; ``x_0`` drops out (translation along the path). ``delta=None``
    closes the loop with the BS-RVH command (its saturations are inactive near the equilibrium).
    """
    from analysis.model.controllers.bsrvh import bsrvh_law
    from analysis.model.kernel import chain_geometry, heading_rates

    L, spm, tdm = _vectors(cfg)
    n = L.shape[0] - 1
    v0 = cfg.run.v0_m_s
    state = np.concatenate([[0.0], q])
    pos, vel, trig = np.empty((n + 1, 2)), np.empty(n + 1), np.empty((n + 1, 2))
    chain_geometry(state, L, v0, pos, vel, trig)
    if delta is None:
        # reference point: the projection of the last axle on the line y = 0, tangent heading 0
        delta = bsrvh_law(cp, state, pos, vel, pos[n, 0], 0.0, 0.0, v0, L, bool(cfg.run.reverse), spm, tdm,
                          np.zeros(3), np.zeros((5, n + 1)))
    out = np.empty(n + 1)
    heading_rates(L, v0, float(delta), vel, trig, out)
    return np.concatenate([[v0 * trig[0, 1]], out]), float(delta)


def straight_linearization(cfg: Config, cparams: np.ndarray | None = None, h: float = 1e-8) -> dict:
    """Jacobians about the straight-path equilibrium, by central differences (step ``h`` m / rad).

    The step is small because the cascade is high-gain: at N = 3 and v0 = -0.25 m/s the steering
    row reaches ~1e4 rad/rad, so the truncation error ``h^2 G^3`` of a 1e-6 step already moves the
    eigenvalues by 1e-3 (1e-8: below 1e-6; tests/test_tune.py checks ``A + B K = J``).

    Returns
    -------
    dict
        ``A`` open loop (steering as input), ``B`` steering input column, ``K`` the BS-RVH row
        ``d delta_cmd / d q`` and ``J`` the closed loop, all for ``q = (y_0, theta_0..theta_N)``.
    """
    from analysis.model.controllers.bsrvh import pack_bsrvh

    cp = pack_bsrvh(cfg) if cparams is None else np.asarray(cparams, dtype=np.float64)
    n = cfg.N
    th = math.pi if cfg.run.reverse else 0.0
    q0 = np.array([0.0] + [th] * (n + 1))
    m = n + 2
    A, J, K = np.empty((m, m)), np.empty((m, m)), np.empty(m)
    for k in range(m):
        e = np.zeros(m)
        e[k] = h
        fp, dp = _rates(q0 + e, None, cp, cfg)
        fm, dm = _rates(q0 - e, None, cp, cfg)
        J[:, k] = (fp - fm) / (2 * h)
        K[k] = (dp - dm) / (2 * h)
        A[:, k] = (_rates(q0 + e, 0.0, cp, cfg)[0] - _rates(q0 - e, 0.0, cp, cfg)[0]) / (2 * h)
    B = (_rates(q0, h, cp, cfg)[0] - _rates(q0, -h, cp, cfg)[0]) / (2 * h)
    return dict(A=A, B=B, K=K, J=J)


def straight_eigenvalues(cfg: Config, cparams: np.ndarray | None = None) -> np.ndarray:
    """Closed-loop eigenvalues (1/s) about the straight-path equilibrium (``N + 2`` of them)."""
    return np.linalg.eigvals(straight_linearization(cfg, cparams)["J"])


def _issue4_eigenvalues() -> EigenFn | None:
    """The issue-4 linear analysis, if it has landed with a usable entry point (else ``None``)."""
    try:
        from analysis.linear.linearize import linearize
    except ImportError:  # pragma: no cover - issue 4 has landed
        return None

    def eig(cfg: Config, cparams: np.ndarray | None = None) -> np.ndarray:
        if cparams is not None:
            cp = np.asarray(cparams, dtype=float)
            cfg = cfg.with_overrides({"bsrvh": {"K_ct": float(cp[0]), "K_soft": float(cp[1]), "K_head": float(cp[2]),
                                                "K_psi": [float(v) for v in cp[3:]]}})
        return linearize(cfg, 0.0).eigenvalues_ct

    return eig


def closed_loop_eigenvalues(cfg: Config, cparams: np.ndarray | None = None) -> np.ndarray:
    """Default linear filter: issue 4's analysis when available, else :func:`straight_eigenvalues`."""
    fn = _issue4_eigenvalues()
    return fn(cfg, cparams) if fn is not None else straight_eigenvalues(cfg, cparams)


def linear_margins(cfg: Config, cparams: np.ndarray | None = None) -> dict:
    """Stability margins of the straight-path loop broken at the steering input.

    Returns a dict with ``eigenvalues`` ([re, im] pairs, 1/s), ``decay_rate`` ``-max Re lambda``
    (1/s), ``min_damping`` (-), ``gain_margin_interval`` ``[k_lo, k_hi]``: the loop gain factors on
    the steering command between which the closed loop stays Hurwitz (exact eigenvalue scan,
    ``None`` end where unbounded up to 1e3 / down to 1e-3), and ``phase_margin_deg``,
    ``gain_crossover_rad_s``, ``stability_margin`` (min |1 + L(jw)|) from python-control.
    """
    lin = straight_linearization(cfg, cparams)
    A, B, K = lin["A"], lin["B"], lin["K"]
    lam = np.linalg.eigvals(lin["J"])
    wn = np.abs(lam)
    zeta = np.where(wn > 1e-12, -lam.real / np.maximum(wn, 1e-300), 1.0)
    stable = lambda k: np.max(np.linalg.eigvals(A + k * np.outer(B, K)).real) < 0  # noqa: E731

    def edge(ks: np.ndarray) -> float | None:
        """First loop-gain factor along ``ks`` (moving away from 1) where stability is lost, bisected."""
        good = 1.0
        for k in ks:
            if not stable(k):
                bad = k
                for _ in range(40):  # bisection in log-space between the last stable and first unstable
                    mid = math.sqrt(good * bad)
                    good, bad = (mid, bad) if stable(mid) else (good, mid)
                return math.sqrt(good * bad)
            good = k
        return None

    ok = bool(stable(1.0))
    gm = [edge(np.geomspace(1.0, 1e-3, 61)[1:]), edge(np.geomspace(1.0, 1e3, 61)[1:])] if ok else [None, None]
    out = dict(eigenvalues=[[float(x.real), float(x.imag)] for x in sorted(lam, key=lambda z: (z.real, z.imag))],
               decay_rate=float(-lam.real.max()), min_damping=float(zeta.min()), gain_margin_interval=gm,
               phase_margin_deg=None, gain_crossover_rad_s=None, stability_margin=None)
    try:
        import control

        sys = control.ss(A, B.reshape(-1, 1), -K.reshape(1, -1), 0.0)
        _gm, pm, sm, _wpc, wgc, _wms = control.stability_margins(sys)
        out.update(phase_margin_deg=float(pm) if np.isfinite(pm) else None,
                   gain_crossover_rad_s=float(wgc) if np.isfinite(wgc) else None,
                   stability_margin=float(sm) if np.isfinite(sm) else None)
    except Exception:  # python-control missing or margins undefined: keep the exact eigenvalue results
        pass
    return out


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
    """Outcome of :func:`tune`: the chosen gains, their metrics and linear margins, the baseline, the history."""

    cfg: Config
    gains: np.ndarray
    metrics: dict
    margins: dict
    baseline_gains: np.ndarray
    baseline_metrics: dict
    baseline_margins: dict
    history: GainEvaluation = field(repr=False)
    history_keys: np.ndarray = field(repr=False)
    settings: dict = field(default_factory=dict)
    filter_stats: dict = field(default_factory=dict)
    wall_time_s: float = 0.0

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
                f"straight-path decay rate {self.margins['decay_rate']:.4f} 1/s.", ""]
        return "\n".join(head) + self.config().to_toml()

    def to_dict(self) -> dict:
        names = gain_names(self.cfg.N)
        return dict(trailers=self.cfg.N, gains=dict(zip(names, map(float, self.gains))), metrics=self.metrics,
                    completed_all=self.completed_all, margins=self.margins,
                    baseline=dict(gains=dict(zip(names, map(float, self.baseline_gains))),
                                  metrics=self.baseline_metrics, margins=self.baseline_margins),
                    settings=self.settings, filter=self.filter_stats, evaluated=int(self.history.cparams.shape[0]),
                    wall_time_s=self.wall_time_s)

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
        for m, lab, mk in ((self.baseline_margins, "start gains", "x"), (self.margins, "tuned", "o")):
            ev = np.array(m["eigenvalues"])
            b.plot(ev[:, 0], ev[:, 1], mk, label=lab)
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


def tune(cfg: Config, budget: int = 200, seed: int = 0, paths: Sequence[str] = BUILTIN_PATHS,
         bounds: Mapping[str, tuple[float, float]] | None = None, sigma: float = 0.02, rmse_stat: str = "max",
         rmse_tol: float = 0.01, global_fraction: float = 0.6, rounds: int = 4, n_parents: int = 4,
         client=None, eigenvalues: EigenFn | None = None, progress: bool = True) -> TuneResult:
    """Search BS-RVH gains for ``cfg``'s vehicle (see the module docstring for the method).

    Parameters
    ----------
    cfg : Config
        Vehicle, limits, run settings; its gains are the baseline.
    budget : int
        Gain sets to simulate (each on every path), >= 1.
    seed : int
        Seed of every random draw.
    paths : sequence of str
        Built-in paths of the criterion.
    bounds : mapping, optional
        ``{name: (lo, hi)}`` as :data:`DEFAULT_BOUNDS`; ``K_psi`` covers every trailer unless
        ``K_psi1``... are given.
    sigma : float
        Required linear decay rate, 1/s: ``max Re lambda <= -sigma``.
    rmse_stat : {"max", "mean"}
        Aggregate of RMSE_y over the curved paths.
    rmse_tol : float
        Relative RMSE band within which the smaller max |psi| wins.
    client : distributed.Client, optional
        Where to simulate; ``None`` runs in this process.
    eigenvalues : callable, optional
        ``(cfg, cparams) -> eigenvalues``; default :func:`closed_loop_eigenvalues`.
    progress : bool
        tqdm progress bar on stderr.
    """
    if isinstance(budget, bool) or not isinstance(budget, (int, np.integer)) or budget < 1:
        raise ConfigError(f"--budget {budget!r}: must be a positive integer (gain sets to simulate)")
    if rmse_stat not in ("max", "mean"):
        raise ConfigError(f"rmse_stat {rmse_stat!r}: choose max or mean")
    if not (math.isfinite(sigma) and sigma >= 0):
        raise ConfigError(f"sigma = {sigma!r}: must be a finite number >= 0 (1/s)")
    from tqdm import tqdm

    from analysis.model.controllers.bsrvh import pack_bsrvh

    t0 = time.perf_counter()
    eig = eigenvalues or closed_loop_eigenvalues
    box = _bounds_array(cfg.N, {**DEFAULT_BOUNDS, **(bounds or {})})
    rng = np.random.default_rng(seed)
    stats = dict(drawn=0, passed=0, sigma=sigma)

    def passes(row: np.ndarray) -> bool:
        stats["drawn"] += 1
        lam = eig(cfg, row)
        ok = bool(np.all(np.isfinite(lam)) and lam.real.max() <= -sigma)
        stats["passed"] += ok
        return ok

    bar = tqdm(total=budget + 2, desc="tune", unit="gain set", disable=not progress, leave=False)
    evals: list[GainEvaluation] = []

    def run(rows: np.ndarray) -> GainEvaluation:
        ev = sweep(cfg, rows, paths, client=client, progress=bar.update)
        evals.append(ev)
        return ev

    base = pack_bsrvh(cfg)
    base_ev = sweep(cfg, base[None, :], paths, client=client, progress=bar.update)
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
                    linear_filter=getattr(eig, "__name__", str(eig)))
    return TuneResult(cfg=cfg, gains=np.asarray(best, dtype=np.float64), metrics=best_row,
                      margins=linear_margins(cfg, best), baseline_gains=base, baseline_metrics=base_ev.row(0),
                      baseline_margins=linear_margins(cfg, base), history=hist, history_keys=keys, settings=settings,
                      filter_stats=stats, wall_time_s=time.perf_counter() - t0)


def tune_on_cluster(cfg: Config, address: str | None = None, n_workers: int = 2, processes: bool | None = None,
                    **kw) -> TuneResult:
    """:func:`tune` on a local Dask cluster (``address=None``), an existing one, or in-process (``"off"``).

    ``processes`` as in :func:`analysis.studies.sweep.dask_client` (default: threads when numba allows).
    """
    from analysis.model.controllers.bsrvh import pack_bsrvh
    from analysis.studies.sweep import evaluate_gains

    if address not in (None, "local", "off"):
        with dask_client(address, n_workers=n_workers) as client:
            return tune(cfg, client=client, **kw)
    evaluate_gains(cfg, pack_bsrvh(cfg)[None, :], ("straight",))  # loads the compiled code, starts numba's threads
    with dask_client(address, n_workers=n_workers, processes=processes) as client:
        return tune(cfg, client=client, **kw)
