"""``bsrvh reproduce [--config FILE] [--json] [--figures DIR]``: the paper's tables beside ours.

Table 2 runs with the given (default N = 2) configuration. Table 3 (BS-RVH, N = 3) runs with the
embedded N = 3 configuration unless ``--config`` itself has three trailers, in which case the
Table 2 run already is the N = 3 run and is not repeated.
"""

from __future__ import annotations

from analysis.cli.common import add_config_args, emit_json, load_cfg, prepare_figure_dir


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="rerun Table 2 and print it beside the paper")
    add_config_args(p, trailers=False)
    p.add_argument("--json", action="store_true", help="print the rows as JSON")
    p.add_argument("--figures", metavar="DIR", help="write the counterparts of Figs. 3-8 (PNG) into DIR")
    p.add_argument("--table3-config", metavar="FILE.toml",
                   help="N = 3 configuration for Table 3 (default: the embedded one), e.g. a `bsrvh tune --out` file")
    p.set_defaults(func=run)


def run(args) -> int:
    from analysis.studies.reproduce import reproduce_table2, reproduce_table3

    cfg = load_cfg(args)
    prepare_figure_dir(args.figures)  # before the runs, not after
    rep = reproduce_table2(cfg)
    cfg3 = None
    if args.table3_config:
        from analysis.config.params import load_config

        cfg3 = load_config(args.table3_config, 3)
    rep3 = reproduce_table3(cfg3) if cfg.N != 3 or cfg3 is not None else None
    if args.figures:
        from analysis.studies.figures import write_fig8, write_reproduction_figures

        written = write_reproduction_figures(rep, args.figures)
        written += write_fig8(rep3 if rep3 is not None else rep, args.figures)
    if args.json:
        emit_json(rep.to_dict() + (rep3.to_dict() if rep3 is not None else []))
    else:
        print(f"Table 2 reproduction (N = {cfg.N}, v0 = {cfg.run.v0_m_s} m/s, dt = {cfg.run.dt_s} s)")
        print(rep.to_text())
        if rep3 is not None:
            print("")
            src = args.table3_config or "embedded configuration"
            print(f"Table 3 reproduction (BS-RVH, N = 3, {src}: {_n3_summary(rep3.runs)})")
            print(rep3.to_text(fig7=False))
        if args.figures:
            print(f"figures: {', '.join(written)}")
    return 0


def _n3_summary(runs: dict) -> str:
    """Speed and gains of the Table 3 runs, one line (the embedded K_psi3 is ours, not the paper's)."""
    c = next(iter(runs.values())).setup.cfg
    b = c.bsrvh
    return (f"v0 = {c.run.v0_m_s:g} m/s, K_ct = {b.K_ct:g}, K_soft = {b.K_soft:g}, K_head = {b.K_head:g}, "
            f"K_psi = {list(b.K_psi)}")
