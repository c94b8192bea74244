"""``bsrvh validate [--trailers N] [--config FILE] [--json] [--plot OUT.png]``: the CasADi checks."""

from __future__ import annotations

from analysis.cli.common import add_config_args, emit_json, load_cfg, prepare_figure_file


def register(sub) -> None:
    p = sub.add_parser("validate", help="CasADi checks: AD vs sympy Jacobians, CVODES vs Euler, rootfinder")
    add_config_args(p, law=True)
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--plot", metavar="OUT.png", help="write the Euler-vs-CVODES convergence plot")
    p.set_defaults(func=run)


def run(args) -> int:
    from analysis.roa.casadi_check import validate

    prepare_figure_file(args.plot)
    res = validate(load_cfg(args))
    if args.plot is not None:
        res.plot(args.plot)
    if args.json:
        emit_json(res.to_dict())
        return 0
    kappas = ", ".join(f"{j['kappa']:.4g}" for j in res.jacobians)
    print(f"Jacobian, CasADi AD vs sympy: max |diff| = {res.jacobian_max_abs_diff:.3g} (kappa = {kappas} 1/m)")
    print(f"Equilibria, rootfinder vs closed form: max |diff| = {res.equilibrium_max_abs_diff:.3g}")
    print(f"Euler (exact projection, no rate limit) vs CVODES (1e-12), kappa = {res.kappa:.4g} 1/m, "
          f"t = {res.horizon_s:g} s:")
    print(res.table())
    print(f"observed order {res.observed_order:.3f}")
    if args.plot:
        print(f"figure {args.plot}")
    return 0
