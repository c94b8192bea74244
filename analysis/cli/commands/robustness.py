"""``bsrvh robustness [--factor offset|lag|delay|speed|noise ...] [--controller bsrvh|robust|both] [--json] [--figures DIR]``.

For each factor and gain set (the configuration's, by default the paper's, and the shipped robust
``bsrvh-ff`` point): the linear stability envelope (straight and ``kappa = +-1/15.5``), the simulated limit on
the straight line and a seeded Monte Carlo on the three curved paths (:mod:`analysis.studies.robustness_study`).
The Monte Carlo batches run on a local Dask cluster of ``--workers`` processes by default, on a scheduler with
``--dask tcp://host:8786``, or in this process (numba threads) with ``--dask off``.
"""

from __future__ import annotations

import json
import os
import sys

from analysis.cli.common import add_config_args, emit_json, load_cfg, prepare_figure_dir, write_text_atomic
from analysis.errors import ConfigError

#: Most Monte Carlo runs per point and path (a run keeps only its metrics; 1e5 runs of 3 paths take ~10 min).
MAX_RUNS = 100_000


def register(sub) -> None:
    from analysis.studies.robustness import FACTORS

    p = sub.add_parser("robustness", help="stability envelopes, simulated limits and Monte Carlo per factor")
    p.add_argument("--factor", action="append", choices=tuple(FACTORS), metavar="F",
                   help=f"factor to study, repeatable: {', '.join(FACTORS)} (default: all)")
    add_config_args(p)
    p.add_argument("--controller", choices=("bsrvh", "robust", "both"), default="both",
                   help="gain sets: bsrvh (the configuration's, by default the paper's), robust (the shipped "
                        "bsrvh-ff point) or both (default)")
    p.add_argument("--runs", type=int, metavar="R", help="Monte Carlo runs per point and path (default 1000; 0: none)")
    p.add_argument("--no-curves", action="store_true", help="skip the envelopes at kappa = +-1/15.5")
    p.add_argument("--seed", type=int, metavar="S", help="seed of the Monte Carlo (default 0)")
    p.add_argument("--json", action="store_true", help="print the results as JSON (a list, one entry per factor)")
    p.add_argument("--figures", metavar="DIR", help="write envelope_<factor>.png, montecarlo_<factor>.png and "
                                                   "robustness.json here")
    p.add_argument("--dask", metavar="ADDRESS", default="local",
                   help="'local' (default: a local cluster of --workers processes), a scheduler address, or 'off'")
    p.add_argument("--workers", type=int, default=2, metavar="W", help="workers of the local cluster (default 2)")
    p.add_argument("--no-progress", action="store_true", help="no progress messages")
    p.set_defaults(func=run)


def run(args) -> int:
    from dataclasses import replace

    from analysis.config.methods import RobustnessSettings
    from analysis.studies.robustness import FACTORS
    from analysis.studies.robustness_study import gain_sets, robustness_study

    s = RobustnessSettings()
    if args.runs is not None:
        if not 0 <= args.runs <= MAX_RUNS:
            raise ConfigError(f"--runs {args.runs}: must be an integer in [0, {MAX_RUNS}]")
        s = replace(s, runs=args.runs)
    if args.seed is not None:
        s = replace(s, seed=args.seed)  # validated: robustness.seed in [0, 2^31 - 1]
    if args.workers < 1:
        raise ConfigError(f"--workers {args.workers}: must be at least 1")
    prepare_figure_dir(args.figures)
    cfg = load_cfg(args)
    sets = gain_sets(cfg, args.controller)
    factors = args.factor or list(FACTORS)
    say = (lambda msg: None) if args.no_progress else (lambda msg: print(f"bsrvh: {msg}", file=sys.stderr,
                                                                          flush=True))
    runs = s.runs
    from analysis.studies.sweep import dask_client

    results = []
    with dask_client(args.dask if runs > 0 else "off", n_workers=args.workers, processes=True) as client:
        for f in dict.fromkeys(factors):
            say(f"factor {f} ...")
            results.append(robustness_study(sets, f, s, monte_carlo_runs=runs, curves=not args.no_curves,
                                            client=client, progress=lambda m, f=f: say(f"{f}: {m}")))
    if args.figures:
        from analysis.plotting import savefig

        for res in results:
            env, mc = res.plot()
            if env is not None:
                savefig(env, os.path.join(args.figures, f"envelope_{res.factor}.png"))
            if mc is not None:
                savefig(mc, os.path.join(args.figures, f"montecarlo_{res.factor}.png"))
        write_text_atomic(os.path.join(args.figures, "robustness.json"),
                          json.dumps([r.to_dict() for r in results], indent=2, allow_nan=False) + "\n")
    if args.json:
        emit_json([r.to_dict() for r in results])
    else:
        for res in results:
            print("\n".join(res.to_text()))
        if args.figures:
            print(f"written: {args.figures}/robustness.json and the figures")
    return 0
