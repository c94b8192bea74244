"""The sections of ``bsrvh report`` (see :mod:`analysis.report.build`), each built from result objects.

Each builder takes the :class:`analysis.report.context.Context`, stores the result objects it made in
``ctx.results`` (the findings read them there) and returns a :class:`analysis.report.context.Section`.
"""

from __future__ import annotations

import math
import re

import numpy as np

from analysis.config.params import Config, config_reference
from analysis.config.paths import C_RADIUS_M
from analysis.errors import ConfigError
from analysis.report.context import (CARRIED_OVER_LABEL, CURVED, GAIN_SCAN, REFERENCE_RULES, ROA_SETTINGS, Context,
                                     Section, carried_over_n3, eig_text, estimate_roa, fmt, interval_text,
                                     linear_cases, omitted)

__all__ = ["DISPLAY", "STEPS", "case_key", "config_section"]

#: Lateral offset (m) of the straight-path start used to probe saturation (findings, bounds section).
OFFSET_M = 0.3
#: Curvature of the circular path's arc (1/m); the linear analysis uses both turn directions.
KAPPA_ARC = 1.0 / C_RADIUS_M


def config_section(ctx: Context) -> Section:
    """Every configuration key with its unit, allowed range and the value for each N."""
    sec = Section("configuration", "Configuration")
    ns = sorted(ctx.cfgs)
    vals = {n: ctx.cfgs[n].to_dict() for n in ns}
    rows = []
    for ref in config_reference():
        sec_name, key = ref["key"].split(".", 1)
        rows.append([ref["key"], ref["unit"], *[fmt(vals[n][sec_name][key]) for n in ns], ref["meaning"]])
    prov = getattr(ctx, "provenance", {}) or {}
    user = {n: p for n, p in prov.items() if p["source"] != "embedded default"}
    if not user:
        sec.text("Embedded defaults: N = 2 is the paper's Table 1 with the Section 3.3 gains; N = 3 is Section 4.4 "
                 "(L_3 = 2.5 m, v0 = -0.25 m/s) with gains found by `bsrvh tune`, because the paper gives none for "
                 "N = 3 (see the Table 3 section and docs/three_trailers.md). Keys: docs/user_guide.md.")
    for n, p in sorted(user.items()):
        diffs = p["differs_from_default"]
        listed = "; ".join(f"{k} = {fmt(d['value'])} (default {fmt(d['default'])})" for k, d in diffs.items())
        sec.text(f"N = {n} comes from {p['source']} (SHA-256 {p['sha256'][:16]}…): "
                 + (f"{len(diffs)} value(s) differ from the embedded default: {listed}. " if diffs else
                    "every value equals the embedded default. ")
                 + ("This is not the paper's setup: the comparisons with the paper's tables below compare a "
                    "different vehicle or controller with the published numbers." if not p["paper_setup"] else
                    "This is the paper's setup."))
    sec.table(["key", "unit", *[f"N = {n}" for n in ns], "meaning"], rows)
    sec.data = {str(n): vals[n] for n in ns}
    return sec


