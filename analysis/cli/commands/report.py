"""``bsrvh report [--config FILE] [--out DIR] [--serial] [--recompute] [--no-progress]``: the stability report.

Writes ``DIR/report.html`` (self-contained), ``DIR/report.md`` with ``DIR/figures/*.png`` and
``DIR/report.json``; prints the wall time. The report is built in a temporary folder inside ``DIR`` and
moved into place only when complete: an interrupted run leaves ``DIR`` as it was, and only these four
outputs of an earlier run are replaced (other files in ``DIR`` are never touched). Exit codes: 0 written; 2 bad input (unreadable or invalid
``--config``, unwritable ``--out``).
"""

from __future__ import annotations

import sys
import time

DEFAULT_OUT = "report"


def register(sub) -> None:
    p = sub.add_parser("report", help="write the stability report (HTML, Markdown, JSON) for N = 2 and N = 3")
    p.add_argument("--config", metavar="FILE.toml",
                   help="TOML file overriding the embedded default of its N (2 or 3; other N: that config only)")
    p.add_argument("--out", metavar="DIR", default=DEFAULT_OUT, help=f"output directory (default: {DEFAULT_OUT}/)")
    p.add_argument("--serial", action="store_true", help="no worker process for the N = 3 region of attraction")
    p.add_argument("--recompute", action="store_true",
                   help="rebuild every section instead of reusing those stored by an earlier build of the same code "
                        "and configurations, and store them again (analysis.report.memo)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=run)


def run(args) -> int:
    import json
    import os

    from analysis.report.build import build_report, resolve_configs, staged_output
    from analysis.report.render import write_report

    t0 = time.perf_counter()
    cfgs = resolve_configs(args.config)
    from analysis.cli.common import input_valid

    input_valid()
    with staged_output(args.out) as stage:  # nothing in --out changes unless the whole report is built
        rep = build_report(cfgs, stage, progress=not args.no_progress, parallel=not args.serial,
                           config_path=args.config, memo=not args.recompute)
        staged = write_report(rep, stage)
        wall = round(time.perf_counter() - t0, 2)
        # the JSON gets the final wall time, measured after the HTML and Markdown were written
        with open(staged[2], encoding="utf-8") as fh:
            data = json.load(fh)
        data["meta"]["wall_time_s"] = wall
        with open(staged[2], "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=1, allow_nan=False)
            fh.write("\n")
    paths = [os.path.join(args.out, os.path.basename(p)) for p in staged]
    live = [s.key for s in rep.sections if s.available]
    missing = [s.key for s in rep.sections if not s.available]
    for p in paths:
        print(p)
    print(f"sections: {len(live)} available" + (f", omitted (nothing to show): {', '.join(missing)}" if missing else ""))
    reused = rep.meta.get("sections_reused") or []
    if reused:
        print(f"reused from an earlier identical build: {', '.join(reused)} (--recompute rebuilds them)")
    print(f"wall time: {wall:.1f} s ({os.cpu_count()} CPUs)")
    sys.stdout.flush()
    return 0
