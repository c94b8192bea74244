"""``bsrvh tune --objective pareto``: NSGA-II gains on the front of accuracy against basin (:mod:`analysis.studies.pareto`).

The candidates of a generation are evaluated on a local Dask cluster of ``--workers`` processes by default, on a
running scheduler with ``--dask tcp://host:8786``, or in this process with ``--dask off``.

Writes, into ``--out-dir DIR`` when given: ``front.json`` (every front point, the start and the chosen points),
one ``<point>.toml`` per chosen point (a full configuration for ``--config``) and ``front.png``.
"""

from __future__ import annotations

import json
import os
import sys

from analysis.cli.common import emit_json, load_cfg, prepare_figure_dir, write_text_atomic
from analysis.config.methods import ParetoSettings


def add_arguments(p) -> None:
    """The pareto options of ``bsrvh tune``."""
    d = ParetoSettings()
    p.add_argument("--population", type=int, metavar="P", help=f"pareto: gain sets per generation (default {d.population})")
    p.add_argument("--generations", type=int, metavar="G", help=f"pareto: NSGA-II generations (default {d.generations})")
    p.add_argument("--prove", type=int, metavar="K",
                   help=f"pareto: front points given an interval proof, {d.proof_budget_s:g} s each (default {d.prove})")
    p.add_argument("--no-stress", action="store_true",
                   help="pareto: drop the stress constraint (curvature-step circle and 0.25 m start must complete)")
    p.add_argument("--out-dir", metavar="DIR", help="pareto: write front.json, front.png and a TOML per chosen point")


def _fmt(x, spec: str, none: str = "n/a") -> str:
    return none if x is None else format(x, spec)


def _text(res) -> str:
    d = res.to_dict()
    paper = d["paper_rmse_y_m"]
    lines = [f"{res.law} Pareto search, N = {res.cfg.N}: {d['evaluated']} sets evaluated, {d['feasible']} feasible, "
             f"{len(res.front)} on the front, {res.wall_s:.0f} s",
             "  paper's RMSE_y [m]: " + ", ".join(f"{p} {v:g}" for p, v in paper.items()),
             f"  {'point':<10}{'accuracy':>9}{'basin [m]':>11}{'proved e_y [m]':>16}{'zeta_min':>9}{'DM [s]':>8}  gains"]

    def row(name, p):
        g = ", ".join(f"{k} {v:.3g}" for k, v in p.gains.items()) + (f", preview {p.preview_m:.3g} m" if p.preview_m else "")
        if p.stress:
            g += "; stress: " + ", ".join(f"{k} {v['status']}" for k, v in p.stress.items())
        lines.append(f"  {name:<10}{_fmt(p.accuracy if p.rmse_y_m else None, '9.3g', '        -')}{p.basin_m:11.4g}"
                     f"{_fmt(p.proved_e_y_m, '16.3g', '               -')}{p.zeta_min:9.3f}"
                     f"{_fmt(p.delay_margin_s, '8.3g', '       -')}  {g}"
                     + ("" if p.feasible else "  (violates: " + ", ".join(k for k, v in p.violations.items() if v > 0)
                        + ")"))

    row("start", res.start)
    for name, p in res.chosen.items():
        row(name, p)
    lines.append("  front (by basin):")
    for p in res.front:
        row("", p)
    if "robust" not in res.chosen:
        lines.append("result: no feasible set on the front reaches the paper's accuracy (accuracy <= 1)")
    return "\n".join(lines)


def run_pareto(args) -> int:
    """Run the search and write its products (bad options fail before any work)."""
    from analysis.studies.pareto import pareto_front

    s = ParetoSettings(**{k: v for k, v in dict(population=args.population, generations=args.generations,
                                                 seed=args.seed, prove=args.prove).items() if v is not None},
                       stress=not args.no_stress)
    out = args.out_dir
    prepare_figure_dir(out, "--out-dir")
    cfg = load_cfg(args)
    bar = None
    if not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(total=s.generations, desc="NSGA-II generations", unit="gen", file=sys.stderr, leave=False)
    from analysis.studies.sweep import dask_client

    # processes: each worker evaluates whole candidates (CasADi and the recorded simulator), not numba batches
    with dask_client(args.dask, n_workers=args.workers, processes=True) as client:
        res = pareto_front(cfg, s, progress=(lambda g, n, f: bar.update(1)) if bar is not None else None,
                           client=client)
    if bar is not None:
        bar.close()
    if out is not None:
        from analysis.plotting import savefig

        write_text_atomic(os.path.join(out, "front.json"), json.dumps(res.to_dict(), indent=2, allow_nan=False) + "\n")
        for name in res.chosen:
            write_text_atomic(os.path.join(out, f"{name}.toml"), res.to_toml(name))
        savefig(res.plot(), os.path.join(out, "front.png"))
    if args.json:
        emit_json(res.to_dict())
    else:
        print(_text(res))
        if out is not None:
            print(f"written: {out}/front.json, front.png" + "".join(f", {n}.toml" for n in res.chosen))
    return 0
