"""The sections of ``bsrvh report`` (see :mod:`analysis.report.build`), each built from result objects.

Each builder takes the :class:`analysis.report.build.Context`, stores the result objects it made in
``ctx.results`` (the findings read them there) and returns a :class:`analysis.report.build.Section`.
"""

from __future__ import annotations

import math

import numpy as np

from analysis.errors import ConfigError
from analysis.config.paths import C_RADIUS_M
from analysis.report.build import (REFERENCE_RULES, ROA_SETTINGS, Context, Section, _carried_over_n3, config_section, eig_text, fmt,
                     optional_module, unavailable)

__all__ = ["DISPLAY", "STEPS"]

CURVED = ("s-curve", "circular", "figure-eight")
#: Lateral offset (m) of the straight-path start used to probe saturation (findings, bounds section).
OFFSET_M = 0.3


def _derivation(ctx: Context) -> Section:
    from derivations.summary import chain_form_residual, derivation_equations

    sec = Section("derivation", "Derivation summary (generated from derivations/)")
    sec.text("Every equation below is printed by sympy.latex from the objects in derivations/ "
             "(kinematics.derive_chain, bsrvh.bsrvh_law, bsrvh.steering_constraint, bounds), via "
             "derivations/summary.py; docs/theory.md carries the same generated block and tests/test_docs.py keeps "
             "it in sync. Sub-expressions defined by an earlier line are shown by their symbol. The chain is "
             "derived from hitch geometry and no-slip; the compact forms v_i = v_{i-1} cos psi_i and "
             "theta_i' = v_{i-1} sin(psi_i) / L_i equal the derived expressions to the residual shown.")
    res = {}
    for n in sorted(ctx.cfgs):
        eqs = derivation_equations(n)
        res[n] = chain_form_residual(n)
        sec.equations(f"N = {n}: {len(eqs)} equations (compact chain forms vs derived: max |diff| = {res[n]:.1e})"
                      + ("" if n == min(ctx.cfgs) else " — click to expand"), eqs, open_=n == min(ctx.cfgs))
    sec.data = dict(chain_form_residual={str(n): r for n, r in res.items()},
                    equations={str(n): [e.to_dict() for e in derivation_equations(n)] for n in ctx.cfgs})
    has23 = any(e.key == "hurwitz.eq23" for n in ctx.cfgs for e in derivation_equations(n))
    if not has23:
        sec.text("Eq. (23) (reduced terminal-trailer polynomial): not available in this build "
                 "(derivations.error_dynamics.reduced_terminal_model has not landed).")
    return sec


def _rows_table(sec: Section, rep, caption: str) -> None:
    rows = []
    for r in rep.rows:
        p = r.paper or {}
        rel = f"{100 * (r.rmse_y_m / p['rmse_y_m'] - 1):+.0f} %" if p.get("rmse_y_m") else "-"
        rows.append([r.path, r.controller, r.status, f"{r.rmse_y_m:.4f}", fmt(p.get("rmse_y_m")), rel,
                     ", ".join(f"{v:.2f}" for v in r.psi_max_deg),
                     ", ".join(f"{v:.2f}" for v in p.get("psi_max_deg", [])) or "-",
                     f"{r.completion_pct:.2f}", fmt(p.get("completion_pct")),
                     fmt(max(r.saturation_residual_max), 3),
                     "-" if r.rmse_reduction_vs_curv_pct is None else f"{r.rmse_reduction_vs_curv_pct:.1f} %"])
    sec.table(["path", "controller", "status", "RMSE_y [m]", "paper", "diff", "|psi_i|max [deg]", "paper",
               "C [%]", "paper", "max |d_sat| [rad/s]", "reduction vs CURV"], rows, caption)


