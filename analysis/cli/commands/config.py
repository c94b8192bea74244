"""``bsrvh config --dump [--trailers N] [--config FILE]``: print the effective configuration as TOML.

The output is what every other command would run with (the embedded default for N, with the file's
overrides applied and validated); ``--config`` accepts it back unchanged.
"""

from __future__ import annotations

import sys

from analysis.cli.common import add_config_args, load_cfg


def register(sub) -> None:
    p = sub.add_parser("config", help="print the effective configuration (TOML) that the other commands use")
    add_config_args(p, law=True)
    p.add_argument("--dump", action="store_true", required=True, help="write the configuration as TOML to stdout")
    p.set_defaults(func=run)


def run(args) -> int:
    cfg = load_cfg(args)
    src = args.config or "the embedded default"
    sys.stdout.write(f"# bsrvh effective configuration: N = {cfg.N}, from {src}\n" + cfg.to_toml())
    return 0
