"""``bsrvh path NAME|FILE.csv [--trailers N] [--config FILE] (--csv | --check [--json] [--figures DIR])``.

``--csv`` writes the reference path as CSV. ``--check`` reports whether the chain can follow it within the
steering, steering-rate and hitch-angle limits (quasi-static flat map, :mod:`analysis.config.feasibility`):
exit 0 feasible, 1 infeasible, 2 bad input.
"""

from __future__ import annotations

import math
import re
import sys
from pathlib import Path

from analysis.cli.common import add_config_args, emit_json, load_cfg, prepare_figure_dir
from analysis.errors import ConfigError


def register(sub) -> None:
    p = sub.add_parser("path", help="write a reference path as CSV, or check that the chain can follow it")
    p.add_argument("name", metavar="NAME|FILE.csv")
    add_config_args(p)
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--csv", action="store_true", help="write the path (x,y,theta,s,kappa) as CSV to stdout")
    what.add_argument("--check", action="store_true",
                      help="check steering, steering rate and hitch angles against the limits (exit 1 if infeasible)")
    p.add_argument("--json", action="store_true", help="with --check: print the result as JSON")
    p.add_argument("--figures", metavar="DIR", help="with --check: write the profiles against s here")
    p.set_defaults(func=run)


def run(args) -> int:
    from analysis.config.paths import resolve_path

    if args.csv and (args.json or args.figures is not None):
        raise ConfigError(f"{'--json' if args.json else '--figures'}: only valid with --check")
    cfg = load_cfg(args)
    if args.check:
        prepare_figure_dir(args.figures)  # before the computation, not after
    path = resolve_path(args.name, cfg.run.path_ds_m)
    if args.csv:
        sys.stdout.write(path.to_csv())
        return 0
    from analysis.config.feasibility import check_path

    res = check_path(cfg, path)
    out = res.to_dict()
    if args.figures is not None:
        from analysis.plotting import savefig

        stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", path.name)
        fig_path = str(Path(args.figures) / f"feasibility_{stem}_n{cfg.N}.png")
        savefig(res.plot(), fig_path)
        out["figures"] = [fig_path]
    if args.json:
        emit_json(out)
    else:
        print(res.summary())
        print(f"  path {path.name}, N = {cfg.N}, v0 = {res.v0:g} m/s, {path.n_points} stations over "
              f"{path.length:.2f} m (quasi-static flat map)")
        print(f"  {'quantity':<10} {'max |value|':>16} {'at s [m]':>10} {'limit':>14}")
        for q, (val, s_m) in res.maxima.items():
            unit = "deg/s" if q == "delta_dot" else "deg"
            lim = math.degrees(res.limit_of(q))
            flag = "  exceeded" if math.degrees(val) > lim else ""
            print(f"  {q:<10} {math.degrees(val):>10.3f} {unit:<5} {s_m:>10.2f} {lim:>8g} {unit:<5}{flag}".rstrip())
        c = out["curvature"]
        print(f"  curvature  |kappa|max {c['kappa_max_abs_inv_m']:.5g} 1/m; max |dkappa| between samples "
              f"{c['step_max_inv_m']:.3g} 1/m at s = {c['step_s_m']:.2f} m; max |dkappa/ds| "
              f"{c['slope_max_inv_m2']:.3g} 1/m^2 at s = {c['slope_s_m']:.2f} m")
        for f in out.get("figures", []):
            print(f"  figure     {f}")
    return 0 if res.feasible else 1