def _reference_rule_rows(ctx: Context, sec: Section, rep2) -> list:
    """BS-RVH on every curved path with the other reference rule (``run.interpolate_reference``) beside Table 2."""
    from analysis.config.paths import builtin_path
    from analysis.sim.simulate import simulate

    cfg = ctx.cfgs[2]
    other = cfg.with_overrides({"run": {"interpolate_reference": not cfg.run.interpolate_reference}})
    name = REFERENCE_RULES
    rows, out = [], []
    for path_name in ("s-curve", "circular", "figure-eight"):
        base = rep2.runs.get(("bsrvh", path_name, 2))
        if base is None:
            continue
        alt = simulate(other, builtin_path(path_name, other.run.path_ds_m))
        ctx.results[f"reference_rule_{path_name}"] = alt
        for rule, res in ((cfg.run.interpolate_reference, base), (not cfg.run.interpolate_reference, alt)):
            ch = res.chatter
            rows.append([path_name, name[rule], res.metrics.status, f"{res.metrics.rmse_y_m:.4f}",
                         ", ".join(f"{p:.2f}" for p in res.metrics.psi_max_deg), f"{ch.rate_limited_pct:.1f}",
                         f"{ch.max_command_step_deg:.2f}"])
            out.append(dict(path=path_name, interpolate_reference=rule, **res.metrics.to_dict(), **ch.to_dict()))
    if rows:
        sec.table(["path", "reference pose", "status", "RMSE_y [m]", "|psi|max [deg]", "rate-limited steps [%]",
                   "largest step of delta_cmd [deg]"], rows,
                  "BS-RVH, N = 2: the paper's nearest-sample reference against the continuous projection "
                  "(run.interpolate_reference, docs/paths.md (b')). The sample rule's steering chatter is an "
                  "artefact of theta_ref moving in steps of kappa ds.")
    circ = rep2.runs.get(("bsrvh", "circular", 2))
    alt = ctx.results.get("reference_rule_circular")
    if circ is not None and alt is not None:
        from analysis.plotting import plot_steering_comparison

        runs = {name[cfg.run.interpolate_reference]: circ, name[not cfg.run.interpolate_reference]: alt}
        sec.figure(ctx.fig(plot_steering_comparison(runs), "steering_reference_rule_circular.png"),
                   "Steering on the circular path (BS-RVH, N = 2) with both reference rules; zoom: commanded "
                   "(thin) and applied (thick).")
    return out


def _tables(ctx: Context) -> Section:
    from analysis.studies.figures import write_fig8, write_reproduction_figures
    from analysis.studies.reproduce import PAPER_REDUCTION_PCT, reproduce_table2, reproduce_table3

    sec = Section("tables", "Table 2 and Table 3 reproduction beside the paper")
    data = {}
    if 2 in ctx.cfgs:
        rep2 = reproduce_table2(ctx.cfgs[2], progress=ctx.progress)
        ctx.results["rep2"] = rep2
        sec.text(f"Table 2 (N = 2, v0 = {ctx.cfgs[2].run.v0_m_s:g} m/s): DSE, CURV and BS-RVH on every path, "
                 f"ours beside the paper's value. The paper states BS-RVH reductions of "
                 f"{', '.join(f'{v:.1f} %' for v in PAPER_REDUCTION_PCT.values())} against CURV.")
        _rows_table(sec, rep2, "Table 2. 'diff' is ours relative to the paper; the paper did not tabulate the "
                    "straight path for N = 2.")
        for f in write_reproduction_figures(rep2, ctx.fig_dir):
            name = f.rsplit("/", 1)[-1]
            sec.figure(f"figures/{name}", f"{name}: counterpart of the paper's figure (written by "
                       "analysis.studies.figures.write_reproduction_figures)")
        data["table2"] = rep2.to_dict()
        data["reference_rule"] = _reference_rule_rows(ctx, sec, rep2)
        fig7 = rep2.fig7()
        if fig7 is not None:
            data["fig7"] = fig7
            sec.table(["body", "v range [m/s]", "peak |dv/dt| [m/s^2]"],
                      [[i, fmt(v, 5), fmt(a, 3)] for i, (v, a) in enumerate(zip(fig7["v_range_m_s"],
                                                                                fig7["accel_peak_m_s2"]))],
                      "Fig. 7 numbers (BS-RVH, figure-eight, N = 2). Paper: v_1 in [-0.400, -0.3968], v_2 in "
                      "[-0.400, -0.3953] m/s, |a| within 1.5e-3 m/s^2.")
    if 3 in ctx.cfgs:
        cfg3 = ctx.cfgs[3]
        rep3 = reproduce_table3(cfg3, progress=ctx.progress)
        rep3c = reproduce_table3(_carried_over_n3(), progress=ctx.progress)
        ctx.results.update(rep3=rep3, rep3_carried=rep3c)
        g = cfg3.bsrvh
        sec.text(f"Table 3 (BS-RVH, N = 3, v0 = {cfg3.run.v0_m_s:g} m/s) with the embedded N = 3 gains "
                 f"K_ct = {g.K_ct:.4g}, K_soft = {g.K_soft:.4g}, K_head = {g.K_head:.4g}, "
                 f"K_psi = [{fmt(list(g.K_psi))}] (from `bsrvh tune`; the paper gives no N = 3 gains).")
        _rows_table(sec, rep3, "Table 3 with the embedded (tuned) gains. Table 3's '<0.001' entries are shown "
                    "as 0.001.")
        _rows_table(sec, rep3c, "Table 3 with the N = 2 gains carried over stage by stage (K_psi = [2, 1, 1], "
                    "analysis/config/data/carried_over_n3.toml).")
        for rep, name, title in ((rep3, "fig8_bsrvh_N3.png", "embedded N = 3 gains"),
                                 (rep3c, "fig8_bsrvh_N3_carried_over.png", "carried-over N = 2 gains")):
            for f in write_fig8(rep, ctx.fig_dir, name=name, title=title):
                sec.figure(f"figures/{name}", f"Fig. 8 counterpart, {title} (analysis.studies.figures.write_fig8)")
        data.update(table3=rep3.to_dict(), table3_carried_over=rep3c.to_dict())
    sec.data = data
    return sec


