"""``bsrvh roa [--equilibrium straight|curvature] [--method estimate|interval] [--model ct|ct-actuator|euler]
[--budget SECONDS] [--boxes N] [--level C] [--trailers N] [--config FILE] [--json] [--figures DIR]``.

``--method estimate`` (default) is the optimised-and-sampled Lyapunov level against the simulated basin;
``--method interval`` adds a proof (:mod:`analysis.roa.interval`), graded ``proved-interval``.
"""

from __future__ import annotations

import math

from analysis.cli.common import add_config_args, law_name, emit_json, load_cfg, prepare_figure_dir
from analysis.config.methods import ProofSettings, ROASettings


def register(sub) -> None:
    p = sub.add_parser("roa", help="region of attraction: Lyapunov inner estimate vs batched simulation")
    p.add_argument("--equilibrium", choices=("straight", "curvature"), default="straight",
                   help="straight path, or a circle of curvature --curvature (default: straight)")
    p.add_argument("--curvature", "--kappa", dest="kappa", type=float, default=None, metavar="1/m",
                   help="curvature of the 'curvature' equilibrium (default: 1/15.5, the circular path's arc); "
                        "--kappa is an alias")
    add_config_args(p, law=True)
    # defaults: read from analysis.config.methods.ROASettings (the one place they are written)
    d = ROASettings()
    p.add_argument("--grid", type=int, default=d.grid, metavar="N",
                   help=f"points per side of each 2-D slice (default {d.grid})")
    p.add_argument("--samples", type=int, default=d.samples, metavar="N",
                   help=f"random initial states, half in a box, half inside the estimate (default {d.samples})")
    p.add_argument("--seed", type=int, default=d.seed, help=f"random seed (default {d.seed})")
    dp = ProofSettings()
    p.add_argument("--method", choices=("estimate", "interval"), default="estimate",
                   help="estimate: optimised + sampled level (default); interval: also prove a level")
    p.add_argument("--model", choices=("ct", "ct-actuator", "euler"), default="ct",
                   help="model of the proof: continuous ideal steering, continuous with the steering state, or the "
                        "simulator's Euler map (default ct)")
    p.add_argument("--budget", type=float, default=dp.budget_s, metavar="SECONDS",
                   help=f"wall-time budget of the proof (default {dp.budget_s:g})")
    p.add_argument("--boxes", type=int, default=dp.max_boxes, metavar="N",
                   help="box-count budget of the float branch and bound: the same certificate on any machine, "
                        f"--budget then only a safety limit (default {dp.max_boxes}: the wall-time budget alone)")
    p.add_argument("--level", type=float, default=None, metavar="C",
                   help="decide this level of V (proved / refuted / undetermined) instead of the largest provable")
    p.add_argument("--lyapunov", choices=("auto", "identity"), default=dp.lyapunov,
                   help="V: best-scored candidate (default) or Q = I only")
    p.add_argument("--workers", type=int, default=dp.workers, metavar="N",
                   help=f"worker processes of the proof (default {dp.workers})")
    p.add_argument("--dask", metavar="ADDRESS", default=None,
                   help="run the proof's arb pass on a Dask scheduler (tcp://host:8786) or 'local' (default: "
                        "--workers local processes)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--figures", metavar="DIR", help="write the slice figures (PNG) into DIR")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=run)


