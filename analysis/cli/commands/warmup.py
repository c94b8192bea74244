"""``bsrvh warmup [--trailers N] [--config FILE] [--json]``: compile the simulator and derive the model once.

After an install or a code change the first simulating command compiles numba's loops (10-20 s) and derives the
closed loop; ``warmup`` does it ahead of time (:mod:`analysis.sim.warmup`), e.g. in a Docker build or a CI cache
step, and prints what each stage cost.
"""

from __future__ import annotations

import sys

from analysis.cli.common import add_config_args, emit_json, load_cfg


def register(sub) -> None:
    p = sub.add_parser("warmup", help="compile the simulator and derive the model now (first-run cost, once)")
    add_config_args(p)
    p.add_argument("--json", action="store_true", help="print {trailers, cache_was_warm, total_s, stages} as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from analysis.sim.warmup import warmup

    cfg = load_cfg(args)
    res = warmup(cfg, progress=lambda s: print(f"warmup: {s} ...", file=sys.stderr))
    if args.json:
        emit_json(res.to_dict())
    else:
        print(res.to_text())
    return 0