def _validate_results(ctx: Context) -> dict:
    """CasADi validation per N: N = 2 here, N = 3 from the worker."""
    if "validate" in ctx.results:
        return ctx.results["validate"]
    out = {}
    cc = optional_module("analysis.roa.casadi_check")
    if cc is not None:
        for n in sorted(ctx.cfgs):
            if n == 3 and ctx.worker is not None:
                out[n] = ctx.worker.result()["validate"]
            else:
                out[n] = cc.validate(ctx.cfgs[n])
    ctx.results["validate"] = out
    return out


def _equilibria(ctx: Context) -> Section:
    title = "Equilibria"
    val = _validate_results(ctx)
    if not val:
        return unavailable("equilibria", title, "analysis.roa.casadi_check")
    sec = Section("equilibria", title)
    sec.text("Equilibria of the closed loop in error coordinates x = (e_y, e_theta, psi_N, ..., psi_1) on the "
             "straight path (kappa = 0) and on the circular path's arc (kappa = 1/15.5 1/m): CasADi's Newton "
             "rootfinder started at 0 against the closed-form reduction (analysis.roa.casadi_check.validate). BS-RVH "
             "has no curvature feedforward, so the steady e_y is nonzero on the arc.")
    rows, data = [], {}
    for n, v in sorted(val.items()):
        for e in v.equilibria:
            x = e["rootfinder"]
            rows.append([n, fmt(e["kappa"]), f"{x[0] * 1e3:.4g}", f"{x[1] * 1e3:.4g}",
                         ", ".join(f"{math.degrees(a):.3f}" for a in x[2:][::-1]), f"{e['max_abs_diff']:.1e}"])
        data[str(n)] = v.equilibria
    sec.table(["N", "kappa [1/m]", "e_y* [mm]", "e_theta* [mrad]", "psi_1*..psi_N* [deg]",
               "|rootfinder - closed form|"], rows)
    lz = optional_module("analysis.linear.linearize")
    if lz is None:
        sec.text("Steady steering angles and e_h* (derivations/equilibria.py, issue #4): not available in this build.")
    else:
        rows2, steady = [], {}
        for label, cfg in _linear_cases(ctx):
            for kappa in (1 / 15.5, -1 / 15.5):
                eq = lz.find_equilibrium(cfg, kappa)
                steady[f"{label} kappa={kappa:+.5f}"] = dict(delta_deg=math.degrees(eq.delta_rad), e_h_rad=eq.e_h_rad,
                                                             e_y_m=eq.e_y_m, psi_rad=list(eq.psi_rad))
                rows2.append([label, fmt(kappa, 4), f"{math.degrees(eq.delta_rad):.3f}", f"{eq.e_h_rad * 1e3:.4g}",
                              f"{eq.e_y_m * 1e3:.4g}", ", ".join(f"{math.degrees(a):.3f}" for a in eq.psi_rad)])
        sec.table(["case", "kappa [1/m]", "delta* [deg]", "e_h* [mrad]", "e_y* [mm]", "psi_1*..psi_N* [deg]"], rows2,
                  "Steady turns from derivations/equilibria.py (closed form, issue #4) via analysis.linear.linearize."
                  "find_equilibrium; both turn directions (the offsets flip sign).")
        data["steady_turns"] = steady
    sec.data = data
    return sec


