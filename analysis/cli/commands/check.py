"""``bsrvh check [--config FILE] [--trailers N] [--json]``: analytic bounds as a CI gate.

Exit codes: 0 all checks hold; 1 some check fails (named on stderr); 2 bad input.
"""

from __future__ import annotations

import sys

from analysis.cli.common import add_config_args, emit_json, load_cfg


def register(sub) -> None:
    p = sub.add_parser("check", help="run every analytic check; exit 1 if any fails")
    add_config_args(p, law=True)
    p.add_argument("--json", action="store_true", help="print {passed, checks: [...]} as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from analysis.studies.check import run_checks

    cfg = load_cfg(args)
    rep = run_checks(cfg, progress=lambda label: print(f"check: {label} done", file=sys.stderr))
    if args.json:
        emit_json(rep.to_dict())
    else:
        print(rep.to_text())
    if not rep.passed:
        print("bsrvh: check failed: " + ", ".join(rep.failing), file=sys.stderr)
        return 1
    return 0
