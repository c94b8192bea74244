"""N = 1..6 trailers: derivation, compile and tuning time, and what the tuned loop achieves (issue #16, item 4).

For each N, one process after another (cold sympy memo: ``BSRVH_SYMPY_CACHE=0`` is set here):

1. **derive**: the symbolic closed loop (:func:`derivations.closed_loop.closed_loop`), wall time;
2. **compile**: the CasADi functions of :class:`analysis.model.closed_loop.ClosedLoop` and the first simulated run
   (numba, the on-disk cache warm or not: stated in the output);
3. **tune**: ``bsrvh tune`` (:func:`analysis.studies.tune.tune`, budget ``--budget``, seed 0, in this process) from
   a start configuration built here (Table 1 geometry, L_i = 2.5 m, psi_cmd = 70 deg, the paper's gains with
   K_psi_i = 1 for i >= 2; |v0| = 0.4 m/s for N <= 2 and 0.25 m/s beyond, as the paper's N = 3 study);
4. the tuned loop's Hurwitz margin (largest real part), delay margin, simulated e_y basin
   (:func:`analysis.studies.pareto.simulated_basin`) and RMSE_y on the three curved paths.

Run: ``.venv/bin/python benchmarks/trailers.py [--max-n 6] [--budget 120] [--out docs/figures/trailers.json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

os.environ.setdefault("BSRVH_SYMPY_CACHE", "0")


def start_config(N: int):
    """The start configuration for N trailers (module docstring)."""
    from analysis.config.params import load_config

    base = load_config(trailers=2).to_dict()
    v0 = -0.4 if N <= 2 else -0.25
    base["vehicle"].update(L_m=[2.5] * N, hitch_offsets_m=[0.0] * N)
    base["limits"]["psi_cmd_max_deg"] = [70.0] * N
    base["bsrvh"]["K_psi"] = ([2.0, 1.0] + [1.0] * N)[:N]
    base["lookahead"]["L_min_m"] = [2.0 + 0.4 * i for i in range(N + 1)]
    base["run"]["v0_m_s"] = v0
    base["slip"]["angle_deg"] = [0.0] * (N + 1)
    from analysis.config.params import _build

    return _build(base)


def study(N: int, budget: int) -> dict:
    from analysis.errors import ConfigError
    from analysis.linear.margins import margins
    from analysis.model.closed_loop import ClosedLoop
    from analysis.model.gains import gain_vector
    from analysis.sim.simulate import simulate
    from analysis.studies.pareto import simulated_basin
    from analysis.studies.tune import tune
    from derivations.closed_loop import closed_loop

    out: dict = dict(N=N)
    t = time.perf_counter()
    closed_loop(N)
    out["derive_s"] = time.perf_counter() - t
    cfg = start_config(N)
    t = time.perf_counter()
    ClosedLoop(cfg)
    out["compile_casadi_s"] = time.perf_counter() - t
    t = time.perf_counter()
    simulate(cfg, "straight")
    out["first_run_s"] = time.perf_counter() - t
    t = time.perf_counter()
    try:
        res = tune(cfg, budget=budget, seed=0, progress=False)
    except ConfigError as exc:  # no gains found: the row says so and where it stopped
        out["tune_s"] = time.perf_counter() - t
        out["tune_error"] = str(exc)
        lin = ClosedLoop(cfg).linearize(0.0)
        out["start_max_re_1_s"] = float(max(lin.eigenvalues_ct.real))
        return out
    out["tune_s"] = time.perf_counter() - t
    best = res.config()
    out["gains"] = dict(zip(["K_ct", "K_soft", "K_head", *[f"K_psi{i}" for i in range(1, N + 1)]],
                            map(float, gain_vector(best))))
    out["v0_m_s"] = best.run.v0_m_s
    try:
        lin = ClosedLoop(best).linearize(0.0)
        out["max_re_1_s"] = float(max(lin.eigenvalues_ct.real))
        out["delay_margin_s"] = margins(lin).delay_margin_s if lin.hurwitz else None
    except Exception as exc:  # noqa: BLE001 - reported, not hidden
        out["linear_error"] = str(exc)
    t = time.perf_counter()
    out["basin_e_y_m"] = float(simulated_basin(best, gain_vector(best)[None, :])[0])
    out["basin_s"] = time.perf_counter() - t
    out["paths"] = {}
    for p in ("s-curve", "circular", "figure-eight"):
        m = simulate(best, p).metrics.to_dict()
        out["paths"][p] = dict(status=m["status"], rmse_y_m=m["rmse_y_m"], completion_pct=m["completion_pct"])
    out["tune_filter"] = {k: v for k, v in res.filter_stats.items() if isinstance(v, (int, float))}
    out["start_passed_filter"] = bool(res.start_passed_filter)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-n", type=int, default=6)
    ap.add_argument("--budget", type=int, default=120)
    ap.add_argument("--out", default="docs/figures/trailers.json")
    ap.add_argument("--min-n", type=int, default=1)
    args = ap.parse_args(argv)
    rows = []
    if args.min_n > 1 and os.path.exists(args.out):  # extend an earlier run
        with open(args.out, encoding="utf-8") as fh:
            rows = [r for r in json.load(fh)["rows"] if r["N"] < args.min_n]
    for N in range(args.min_n, args.max_n + 1):
        t = time.perf_counter()
        row = study(N, args.budget)
        row["total_s"] = time.perf_counter() - t
        rows.append(row)
        print(json.dumps(row), flush=True)
        tmp = args.out + ".tmp"
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(dict(budget=args.budget, rows=rows), fh, indent=2, allow_nan=False)
        os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