def _eq23_roots(cfg) -> list | None:
    """Roots of the derived Eq. (23) at ``cfg`` on the straight path (u_N = |v0|), if the reduced model has landed."""
    import sympy as sp

    from derivations.summary import eq23_polynomial

    poly = eq23_polynomial(cfg.N)
    if poly is None:
        return None
    g = cfg.bsrvh
    vals = {"K_head": g.K_head, "K_ct": g.K_ct, "K_soft": g.K_soft, "u_N": abs(cfg.run.v0_m_s), "v0": cfg.run.v0_m_s}
    poly = poly.subs({sym: vals[str(sym)] for sym in poly.free_symbols if str(sym) in vals})
    lam = list(poly.free_symbols)
    if len(lam) != 1:
        return None
    return [complex(r) for r in sp.Poly(poly, lam[0]).nroots()]


def _error_coordinate_table(ctx: Context, sec: Section, cases: list) -> None:
    """Issue #4's linearisation in error coordinates at kappa = 0 and the circular arc, both turn directions."""
    lz = optional_module("analysis.linear.linearize")
    if lz is None or not hasattr(lz, "linearize"):
        sec.text("Linearisation in error coordinates at the curvature equilibria, the Euler map and the symbolic "
                 "Routh-Hurwitz conditions (analysis/linear/linearize.py, analysis/linear/stability.py, issue #4): not available "
                 "in this build.")
        return
    kap = 1.0 / 15.5
    rows, data = [], {}
    try:
        for label, cfg in cases:
            for k in (0.0, kap, -kap):
                lin = lz.linearize(cfg, k)
                d = lin.to_dict()
                rows.append([label, fmt(k, 4), eig_text(d["eigenvalues_ct"]), "yes" if d["hurwitz"] else "NO",
                             fmt(d["spectral_radius_dt"], 6), eig_text(d["reduced_eq23"]["eigenvalues"])])
                data[f"{label} kappa={k:.5g}"] = d
                if label.startswith("N = 2") and k == 0.0:
                    ctx.results["linearize_n2"] = lin
                    sec.figure(ctx.fig(lin.plot(None), "poles_N2_straight.png"),
                               "N = 2, straight: full-chain poles against Eq. (23) (Linearization.plot)")
    except Exception as exc:  # issue #4 still landing: say so rather than stop the report
        sec.text(f"analysis.linear.linearize is present but failed in this build: {type(exc).__name__}: {exc}")
        return
    sec.table(["case", "kappa [1/m]", "eigenvalues (CT) [1/s]", "Hurwitz", "Euler spectral radius",
               "Eq. (23) at this point [1/s]"], rows, "analysis.linear.linearize: unsaturated loop in error coordinates "
              "(e_y, e_theta, psi_N..psi_1), derived symbolically; Euler map I + dt A.")
    sec.data["error_coordinates"] = data


def _linear_cases(ctx: Context) -> list:
    """(label, Config) of the linear analysis: each configured N, plus the N = 2 gains carried over to N = 3."""
    cases = [(f"N = {n}" + (" (embedded, tuned)" if n == 3 else " (paper gains)"), ctx.cfgs[n]) for n in sorted(ctx.cfgs)]
    if 3 in ctx.cfgs:
        cases.append(("N = 3 (N = 2 gains carried over)", _carried_over_n3()))
    return cases


