"""``bsrvh linearize [--equilibrium straight|curvature] [--curvature K] [--trailers N] [--config FILE] [--json] [--figures DIR]``.

Linearises the unsaturated BS-RVH closed loop about the straight-path equilibrium or a steady turn,
and reports the eigenvalues (CT and Euler DT), the Hurwitz verdict with Routh evidence, the
equilibrium, Eq. (23) at the same operating point and the margins with the loop broken at the
steering input. ``--curvature`` defaults to the circular path's arc (``1 / 15.5`` 1/m).
"""

from __future__ import annotations

import math
from pathlib import Path

from analysis.cli.common import add_config_args, law_name, emit_json, load_cfg, prepare_figure_dir
from analysis.errors import ConfigError


def register(sub) -> None:
    p = sub.add_parser("linearize", help="equilibrium, linearisation, Hurwitz, Eq. (23) and margins")
    p.add_argument("--equilibrium", choices=["straight", "curvature"], default="straight",
                   help="straight path (default) or a steady turn at --curvature")
    p.add_argument("--curvature", "--kappa", dest="curvature", type=float, metavar="K",
                   help="signed path curvature, 1/m (only with --equilibrium curvature; default 1/15.5); --kappa is an alias")
    add_config_args(p, law=True)
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--figures", metavar="DIR", help="write the pole map and a K_head x K_psi1 gain map here")
    p.set_defaults(func=run)


def resolve_curvature(args) -> float:
    """The curvature the arguments ask for (1/m); ConfigError for inconsistent options."""
    if args.equilibrium == "straight":
        if args.curvature is not None:
            raise ConfigError("--curvature: only valid with --equilibrium curvature")
        return 0.0
    from analysis.config.paths import C_RADIUS_M

    k = 1.0 / C_RADIUS_M if args.curvature is None else args.curvature
    if not math.isfinite(k) or k == 0.0:
        raise ConfigError(f"--curvature {k!r}: must be finite and nonzero (use --equilibrium straight for 0)")
    return k


def run(args) -> int:
    from analysis.linear.linearize import linearize
    from analysis.linear.margins import margins
    from analysis.linear.stability import assess

    cfg = load_cfg(args)
    kappa = resolve_curvature(args)
    prepare_figure_dir(args.figures)  # before the computation, not after
    lin = linearize(cfg, kappa)
    verdict = assess(lin, cfg=cfg)
    marg = margins(lin)
    out = lin.to_dict()
    from analysis.linear.loopplot import nyquist_count

    out.update(stability=verdict.to_dict(), margins=marg.to_dict(), nyquist=nyquist_count(lin))
    if args.figures:
        from analysis.linear.gainmap import gain_map

        d = Path(args.figures)
        d.mkdir(parents=True, exist_ok=True)
        tag = "straight" if kappa == 0 else f"kappa{kappa:+.4f}"
        poles = d / f"poles_n{cfg.N}_{tag}.png"
        lin.plot(str(poles))
        g = cfg.bsrvh
        gm = gain_map(cfg, "K_head", "K_psi1", (g.K_head / 20, g.K_head * 3), (g.K_psi[0] / 10, g.K_psi[0] * 2.5), n=61)
        gmap = d / f"gainmap_n{cfg.N}_khead_kpsi1.png"
        gm.plot(str(gmap))
        gm.save_csv(str(gmap.with_suffix(".csv")))
        from analysis.linear.loopplot import loop_figure
        from analysis.plotting import savefig

        loop = d / f"loop_n{cfg.N}_{tag}.png"
        savefig(loop_figure(lin, marg), str(loop))
        out["figures"] = [str(poles), str(loop), str(gmap), str(gmap.with_suffix(".csv"))]
        out["gain_map"] = gm.to_dict(data=False)
    if args.json:
        emit_json(out)
        return 0
    eq = lin.equilibrium
    print(f"{law_name(cfg)} linearisation, N = {cfg.N}, v0 = {cfg.run.v0_m_s:g} m/s, kappa = {kappa:.5g} 1/m")
    print(f"  equilibrium       e_y* = {eq.e_y_m * 1000:.3f} mm, delta* = {math.degrees(eq.delta_rad):.3f} deg, "
          f"psi* = " + ", ".join(f"{math.degrees(p):.3f}" for p in eq.psi_rad) + " deg")
    print(f"  verdict           {verdict.verdict} (max Re = {verdict.max_real_part:.5f} 1/s; Routh "
          f"{'all > 0' if verdict.routh_hurwitz else 'sign change'}, {verdict.routh_source})")
    for m in lin.modes:
        print(f"  lambda            {m['re']:+.4f} {m['im']:+.4f}j   zeta {m['damping']:.4f}   "
              f"tau {m['time_constant_s']:.2f} s")
    r = lin.reduced.to_dict()
    print("  Eq. (23)          " + ", ".join(f"{a:+.4f} {b:+.4f}j" for a, b in r["eigenvalues"])
          + f"   zeta {r['damping'][0]:.4f}")
    for k, line in enumerate(marg.to_text()):
        print(f"  {'margins' if k == 0 else '':<18}{line}")
    for f in out.get("figures", []):
        print(f"  figure            {f}")
    return 0
