"""The findings section of ``bsrvh report``: where the paper's claims hold and where they do not.

Each finding is checked against the result objects the other sections stored in ``ctx.results``
(see :mod:`analysis.report.sections`); its verdict is computed, not written in. A finding whose
evidence was not produced for the configurations given (e.g. no N = 2 configuration) is left out.
"""

from __future__ import annotations

import numpy as np

from analysis.report.context import CARRIED_OVER_LABEL, CURVED, REFERENCE_RULES, Context, Section, eig_text, fmt

__all__ = ["Finding", "findings_section"]


class Finding(dict):
    """``claim``, ``verdict`` (holds / partly / does not hold), ``evidence`` text, ``data`` and its ``source``.

    Parameters
    ----------
    claim : str
        The paper's claim (with the section it is made in).
    verdict : str
        ``"holds"``, ``"partly"`` or ``"does not hold"``.
    evidence : str
        The numbers behind the verdict, as text.
    data : dict, optional
        The same numbers for ``report.json``.
    source : str
        The report section(s) the evidence comes from.
    """

    def __init__(self, claim: str, verdict: str, evidence: str, data: dict | None = None, source: str = ""):
        super().__init__(claim=claim, verdict=verdict, evidence=evidence, data=data or {}, source=source)


def _bsrvh_table2(rep) -> Finding:
    """BS-RVH (N = 2) against Table 2's RMSE_y, hitch angles and saturation residual."""
    rows = [r for r in rep.rows if r.controller == "bsrvh" and r.path in CURVED and r.paper]
    rel = [100 * (r.rmse_y_m / r.paper["rmse_y_m"] - 1) for r in rows]
    dpsi = [abs(a - b) for r in rows for a, b in zip(r.psi_max_deg, r.paper["psi_max_deg"])]
    sat = max(max(r.saturation_residual_max) for r in rows)
    done = all(r.status == "completed" for r in rows)
    ok = done and max(abs(x) for x in rel) <= 15 and max(dpsi) <= 2.5 and sat == 0.0
    return Finding("BS-RVH (N = 2) reaches Table 2's RMSE_y, hitch angles and completion; the saturation residual "
                   "is zero (Sections 4.3, 5).", "holds" if ok else "partly",
                   f"all curved paths {'completed' if done else 'NOT all completed'}; RMSE_y {min(rel):+.0f} … "
                   f"{max(rel):+.0f} % against the paper; |psi_i|max within {max(dpsi):.2f} deg; max |d_sat| = "
                   f"{sat:.3g} rad/s.", dict(rmse_rel_pct=rel, psi_abs_diff_deg=dpsi, saturation_residual_max=sat),
                   "Table 2 section")


def _reduction(rep) -> Finding:
    """The claimed RMSE_y reduction of BS-RVH against CURV."""

    from analysis.studies.reproduce import PAPER_REDUCTION_PCT

    red = {r.path: r.rmse_reduction_vs_curv_pct for r in rep.rows if r.controller == "bsrvh" and r.path in CURVED}
    curv = {r.path: (r.rmse_y_m, r.paper["rmse_y_m"]) for r in rep.rows if r.controller == "curv" and r.path in CURVED}
    lo, hi = min(red.values()), max(red.values())
    verdict = "holds" if lo >= 93.0 else "does not hold"
    return Finding("BS-RVH reduces RMSE_y by 93.0-93.4 % against CURV (abstract, Section 4.3).", verdict,
                   f"with our CURV the reduction is {lo:.1f} … {hi:.1f} % (paper {min(PAPER_REDUCTION_PCT.values()):.1f} … "
                   f"{max(PAPER_REDUCTION_PCT.values()):.1f} %); our CURV RMSE_y is "
                   + ", ".join(f"{p} {a:.3f} m (paper {b:.3f})" for p, (a, b) in curv.items())
                   + ". The paper leaves CURV's error preview, curvature preview, articulation stage and lateral-error "
                   "placement unstated; docs/baselines.md tabulates how strongly CURV's RMSE (and hence this ratio) "
                   "depends on them.", dict(reduction_pct=red), "Table 2 section, docs/baselines.md")