def _gain_map(ctx: Context, sec: Section) -> None:
    gm = optional_module("analysis.linear.gainmap")
    if gm is None:
        sec.text("Gain-space Hurwitz maps (analysis/linear/gainmap.py, issue #4): not available in this build.")
        return
    maps = {}
    for n in sorted(ctx.cfgs):
        g = gm.gain_map(ctx.cfgs[n], "K_head", "K_psi1", (0.05, 5.0), (0.1, 10.0), n=61)
        d = g.to_dict(data=False)
        maps[str(n)] = d
        sec.figure(ctx.fig(g.plot(None), f"gainmap_N{n}_khead_kpsi1.png"),
                   f"N = {n}: Hurwitz region over (K_head, K_psi1), other gains as configured, configured point marked; "
                   f"stable fraction {fmt(d['stable_fraction'], 3)}, Routh vs eigenvalue agreement "
                   f"{fmt(d['agreement'], 4)} (GainMap.plot)")
    sec.data["gain_maps"] = maps


def _linearization(ctx: Context) -> Section:
    title = "Linearisation and Hurwitz (Eq. 23 against the full chain)"
    tune = optional_module("analysis.studies.tune")
    if tune is None:
        return unavailable("linearization", title, "analysis.studies.tune / analysis.linear.linearize")
    sec = Section("linearization", title)
    sec.text("Full chain: the closed loop (plant + unsaturated BS-RVH) linearised about the straight-path "
             "equilibrium (analysis.studies.tune.linear_margins, central differences of the compiled kinematics and law; "
             "N + 2 eigenvalues). Eq. (23): the paper's reduced terminal-trailer polynomial "
             "lambda^2 + K_head lambda + u_N K_head c, c = K_ct / (K_soft + |v0|), u_N = |v0| on the straight path.")
    cases = _linear_cases(ctx)
    rows, data = [], {}
    for label, cfg in cases:
        m = tune.linear_margins(cfg)
        ev = m["eigenvalues"]
        lam = np.array([complex(*p) for p in ev])
        zeta = [(-z.real / abs(z)) if abs(z) > 0 else 1.0 for z in lam]
        r23 = _eq23_roots(cfg)
        hurwitz = bool(max(lam.real) < 0)
        rows.append([label, eig_text(ev), "yes" if hurwitz else "NO", fmt(min(zeta), 3), fmt(m["decay_rate"], 3),
                     "-" if r23 is None else eig_text(r23),
                     "-" if r23 is None else fmt(min(-z.real / abs(z) for z in r23), 3)])
        data[label] = dict(margins=m, eq23_roots=r23, hurwitz=hurwitz)
        ctx.results.setdefault("linear", {})[label] = data[label]
    sec.table(["case", "full-chain eigenvalues [1/s]", "Hurwitz", "min damping", "decay rate [1/s]",
               "Eq. (23) roots [1/s]", "Eq. (23) damping"], rows,
              "Straight path. Curvature equilibria: eigenvalues in the region-of-attraction section (CasADi AD Jacobian).")
    sec.data = data
    _error_coordinate_table(ctx, sec, cases)
    _gain_map(ctx, sec)
    return sec


