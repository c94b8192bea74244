"""Helpers shared by the subcommands: the common options, configuration loading and JSON output."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

__all__ = ["add_config_args", "emit_json", "load_cfg", "write_text_atomic"]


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


def write_text_atomic(path: str, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary sibling and a rename: never a half-written file."""
    import os
    import tempfile

    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".bsrvh-", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