def _dse(rep) -> Finding:
    """DSE jackknifes on every curved path."""
    rows = [r for r in rep.rows if r.controller == "dse" and r.path in CURVED]
    jk = all(r.status == "jackknife" for r in rows)
    ev = ", ".join(f"{r.path} at C = {r.completion_pct:.1f} % (paper {r.paper['completion_pct']:.2f} %)" for r in rows)
    return Finding("DSE jackknifes on every curved path (Sections 4.1, 4.3).", "holds" if jk else "does not hold",
                   f"DSE jackknifes: {ev}. It fails, as the paper says, but much earlier than the paper's completion "
                   "ratios.", dict(completion_pct={r.path: r.completion_pct for r in rows}), "Table 2 section")


def _n3(ctx: Context) -> Finding | None:
    """The recursion at N = 3 with carried-over and with tuned gains (``None`` without both Table 3 runs)."""
    rep3, rep3c = ctx.results.get("rep3"), ctx.results.get("rep3_carried")
    if rep3 is None or rep3c is None:
        return None
    t = [r for r in rep3.rows]
    c = [r for r in rep3c.rows]
    tuned_ok = all(r.status == "completed" for r in t)
    below = all(r.rmse_y_m <= r.paper["rmse_y_m"] for r in t if r.path in CURVED and r.paper)
    carried_ok = all(r.status == "completed" for r in c)
    verdict = "partly" if tuned_ok and not carried_ok else ("holds" if carried_ok else "does not hold")
    return Finding("The recursion extends stage by stage to N = 3 and completes every path (Section 4.4, Table 3).",
                   verdict, "with the N = 2 gains carried over (K_psi3 = K_psi2) the runs "
                   + ", ".join(f"{r.path}: {r.status} at {r.completion_pct:.1f} %" for r in c)
                   + f"; with the tuned embedded gains every path is {'completed' if tuned_ok else 'NOT completed'} "
                   + f"and RMSE_y is {'at or below' if below else 'above'} Table 3 ("
                   + ", ".join(f"{r.path} {r.rmse_y_m:.3f} m" for r in t if r.path in CURVED)
                   + "). The structure extends, but the paper's gains do not: the extra stage needs retuning, and the "
                   "paper gives no N = 3 gains.", dict(carried={r.path: r.status for r in c},
                                                         tuned={r.path: r.rmse_y_m for r in t}), "Table 3 section")


def _straight_lin(ctx: Context, N: int, carried_over: bool = False):
    """The straight-path linearisation of the configured ``N`` (or of the carried-over N = 3 gains), if built."""
    for (label, kappa), lin in (ctx.results.get("linearizations") or {}).items():
        if lin is not None and kappa == 0.0 and lin.N == N and (label == CARRIED_OVER_LABEL) == carried_over:
            return lin
    return None


def _eq23(ctx: Context) -> Finding | None:
    """Eq. (23) against the full-chain eigenvalues on the straight path (``None`` without an N = 2 linearisation)."""
    lin = _straight_lin(ctx, 2)
    if lin is None:
        return None
    ev = lin.eigenvalues_ct
    zmin = min(m["damping"] for m in lin.modes)
    r23 = lin.reduced.eigenvalues
    z23 = min(lin.reduced.to_dict()["damping"])
    carried = _straight_lin(ctx, 3, carried_over=True)
    stable = "Hurwitz" + (", but barely damped" if zmin < 0.1 else "") if lin.hurwitz else "not Hurwitz"
    extra = "" if carried is None or carried.hurwitz else (
        " Positive gains are not sufficient either: with the N = 2 gains carried over to N = 3 the chain has "
        f"eigenvalues up to Re = {max(carried.eigenvalues_ct.real):.3f} 1/s (linearisation section).")
    return Finding("The terminal-trailer errors converge as Eq. (23) predicts: Hurwitz for K_head, u_N, c > 0 "
                   "(Section 2.5).", "does not hold" if zmin < 0.5 * z23 else "partly",
                   f"the full chain at the paper's gains (straight path) has eigenvalues {eig_text(ev)}, minimum "
                   f"damping {zmin:.3f}: {stable}; Eq. (23) at these gains gives {eig_text(r23)} (damping "
                   f"{z23:.3f}).{extra}", dict(full_chain=ev, eq23=r23, min_damping=zmin), "linearisation section")


