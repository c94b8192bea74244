"""An open benchmark for reverse multi-trailer path tracking (#19): controllers ranked on many paths under the same
conditions.

Every controller of :data:`analysis.model.controllers.CONTROLLERS` that is named runs in the one simulator on every
path of a suite (and ``nmpc``, :mod:`analysis.studies.nmpc`, on the simulator's kernel stepped from Python): ``random100`` (:mod:`analysis.config.path_suite`, seeded, feasible for N = 2 and 3) or
``builtin`` (the paper's four paths). A factor (:data:`FACTORS`) applies one disturbance of #13 to every run.
The per-run metrics (status, RMSE_y, |psi|max, steering effort, the share of rate-limited steps, compute time per
step) are aggregated per controller into the leaderboard. ``bsrvh-ff`` runs the shipped robust gains
(``analysis/data/robust_n<N>.toml``), every other controller the configuration's.

Examples
--------
>>> from analysis.config.params import load_config
>>> res = benchmark(load_config(), ["bsrvh", "lqr"], suite="builtin", paths=["circular"])
>>> sorted(res.leaderboard), res.leaderboard["lqr"]["success_rate"]
(['bsrvh', 'lqr'], 1.0)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from analysis.config.params import Config, load_config
from analysis.errors import ConfigError

__all__ = ["FACTORS", "BenchmarkResult", "benchmark", "suite_paths"]

#: Disturbances a benchmark can apply to every run (the #13 options), as configuration overrides.
FACTORS = {
    "none": ("no disturbance", lambda cfg: {}),
    "noise": ("sensing noise: 0.5 deg on headings and hitch angles, 2 cm on position (seeded)",
              lambda cfg: {"sensing": {"noise_heading_deg": 0.5, "noise_hitch_deg": 0.5, "noise_pos_m": 0.02}}),
    "delay": ("steering delay 0.2 s", lambda cfg: {"actuator": {"steering_delay_s": 0.2}}),
    "offset": ("every hitch 0.1 m behind its axle (the laws stay on-axle)",
               lambda cfg: {"vehicle": {"hitch_offsets_m": [0.1] * cfg.N}}),
    "speed": ("25 % faster reversing", lambda cfg: {"run": {"v0_m_s": 1.25 * cfg.run.v0_m_s}}),
}
#: The built-in suite.
BUILTIN = ("straight", "s-curve", "circular", "figure-eight")


def suite_paths(suite: str, cfg: Config, count: int = 100, seed: int = 0):
    """``(paths, manifest)`` of a suite: ``"builtin"`` or ``"random<K>"`` (K paths, default ``random100``)."""
    from analysis.config.path_suite import random_suite
    from analysis.config.paths import builtin_path

    if suite == "builtin":
        return [builtin_path(p, cfg.run.path_ds_m) for p in BUILTIN], dict(suite="builtin", paths=list(BUILTIN))
    if suite.startswith("random"):
        tail = suite[len("random"):]
        n = int(tail) if tail.isdigit() else count
        s = random_suite(n, seed=seed, ds=cfg.run.path_ds_m)
        return s.paths, s.manifest
    raise ConfigError(f"--suite {suite!r}: choose builtin or random100 (random<K>, K paths)")


def _config_for(cfg: Config, controller: str) -> Config:
    """The configuration a controller runs with: the shipped robust gains for ``bsrvh-ff``."""
    if controller != "bsrvh-ff":
        return cfg
    from analysis.data import robust_config_path

    if cfg.N not in (2, 3):
        return cfg.with_overrides({"bsrvh": {"feedforward": True}})
    robust = load_config(robust_config_path(cfg.N))
    return cfg.with_overrides({"bsrvh": robust.to_dict()["bsrvh"]})


def _run_row(cfg: Config, path, controller: str) -> dict:
    from analysis.sim.simulate import simulate

    if controller == "nmpc":
        from analysis.studies.nmpc import run_nmpc

        return run_nmpc(cfg, path)

    t0 = time.perf_counter()
    r = simulate(cfg, path, controller=controller)
    wall = time.perf_counter() - t0
    m = r.metrics
    d = np.asarray(r.delta, dtype=float)
    steps = max(int(m.steps), 1)
    step_max = math.radians(cfg.limits.delta_rate_max_deg_s) * cfg.run.dt_s
    dd = np.abs(np.diff(d)) if d.size > 1 else np.zeros(1)
    return dict(status=m.status, rmse_y_m=float(m.rmse_y_m), psi_max_deg=float(max(m.psi_max_deg)),
                completion_pct=float(m.completion_pct), effort_rad=float(dd.sum()),
                rate_limited_share=float(np.mean(dd >= step_max * (1 - 1e-9))), us_per_step=1e6 * wall / steps)


@dataclass
class BenchmarkResult:
    """Per-path results and the leaderboard of one benchmark.

    Attributes
    ----------
    suite, factor : str
    trailers : int
    controllers : list of str
    paths : list of dict
        ``{name, results: {controller: {status, rmse_y_m, psi_max_deg, completion_pct, effort_rad,
        rate_limited_share, us_per_step}}}``.
    leaderboard : dict
        Per controller: ``success_rate``, ``rmse_median_m`` and ``rmse_p95_m`` (completed runs), ``psi_max_p95_deg``,
        ``effort`` (median steering travel, rad), ``rate_limited_share`` (mean), ``us_per_step`` (median).
    manifest : dict
        The suite's manifest (random suites regenerate from it).
    """

    suite: str
    factor: str
    trailers: int
    controllers: list
    paths: list
    leaderboard: dict
    manifest: dict
    wall_time_s: float = 0.0
    notes: list = field(default_factory=list)

    def to_dict(self) -> dict:
        from analysis.outputs import jsonable

        return jsonable(dict(suite=self.suite, factor=self.factor, factor_text=FACTORS[self.factor][0],
                             trailers=self.trailers, controllers=self.leaderboard, paths=self.paths,
                             manifest=self.manifest, wall_time_s=self.wall_time_s, notes=self.notes))

    def to_text(self) -> str:
        lines = [f"benchmark {self.suite}, N = {self.trailers}, factor {self.factor} ({FACTORS[self.factor][0]}): "
                 f"{len(self.paths)} paths, {self.wall_time_s:.1f} s",
                 f"  {'controller':<10} {'success':>8} {'RMSE med':>10} {'RMSE p95':>10} {'|psi| p95':>10} "
                 f"{'effort':>8} {'rate-lim':>9} {'us/step':>8}"]
        for c in sorted(self.leaderboard, key=lambda c: (-self.leaderboard[c]["success_rate"],
                                                         self.leaderboard[c]["rmse_median_m"] or math.inf)):
            b = self.leaderboard[c]
            f = lambda v, s: format("-", ">" + s.split(".")[0]) if v is None else format(v, s)  # noqa: E731
            lines.append(f"  {c:<10} {100 * b['success_rate']:7.1f}% {f(b['rmse_median_m'], '10.4f')} "
                         f"{f(b['rmse_p95_m'], '10.4f')} {f(b['psi_max_p95_deg'], '10.2f')} {b['effort']:8.3f} "
                         f"{100 * b['rate_limited_share']:8.1f}% {b['us_per_step']:8.2f}")
        b = self.leaderboard.get("nmpc")
        if b is not None and "solves" in b:
            lines.append(f"  nmpc: {b['paths_run']} paths, {b['solves']} solves, {b['failed_solves']} failed (previous "
                         f"plan shifted); solve time median {b['solve_ms_median']:.1f} ms, p95 {b['solve_ms_p95']:.1f} ms, "
                         f"max {b['solve_ms_max']:.0f} ms")
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)

    def plot(self):
        """Success rate bars, RMSE_y box plots (completed runs) and the worst path per controller."""
        import matplotlib.pyplot as plt

        ctrls = list(self.leaderboard)
        colours = ["#0072B2", "#E69F00", "#009E73", "#D55E00", "#CC79A7", "#56B4E9", "#F0E442"]
        fig, ax = plt.subplots(1, 3, figsize=(15, 4.6), layout="constrained")
        # a subsampled controller (nmpc) says over how many paths its bar and box are
        ran = {c: sum(p["results"][c] is not None for p in self.paths) for c in ctrls}
        labels = [c if ran[c] == len(self.paths) else f"{c}\n({ran[c]} paths)" for c in ctrls]
        ax[0].bar(labels, [100 * self.leaderboard[c]["success_rate"] for c in ctrls],
                  color=colours[:len(ctrls)])
        ax[0].set_ylabel("completed [%]")
        ax[0].set_ylim(0, 105)
        ax[0].set_title(f"success rate, {self.suite}, N = {self.trailers}, {self.factor}")
        # floored at 1e-3 mm: a path the chain starts on and never leaves (the straight line) has RMSE ~1e-12 m,
        # which would stretch the log axis over ten decades
        data = [[max(1e3 * p["results"][c]["rmse_y_m"], 1e-3) for p in self.paths
                 if p["results"][c] is not None and p["results"][c]["status"] == "completed"] for c in ctrls]
        ax[1].boxplot([d if d else [np.nan] for d in data], tick_labels=labels)
        ax[1].set_yscale("log")
        ax[1].set_ylabel("RMSE_y of completed runs [mm] (floor 1e-3)")
        ax[1].set_title("tracking error")
        worst = {}
        for c in ctrls:
            ran = [p for p in self.paths if p["results"][c] is not None]
            worst[c] = max(ran, key=lambda p: (p["results"][c]["status"] != "completed",
                                               p["results"][c]["rmse_y_m"]))["name"]
        shown = set()
        for k, c in enumerate(ctrls):
            name = worst[c]
            if name in shown:
                continue
            shown.add(name)
            xy = self._xy.get(name)
            if xy is not None:
                ax[2].plot(xy[0], xy[1], color=colours[k % len(colours)], lw=1.2,
                           label=f"{name} (worst for {', '.join(x for x in ctrls if worst[x] == name)})")
        ax[2].set_aspect("equal", adjustable="datalim")
        ax[2].set_title("the worst path per controller")
        ax[2].legend(fontsize=7)
        return fig

    _xy: dict = field(default_factory=dict, repr=False)


def _aggregate(rows: list[dict]) -> dict:
    rows = [r for r in rows if r is not None]  # paths a subsampled controller (NMPC) did not run
    ok = [r for r in rows if r["status"] == "completed"]
    rm = np.array([r["rmse_y_m"] for r in ok])
    extra = {}
    if rows and "solves" in rows[0]:  # NMPC: the solve-time distribution and the failed solves
        extra = dict(paths_run=len(rows), solves=int(sum(r["solves"] for r in rows)),
                     failed_solves=int(sum(r["failures"] for r in rows)),
                     solve_ms_median=float(np.median([r["solve_ms_median"] for r in rows])),
                     solve_ms_p95=float(max(r["solve_ms_p95"] for r in rows)),
                     solve_ms_max=float(max(r["solve_ms_max"] for r in rows)))
    return dict(**extra, success_rate=len(ok) / max(len(rows), 1),
                rmse_median_m=float(np.median(rm)) if rm.size else None,
                rmse_p95_m=float(np.percentile(rm, 95)) if rm.size else None,
                psi_max_p95_deg=float(np.percentile([r["psi_max_deg"] for r in rows], 95)),
                effort=float(np.median([r["effort_rad"] for r in rows])),
                rate_limited_share=float(np.mean([r["rate_limited_share"] for r in rows])),
                us_per_step=float(np.median([r["us_per_step"] for r in rows])))


def _run_group(cfgs: dict, path, names: tuple) -> dict:
    """The rows of ``names`` on one path (one Dask task)."""
    return {c: _run_row(cfgs[c], path, c) for c in names}


def benchmark(cfg: Config, controllers: list[str], suite: str = "random100", factor: str = "none", seed: int = 0,
              paths: list[str] | None = None, progress=None, nmpc_paths: int | None = None,
              client=None) -> BenchmarkResult:
    """Run ``controllers`` on every path of ``suite`` under ``factor`` (module docstring).

    Parameters
    ----------
    cfg : Config
    controllers : list of str
        Names from :data:`analysis.model.controllers.CONTROLLERS`.
    suite : str
        ``builtin`` or ``random100`` (``random<K>``).
    factor : str
        One of :data:`FACTORS`.
    seed : int
        Seed of the random suite.
    paths : list of str, optional
        Keep only these path names of the suite.
    progress : callable, optional
        Called with ``(done, total)``.
    nmpc_paths : int, optional
        Run ``nmpc`` on the first this many paths only (default: all of ``builtin``, 10 of a random suite; one
        NMPC run costs 1-3 min at N = 2 and up to 15 at N = 3); the leaderboard says how many.
    client : distributed.Client, optional
        Run on this Dask cluster: one task per path for the compiled controllers and one per NMPC run (submitted
        first, the longest). The first path runs in this process first, so that the workers load the compiled
        code from numba's disk cache instead of each compiling it. ``None``: in this process, in order. The rows
        are the same either way (every run is deterministic; the noise is seeded per run); ``us_per_step`` is
        measured on whichever core ran it.
    """
    from analysis.model.controllers import controller_spec

    if factor not in FACTORS:
        raise ConfigError(f"--factor {factor!r}: choose one of {', '.join(FACTORS)}")
    names = ["nmpc" if c.lower() == "nmpc" else controller_spec(c).name for c in controllers]
    if not names:
        raise ConfigError("--controllers: name at least one controller")
    t0 = time.perf_counter()
    run_cfg = cfg.with_overrides(FACTORS[factor][1](cfg))
    cfgs = {c: _config_for(run_cfg, c) for c in names}
    compiled = tuple(c for c in names if c != "nmpc")
    from analysis import simulator_compiled

    warm = []
    if client is not None and compiled and simulator_compiled():
        # the workers load the compiled loops and build the laws' tables while this process draws the suite
        from analysis.config.paths import builtin_path

        straight = builtin_path("straight", cfg.run.path_ds_m)
        warm = [client.submit(_run_group, cfgs, straight, compiled, workers=[w], pure=False)
                for w in client.scheduler_info()["workers"]]
    plist, manifest = suite_paths(suite, cfg, seed=seed)
    if paths:
        plist = [p for p in plist if p.name in paths]
        if not plist:
            raise ConfigError(f"--paths {paths}: none of them is in the suite {suite}")
    k_nmpc = len(plist) if suite == "builtin" else 10
    k_nmpc = min(len(plist), k_nmpc if nmpc_paths is None else nmpc_paths)
    groups = [(i, ("nmpc",)) for i in range(k_nmpc) if "nmpc" in names] + [(i, compiled) for i in range(len(plist))
                                                                           if compiled]
    rows: list[dict] = [dict() for _ in plist]
    total, done = sum(len(g) for _, g in groups), 0

    def collect(i: int, got: dict) -> None:
        nonlocal done
        rows[i].update(got)
        done += len(got)
        if progress is not None:
            progress(done, total)

    if client is None:
        for i, g in sorted(groups):
            collect(i, _run_group(cfgs, plist[i], g))
    else:
        from distributed import as_completed

        if compiled and not warm:  # compile here once: the workers then load the disk cache
            collect(0, _run_group(cfgs, plist[0], compiled))
            groups.remove((0, compiled))
        futures = {client.submit(_run_group, cfgs, plist[i], g, pure=False): i for i, g in groups}
        for fut in as_completed(futures):
            collect(futures[fut], fut.result())
        client.gather(warm)  # a failure there is a failure of the run
    out = [dict(name=p.name, results={c: rows[i].get(c) for c in names}) for i, p in enumerate(plist)]
    board = {c: _aggregate([p["results"][c] for p in out]) for c in names}
    res = BenchmarkResult(suite=suite, factor=factor, trailers=cfg.N, controllers=names, paths=out,
                          leaderboard=board, manifest=manifest, wall_time_s=round(time.perf_counter() - t0, 2))
    res._xy = {p.name: (np.asarray(p.x), np.asarray(p.y)) for p in plist}
    if "nmpc" in names and k_nmpc < len(plist):
        res.notes.append(f"nmpc ran on the first {k_nmpc} of the {len(plist)} paths "
                         "(subsampled: one NMPC run costs minutes)")
    return res
