"""The ``bsrvh`` command line. Each subcommand lives in ``analysis/cli/commands/<name>.py``.

Exit codes: 0 success; 1 a check failed (``bsrvh check``); 2 bad input (one-line message on stderr).

Examples
--------
>>> main(["simulate", "--path", "nowhere"])
2
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Sequence

from analysis.errors import ConfigError

__all__ = ["main"]

#: Registered subcommands (module names in analysis/commands).
COMMANDS = ["simulate", "path", "reproduce", "check", "tune", "roa", "validate", "report", "linearize"]


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2."""

    def error(self, message: str):  # noqa: D401 - argparse API
        raise ConfigError(f"{self.prog}: {message}")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="bsrvh", description="Formal analysis of BS-RVH reverse path tracking for N trailers.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMANDS:
        importlib.import_module(f"analysis.cli.commands.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code."""
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except ConfigError as exc:
        print(f"bsrvh: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        where = f" {exc.filename}" if getattr(exc, "filename", None) else ""
        print(f"bsrvh: error: cannot write or read{where}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except SystemExit as exc:  # --help
        return int(exc.code or 0)


def entry() -> None:
    """Console-script entry point."""
    sys.exit(main())