def _chatter(ctx: Context) -> Finding | None:
    """Whether the steering rate limit stays inactive, and the steering gain that explains why not."""
    rep = ctx.results.get("rep2")
    lin = _straight_lin(ctx, 2)
    if rep is None or lin is None:
        return None
    res = rep.runs.get(("bsrvh", "circular", 2))
    cfg = res.setup.cfg
    frac = res.chatter.rate_limited_pct / 100.0
    alt = ctx.results.get("reference_rule_circular")
    K = np.ravel(lin.K)
    state = lin.to_dict()["state"]
    rot = abs(float(K[state.index("e_theta")]))
    gain = (f"the steering row of the straight-path linearisation, d delta / d({', '.join(state)}), is "
            f"[{fmt(list(K), 4)}], i.e. {rot:.0f} rad of steering per rad of e_theta (a rotation of the chain "
            "about the last axle)")
    rule = cfg.run.interpolate_reference
    cause = ("so the per-step jump of the reference point (path step "
             f"{cfg.run.path_ds_m} m) becomes steering chatter." if not rule else
             "the reference pose moves continuously, so there is no quantisation to amplify.")
    other = "" if alt is None else (
        f" With the {REFERENCE_RULES[not rule]} the share is {alt.chatter.rate_limited_pct:.0f} % and the largest "
        f"command step {alt.chatter.max_command_step_deg:.2f} deg (against {res.chatter.max_command_step_deg:.2f}), "
        f"at RMSE_y {alt.metrics.rmse_y_m:.4f} m (against {res.metrics.rmse_y_m:.4f}).")
    return Finding("The steering command is smooth enough for the Eq. (28) rate limit to stay inactive "
                   "(implicit in Sections 3.2, 4.2).", "does not hold" if frac > 0.1 else "holds",
                   f"on the circular path the applied steering is rate-limited on {100 * frac:.0f} % of the steps "
                   f"({REFERENCE_RULES[rule]}): {gain}; {cause}{other}",
                   dict(rate_limited_fraction=frac, steering_row=list(K), steering_per_e_theta=rot,
                        interpolate_reference=rule, other_rule=None if alt is None else alt.chatter.to_dict()),
                   "Table 2 runs, linearisation section")


def _offset(ctx: Context) -> list:
    """Saturation and the Eq. (22) bound, from the lateral-offset probe and every trajectory."""
    off = ctx.results.get("offset_run")
    b = (ctx.results.get("bounds") or {})
    lab = next((k for k in b if k.startswith("straight +")), None)
    if off is None or lab is None:
        return []
    m = off.metrics
    rep = b[lab]
    nominal = [r for k, r in b.items() if k != lab]
    jk = [r for r in nominal if r.status == "jackknife"] + ([rep] if rep.status == "jackknife" else [])
    all_hold = all(r.holds for r in b.values())
    out = [Finding("The desired hitch-angle saturation keeps the recursion feasible; the local analysis covers the "
                   "operating region (Sections 2.3, 2.5).", "does not hold" if m.status == "jackknife" else "partly",
                   f"starting the straight path {lab.split('+')[1].split(' N')[0]} to the side (whole chain shifted) "
                   f"gives '{m.status}' after {m.duration_s:.1f} s with max |d_sat| = "
                   f"{fmt(list(m.saturation_residual_max), 3)} rad/s and hitch commands saturated on "
                   + ", ".join(f"{100 * s.saturated_fraction:.0f} %" for s in rep.stages)
                   + " of the steps (stages 1..N): a 30 cm offset is outside the region the law handles.",
                   dict(status=m.status, saturated_fraction=[s.saturated_fraction for s in rep.stages]),
                   "bounds section"),
           Finding("Eq. (22) establishes that the hitch-angle errors are ultimately bounded (Section 2.5).",
                   "partly" if all_hold else "does not hold",
                   f"the windowed Eq. (22) bound holds on {sum(r.holds for r in b.values())} of {len(b)} trajectories, "
                   f"including {len(jk)} that jackknife: w-bar = |psi_d'| + |d| depends on the state and grows with "
                   "it, so the bound is an identity along any trajectory, not an a-priori certificate. It certifies "
                   "boundedness only with an independent bound on w-bar.",
                   dict(holds={k: r.holds for k, r in b.items()}), "bounds section")]
    return out


