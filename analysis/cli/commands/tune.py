"""``bsrvh tune [--trailers N] [--config FILE] [--budget N] [--seed S] [--out gains.toml] [--json] [--dask ADDRESS]``.

Searches BS-RVH gains (:func:`analysis.studies.tune.tune`) on a local Dask cluster (2 workers) by default,
on an existing cluster with ``--dask tcp://host:8786``, or in this process with ``--dask off``.
"""

from __future__ import annotations

import os

from analysis.cli.commands.tune_pareto import add_arguments, run_pareto
from analysis.cli.common import add_config_args, law_name, emit_json, load_cfg, prepare_figure_file, write_text_atomic
from analysis.config.methods import TuneSettings
from analysis.errors import ConfigError


def register(sub) -> None:
    p = sub.add_parser("tune", help="search BS-RVH gains: linear filter, then simulation on every path")
    add_config_args(p, law=True)
    d = TuneSettings()
    p.add_argument("--budget", type=int, metavar="N",
                   help=f"gain sets to simulate, each on every built-in path (default {d.budget})")
    p.add_argument("--seed", type=int, metavar="S", help=f"random seed (default {d.seed})")
    p.add_argument("--sigma", type=float, metavar="1/S",
                   help=f"linear filter: required decay rate, max Re lambda <= -sigma (default {d.sigma:g} 1/s)")
    p.add_argument("--out", metavar="FILE.toml", help="write the chosen gains as a configuration for --config "
                   "(an existing file only with --force; never the --config file)")
    p.add_argument("--force", action="store_true", help="allow --out to overwrite an existing file")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--dask", metavar="ADDRESS", default="local",
                   help="'local' (default: a 2-worker local cluster), a scheduler address, or 'off'")
    p.add_argument("--workers", type=int, default=2, metavar="W", help="workers of the local cluster (default 2)")
    p.add_argument("--plot", metavar="FILE.png", help="write the search history and eigenvalues")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--objective", choices=("rmse", "pareto"), default="rmse",
                   help="rmse (default): the lexicographic RMSE search; pareto: NSGA-II on accuracy against basin "
                        "(docs/robust.md)")
    add_arguments(p)
    p.set_defaults(func=run)


def _check_out(path: str, config: str | None = None, force: bool = False) -> None:
    """Refuse an --out we could not write, before spending the budget."""
    if not path.lower().endswith(".toml"):
        raise ConfigError(f"--out {path}: the file name must end in .toml")
    if os.path.isdir(path):
        raise ConfigError(f"--out {path}: is a directory")
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise ConfigError(f"--out {path}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK) or (os.path.exists(path) and not os.access(path, os.W_OK)):
        raise ConfigError(f"--out {path}: not writable")
    if config is not None and os.path.exists(path) and os.path.samefile(path, config):
        raise ConfigError(f"--out {path}: is the --config file; write the tuned gains to another file")
    if os.path.exists(path) and not force:
        raise ConfigError(f"--out {path}: exists; choose another name or pass --force to overwrite it")


def _margins_lines(lin, mar) -> list[str]:
    """Straight-path eigenvalues and the margins of the loop broken at the steering input (a Margins object)."""
    from analysis.studies.tune import linear_summary

    s = linear_summary(lin)
    lam = ", ".join(f"{re:.3f}{im:+.3f}j" for re, im in s["eigenvalues"])
    out = [f"  straight-path eigenvalues [1/s]: {lam}",
           f"  {s['verdict']}: decay rate {s['decay_rate']:.4f} 1/s, min damping {s['min_damping']:.3f}"]
    return out + [f"  {'margins: ' if k == 0 else '         '}{line}" for k, line in enumerate(mar.to_text())]


def _text(res) -> str:
    from analysis.model.gains import gain_names

    names = gain_names(res.cfg.N)
    lines = [f"{law_name(res.cfg)} gain search, N = {res.cfg.N}, v0 = {res.cfg.run.v0_m_s} m/s: seed {res.settings['seed']}, "
             f"budget {res.settings['budget']}, {res.filter_stats['passed']}/{res.filter_stats['drawn']} draws passed "
             f"the linear filter (sigma = {res.settings['sigma']} 1/s), wall time {res.wall_time_s:.1f} s"]
    for title, g, met, lin, mar in (
            ("start", res.baseline_gains, res.baseline_metrics, res.baseline_linearization, res.baseline_margins),
            ("tuned", res.gains, res.metrics, res.linearization, res.margins)):
        lines.append("")
        lines.append(f"{title}: " + ", ".join(f"{n} = {v:.4g}" for n, v in zip(names, g)))
        lines.extend(_margins_lines(lin, mar))
        for p, m in met.items():
            psi = ", ".join(f"{x:.2f}" for x in m["psi_max_deg"])
            lines.append(f"  {p:<13}{m['status']:<10} RMSE_y {m['rmse_y_m']:.4f} m  |psi|max [{psi}] deg  "
                         f"C {m['completion_pct']:.2f} %")
    lines.append("")
    if not res.start_passed_filter:
        lines.append("result: the start gains fail the linear filter, so they were not a candidate")
    if not res.improved:
        lines.append("result: no better gain set was found within the budget; the start gains are kept")
    else:
        lines.append("result: tuned against start, RMSE_y per path [m]: " + "; ".join(
            f"{p} {a[0]:.4f} -> {a[1]:.4f}" + ("" if s[0] == s[1] else f" ({s[0]} -> {s[1]})")
            for p, d in res.comparison().items() for a, s in [(d["rmse_y_m"], d["status"])]))
    return "\n".join(lines)


def run(args) -> int:
    from analysis.studies.tune import tune_on_cluster

    TuneSettings.with_overrides(budget=args.budget, seed=args.seed, sigma=args.sigma)  # bad values: exit 2 now
    if args.workers < 1:
        raise ConfigError(f"--workers {args.workers}: must be at least 1")
    if args.objective == "pareto":
        return run_pareto(args)
    if args.out:
        _check_out(args.out, args.config, args.force)
    prepare_figure_file(args.plot)
    cfg = load_cfg(args)
    res = tune_on_cluster(cfg, address=args.dask, n_workers=args.workers, budget=args.budget, seed=args.seed,
                          sigma=args.sigma, progress=not args.no_progress)
    if args.out:
        write_text_atomic(args.out, res.to_toml())
    if args.plot:
        res.plot(args.plot)
    if args.json:
        d = res.to_dict()
        d["out"] = args.out
        emit_json(d)
    else:
        print(_text(res))
        print("")
        print(f"configuration written to {args.out}" if args.out else "configuration (use --out FILE.toml to save):")
        if not args.out:
            print(res.to_toml())
    return 0
