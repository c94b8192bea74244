"""``bsrvh bifurcation --param NAME --range A B [--points K] [--controller bsrvh|robust|both] [--json] [--figures DIR]``.

The equilibrium branch and its Hopf points (with the first Lyapunov coefficient), the periodic orbits of the
continuous-time model with the steering-angle limit (shooting, Floquet multipliers, continued in the parameter),
the describing-function prediction of the steering saturations, and whether the orbit bounds the basin
(:mod:`analysis.nonlinear.bifurcation`).
"""

from __future__ import annotations

import json
import math
import os
import sys

from analysis.cli.common import add_config_args, emit_json, load_cfg, prepare_figure_dir, write_text_atomic
from analysis.errors import ConfigError


def register(sub) -> None:
    p = sub.add_parser("bifurcation", help="Hopf points, periodic orbits and the describing function in one parameter")
    p.add_argument("--param", required=True, metavar="NAME",
                   help="K_ct, K_soft, K_head, K_psi1 ... K_psiN, v0 (m/s), kappa (1/m) or delay (s)")
    p.add_argument("--range", nargs=2, type=float, required=True, metavar=("A", "B"), help="parameter range")
    p.add_argument("--points", type=int, metavar="K", help="parameter values (default 41)")
    add_config_args(p)
    p.add_argument("--controller", dest="gain_set", choices=("bsrvh", "robust", "both"), default="bsrvh",
                   help="gain sets: bsrvh (the configuration's, default), robust (the shipped bsrvh-ff point) or both")
    p.add_argument("--no-map", action="store_true", help="skip the simulated basin map behind the orbit figure")
    p.add_argument("--json", action="store_true", help="print the results as JSON (a list, one entry per gain set)")
    p.add_argument("--figures", metavar="DIR", help="write bifurcation_<param>_<set>.png and bifurcation.json here")
    p.add_argument("--no-progress", action="store_true", help="no progress messages")
    p.set_defaults(func=run)


def run(args) -> int:
    from dataclasses import replace

    from analysis.config.methods import BifurcationSettings
    from analysis.nonlinear.bifurcation import bifurcation_study, parameter_unit
    from analysis.studies.robustness_study import gain_sets

    s = BifurcationSettings()
    if args.points is not None:
        s = replace(s, points=args.points)  # validated: bifurcation.points in [3, 400]
    lo, hi = args.range
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ConfigError(f"--range {lo!r} {hi!r}: must be two finite numbers, the first below the second")
    prepare_figure_dir(args.figures)
    cfg = load_cfg(args)
    parameter_unit(cfg, args.param)  # an unknown name: one line listing the names
    sets = gain_sets(cfg, args.gain_set)
    say = (lambda msg: None) if args.no_progress else (lambda msg: print(f"bsrvh: {msg}", file=sys.stderr,
                                                                          flush=True))
    results = []
    for label, c in sets.items():
        results.append(bifurcation_study(c, args.param, lo, hi, label=label, settings=s,
                                         progress=lambda m, lab=label: say(f"bifurcation {args.param}, {lab}: {m} ..."),
                                         basin_map=not args.no_map and bool(args.figures)))
    if args.figures:
        from analysis.plotting import savefig

        for res in results:
            savefig(res.plot(), os.path.join(args.figures, f"bifurcation_{res.param}_{res.label}.png"))
        write_text_atomic(os.path.join(args.figures, "bifurcation.json"),
                          json.dumps([r.to_dict() for r in results], indent=2, allow_nan=False) + "\n")
    if args.json:
        emit_json([r.to_dict() for r in results])
    else:
        print("\n\n".join(r.to_text() for r in results))
        if args.figures:
            print(f"written: {args.figures}/bifurcation.json and the figures")
    return 0