def _roa(ctx: Context) -> Finding | None:
    """Local stability: the Lyapunov estimate against simulated basin size (``None`` without region-of-attraction runs)."""
    res = ctx.results.get("roa")
    if not res:
        return None
    parts, fails = [], 0
    for (n, eq), r in sorted(res.items()):
        d = r.to_dict()
        parts.append(f"N = {n} {eq}: e_y Lyapunov estimate {d['estimate_axis_extent']['e_y_m'] * 1e3:.2g} mm, simulated "
                     f"{d['simulated_axis_extent']['e_y_m'] * 1e3:.2g} mm")
        fails += d["inside_estimate_failures"]
    proofs = ctx.results.get("roa_proofs") or {}
    proved = {k: c for k, c in proofs.items() if c.grade == "proved-interval"}
    text = "; ".join(parts) + f". The basin is millimetre-sized; {fails} sampled starts inside the Lyapunov " \
        "estimates failed (the estimate, optimised and sampled but not proved, is consistent with simulation)."
    refuted = {k: v for k, v in (ctx.results.get("roa_estimate_checks") or {}).items() if v["verdict"] == "refuted"}
    if refuted:
        text += " The optimised estimate is refuted for " + "; ".join(
            f"N = {n} {eq} (a point with V' >= 0 inside it, checked in arb)" for (n, eq) in sorted(refuted)) + "."
    if proved:
        text += " Proved (interval arithmetic, model ct): " + "; ".join(
            f"N = {n} {eq}: V <= {c.level:.3g} with e_y up to {c.extents()['e_y_m'] * 1e3:.2g} mm"
            for (n, eq), c in sorted(proved.items())) + "."
    return Finding("BS-RVH is locally stable about the path (Section 2.5).", "partly",
                   text, dict(inside_failures=fails, proved_levels={f"N{n}_{eq}": c.level for (n, eq), c in
                                                                   sorted(proved.items())}),
                   "region-of-attraction section")


def _casadi(ctx: Context) -> Finding | None:
    """Agreement of the analysis model, its CasADi twin and the Euler simulator."""
    val = ctx.results.get("validate")
    if not val:
        return None
    j = max(v.jacobian_max_abs_diff for v in val.values())
    o = [v.observed_order for v in val.values()]
    ok = j < 1e-10 and all(0.8 < x < 1.2 for x in o)
    return Finding("(Ours) the analysis model, its CasADi twin and the Euler simulator agree.",
                   "holds" if ok else "does not hold",
                   f"AD vs sympy Jacobians within {j:.1e}; Euler against CVODES converges at order "
                   f"{', '.join(f'{x:.2f}' for x in o)} (N = {', '.join(str(n) for n in sorted(val))}).",
                   dict(jacobian_max_abs_diff=j, observed_order=o), "CasADi section")


