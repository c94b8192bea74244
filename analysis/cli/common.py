"""Helpers shared by the subcommands: the common options, configuration loading and JSON output."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

__all__ = ["add_config_args", "emit_json", "load_cfg", "prepare_figure_dir", "prepare_figure_file", "write_text_atomic"]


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


def prepare_figure_file(name: str | None, option: str = "--plot") -> None:
    """Check a figure file option before any computation: a name with a figure extension in a writable folder."""
    if name is None:
        return
    import os

    from analysis.errors import ConfigError
    from analysis.plotting import check_figure_name

    if not name.strip():
        raise ConfigError(f"{option} '': must name a file ending in .png, .pdf or .svg")
    check_figure_name(name, option)
    if os.path.isdir(name):
        raise ConfigError(f"{option} {name}: is a directory")
    parent = os.path.dirname(os.path.abspath(name))
    if not os.path.isdir(parent):
        raise ConfigError(f"{option} {name}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise ConfigError(f"{option} {name}: directory {parent} is not writable")


def prepare_figure_dir(name: str | None, option: str = "--figures") -> None:
    """Create a figure folder before any computation and prove it writable (uniquely named probe)."""
    if name is None:
        return
    import os
    import tempfile

    from analysis.errors import ConfigError

    if not name.strip():
        raise ConfigError(f"{option} '': must name a directory")
    try:
        os.makedirs(name, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=name, prefix=".bsrvh-probe-"):
            pass
    except OSError as exc:
        raise ConfigError(f"{option} {name}: cannot write there ({exc.strerror or exc})") from None
