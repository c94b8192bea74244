"""``bsrvh reproduce [--config FILE] [--json] [--figures DIR]``: the paper's tables beside ours."""

from __future__ import annotations

from ..cli import add_config_args, emit_json, load_cfg


def register(sub) -> None:
    p = sub.add_parser("reproduce", help="rerun Table 2 and print it beside the paper")
    add_config_args(p, trailers=False)
    p.add_argument("--json", action="store_true", help="print the rows as JSON")
    p.add_argument("--figures", metavar="DIR", help="write the counterparts of Figs. 3-7 (PNG) into DIR")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..reproduce import reproduce_table2

    cfg = load_cfg(args)
    rep = reproduce_table2(cfg)
    if args.figures:
        from ..figures import write_reproduction_figures

        written = write_reproduction_figures(rep, args.figures)
    if args.json:
        emit_json(rep.to_dict())
    else:
        print(f"Table 2 reproduction (N = {cfg.N}, v0 = {cfg.run.v0_m_s} m/s, dt = {cfg.run.dt_s} s)")
        print(rep.to_text())
        if args.figures:
            print(f"figures: {', '.join(written)}")
    return 0
