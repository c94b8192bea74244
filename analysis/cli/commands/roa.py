"""``bsrvh roa [--equilibrium straight|curvature] [--trailers N] [--config FILE] [--json] [--figures DIR]``."""

from __future__ import annotations

from analysis.cli.common import add_config_args, emit_json, load_cfg, prepare_figure_dir
from analysis.config.methods import ROASettings


def register(sub) -> None:
    p = sub.add_parser("roa", help="region of attraction: Lyapunov inner estimate vs batched simulation")
    p.add_argument("--equilibrium", choices=("straight", "curvature"), default="straight",
                   help="straight path, or a circle of curvature --kappa (default: straight)")
    p.add_argument("--kappa", type=float, default=None, metavar="1/m",
                   help="curvature of the 'curvature' equilibrium (default: 1/15.5, the circular path's arc)")
    add_config_args(p)
    # defaults: read from analysis.config.methods.ROASettings (the one place they are written)
    d = ROASettings()
    p.add_argument("--grid", type=int, default=d.grid, metavar="N",
                   help=f"points per side of each 2-D slice (default {d.grid})")
    p.add_argument("--samples", type=int, default=d.samples, metavar="N",
                   help=f"random initial states, half in a box, half inside the estimate (default {d.samples})")
    p.add_argument("--seed", type=int, default=d.seed, help=f"random seed (default {d.seed})")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--figures", metavar="DIR", help="write the slice figures (PNG) into DIR")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=run)


def run(args) -> int:
    from analysis.roa.estimate import DEFAULT_KAPPA, estimate_roa

    cfg = load_cfg(args)
    prepare_figure_dir(args.figures)  # created on every command that has --figures
    kappa = DEFAULT_KAPPA if args.kappa is None else args.kappa
    # a value out of range raises the one-line ConfigError of ROASettings (exit 2)
    res = estimate_roa(cfg, args.equilibrium, kappa=kappa, grid=args.grid, samples=args.samples, seed=args.seed,
                       progress=not args.no_progress)
    paths = res.plot(args.figures) if args.figures else []
    if args.json:
        emit_json(res.to_dict())
        return 0
    d = res.to_dict()
    det = d["details"]

    def fmt(e):
        return (f"e_y {e['e_y_m'] * 1e3:.3g} mm, e_theta {e['e_theta_rad'] * 1e3:.3g} mrad, "
                + ", ".join(f"psi_{i + 1} {v * 1e3:.3g} mrad" for i, v in enumerate(e["psi_rad"]))
                + (f", delta {e['delta_rad'] * 1e3:.3g} mrad" if "delta_rad" in e else ""))

    print(f"BS-RVH region of attraction, {args.equilibrium} equilibrium, N = {cfg.N} "
          f"(kappa = {det['kappa_inv_m']:.5g} 1/m)")
    print(f"  equilibrium x*       {', '.join(f'{n} = {v:.5g}' for n, v in zip(det['state_order'], det['x_eq']))}")
    print(f"  Lyapunov level c     {d['lyapunov_level']:.4g} (saturation-free {det['lyapunov_level_saturation_free']:.4g};"
          f" NLP {det['level_nlp']:.4g}, {det['verification_samples']} samples, "
          f"{det['verification_violations']} violations)")
    print(f"  estimate extent      {fmt(d['certified_axis_extent'])}  (grade: optimised + sampled, not proved)")
    print(f"  simulated extent     {fmt(d['simulated_axis_extent'])}")
    s = d["sampled"]
    print(f"  sampled              {s['n']}: {s['converged']} converged, {s['jackknifed']} jackknifed, "
          f"{s['timeout']} timeout")
    print(f"  inside the estimate  {det['inside_estimate_samples']} samples, {d['inside_estimate_failures']} failures")
    print(f"  wall time            {det['wall_time_s']:.1f} s")
    for p in paths:
        print(f"  figure               {p}")
    return 0