def _margins(ctx: Context) -> Section:
    title = "Margins"
    lin = ctx.results.get("linear")
    if not lin:
        return unavailable("margins", title, "analysis.studies.tune / analysis.linear.margins")
    sec = Section("margins", title)
    sec.text("Loop broken at the steering input, straight-path linearisation (analysis.studies.tune.linear_margins): the "
             "interval of loop-gain factors on the steering command that keeps the loop Hurwitz (exact eigenvalue "
             "scan; '-' = unbounded within 1e-3..1e3), python-control's phase margin and stability margin "
             "(min |1 + L(jw)|).")
    rows = []
    for label, d in lin.items():
        m = d["margins"]
        lo, hi = m["gain_margin_interval"]
        rows.append([label, fmt(lo, 4), fmt(hi, 4), fmt(m["phase_margin_deg"], 4), fmt(m["gain_crossover_rad_s"], 4),
                     fmt(m["stability_margin"], 4)])
    sec.table(["case", "min loop gain", "max loop gain", "phase margin [deg]", "crossover [rad/s]",
               "stability margin"], rows)
    sec.data = {k: v["margins"] for k, v in lin.items()}
    mg, lz = optional_module("analysis.linear.margins"), optional_module("analysis.linear.linearize")
    if mg is None or lz is None:
        sec.text("Delay margins and their nonlinear-simulation cross-checks (analysis/linear/margins.py, issue #4): not "
                 "available in this build.")
        return sec
    rows, data = [], {}
    for label, cfg in _linear_cases(ctx):
        d = mg.margins(lz.linearize(cfg)).to_dict()
        data[label] = d
        rows.append([label, "yes" if d["nominal_stable"] else "NO", fmt(d["gain_margins"], 4),
                     fmt(d["phase_margins_deg"], 4), fmt(d["delay_margin_s"], 4), fmt(d["gain_interval"], 4),
                     fmt(d["gain_interval_dt"], 4), fmt(d["delay_margin_dt_s"], 3), fmt(d["stability_margin"], 4)])
    sec.table(["case", "stable", "gain margins", "phase margins [deg]", "delay margin [s]", "exact gain interval (CT)",
               "gain interval (Euler, dt)", "delay tolerated (Euler) [s]", "stability margin"], rows,
              "analysis.linear.margins.margins on analysis.linear.linearize (straight path): python-control margins of "
              "L = -K (sI - A_ol)^-1 B and the exact gain/delay limits. A gain margin below 1 is a lower margin (the "
              "open loop is unstable).")
    sec.data["issue4"] = data
    rows, cross = [], {}
    curves = [(f"N = {n}, kappa = {sign}1/{C_RADIUS_M:g}", ctx.cfgs[n], sign_v / C_RADIUS_M)
              for n in sorted(ctx.cfgs) for sign, sign_v in (("+", 1.0), ("-", -1.0))]
    skipped = []
    for label, cfg, kappa in [(lab, c, 0.0) for lab, c in _linear_cases(ctx)] + curves:
        try:
            lin_ = lz.linearize(cfg, kappa=kappa)
            if not mg.margins(lin_).nominal_stable:
                continue
            from analysis.linear.crosscheck import crosscheck

            c = crosscheck(cfg, lin_).to_dict()
        except ConfigError as e:  # e.g. no steady turn at this curvature for a user configuration
            skipped.append(f"{label}: {e}")
            continue
        cross[label] = c
        rows.append([label, fmt(c["gain_interval_linear_dt"], 4), fmt(c["gain_interval_sim"], 4),
                     str(c["delay_steps_linear"]), str(c["delay_steps_sim"])])
    if rows:
        sec.table(["case", "gain interval (Euler linear)", "gain interval (nonlinear simulation)",
                   "delay limit [steps] (linear)", "delay limit [steps] (simulation)"], rows,
                  "analysis.linear.crosscheck.crosscheck: the nonlinear simulator with the steering command scaled, or delayed "
                  "by whole steps, bisected until a 10 um offset grows (240 s; on the curves from the simulator's own "
                  "steady turn, interpolated reference pose, differential signals: docs/linearization.md). "
                  "'-' = no limit found or not determined (see gain_notes in report.json: where the verdict is "
                  "not monotone in the gain the limit is left open)." + ("" if not skipped else
                                                                         " Skipped: " + "; ".join(skipped)))
    sec.data["crosscheck"] = cross
    return sec


def _offset_run(ctx: Context):
    """BS-RVH on the straight path from a start shifted OFFSET_M sideways (whole chain), N = 2."""
    from analysis.config.paths import builtin_path
    from analysis.sim.simulate import default_initial_state, make_setup, simulate

    cfg = ctx.cfgs[2]
    path = builtin_path("straight", cfg.run.path_ds_m)
    s0 = default_initial_state(make_setup(cfg, path))
    s0[:2] += OFFSET_M * np.array([-math.sin(path.theta[0]), math.cos(path.theta[0])])
    return simulate(cfg, path, initial_state=s0)


