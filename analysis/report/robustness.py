"""Report section: how much hitch offset, steering lag and delay, speed and sensing noise the laws survive.

Built from :class:`analysis.studies.robustness_study.RobustnessResult` objects, recomputed at every build for
the configured gains and the shipped robust ``bsrvh-ff`` point: the envelope table (straight line; continuous
time, the simulator's Euler map and the simulator itself) and figures for every factor, and a Monte Carlo
of the sensing noise on the three curved paths with :data:`REPORT_MC_RUNS` runs per point (``bsrvh robustness``
runs 1000 and the curves ``kappa = +-1/15.5``; docs/robustness.md).
"""

from __future__ import annotations

from analysis.config.methods import RobustnessSettings
from analysis.report.context import Context, Section, fmt

__all__ = ["REPORT_MC_RUNS", "REPORT_SETTINGS", "robustness_section"]

#: Monte Carlo runs per noise level and path in the report (the CLI's default is 1000).
REPORT_MC_RUNS = 100
#: Coarser scans than the CLI's default (the limits are bisected all the same).
REPORT_SETTINGS = RobustnessSettings(scan_points=10, bisect=20, sim_bisect=10, runs=REPORT_MC_RUNS)

#: Factors with an envelope, in table order.
ENVELOPE_FACTORS = ("delay", "lag", "offset", "speed")


def _limit_text(c: dict, side: str, unit: str) -> str:
    f = lambda v: "-" if v is None else f"{v:.4g}"  # noqa: E731
    return (f"{f(c['linear_limit'][side])} / {f(c['euler_limit'][side])} / {f(c['simulated_limit'][side])}")


def robustness_section(ctx: Context) -> Section:
    """Envelope table and figures per factor, and the noise Monte Carlo, for N = 2 (and 3 when configured)."""
    from analysis.studies.robustness import FACTORS
    from analysis.studies.robustness_study import gain_sets, robustness_study

    sec = Section("robustness", "Robustness: hitch offsets, steering lag and delay, speed, sensing noise")
    sec.text("Each factor the paper leaves untested is applied to the one closed-loop model and to the simulator "
             "(analysis/studies/robustness.py). Limits: the value at which the linearised loop stops being Hurwitz "
             "(CT), at which the simulator's Euler map linearised at the same equilibrium reaches spectral radius 1 "
             "(Euler map), and at which runs from a 1e-5 m offset on the straight line stop decaying (simulated, "
             "bisected on the growth-rate sign). The delay's CT limit is the exact delay margin (e^{-sT}); offsets "
             "are the same on every hitch, positive behind the axle ahead, under the published (on-axle) recursion. "
             "The loop at the paper's gains is so lightly damped (zeta = 0.025) that the Euler step (dt = 0.02 s) "
             "moves several limits: the simulator follows the Euler map to three digits, not the CT model.")
    data: dict = {}
    for n in sorted(k for k in ctx.cfgs if k in (2, 3)):
        sets = gain_sets(ctx.cfgs[n], "both")
        rows, results = [], {}
        for factor in ENVELOPE_FACTORS:
            ctx.progress(f"robustness: N = {n}, {factor}")
            res = robustness_study(sets, factor, REPORT_SETTINGS, monte_carlo_runs=0, curves=False)
            results[factor] = res
            f = FACTORS[factor]
            for name, c in res.controllers.items():
                sides = ("lower", "upper") if f.two_sided else ("upper",)
                for side in sides:
                    agree = c["agreement"][side]
                    rows.append([factor, f.unit, name, side, f"{c['nominal']:.4g}", _limit_text(c, side, f.unit),
                                 "-" if agree is None else f"{agree * 100:.1f} %", c["notes"][side] or ""])
            env, _ = res.plot()
            sec.figure(ctx.fig(env, f"robustness_envelope_{factor}_N{n}.png"),
                       f"N = {n}, factor {factor} ({f.meaning}): largest real part and delay margin against the "
                       "factor for each gain set, the CT and Euler-map limits (vertical lines) and the simulated "
                       "limit (diamond).")
        sec.table(["factor", "unit", "gains", "side", "nominal", "limit CT / Euler map / simulated",
                   "simulated vs Euler map", "notes"], rows,
                  f"N = {n}: stability limits on the straight line. 'simulated vs Euler map' is the difference "
                  "relative to the limit's distance from the nominal value.")
        ctx.progress(f"robustness: N = {n}, noise Monte Carlo")
        noise = robustness_study(sets, "noise", REPORT_SETTINGS, monte_carlo_runs=REPORT_MC_RUNS, curves=False)
        mc_rows = []
        for name, c in noise.controllers.items():
            for r in c["monte_carlo"]:
                level = (f"sigma_psi {r['sigma_psi_deg']:g} deg" if r["sigma_pos_m"] == 0 and r["sigma_psi_deg"]
                         else f"sigma_pos {r['sigma_pos_m'] * 100:g} cm" if r["sigma_pos_m"] else "none")
                mc_rows.append([name, level, *[f"{p['completion_rate'] * 100:.0f} % / {fmt(p['rmse_p95_m'] * 1e3, 3)}"
                                               for p in r["paths"].values()]])
        sec.table(["gains", "noise", "S-curve: completion / RMSE_y p95 [mm]", "circle", "figure-eight"], mc_rows,
                  f"N = {n}: Monte Carlo, {REPORT_MC_RUNS} seeded runs per level and path (sampled), each from the "
                  "path start displaced sideways by N(0, 1 mm); white Gaussian noise on the hitch encoders or on "
                  "the tractor position, every step.")
        _, mc = noise.plot()
        sec.figure(ctx.fig(mc, f"robustness_noise_N{n}.png"), f"N = {n}: completion and 95th-percentile RMSE_y "
                   "against the noise level, per path and gain set.")
        data[f"N{n}"] = {k: r.to_dict() for k, r in {**results, "noise": noise}.items()}
    sec.data = data
    ctx.results["robustness"] = data
    return sec
