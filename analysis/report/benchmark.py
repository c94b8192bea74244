"""Report section: the benchmark leaderboard (#19) on the seeded ``random100`` suite and the built-in paths.

Built from :class:`analysis.studies.benchmark.BenchmarkResult` objects, recomputed at every build for each
configured N in (2, 3), without a disturbance (``bsrvh benchmark --factor`` applies one; docs/benchmark.md).
"""

from __future__ import annotations

from analysis.report.context import Context, Section, omitted, length_text

__all__ = ["REPORT_CONTROLLERS", "benchmark_section"]

#: The controllers ranked in the report. The NMPC (``bsrvh benchmark --controllers nmpc``) is left out: about 25 ms per
#: solve makes its 100-path run take hours (docs/benchmark.md).
REPORT_CONTROLLERS = ("bsrvh", "bsrvh-ff", "curv", "dse", "lqr")


def _pct(x) -> str:
    return f"{100 * x:.0f} %"


def benchmark_section(ctx: Context) -> Section:
    """Leaderboard tables and one figure per N and suite."""
    from analysis.studies.benchmark import benchmark

    title = "Benchmark: every controller on 100 seeded random paths and on the built-in paths"
    ns = [n for n in (2, 3) if n in ctx.cfgs]
    if not ns:
        return omitted("benchmark", title,
                       "The report ranks N = 2 and N = 3 only; run `bsrvh benchmark --trailers N`.")
    sec = Section("benchmark", title)
    sec.text("random100: 100 curvature-continuous paths (lines, clothoids, arcs; analysis/config/path_suite.py, seed 0), "
             "each feasible for N = 2 and N = 3 by the feasibility checker; builtin: the paper's four paths. Every "
             "controller runs in the one simulator under the same conditions; bsrvh-ff runs the shipped robust gains, "
             "LQR is gain-scheduled on the path curvature from the one model's linearisation. RMSE over completed "
             "runs; effort is the median steering travel sum |delta(k) - delta(k-1)| (rad); compute time per "
             "simulated step includes the controller and the simulator.")
    data = {}
    for n in ns:
        for suite in ("random100", "builtin"):
            ctx.progress(f"benchmark: N = {n}, {suite}")
            res = benchmark(ctx.cfgs[n], list(REPORT_CONTROLLERS), suite=suite)
            rows = []
            for c, b in sorted(res.leaderboard.items(), key=lambda kv: (-kv[1]["success_rate"],
                                                                         kv[1]["rmse_median_m"] or 1e9)):
                rows.append([c, _pct(b["success_rate"]), length_text(b["rmse_median_m"]), length_text(b["rmse_p95_m"]),
                             f"{b['psi_max_p95_deg']:.1f}", f"{b['effort']:.3g}", _pct(b["rate_limited_share"]),
                             f"{b['us_per_step']:.2f}"])
            sec.table(["controller", "completed", "RMSE_y median [mm]", "RMSE_y p95 [mm]", "|psi|max p95 [deg]",
                       "steering effort [rad]", "rate-limited steps", "us per step"], rows,
                      f"N = {n}, suite {suite} ({len(res.paths)} paths), no disturbance; {res.wall_time_s:.0f} s.")
            if suite == "random100":
                sec.figure(ctx.fig(res.plot(), f"benchmark_{suite}_N{n}.png"),
                           f"N = {n}, {suite}: share of paths completed, RMSE_y of the completed runs, and the path "
                           "on which each controller did worst.")
            data[f"N{n}_{suite}"] = res.to_dict()
    sec.data = data
    ctx.results["benchmark"] = data
    return sec