def _bounds(ctx: Context) -> Section:
    from analysis.bounds.trajectory import trajectory_bounds

    sec = Section("bounds", "Ultimate bounds and saturation")
    sec.text("Eq. (20)-(22) and (26) measured on every BS-RVH trajectory (analysis.bounds.trajectory.trajectory_bounds): the "
             "Eq. (20) residual, whether the windowed form of Eq. (22), |e| <= a|e(k-W)| + (1 - a) wbar / K, holds "
             "at every step, its tightness max |e| / bound, and the saturation residual d_sat (Eq. 26). The last "
             f"rows are a probe: the straight path started {OFFSET_M} m to the side (whole chain shifted).")
    runs = []
    for key in ("rep2", "rep3"):
        rep = ctx.results.get(key)
        if rep is not None:
            runs += [(f"{p} N={n}", res) for (c, p, n), res in rep.runs.items() if c == "bsrvh"]
    off = None
    if 2 in ctx.cfgs:
        off = _offset_run(ctx)
        ctx.results["offset_run"] = off
        runs.append((f"straight +{OFFSET_M} m N=2", off))
    rows, data, reports = [], [], {}
    for label, res in runs:
        b = trajectory_bounds(res)
        reports[label] = b
        for s in b.stages:
            rows.append([label, b.status, s.i, "yes" if s.bound_holds else "NO", f"{s.eq20_residual_max:.1e}",
                         fmt(s.tightness_ratio, 3), fmt(s.e_psi_max, 3), fmt(s.w_bar_max, 3),
                         fmt(s.saturation_residual_max, 3), f"{100 * s.saturated_fraction:.1f} %"])
        data.append(dict(run=label, **b.to_dict()))
    ctx.results["bounds"] = reports
    sec.table(["run", "status", "stage", "bound holds", "Eq. (20) residual [rad]", "tightness", "max |e_psi| [rad]",
               "max wbar [rad/s]", "max |d_sat| [rad/s]", "saturated steps"], rows)
    for label, name in (("circular N=2", "bounds_circular_N2.png"), (f"straight +{OFFSET_M} m N=2", "bounds_offset_N2.png")):
        if label in reports:
            sec.figure(ctx.fig(reports[label].plot(), name), f"{label}: |e_psi_i| against wbar_i / K_psi_i "
                       "(BoundsReport.plot)")
    if off is not None:
        sec.figure(ctx.fig(off.plot(), "offset_run_N2.png"), f"straight path from a {OFFSET_M} m lateral offset "
                   "(SimResult.plot)")
    sec.data = dict(runs=data)
    return sec


def _roa_results(ctx: Context) -> dict:
    roa = optional_module("analysis.roa.estimate")
    out = {}
    if roa is None:
        return out
    s = ROA_SETTINGS
    if 2 in ctx.cfgs:
        for eq in ("straight", "curvature"):
            ctx.progress(f"roa N=2 {eq}")
            out[(2, eq)] = roa.estimate_roa(ctx.cfgs[2], eq, grid=s["grid"], samples=s["samples"], seed=s["seed"],
                                            progress=False, starts=s["starts"], verify_samples=s["verify_samples"])
    if 3 in ctx.cfgs and ctx.worker is not None:
        ctx.progress("waiting for the N = 3 worker")
        out[(3, "straight")] = ctx.worker.result()["roa"]["straight"]
    return out


