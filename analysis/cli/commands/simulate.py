"""``bsrvh simulate --path NAME|FILE.csv [--trailers N] [--controller bsrvh|bsrvh-ff|dse|curv] [--config FILE] [--json] [--plot OUT.png]
[--out RUN.csv|RUN.npz]``."""

from __future__ import annotations

from analysis.cli.common import input_valid, add_config_args, emit_json, load_cfg, prepare_figure_file
from analysis.outputs import prepare_series_file, write_series


def register(sub) -> None:
    p = sub.add_parser("simulate", help="simulate one run and print its metrics")
    p.add_argument("--path", required=True, metavar="NAME|FILE.csv",
                   help="straight, s-curve, circular, figure-eight, or a CSV of x,y waypoints")
    add_config_args(p)
    p.add_argument("--controller", default=None,
                   help="bsrvh, bsrvh-ff, dse or curv (default: bsrvh, with the configuration's bsrvh.feedforward)")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.add_argument("--plot", metavar="OUT.png", help="write trajectories, hitch angles and steering")
    p.add_argument("--out", metavar="RUN.csv|RUN.npz",
                   help="write the time series (t, states, hitch angles, steering, errors; units in the column names)")
    p.set_defaults(func=run)


def run(args) -> int:
    from analysis.config.paths import resolve_path
    from analysis.sim.simulate import simulate

    prepare_figure_file(args.plot)  # before the run, not after
    prepare_series_file(args.out)
    cfg = load_cfg(args, valid=False)
    path = resolve_path(args.path, cfg.run.path_ds_m)  # a bad path file is one line, before the compile notice
    input_valid()
    res = simulate(cfg, path, args.controller or "bsrvh")  # an infeasible path warns in one line (cli.main)
    if args.plot is not None:
        res.plot(args.plot)
    if args.out is not None:
        write_series(args.out, res.series())
    if args.json:
        emit_json(res.to_dict())
    else:
        m = res.metrics
        print(f"{res.setup.controller} on {path.name}, N = {cfg.N}: {m.status}")
        print(f"  RMSE_y            {m.rmse_y_m:.5f} m")
        print("  |psi_i|max        " + ", ".join(f"{v:.2f}" for v in m.psi_max_deg) + " deg")
        print(f"  completion        {m.completion_pct:.2f} %")
        print(f"  duration          {m.duration_s:.2f} s ({m.steps} steps)")
        print("  max |d_i,sat|     " + ", ".join(f"{v:.3g}" for v in m.saturation_residual_max) + " rad/s")
        if args.plot:
            print(f"  figure            {args.plot}")
    return 0
