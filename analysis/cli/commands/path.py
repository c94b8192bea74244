"""``bsrvh path NAME [--trailers N] [--config FILE] --csv``: write a reference path as CSV."""

from __future__ import annotations

import sys

from analysis.cli.common import add_config_args, load_cfg


def register(sub) -> None:
    p = sub.add_parser("path", help="write a reference path (x,y,theta,s,kappa) as CSV")
    p.add_argument("name", metavar="NAME|FILE.csv")
    add_config_args(p)
    p.add_argument("--csv", action="store_true", required=True, help="write CSV to stdout")
    p.set_defaults(func=run)


def run(args) -> int:
    from analysis.config.paths import resolve_path

    cfg = load_cfg(args)
    sys.stdout.write(resolve_path(args.name, cfg.run.path_ds_m).to_csv())
    return 0
