"""Helpers shared by the subcommands: the common options, configuration loading and JSON output."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

__all__ = ["add_config_args", "emit_json", "load_cfg", "prepare_figure_dir", "prepare_figure_file", "write_text_atomic"]

# the output-safety helpers live with the library (the report uses them too); the commands import them from here
from analysis.outputs import prepare_figure_dir, prepare_figure_file, write_text_atomic  # noqa: E402,F401


def add_config_args(p: argparse.ArgumentParser, trailers: bool = True) -> None:
    """The common ``--config FILE.toml`` and ``--trailers N`` options."""
    p.add_argument("--config", metavar="FILE.toml", help="TOML file overriding the embedded default")
    if trailers:
        p.add_argument("--trailers", type=int, metavar="N", help="number of trailers (embedded defaults: 2, 3)")


def load_cfg(args: argparse.Namespace):
    from analysis.config.params import load_config

    return load_config(args.config, getattr(args, "trailers", None))


def emit_json(obj: Any) -> None:
    """Write JSON to stdout, refusing NaN/inf (they would be invalid JSON)."""
    try:
        sys.stdout.write(json.dumps(obj, indent=2, allow_nan=False) + "\n")
    except ValueError as exc:
        raise RuntimeError(f"result contains a non-finite number: {exc}") from None
