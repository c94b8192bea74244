"""``bsrvh benchmark [--suite random100|builtin] [--controllers bsrvh,bsrvh-ff,curv,dse,lqr] [--trailers N]
[--factor none|noise|delay|offset|speed] [--json] [--figures DIR] [--export DIR] [--dask ADDRESS] [--workers W]``.

Every controller on every path of the suite under the same conditions, and the leaderboard
(:mod:`analysis.studies.benchmark`). ``--export DIR`` writes the suite's paths as CSV with its manifest. The runs
go to a local Dask cluster of ``--workers`` processes by default (the compiled loops hold the GIL, so processes,
not threads), to a running scheduler with ``--dask tcp://host:8786``, or stay in this process with ``--dask off``.
"""

from __future__ import annotations

import json
import os
import sys

from analysis.cli.common import add_config_args, emit_json, load_cfg, prepare_figure_dir, write_text_atomic
from analysis.errors import ConfigError

DEFAULT_CONTROLLERS = "bsrvh,bsrvh-ff,curv,dse,lqr,nmpc"


def register(sub) -> None:
    from analysis.studies.benchmark import FACTORS

    p = sub.add_parser("benchmark", help="rank controllers on a path suite (random100 or builtin), with a leaderboard")
    p.add_argument("--suite", default="random100", help="random100 (seeded, feasible random paths; random<K> for K) "
                                                        "or builtin (the paper's four paths)")
    p.add_argument("--controllers", default=DEFAULT_CONTROLLERS, metavar="LIST",
                   help=f"comma-separated controller names (default {DEFAULT_CONTROLLERS})")
    add_config_args(p)
    p.add_argument("--factor", default="none", choices=tuple(FACTORS), help="disturbance applied to every run")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the random suite (default 0)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--figures", metavar="DIR", help="write benchmark_<suite>_N<N>_<factor>.png and benchmark.json")
    p.add_argument("--export", metavar="DIR", help="write the suite's paths (CSV, x_m,y_m) and manifest.json here")
    p.add_argument("--nmpc-paths", type=int, metavar="K", help="run nmpc on the first K paths only (default: all "
                   "of builtin, 10 of a random suite)")
    p.add_argument("--dask", metavar="ADDRESS", default="local",
                   help="'local' (default: a local cluster of --workers processes), a scheduler address, or 'off'")
    p.add_argument("--workers", type=int, default=2, metavar="W", help="workers of the local cluster (default 2)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    from analysis.studies.benchmark import benchmark, suite_paths

    if not 0 <= args.seed <= 2**31 - 1:
        raise ConfigError(f"--seed {args.seed}: must be an integer in [0, 2147483647]")
    if args.nmpc_paths is not None and not 0 <= args.nmpc_paths <= 10_000:
        raise ConfigError(f"--nmpc-paths {args.nmpc_paths}: must be an integer in [0, 10000]")
    if not 1 <= args.workers <= 256:
        raise ConfigError(f"--workers {args.workers}: must be an integer in [1, 256]")
    tail = args.suite[len("random"):] if args.suite.startswith("random") else ""
    if args.suite != "builtin" and not (args.suite.startswith("random") and tail.isdigit()
                                        and 1 <= int(tail) <= 10_000):
        raise ConfigError(f"--suite {args.suite!r}: choose builtin or random<K> with K in [1, 10000] (random100)")
    prepare_figure_dir(args.figures)
    prepare_figure_dir(args.export, "--export")
    cfg = load_cfg(args)
    names = [c.strip() for c in args.controllers.split(",") if c.strip()]
    from analysis.model.controllers import controller_spec

    for c in names:
        if c.lower() != "nmpc":
            controller_spec(c)  # an unknown name: one line listing the controllers
    if args.export:
        paths, manifest = suite_paths(args.suite, cfg, seed=args.seed)
        for p in paths:
            rows = "".join(f"{x!r},{y!r}\n" for x, y in zip(p.x.tolist(), p.y.tolist()))
            write_text_atomic(os.path.join(args.export, f"{p.name}.csv"), "x_m,y_m\n" + rows)
        write_text_atomic(os.path.join(args.export, "manifest.json"), json.dumps(manifest, indent=1) + "\n")
    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(desc="benchmark", unit="run", file=sys.stderr, leave=False)

    def progress(done: int, total: int) -> None:
        if bar is not None:
            bar.total = total
            bar.n = done
            bar.refresh()

    from analysis.studies.sweep import dask_client

    try:
        with dask_client(args.dask, n_workers=args.workers, processes=True) as client:
            res = benchmark(cfg, names, suite=args.suite, factor=args.factor, seed=args.seed, progress=progress,
                            nmpc_paths=args.nmpc_paths, client=client)
    finally:
        if bar is not None:
            bar.close()
    if args.figures:
        from analysis.plotting import savefig

        savefig(res.plot(), os.path.join(args.figures, f"benchmark_{args.suite}_N{cfg.N}_{args.factor}.png"))
        write_text_atomic(os.path.join(args.figures, "benchmark.json"),
                          json.dumps(res.to_dict(), indent=1, allow_nan=False) + "\n")
    if args.json:
        emit_json(res.to_dict())
    else:
        print(res.to_text())
        if args.export:
            print(f"written: {len(res.paths)} paths and manifest.json in {args.export}")
    return 0