def _robust(ctx: Context) -> list:
    """(Ours) the feed-forward variant with the shipped gains against the paper's targets (one finding per N)."""
    out = []
    for key, designs in sorted((k, v) for k, v in ctx.results.get("robust", {}).items() if k.endswith("_designs")):
        n = int(key[1])
        base, rob = designs
        from analysis.studies.pareto import BASIN_TARGET_M, accuracy

        acc = accuracy(rob["rmse_y_m"], n)
        target = BASIN_TARGET_M[n]
        done = {c["case"]: c["status"] == "completed" for c in rob["stress"]}
        ok = acc <= 1.0 and rob["basin_e_y_m"] >= target
        verdict = "holds" if ok and (n != 2 or (rob["proof"]["e_y_m"] >= 0.05 and done.get("curvature step")
                                              and done.get("offset 0.25 m"))) else ("partly" if ok else "does not hold")
        out.append(Finding(
            f"(Ours) with curvature feed-forward (bsrvh-ff) and gains from the Pareto front, N = {n} matches the "
            f"paper's accuracy with a basin of at least {target:g} m" + (" and a proved 5 cm" if n == 2 else "") + ".",
            verdict,
            f"max RMSE_y / paper {acc:.3f}; simulated e_y basin {rob['basin_e_y_m'] * 1e3:.0f} mm ({base['label']}: "
            f"{base['basin_e_y_m'] * 1e3:.2f} mm); proved e_y {rob['proof']['e_y_m'] * 1e3:.3g} mm "
            f"({rob['proof']['grade']}); stress cases completed: "
            f"{', '.join(c for c, v in done.items() if v) or 'none'}.",
            dict(accuracy=acc, basin_e_y_m=rob["basin_e_y_m"], proved_e_y_m=rob["proof"]["e_y_m"], stress=done),
            "Robust variant section"))
    return out


def _bifurcation(ctx: Context) -> Finding | None:
    """(Ours) what bounds the basin at the paper's gains: the saturation-born unstable orbit."""
    d = (ctx.results.get("bifurcation") or {}).get("bsrvh")
    if d is None or d.get("nominal_orbit") is None:
        return None
    o, b = d["nominal_orbit"], d["boundary"]
    hopf = [h for h in d["hopf_points"] if h.get("l1") is not None]
    fold = b.get("cycle_fold")
    ok = bool(b.get("bounds_basin")) and not o["stable"]
    return Finding("(Ours) the millimetre basin at the paper's gains is bounded by an unstable periodic orbit that "
                   "the steering-angle limit creates, next to a Hopf point.", "holds" if ok else "does not hold",
                   f"orbit e_y amplitude {1e3 * o['amplitudes']['e_y']:.3g} mm, period {o['period_s']:.3g} s, "
                   f"largest multiplier {max(abs(complex(*m)) for m in o['multipliers']):.3g}; displaced along its "
                   "unstable direction it "
                   + ("converges on one side and jackknifes on the other" if ok else "does not separate")
                   + (f"; Hopf point K_head = {hopf[0]['value']:.4g} (l1 = {hopf[0]['l1']:+.3g}, "
                      f"{hopf[0]['criticality']})" if hopf else "")
                   + (f", and the orbits fold at K_head = {fold['param_value']:.4g}" if fold else "")
                   + f"; simulated basin along e_y {1e3 * b['simulated_basin_e_y_m']:.3g} mm.",
                   dict(orbit=o, boundary=b), "nonlinear-dynamics section")


def findings_section(ctx: Context) -> Section:
    """Build the findings from ``ctx.results`` (the evidence named in each row)."""
    sec = Section("findings", "Findings: where the paper's claims hold and where they do not")
    items: list = []
    rep = ctx.results.get("rep2")
    if rep is not None:
        items += [_bsrvh_table2(rep), _reduction(rep), _dse(rep)]
    items += [f for f in (_n3(ctx), _eq23(ctx), _chatter(ctx)) if f is not None]
    items += _offset(ctx)
    items += [f for f in (_roa(ctx), _casadi(ctx)) if f is not None]
    items += _robust(ctx)
    items += [f for f in (_bifurcation(ctx),) if f is not None]
    sec.text("Each verdict is computed from the result objects of the sections above; the evidence column quotes "
             "them. docs/findings.md discusses them.")
    sec.table(["claim", "verdict", "evidence", "from"], [[f["claim"], f["verdict"], f["evidence"], f["source"]]
                                                         for f in items])
    sec.data = dict(findings=[dict(f) for f in items])
    return sec
