"""The ``bsrvh`` command line. Each subcommand lives in ``analysis/cli/commands/<name>.py``.

Exit codes: 0 success; 1 a check failed (``bsrvh check``); 2 bad input (one-line message on stderr);
130 interrupted (Ctrl-C, one line); 141 the reader of standard output went away (``| head``), silently.

The CLI is the only place that chooses a matplotlib backend: it sets ``MPLBACKEND=Agg`` (unless the
user set one) before any command runs; the library's ``plot()`` methods never choose one.

Examples
--------
>>> main(["simulate", "--path", "nowhere"])
2
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from typing import Sequence

from analysis.errors import ConfigError

__all__ = ["main"]

#: Subcommands that run the compiled simulator (the first run after an install or a code change compiles it).
SIMULATING = {"simulate", "reproduce", "check", "tune", "roa", "report", "validate", "robustness", "bifurcation",
              "benchmark", "warmup"}


def _compile_notice(command: str) -> None:
    """One line on stderr when the simulator's compiled-code cache is empty (numba compiles on first use).

    Printed once the command's input is valid (:func:`analysis.cli.common.input_valid`), so that bad input still
    gets exactly one line.
    """
    from analysis import simulator_compiled
    from analysis.cli import common

    if command in SIMULATING and not simulator_compiled():
        common.PENDING_NOTICE = "bsrvh: compiling the simulator, once per install or code change (about 10-20 s) ..."


#: Registered subcommands (module names in analysis/commands).
COMMANDS = ["simulate", "path", "reproduce", "check", "tune", "roa", "validate", "report", "linearize", "robustness",
            "bifurcation", "benchmark", "warmup", "config"]


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2."""

    def error(self, message: str):  # noqa: D401 - argparse API
        sub = self.prog.removeprefix("bsrvh").strip()  # "bsrvh simulate" -> "simulate"; the top level -> ""
        raise ConfigError(f"{sub}: {message}" if sub else message)


def build_parser() -> argparse.ArgumentParser:
    from analysis import __version__

    parser = _Parser(prog="bsrvh", description="Formal analysis of BS-RVH reverse path tracking for N trailers.")
    parser.add_argument("--version", action="version", version=f"bsrvh {__version__}")
    level = parser.add_mutually_exclusive_group()
    level.add_argument("-q", "--quiet", action="store_true", help="log errors only")
    level.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMANDS:
        importlib.import_module(f"analysis.cli.commands.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code."""
    from analysis import interrupt

    os.environ.setdefault("MPLBACKEND", "Agg")  # files only; worker processes inherit it
    with interrupt.guard():
        code = _run(argv)
        if interrupt.interrupted() and code != 130:  # swallowed by a library and the command then finished
            interrupt.stop()
            print("bsrvh: interrupted", file=sys.stderr)
            code = 130
    if code == 130:  # handled: exit with 130, not by SIGINT because a library's PyRun_String saw it first
        interrupt.forget_unhandled()
    return code


def _run(argv: Sequence[str] | None) -> int:
    try:
        args = build_parser().parse_args(argv)
        import logging

        level = logging.ERROR if args.quiet else logging.DEBUG if args.verbose else logging.WARNING
        if not logging.getLogger().handlers:  # a host application's (or pytest's) logging stays as it is
            logging.basicConfig(format="bsrvh: %(levelname)s: %(name)s: %(message)s")
        for name in ("analysis", "derivations", "distributed", "numba"):
            logging.getLogger(name).setLevel(max(level, logging.INFO) if name in ("distributed", "numba") else level)
        import warnings

        if not args.quiet:
            _compile_notice(args.command)
        with warnings.catch_warnings():
            # a library warning (an infeasible path, ...) is one line, as every other message of the CLI
            warnings.showwarning = lambda message, category, *_a, **_k: print(  # noqa: E731
                f"bsrvh: warning: {message}", file=sys.stderr)
            return int(args.func(args) or 0)
    except ConfigError as exc:
        print(f"bsrvh: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # the reader closed the pipe (``bsrvh ... | head``): no traceback, and no second error at exit
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    except OSError as exc:
        where = f" {exc.filename}" if getattr(exc, "filename", None) else ""
        print(f"bsrvh: error: cannot write or read{where}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except SystemExit as exc:  # --help, --version
        return int(exc.code or 0)
    except (KeyboardInterrupt, SystemError) as exc:
        from analysis import interrupt

        if isinstance(exc, SystemError) and not (interrupt.interrupted() or _caused_by_interrupt(exc)):
            raise
        # SystemError: Ctrl-C while numba compiled or dispatched ("returned a result with an exception set")
        interrupt.stop()
        _close_progress_bars()  # the message starts its own line, not the end of a half-drawn bar
        print("bsrvh: interrupted", file=sys.stderr)
        return 130


def _caused_by_interrupt(exc: BaseException) -> bool:
    """True if a KeyboardInterrupt is in ``exc``'s chain of causes and contexts."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def _close_progress_bars() -> None:
    """Close every open tqdm bar (an interrupt skips their ``close``): each clears or ends its line."""
    tqdm_mod = sys.modules.get("tqdm")
    if tqdm_mod is None:
        return
    for bar in list(getattr(tqdm_mod.tqdm, "_instances", ())):
        try:
            bar.close()
        except Exception:  # noqa: BLE001 - a bar that cannot close must not hide the interrupt
            pass


def entry() -> None:
    """Console-script entry point."""
    sys.exit(main())
