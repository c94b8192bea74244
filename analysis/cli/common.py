"""Helpers shared by the subcommands: the common options, configuration loading and JSON output."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

__all__ = ["LAWS", "add_config_args", "apply_law", "law_name", "emit_json", "load_cfg", "prepare_figure_dir", "prepare_figure_file", "write_text_atomic"]

# the output-safety helpers live with the library (the report uses them too); the commands import them from here
from analysis.outputs import prepare_figure_dir, prepare_figure_file, write_text_atomic  # noqa: E402,F401


#: The laws every analysis of the one closed-loop model covers (``--controller`` of the analysis commands).
LAWS = ("bsrvh", "bsrvh-ff")


def add_config_args(p: argparse.ArgumentParser, trailers: bool = True, law: bool = False) -> None:
    """The common ``--config FILE.toml`` and ``--trailers N`` options, and ``--controller bsrvh|bsrvh-ff``.

    ``law=True`` adds ``--controller`` for the commands that analyse the closed-loop model: ``bsrvh`` is the
    paper's law, ``bsrvh-ff`` the curvature feed-forward variant; without the option the configuration's
    ``bsrvh.feedforward`` decides.
    """
    p.add_argument("--config", metavar="FILE.toml", help="TOML file overriding the embedded default")
    if trailers:
        p.add_argument("--trailers", type=int, metavar="N", help="number of trailers (embedded defaults: 2, 3)")
    if law:
        p.add_argument("--controller", choices=LAWS, default=None,
                       help="law of the closed loop: bsrvh (the paper's) or bsrvh-ff (curvature feed-forward); "
                            "default: the configuration's bsrvh.feedforward")


def apply_law(cfg, controller: str | None):
    """``cfg`` with ``bsrvh.feedforward`` set by a controller name (``None`` or a non-BS-RVH name: unchanged)."""
    if controller is None:
        return cfg
    key = controller.lower()
    if key in ("bsrvh", "bs-rvh"):
        return cfg.with_overrides({"bsrvh": {"feedforward": False}}) if cfg.bsrvh.feedforward else cfg
    if key in ("bsrvh-ff", "bs-rvh-ff", "bsrvhff"):
        return cfg if cfg.bsrvh.feedforward else cfg.with_overrides({"bsrvh": {"feedforward": True}})
    return cfg


def law_name(cfg) -> str:
    """``"BS-RVH"`` or ``"bsrvh-ff"``: the law of the configuration, for headings."""
    from analysis.model.controllers import law_of

    return {"bsrvh": "BS-RVH"}.get(law_of(cfg), law_of(cfg))


#: A start-up message waiting for the input to be validated (the compile notice of :mod:`analysis.cli`).
PENDING_NOTICE: str | None = None


def input_valid() -> None:
    """The command's input is valid: print the pending start-up message, if any (once)."""
    global PENDING_NOTICE
    if PENDING_NOTICE:
        print(PENDING_NOTICE, file=sys.stderr, flush=True)
    PENDING_NOTICE = None


def load_cfg(args: argparse.Namespace, valid: bool = True):
    """The configuration of ``--config`` and ``--trailers``, with the law of ``--controller`` when given.

    ``valid=False``: the command checks more input after this (a path file), and calls :func:`input_valid` itself.
    """
    from analysis.config.params import load_config

    cfg = apply_law(load_config(args.config, getattr(args, "trailers", None)), getattr(args, "controller", None))
    if valid:
        input_valid()
    return cfg


def emit_json(obj: Any) -> None:
    """Write JSON to stdout, refusing NaN/inf (they would be invalid JSON)."""
    try:
        sys.stdout.write(json.dumps(obj, indent=2, allow_nan=False) + "\n")
    except ValueError as exc:
        raise RuntimeError(f"result contains a non-finite number: {exc}") from None