def _roa(ctx: Context) -> Section:
    title = "Region of attraction"
    res = _roa_results(ctx)
    if not res:
        return unavailable("roa", title, "analysis.roa.estimate")
    ctx.results["roa"] = res
    sec = Section("roa", title)
    sec.text("Lyapunov inner estimate {V <= c} (quadratic V from the linearisation; c from a CasADi/IPOPT "
             "multi-start NLP on the saturated loop, verified by sampling) against batched simulations from sampled "
             f"initial states (analysis.roa.estimate.estimate_roa; report settings {ROA_SETTINGS}; `bsrvh roa` uses more). "
             "Extents are along each axis from the equilibrium: e_y shifts the chain sideways, e_theta rotates it "
             "about the last axle, psi_i bends joint i.")
    rows, data = [], {}
    for (n, eq), r in sorted(res.items()):
        d = r.to_dict()
        c, s = d["certified_axis_extent"], d["simulated_axis_extent"]
        smp = d["sampled"]
        rows.append([n, eq, fmt(d["lyapunov_level"], 3), f"{c['e_y_m'] * 1e3:.3g} / {s['e_y_m'] * 1e3:.3g}",
                     f"{c['e_theta_rad'] * 1e3:.3g} / {s['e_theta_rad'] * 1e3:.3g}",
                     "; ".join(f"{a * 1e3:.3g} / {b * 1e3:.3g}" for a, b in zip(c["psi_rad"], s["psi_rad"])),
                     f"{smp['n']}: {smp['converged']} / {smp['jackknifed']} / {smp['timeout']}",
                     f"{d['details']['inside_estimate_samples']}, {d['inside_estimate_failures']}",
                     eig_text([complex(x) for x in d["details"]["eigenvalues"]], 3)])
        data[f"N{n}_{eq}"] = d
        for fig, sl in zip(r.plot(None), r.slices):
            i, j = sl["axes"]
            sec.figure(ctx.fig(fig, f"roa_N{n}_{eq}_{r.names[i]}_{r.names[j]}.png"),
                       f"N = {n}, {eq}: simulated basin on the ({r.names[i]}, {r.names[j]}) slice with the Lyapunov "
                       "estimate (solid) and its saturation-free level (dashed) (ROAResult.plot)")
    sec.table(["N", "equilibrium", "level c", "e_y [mm] cert / sim", "e_theta [mrad] cert / sim",
               "psi_1..psi_N [mrad] cert / sim", "sampled: conv / jk / timeout", "inside estimate, failures",
               "eigenvalues at x* [1/s]"], rows)
    sec.data = data
    return sec


def _casadi(ctx: Context) -> Section:
    title = "CasADi validation"
    val = _validate_results(ctx)
    if not val:
        return unavailable("casadi", title, "analysis.roa.casadi_check")
    sec = Section("casadi", title)
    sec.text("analysis.roa.casadi_check.validate: the closed-loop vector field built in CasADi from the same "
             "derivation; its AD Jacobians against sympy's at the equilibria; CVODES (tol 1e-12) against the "
             "explicit-Euler reference loop for shrinking dt (first order expected).")
    rows, data = [], {}
    for n, v in sorted(val.items()):
        rows.append([n, f"{v.jacobian_max_abs_diff:.1e}", f"{v.equilibrium_max_abs_diff:.1e}",
                     f"{v.observed_order:.3f}"])
        conv = [[fmt(r["dt"]), f"{r['diff']:.3e}", fmt(r["ratio"], 4), fmt(r["order"], 4)] for r in v.convergence]
        sec.table(["dt [s]", "|x_Euler - x_CVODES|_inf", "ratio", "order"], conv,
                  f"N = {n}: convergence at kappa = {v.kappa:.4g} 1/m over {v.horizon_s:g} s")
        sec.figure(ctx.fig(v.plot(None), f"casadi_convergence_N{n}.png"), f"N = {n}: Euler vs CVODES "
                   "(ValidationResult.plot)")
        data[str(n)] = v.to_dict()
    sec.table(["N", "Jacobian AD vs sympy, max |diff|", "rootfinder vs closed form", "observed order"], rows)
    sec.data = data
    return sec


#: Sections in display order.
DISPLAY = ["configuration", "derivation", "tables", "equilibria", "linearization", "margins", "bounds", "roa", "casadi"]
#: Builders in execution order: everything the N = 3 worker does not feed comes first, so that the
#: worker's result is waited for as late as possible.
STEPS = [("configuration", config_section), ("derivation", _derivation), ("tables", _tables),
         ("linearization", _linearization), ("margins", _margins), ("bounds", _bounds), ("roa", _roa),
         ("equilibria", _equilibria), ("casadi", _casadi)]