def _derivation(ctx: Context) -> Section:
    """Every derived equation per N as LaTeX, with the compact chain forms' residual."""

    from derivations.summary import chain_form_residual, derivation_equations

    sec = Section("derivation", "Derivation summary (generated from derivations/)")
    sec.text("Every equation below is printed by sympy.latex from the objects in derivations/ "
             "(kinematics.derive_chain, bsrvh.bsrvh_law, bsrvh.steering_constraint, bounds), via "
             "derivations/summary.py; docs/theory.md carries the same generated block. Sub-expressions defined by "
             "an earlier line are shown by their symbol. The chain is "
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
    return sec


def _rows_table(sec: Section, rep, caption: str) -> None:
    """Append a Table 2 / Table 3 style table of ``rep.rows`` (ours beside the paper) to ``sec``."""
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
    for path_name in CURVED:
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


def _reproduction_caption(name: str) -> str:
    """What a reproduction figure shows, from its file name (``fig<k>_trajectories_<path>_N<n>.png``, ``fig7_...``)."""
    m = re.match(r"fig(\d+)_trajectories_(.+)_N(\d+)\.png$", name)
    if m:
        k, path, n = m.groups()
        what = ("every body, hitch angles and steering per controller" if path == "figure-eight" else
                "last trailer against the reference, e_y and psi_N over time")
        return f"Fig. {k} counterpart: DSE, CURV and BS-RVH on the {path} path, N = {n}: {what}."
    m = re.match(r"fig7_bsrvh_(.+)_N(\d+)\.png$", name)
    if m:
        return (f"Fig. 7 counterpart: BS-RVH on the {m.group(1)} path, N = {m.group(2)}: speed, hitch angles and "
                "acceleration of every body.")
    return "Counterpart of one of the paper's figures."


def _tables(ctx: Context) -> Section:
    """Table 2 (N = 2) and Table 3 (N = 3, embedded and carried-over gains) beside the paper, with figures."""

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
            sec.figure(f"figures/{name}", _reproduction_caption(name))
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
        rep3c = reproduce_table3(carried_over_n3(), progress=ctx.progress)
        ctx.results.update(rep3=rep3, rep3_carried=rep3c)
        g = cfg3.bsrvh
        sec.text(f"Table 3 (BS-RVH, N = 3, v0 = {cfg3.run.v0_m_s:g} m/s) with the embedded N = 3 gains "
                 f"K_ct = {g.K_ct:.4g}, K_soft = {g.K_soft:.4g}, K_head = {g.K_head:.4g}, "
                 f"K_psi = [{fmt(list(g.K_psi))}] (from `bsrvh tune`; the paper gives no N = 3 gains).")
        _rows_table(sec, rep3, "Table 3 with the embedded (tuned) gains. Table 3's '<0.001' entries are shown "
                    "as 0.001.")
        _rows_table(sec, rep3c, "Table 3 with the N = 2 gains carried over stage by stage (K_psi = [2, 1, 1]).")
        for rep, name, title in ((rep3, "fig8_bsrvh_N3.png", "embedded N = 3 gains"),
                                 (rep3c, "fig8_bsrvh_N3_carried_over.png", "carried-over N = 2 gains")):
            for f in write_fig8(rep, ctx.fig_dir, name=name, title=title):
                sec.figure(f"figures/{name}", f"Fig. 8 counterpart: BS-RVH, N = 3, every body on the four paths, "
                           f"{title}")
        data.update(table3=rep3.to_dict(), table3_carried_over=rep3c.to_dict())
    sec.data = data
    return sec


def _validate_results(ctx: Context) -> dict:
    """CasADi validation per N: N = 3 from the worker when there is one, the others in this process."""
    if "validate" in ctx.results:
        return ctx.results["validate"]
    from analysis.roa.casadi_check import validate

    out = {n: ctx.worker.result()["validate"] if n == 3 and ctx.worker is not None else validate(ctx.cfgs[n])
           for n in sorted(ctx.cfgs)}
    ctx.results["validate"] = out
    return out


def case_key(label: str, kappa: float) -> str:
    """JSON key of a linear case at curvature ``kappa`` (1/m), e.g. ``'N = 2 (paper gains) kappa=0.064516'``."""
    return f"{label} kappa={kappa:.5g}"


def _lin(ctx: Context, label: str, cfg: Config, kappa: float):
    """The :class:`~analysis.linear.linearize.Linearization` of case ``label`` at ``kappa``, computed once.

    Cached in ``ctx.results["linearizations"]`` under ``(label, kappa)``. ``None`` if ``cfg`` has no
    unsaturated equilibrium there (the reason goes to ``ctx.results["linearization_skipped"]``).
    """
    from analysis.linear.linearize import linearize

    cache = ctx.results.setdefault("linearizations", {})
    if (label, kappa) not in cache:
        try:
            cache[(label, kappa)] = linearize(cfg, kappa=kappa)
        except ConfigError as exc:  # e.g. a user configuration whose steady turn saturates
            cache[(label, kappa)] = None
            ctx.results.setdefault("linearization_skipped", {})[case_key(label, kappa)] = str(exc)
    return cache[(label, kappa)]


def _skipped_text(ctx: Context) -> str:
    """Caption suffix naming the linear cases without an unsaturated equilibrium (empty if none)."""
    skipped = ctx.results.get("linearization_skipped") or {}
    return "" if not skipped else " No unsaturated equilibrium: " + "; ".join(f"{k}: {v}" for k, v in skipped.items())


def _equilibria(ctx: Context) -> Section:
    """Rootfinder equilibria against the closed form, and the steady turns of every linear case."""
    val = _validate_results(ctx)
    sec = Section("equilibria", "Equilibria")
    sec.text("Equilibria of the closed loop in error coordinates x = (e_y, e_theta, psi_N, ..., psi_1) on the "
             f"straight path (kappa = 0) and on the circular path's arc (kappa = 1/{C_RADIUS_M:g} 1/m): CasADi's "
             "Newton rootfinder started at 0 against the closed-form reduction. BS-RVH has no curvature "
             "feedforward, so the steady e_y is nonzero on the arc.")
    rows, data = [], {}
    for n, v in sorted(val.items()):
        for e in v.equilibria:
            x = e["rootfinder"]
            rows.append([n, fmt(e["kappa"]), f"{x[0] * 1e3:.4g}", f"{x[1] * 1e3:.4g}",
                         ", ".join(f"{math.degrees(a):.3f}" for a in x[2:][::-1]), f"{e['max_abs_diff']:.1e}"])
        data[str(n)] = v.equilibria
    sec.table(["N", "kappa [1/m]", "e_y* [mm]", "e_theta* [mrad]", "psi_1*..psi_N* [deg]",
               "|rootfinder - closed form|"], rows)
    rows, steady = [], {}
    for label, cfg in linear_cases(ctx.cfgs):
        for kappa in (KAPPA_ARC, -KAPPA_ARC):
            lin = _lin(ctx, label, cfg, kappa)
            if lin is None:
                continue
            eq = lin.equilibrium
            steady[f"{label} kappa={kappa:+.5f}"] = dict(delta_deg=math.degrees(eq.delta_rad), e_h_rad=eq.e_h_rad,
                                                         e_y_m=eq.e_y_m, psi_rad=list(eq.psi_rad))
            rows.append([label, fmt(kappa, 4), f"{math.degrees(eq.delta_rad):.3f}", f"{eq.e_h_rad * 1e3:.4g}",
                         f"{eq.e_y_m * 1e3:.4g}", ", ".join(f"{math.degrees(a):.3f}" for a in eq.psi_rad)])
    sec.table(["case", "kappa [1/m]", "delta* [deg]", "e_h* [mrad]", "e_y* [mm]", "psi_1*..psi_N* [deg]"], rows,
              "Steady turns on the circular path's arc in both directions (closed form of the derived chain): "
              "steering angle, heading error, lateral offset and hitch angles; the offsets flip sign with the turn."
              + _skipped_text(ctx))
    data["steady_turns"] = steady
    sec.data = data
    return sec


def _gain_map(ctx: Context, sec: Section) -> None:
    """Append the (K_head, K_psi1) Hurwitz map of each configured N to ``sec``."""

    from analysis.linear.gainmap import gain_map

    maps = {}
    for n in sorted(ctx.cfgs):
        g = gain_map(ctx.cfgs[n], "K_head", "K_psi1", (0.05, 5.0), (0.1, 10.0), n=61)
        d = g.to_dict(data=False)
        maps[str(n)] = d
        sec.figure(ctx.fig(g.plot(None), f"gainmap_N{n}_khead_kpsi1.png"),
                   f"N = {n}, straight path: Hurwitz region over (K_head, K_psi1), other gains as configured, "
                   f"configured point marked; stable fraction {fmt(d['stable_fraction'], 3)}, Routh-Hurwitz and "
                   f"eigenvalues agree on {100 * d['agreement']:.4g} % of the grid.")
    sec.data["gain_maps"] = maps


def _linearization(ctx: Context) -> Section:
    """Eigenvalues, Hurwitz verdict and Eq. (23) roots of every linear case on the straight path and the arc."""

    from analysis.linear.stability import assess

    sec = Section("linearization", "Linearisation and Hurwitz (Eq. 23 against the full chain)")
    sec.text("Full chain: the closed loop (plant + unsaturated BS-RVH) linearised in error coordinates "
             "x = (e_y, e_theta, psi_N, ..., psi_1) about its equilibrium on the straight path (kappa = 0) and on "
             f"the circular path's arc in both directions (kappa = ±1/{C_RADIUS_M:g} 1/m), derived symbolically: "
             "N + 2 eigenvalues; the simulator runs the Euler map I + dt A. Eq. (23): the paper's reduced "
             "terminal-trailer polynomial lambda^2 + K_head lambda + u_N K_head c, c = K_ct / (K_soft + |v0|), "
             "at the same operating point (u_N = speed of the last trailer, |v0| on the straight path).")
    rows, data = [], {}
    for label, cfg in linear_cases(ctx.cfgs):
        for k in (0.0, KAPPA_ARC, -KAPPA_ARC):
            lin = _lin(ctx, label, cfg, k)
            if lin is None:
                continue
            v = assess(lin, cfg=cfg)
            zeta = min(m["damping"] for m in lin.modes)
            decay = -float(np.max(lin.eigenvalues_ct.real))
            d = lin.to_dict()
            routh = f"{'holds' if v.routh_hurwitz else 'fails'} ({v.routh_source})" + ("" if v.agree else " DISAGREES")
            rows.append([label, fmt(k, 4), eig_text(lin.eigenvalues_ct), v.verdict, routh, fmt(zeta, 3), fmt(decay, 3),
                         fmt(d["spectral_radius_dt"], 6), eig_text(lin.reduced.eigenvalues),
                         fmt(min(d["reduced_eq23"]["damping"]), 3)])
            data[case_key(label, k)] = dict(d, min_damping=zeta, decay_rate=decay, stability={
                key: val for key, val in v.to_dict().items() if key not in ("eigenvalues", "spectral_radius_dt")})
            if lin.N == 2 and k == 0.0 and label != CARRIED_OVER_LABEL:
                sec.figure(ctx.fig(lin.plot(None), "poles_N2_straight.png"),
                           "N = 2, straight path: closed-loop poles of the full chain (crosses) against the "
                           "reduced Eq. (23) model (circles).")
    sec.table(["case", "kappa [1/m]", "eigenvalues (CT) [1/s]", "verdict", "Routh-Hurwitz", "min damping",
               "decay rate [1/s]", "Euler spectral radius", "Eq. (23) roots [1/s]", "Eq. (23) damping"], rows,
              "Verdict from the eigenvalues (undetermined within 1e-9 1/s of the imaginary axis), checked against "
              "the Routh-Hurwitz first column: symbolic straight-path conditions where derived (N = 2), the "
              "numeric characteristic polynomial otherwise. Decay rate = -max Re lambda; the Euler map is stable "
              "iff its spectral radius is < 1." + _skipped_text(ctx))
    sec.data = dict(linearizations=data)
    _gain_map(ctx, sec)
    return sec


def _margin_cases(ctx: Context) -> list:
    """``(label, Config, kappa)``: every linear case on the straight path, each configured N on the arc."""
    cases = linear_cases(ctx.cfgs)
    return ([(label, cfg, 0.0) for label, cfg in cases]
            + [(label, cfg, s * KAPPA_ARC) for label, cfg in cases if label != CARRIED_OVER_LABEL for s in (1.0, -1.0)])


def _steps_text(steps: int | None, dt: float) -> str:
    """A number of Euler steps with its duration (``> 400`` when no limit was found)."""
    return "> 400" if steps is None else f"{steps} ({steps * dt:.3g} s)"


#: Caption of the margins table: what each column means, and why a gain margin below 1 is a lower margin.
MARGINS_CAPTION = (
    f"Margins per linearisation (kappa = 0: straight path; ±1/{C_RADIUS_M:g} 1/m: the circular arc, both "
    "directions). Reversing, the chain is open-loop unstable (jackknife modes), so the loop is only conditionally "
    "stable: a gain margin below 1 is a LOWER gain margin, the factor to which the steering gain may drop before the "
    "loop goes unstable. Gain margins are python-control's, one per phase crossover; with several, the exact gain "
    "interval tells which one bounds the loop around its nominal gain. Delay margin: smallest phase margin / "
    "crossover frequency. Gain interval: the factors k on the steering command for which A_ol + k B K is Hurwitz "
    "(CT), or for which the Euler map I + dt (A_ol + k B K) that the simulator runs has spectral radius < 1 (exact, "
    f"scanned over {GAIN_SCAN[0]:g} … {GAIN_SCAN[1]:g}). Destabilising delay: the fewest whole Euler steps of input "
    "delay that make the discrete loop unstable. Stability margin: min |1 + L(jw)|. A loop that is unstable at "
    "nominal gain has no margins.")


def _margins(ctx: Context) -> Section:
    """One margins table over the linear cases, then the nonlinear cross-check of its gain and delay limits."""

    from analysis.linear.crosscheck import crosscheck
    from analysis.linear.margins import gain_db, margins

    sec = Section("margins", "Margins")
    sec.text("The loop broken at the steering input, L(s) = -K (sI - A_ol)^-1 B with negative unit feedback, for "
             "the linearisations of the previous section; then the same gain and delay limits found with the "
             "nonlinear simulator.")
    rows, data, stable = [], {}, []
    for label, cfg, k in _margin_cases(ctx):
        lin = _lin(ctx, label, cfg, k)
        if lin is None:
            continue
        m = margins(lin)
        d = data[case_key(label, k)] = m.to_dict()
        if not m.nominal_stable:
            rows.append([label, fmt(k, 4), "NO", *["-"] * 7])
            continue
        stable.append((label, cfg, k, lin, m))
        rows.append([label, fmt(k, 4), "yes", ", ".join(f"{g:.4g} ({gain_db(g):+.2f} dB)"
                                                         for g in d["gain_margins"] if g),
                     ", ".join(f"{p:.4g} at {w:.4g}"
                               for p, w in zip(d["phase_margins_deg"], d["gain_crossovers_rad_s"])),
                     fmt(d["delay_margin_s"], 4), interval_text(*d["gain_interval"]),
                     interval_text(*d["gain_interval_dt"]), _steps_text(d["delay_steps_dt"], m.dt),
                     fmt(d["stability_margin"], 4)])
    sec.table(["case", "kappa [1/m]", "nominal stable", "gain margins", "phase margin [deg] at crossover [rad/s]",
               "delay margin [s]", "gain interval (CT)", "gain interval (Euler)", "destabilising delay (Euler) [steps]",
               "stability margin"], rows,
              MARGINS_CAPTION + _skipped_text(ctx))
    from analysis.linear.loopplot import loop_figure, nyquist_count

    nyquist = {}
    for label, cfg, k, lin, m in [c for c in stable if c[2] == 0.0]:
        nq = nyquist[case_key(label, k)] = nyquist_count(lin)
        name = re.sub(r"[^A-Za-z0-9]+", "_", label).strip("_").lower()
        sec.figure(ctx.fig(loop_figure(lin, m), f"loop_{name}_straight.png"),
                   f"{label}, straight line: Bode and Nyquist of the loop broken at the steering input. The "
                   f"plant has {nq['open_loop_rhp_poles']} unstable open-loop poles, so stability needs "
                   f"{nq['open_loop_rhp_poles']} counter-clockwise encirclements of -1 (found: "
                   f"{-nq['encirclements']}); the loop is conditionally stable, lost below the lower gain margin.")
    rows, cross, skipped = [], {}, []
    for label, cfg, k, lin, m in stable:
        try:
            c = crosscheck(cfg, lin, m).to_dict()
        except ConfigError as e:  # e.g. the simulator finds no steady turn at this curvature for a user configuration
            skipped.append(f"{case_key(label, k)}: {e}")
            continue
        cross[case_key(label, k)] = c
        lo, hi = c["gain_interval_sim"]
        rows.append([label, fmt(k, 4), interval_text(*c["gain_interval_linear_dt"]), f"{fmt(lo, 4)} … {fmt(hi, 4)}",
                     str(c["delay_steps_linear"]), fmt(c["delay_steps_sim"]),
                     "; ".join(n for n in c["gain_notes"] if n)])
    if rows:
        sec.table(["case", "kappa [1/m]", "gain interval (Euler, linear)", "gain interval (nonlinear simulation)",
                   "destabilising delay [steps] (linear)", "destabilising delay [steps] (simulation)",
                   "simulation notes"], rows,
                  "The nonlinear simulator (with the Eq. (28) steering limits) with the steering command scaled by k, "
                  "or delayed by whole steps, bisected until a 10 um offset grows over 240 s; on the arc the runs "
                  "start from the simulator's own steady turn with the interpolated reference pose and use the "
                  "differences to the unperturbed run. '-' = no limit found or not determined: where the verdict is "
                  "not monotone in the gain (the rate limit acts) the limit is left open."
                  + ("" if not skipped else " Skipped: " + "; ".join(skipped)))
    sec.data = dict(margins=data, crosscheck=cross, nyquist=nyquist)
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
    """Eq. (20)-(22) and (26) on every BS-RVH trajectory, plus the lateral-offset probe."""

    from analysis.bounds.trajectory import trajectory_bounds

    sec = Section("bounds", "Ultimate bounds and saturation")
    sec.text("Eq. (20)-(22) and (26) measured on every BS-RVH trajectory: the "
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
            sec.figure(ctx.fig(reports[label].plot(), name), f"{label}: hitch-angle errors |e_psi_i| against "
                       "the windowed ultimate bounds wbar_i / K_psi_i, per stage.")
    if off is not None:
        sec.figure(ctx.fig(off.plot(), "offset_run_N2.png"), f"BS-RVH, N = 2, on the straight path from a "
                   f"{OFFSET_M} m lateral offset: trajectories over the path, hitch angles and steering.")
    sec.data = dict(runs=data)
    return sec


#: Equilibria of the region-of-attraction runs per N (the report runs N = 2 and N = 3 only).
ROA_CASES = {2: ("straight", "curvature"), 3: ("straight",)}


def _roa_results(ctx: Context) -> dict:
    """``{(N, equilibrium): ROAResult}``; the N = 3 run comes from the worker when there is one."""
    out = {}
    for n, eqs in ROA_CASES.items():
        if n not in ctx.cfgs:
            continue
        if n == 3 and ctx.worker is not None:
            ctx.progress("waiting for the N = 3 worker")
            out[(3, "straight")] = ctx.worker.result()["roa"]["straight"]
            continue
        for eq in eqs:
            ctx.progress(f"roa N={n} {eq}")
            out[(n, eq)] = estimate_roa(ctx.cfgs[n], eq)
    return out


def _roa(ctx: Context) -> Section:
    """Lyapunov estimate of the region of attraction against sampled simulations."""
    title = "Region of attraction"
    res = _roa_results(ctx)
    if not res:
        return omitted("roa", title, f"The report estimates the region of attraction for N = "
                       f"{' and '.join(map(str, ROA_CASES))} only; run `bsrvh roa` for N = "
                       f"{', '.join(map(str, sorted(ctx.cfgs)))}.")
    ctx.results["roa"] = res
    sec = Section("roa", title)
    sec.text("Lyapunov inner estimate {V <= c} (quadratic V from the linearisation; c from a CasADi/IPOPT "
             "multi-start NLP on the saturated loop, then checked by sampling; grade: optimised and sampled, not proved) against batched simulations from sampled "
             "initial states (report settings "
             f"{dict((k, getattr(ROA_SETTINGS, k)) for k in ('grid', 'samples', 'starts', 'verify_samples', 'seed'))}"
             "; `bsrvh roa` uses more). Extents are along each axis "
             "from the equilibrium: e_y shifts the chain sideways, e_theta rotates it about the last axle, psi_i "
             "bends joint i.")
    rows, data = [], {}
    for (n, eq), r in sorted(res.items()):
        d = r.to_dict()
        c, s = d["estimate_axis_extent"], d["simulated_axis_extent"]
        smp = d["sampled"]
        rows.append([n, eq, fmt(d["lyapunov_level"], 3), f"{c['e_y_m'] * 1e3:.3g} / {s['e_y_m'] * 1e3:.3g}",
                     f"{c['e_theta_rad'] * 1e3:.3g} / {s['e_theta_rad'] * 1e3:.3g}",
                     "; ".join(f"{a * 1e3:.3g} / {b * 1e3:.3g}" for a, b in zip(c["psi_rad"], s["psi_rad"])),
                     f"{smp['n']}: {smp['converged']} / {smp['jackknifed']} / {smp['timeout']}",
                     f"{d['details']['inside_estimate_samples']}, {d['inside_estimate_failures']}",
                     eig_text(d["details"]["eigenvalues"], 3)])
        data[f"N{n}_{eq}"] = d
        for fig, sl in zip(r.plot(None), r.slices):
            i, j = sl["axes"]
            sec.figure(ctx.fig(fig, f"roa_N{n}_{eq}_{r.names[i]}_{r.names[j]}.png"),
                       f"N = {n}, {eq}: simulated basin on the ({r.names[i]}, {r.names[j]}) slice with the Lyapunov "
                       "estimate (solid) and its saturation-free level (dashed).")
    sec.table(["N", "equilibrium", "level c", "e_y [mm] estimate / sim", "e_theta [mrad] estimate / sim",
               "psi_1..psi_N [mrad] estimate / sim", "sampled: conv / jk / timeout", "inside estimate, failures",
               "eigenvalues at x* [1/s]"], rows)
    _proofs(ctx, sec, res, data)
    sec.data = data
    return sec


#: Box-count budget of each region-of-attraction proof in the report, per N, so that the report proves the same
#: levels on any machine and under any load (a wall-time budget made the proved level depend on the load: 7.9
#: against 16.3 um in two builds). Each is about what the former 20 s budget searched on an idle 2-core machine:
#: 123 528 boxes at N = 2, about 60 000 at N = 3 (5 states: 992 boxes per dyadic shell against 240). Other N
#: take the N = 3 figure. ``bsrvh roa --method interval`` takes ``--boxes`` and ``--budget``.
REPORT_PROOF_BOXES = {2: 120_000, 3: 60_000}
#: Safety limit of each report proof (s): reached only on a machine about 30 times slower than the
#: reference, and then the certificate says ``budget.stopped_by = "time"`` (not reproducible).
REPORT_PROOF_SAFETY_S = 600.0


def report_proof_settings(N: int, share: float = 1.0):
    """The report's :class:`~analysis.config.methods.ProofSettings` for ``N`` trailers: ``share`` of the box-count
    budget :data:`REPORT_PROOF_BOXES`, reproducible."""
    from analysis.config.methods import ProofSettings

    boxes = REPORT_PROOF_BOXES.get(N, REPORT_PROOF_BOXES[3])
    return ProofSettings(max_boxes=int(boxes * share), budget_s=REPORT_PROOF_SAFETY_S)


def _estimate_verdict(ctx: Context, n: int, eq: str, r) -> dict:
    """The interval verdict on the optimised estimate's own level and V (Q = I), within half the box budget."""
    from analysis.roa.interval.certify import certify_problem, state_limits
    from analysis.roa.interval.lyapunov import quadratic
    from analysis.roa.interval.problem import build_problem

    ly = r.lyap
    pb = build_problem(ctx.cfgs[n], "ct", ly.kappa)
    if ly.level <= 0:
        return {"verdict": "empty", "witness_V": None}
    q = quadratic(ly.P, "estimate's P (Q = I)", pb.A)
    cert = certify_problem(pb, n, level=ly.level, quadratic=q, witnesses=[ly.witness], limits=state_limits(ctx.cfgs[n], pb),
                           settings=report_proof_settings(n, 0.5))
    return {"verdict": cert.verdict, "witness_V": cert.witness_V if cert.witness is not None else None,
            "proved_level": cert.level}


def _proofs(ctx: Context, sec: Section, res: dict, data: dict) -> None:
    """Proved regions (:mod:`analysis.roa.interval`, model ct) for the N = 2 cases, over the simulated basin."""
    from analysis.roa.estimate import DEFAULT_KAPPA
    from analysis.roa.interval.certify import certify
    from analysis.roa.plot import plot_certified

    rows, certs, checks = [], {}, {}
    for (n, eq), r in sorted(res.items()):
        if n != 2:
            continue
        ctx.progress(f"roa proof N={n} {eq}")
        cert = certify(ctx.cfgs[n], "ct", 0.0 if eq == "straight" else DEFAULT_KAPPA,
                       settings=report_proof_settings(n), witnesses=[r.lyap.witness])
        certs[(n, eq)] = cert
        checks[(n, eq)] = est = _estimate_verdict(ctx, n, eq, r)
        c, sim = cert.to_dict(), r.to_dict()["simulated_axis_extent"]
        e = c["extents"]
        rows.append([n, eq, f"{fmt(r.lyap.level, 3)}: {est['verdict']}" + (
                         f" (V' >= 0 at V = {est['witness_V'] / r.lyap.level:.3g} c)" if est["verdict"] == "refuted" else ""),
                     c["lyapunov"], c["grade"], fmt(c["level"], 3),
                     "none" if c["bracket"][1] is None else fmt(c["bracket"][1], 3),
                     f"{e['e_y_m'] * 1e3:.3g} / {sim['e_y_m'] * 1e3:.3g}",
                     f"{e['e_theta_rad'] * 1e3:.3g} / {sim['e_theta_rad'] * 1e3:.3g}",
                     "; ".join(f"{a * 1e3:.3g} / {b * 1e3:.3g}" for a, b in zip(e["psi_rad"], sim["psi_rad"])),
                     f"{c['wall_s']['total']:.0f}"])
        data[f"N{n}_{eq}_proof"] = c
        for fig, sl in zip(plot_certified(r, [cert]), r.slices):
            i, j = sl["axes"]
            sec.figure(ctx.fig(fig, f"roa_N{n}_{eq}_{r.names[i]}_{r.names[j]}_proved.png"),
                       f"N = {n}, {eq}: the proved set (black, grade proved-interval) and the optimised estimate "
                       f"(orange, not proved) over the simulated basin on the ({r.names[i]}, {r.names[j]}) slice.")
    if not rows:
        return
    ctx.results["roa_proofs"] = certs
    ctx.results["roa_estimate_checks"] = checks
    sec.text("Proved regions of attraction (grade proved-interval): V is proved to decrease on {rho <= V <= c} by "
             "branch and bound with outward-rounded interval arithmetic on the loop as derived (every trigonometric "
             "function and saturation kept), each accepted box proved again in arb ball arithmetic, and a "
             "contraction argument inside {V <= rho}; model ct (continuous time, ideal steering), exact "
             f"projection on the line or arc, {REPORT_PROOF_BOXES[2]:,} boxes of the float branch and bound per case "
             "(a box-count budget: the same levels on any machine). The bracket's upper end is the "
             "smallest V of a point whose decrease is proved non-negative: no larger level can be proved with this V. "
             "`bsrvh roa --method interval --model ct-actuator|euler` proves the models with the steering state "
             "and the simulator's Euler map.")
    sec.table(["N", "equilibrium", "optimised estimate c (Q = I): interval verdict", "V", "grade", "proved level c",
               "bracket upper end", "e_y [mm] proved / sim",
               "e_theta [mrad] proved / sim", "psi_1..psi_N [mrad] proved / sim", "wall [s]"], rows)


def _casadi(ctx: Context) -> Section:
    """CasADi twin of the loop: Jacobians against sympy, CVODES against the Euler loop."""
    val = _validate_results(ctx)
    sec = Section("casadi", "CasADi validation")
    sec.text("The closed-loop vector field built in CasADi from the same derivation; its AD Jacobians against "
             "sympy's at the equilibria; CVODES (tol 1e-12) against the "
             "explicit-Euler reference loop for shrinking dt (first order expected).")
    rows, data = [], {}
    for n, v in sorted(val.items()):
        rows.append([n, f"{v.jacobian_max_abs_diff:.1e}", f"{v.equilibrium_max_abs_diff:.1e}",
                     f"{v.observed_order:.3f}"])
        conv = [[fmt(r["dt"]), f"{r['diff']:.3e}", fmt(r["ratio"], 4), fmt(r["order"], 4)] for r in v.convergence]
        sec.table(["dt [s]", "|x_Euler - x_CVODES|_inf", "ratio", "order"], conv,
                  f"N = {n}: convergence at kappa = {v.kappa:.4g} 1/m over {v.horizon_s:g} s")
        sec.figure(ctx.fig(v.plot(None), f"casadi_convergence_N{n}.png"), f"N = {n}: distance between the "
                   "explicit-Euler loop and CVODES against the step dt (log-log, slope-1 guide).")
        data[str(n)] = v.to_dict()
    sec.table(["N", "Jacobian AD vs sympy, max |diff|", "rootfinder vs closed form", "observed order"], rows)
    sec.data = data
    return sec


def _robust(ctx: Context) -> Section:
    from analysis.report.robust import robust_section

    return robust_section(ctx)


def _robustness(ctx: Context) -> Section:
    from analysis.report.robustness import robustness_section

    return robustness_section(ctx)


def _benchmark(ctx: Context) -> Section:
    from analysis.report.benchmark import benchmark_section

    return benchmark_section(ctx)


def _bifurcation(ctx: Context) -> Section:
    from analysis.report.bifurcation import bifurcation_section

    return bifurcation_section(ctx)


#: Sections in display order.
DISPLAY = ["configuration", "derivation", "tables", "equilibria", "linearization", "margins", "bounds", "roa", "robust",
           "robustness", "bifurcation", "benchmark", "casadi"]
#: Builders in execution order: everything the N = 3 worker does not feed comes first, so that the
#: worker's result is waited for as late as possible.
STEPS = [("configuration", config_section), ("derivation", _derivation), ("tables", _tables),
         ("linearization", _linearization), ("margins", _margins), ("bounds", _bounds), ("roa", _roa),
         ("robust", _robust), ("robustness", _robustness), ("bifurcation", _bifurcation), ("benchmark", _benchmark),
         ("equilibria", _equilibria), ("casadi", _casadi)]