def run(args) -> int:
    from analysis.roa.estimate import DEFAULT_KAPPA, estimate_roa

    cfg = load_cfg(args)
    prepare_figure_dir(args.figures)  # created on every command that has --figures
    kappa = DEFAULT_KAPPA if args.kappa is None else args.kappa
    if args.method == "interval":  # bad proof settings fail before any work (one line, exit 2)
        from analysis.errors import ConfigError

        settings = ProofSettings(budget_s=args.budget, max_boxes=args.boxes, workers=args.workers,
                                 lyapunov=args.lyapunov)
        if args.level is not None and not (math.isfinite(args.level) and args.level > 0):
            raise ConfigError(f"--level {args.level!r}: must be a positive finite number")
    elif any(v is not None for v in (args.level, args.dask)) or args.boxes != ProofSettings().max_boxes:
        from analysis.errors import ConfigError

        raise ConfigError("--level, --boxes and --dask apply to --method interval only")
    # a value out of range raises the one-line ConfigError of ROASettings (exit 2)
    res = estimate_roa(cfg, args.equilibrium, kappa=kappa, grid=args.grid, samples=args.samples, seed=args.seed,
                       progress=not args.no_progress)
    paths = res.plot(args.figures) if args.figures else []
    cert = None
    if args.method == "interval":
        from analysis.roa.interval.certify import certify

        kap = 0.0 if args.equilibrium == "straight" else kappa
        wit = [res.lyap.witness] if args.model == "ct" else None
        if args.dask is None:
            cert = certify(cfg, args.model, kap, level=args.level, settings=settings, witnesses=wit)
        else:
            from analysis.studies.sweep import dask_client

            with dask_client(args.dask, n_workers=args.workers) as client:
                cert = certify(cfg, args.model, kap, level=args.level, settings=settings, witnesses=wit,
                               client=client)
        if args.figures:
            from analysis.roa.plot import plot_certified

            paths += plot_certified(res, [cert], args.figures)
    if args.json:
        out = res.to_dict()
        if cert is not None:
            out = interval_json(out, cert)
        emit_json(out)
        return 0
    d = res.to_dict()
    det = d["details"]

    def fmt(e):
        return (f"e_y {e['e_y_m'] * 1e3:.3g} mm, e_theta {e['e_theta_rad'] * 1e3:.3g} mrad, "
                + ", ".join(f"psi_{i + 1} {v * 1e3:.3g} mrad" for i, v in enumerate(e["psi_rad"]))
                + (f", delta {e['delta_rad'] * 1e3:.3g} mrad" if "delta_rad" in e else ""))

    print(f"{law_name(cfg)} region of attraction, {args.equilibrium} equilibrium, N = {cfg.N} "
          f"(kappa = {det['kappa_inv_m']:.5g} 1/m)")
    print(f"  equilibrium x*       {', '.join(f'{n} = {v:.5g}' for n, v in zip(det['state_order'], det['x_eq']))}")
    print(f"  Lyapunov level c     {d['lyapunov_level']:.4g} (saturation-free {det['lyapunov_level_saturation_free']:.4g};"
          f" NLP {det['level_nlp']:.4g}, {det['verification_samples']} samples, "
          f"{det['verification_violations']} violations)")
    print(f"  estimate extent      {fmt(d['estimate_axis_extent'])}  (grade: optimised + sampled, not proved)")
    print(f"  simulated extent     {fmt(d['simulated_axis_extent'])}")
    s = d["sampled"]
    print(f"  sampled              {s['n']}: {s['converged']} converged, {s['jackknifed']} jackknifed, "
          f"{s['timeout']} timeout")
    print(f"  inside the estimate  {det['inside_estimate_samples']} samples, {d['inside_estimate_failures']} failures")
    print(f"  wall time            {det['wall_time_s']:.1f} s")
    if cert is not None:
        c = cert.to_dict()
        print(f"  proof ({c['grade']}) model {c['model']}: {c['model_text']}")
        print(f"    V                  {c['lyapunov']}; verdict {c['verdict']}"
              + (f" ({c['reason']})" if c["reason"] else ""))
        print(f"    proved level       {c['level']:.4g}   bracket [{c['bracket'][0]:.4g}, "
              + ("none found" if c["bracket"][1] is None else f"{c['bracket'][1]:.4g}") + "]"
              + f"   inner ball rho {c['rho']:.3g} ({c['contraction']['rule']})")
        print(f"    proved extent      {fmt(c['extents'])}")
        print(f"    boxes              {c['boxes_proved']} proved in arb, {c['boxes_left']} left "
              f"({c['left_fraction']:.3g} of the volume); wall {c['wall_s']['total']:.1f} s "
              f"(select {c['wall_s']['select']:.1f}, search {c['wall_s']['search']:.1f}, arb {c['wall_s']['arb']:.1f})")
        b = c["budget"]
        print("    budget             " + (f"{b['max_boxes']} boxes" if b["max_boxes"] else "wall time alone")
              + f", {b['budget_s']:g} s; stopped by {b['stopped_by']}"
              + ("" if b["reproducible"] else " (the level depends on the machine's speed and load)"))
        print(f"    P (V = (x - x*)^T P (x - x*), order {', '.join(c['state_order'])}; exact W in --json):")
        for row in c["P"]:
            print("      [" + ", ".join(f"{v: .6e}" for v in row) + "]")
        if c["counterexample"] is not None:
            ce = c["counterexample"]
            print(f"    counterexample     V = {ce['V']:.4g}, {ce['decrease_is']} = {ce['decrease']:.3g} at "
                  f"x = ({', '.join(f'{v:.6g}' for v in ce['x'])})")
    for p in paths:
        print(f"  figure               {p}")
    return 0


def interval_json(estimate: dict, cert) -> dict:
    """``roa --method interval --json``: ``certified`` (the proof), ``estimate`` (today's level with its grade),
    the simulated extents and the proved / simulated ratio per axis."""
    c = cert.to_dict()
    sim = estimate["simulated_axis_extent"]
    ratio = {k: (None if not sim.get(k) else c["extents"][k] / sim[k]) for k in ("e_y_m", "e_theta_rad")}
    ratio["psi_rad"] = [p / s if s else None for p, s in zip(c["extents"]["psi_rad"], sim["psi_rad"])]
    return {
        "certified": c,
        "estimate": {"grade": "optimised", "model": "ct", "level": estimate["lyapunov_level"],
                     "extents": estimate["estimate_axis_extent"], "note": "IPOPT multi-start level checked by "
                     "dense sampling; not proved (V with Q = I)"},
        "simulated_axis_extent": sim,
        "proved_over_simulated": ratio,
        "estimate_details": estimate,
    }
