"""Report section: the robust variant ``bsrvh-ff`` with the shipped gains, beside the paper's law and gains.

Built from result objects: the shipped Pareto searches (``analysis/data/pareto_<law>_n<N>.json``, the
``to_dict()`` of :class:`analysis.studies.pareto.ParetoResult`) for the front figure; and, recomputed here for
the paper's gains and for ``analysis/data/robust_n<N>.toml``: the linearisation and margins, the simulated
e_y basin (:func:`analysis.studies.pareto.simulated_basin`), an interval proof (model ``ct``, straight line,
:data:`analysis.report.sections.REPORT_PROOF_BOXES`), the stress cases (:mod:`analysis.studies.stress`)
and the runs on the curved paths, drawn as the Figs. 3-7 counterparts.
"""

from __future__ import annotations

import os
from types import SimpleNamespace

from analysis.config.params import Config, load_config
from analysis.data import pareto_front_data, robust_config_path
from analysis.model.controllers import law_of
from analysis.report.context import Context, Section, fmt, omitted, length_text

__all__ = ["robust_section"]

#: The paper's RMSE_y targets quoted in the section (m), Table 2 (N = 2) and Table 3 (N = 3).
CURVED = ("s-curve", "circular", "figure-eight")


def _design(ctx: Context, label: str, cfg: Config, reuse=None) -> dict:
    """Linear figures, basin, proof (``reuse``: a certificate already computed for ``cfg``), stress and
    curved-path runs of one design (paper or robust)."""
    from analysis.linear.linearize import linearize
    from analysis.linear.margins import margins
    from analysis.model.gains import gain_vector
    from analysis.report.sections import report_proof_settings
    from analysis.roa.interval.certify import certify
    from analysis.studies.pareto import linear_figures, simulated_basin
    from analysis.studies.tune import linear_summary
    from analysis.studies.reproduce import reproduce_table2
    from analysis.studies.stress import stress_cases

    ctx.progress(f"robust: {label}")
    out: dict = {"label": label, "law": law_of(cfg),
                 "kappa_preview_m": cfg.bsrvh.kappa_preview_m,
                 "reference_rule": "interpolated" if cfg.run.interpolate_reference else "nearest sample"}
    lin = linearize(cfg)
    m = margins(lin)
    zeta, _, _ = linear_figures(cfg)  # the tuner's own damping figure (straight line and circle)
    out.update(hurwitz=bool(lin.hurwitz), gain_margin=m.gain_margin, phase_margin_deg=m.phase_margin_deg,
               delay_margin_s=m.delay_margin_s, slowest_decay_1_s=linear_summary(lin)["decay_rate"], zeta_min=zeta)
    out["basin_e_y_m"] = float(simulated_basin(cfg, gain_vector(cfg)[None, :])[0])
    cert = reuse if reuse is not None else certify(cfg, "ct", 0.0,
                                                   settings=report_proof_settings(cfg.N))
    out["proof"] = dict(grade=cert.grade, level=cert.level,
                        e_y_m=cert.extents()["e_y_m"] if cert.level > 0 else 0.0)
    out["stress"] = stress_cases(cfg).rows
    name = law_of(cfg)
    rep = reproduce_table2(cfg, controllers=(name,), paths=CURVED)
    out["rmse_y_m"] = {r.path: r.rmse_y_m for r in rep.rows}
    out["psi_max_deg"] = {r.path: r.psi_max_deg for r in rep.rows}
    out["status"] = {r.path: r.status for r in rep.rows}
    out["_runs"] = {(label, p, cfg.N): res for (c, p, n), res in rep.runs.items()}
    return out


def robust_section(ctx: Context) -> Section:
    """The robust variant: the front, the chosen points against the paper's gains, stress cases, figures."""
    from analysis.report.sections import report_proof_settings
    from analysis.studies.figures import write_reproduction_figures
    from analysis.studies.paper import paper_row
    from analysis.studies.pareto import accuracy, plot_fronts

    title = "Robust variant bsrvh-ff: curvature feed-forward and gains from the Pareto front"
    ns = [n for n in (2, 3) if n in ctx.cfgs]
    if not ns:
        return omitted("robust", title, "Robust gains are shipped for N = 2 and 3 only.")
    sec = Section("robust", title)
    sec.text("`bsrvh-ff` adds the reference arc's heading rate to Eq. (16), theta_N,d' = kappa_ref u_N + "
             "K_head e_h, so that every arc is an equilibrium with e_y* = 0 (derivations/bsrvh.py; the paper's law "
             "needs a standing outward error to turn). Its gains and curvature preview were chosen by `bsrvh tune "
             "--objective pareto` (NSGA-II): accuracy, the largest RMSE_y over the three curved paths divided by the "
             "paper's, against the simulated e_y basin, under damping >= 0.1, delay margin >= 0.2 s, no saturation "
             "or rate-limited step on the nominal paths, and completion of the curvature-step circle and of a "
             "0.25 m sideways start. The paper's law and gains stay the default; docs/robust.md has the method.")
    data: dict = {}
    for n in ns:
        searches = [d for law in ("bsrvh-ff", "bsrvh") if (d := pareto_front_data(law, n)) is not None]
        if searches:
            sec.figure(ctx.fig(plot_fronts(searches), f"robust_front_N{n}.png"),
                       f"N = {n}: accuracy against the simulated e_y basin of every feasible gain set evaluated "
                       "(faint), the Pareto front of each law, the chosen points (diamonds) and each search's start "
                       "(star: the configuration's gains, or the seed of analysis/data/seed_n3.toml). Lower right "
                       "is better; the dashed line is the paper's accuracy.")
            data[f"N{n}_searches"] = [{k: v for k, v in d.items() if k != "evaluated_points"} for d in searches]
        if not os.path.isfile(robust_config_path(n)):
            sec.text(f"N = {n}: no robust gains are shipped (docs/robust.md says why).")
            continue
        robust = load_config(robust_config_path(n))
        proved = ctx.results.get("roa_proofs", {}).get((n, "straight"))  # the ROA section's proof of the paper gains
        if ctx.cfgs[n] == load_config(None, n):
            base = "paper gains, bsrvh" if n == 2 else "embedded N = 3 gains, bsrvh"
        else:  # a --config of the user's: name it as what it is
            base = f"configured gains, {law_of(ctx.cfgs[n])}"
        designs = [_design(ctx, base, ctx.cfgs[n], proved), _design(ctx, "robust, bsrvh-ff", robust)]
        rows = []
        for d in designs:
            acc = accuracy(d["rmse_y_m"], n)
            rows.append([d["label"], fmt(acc, 3), " / ".join(length_text(d["rmse_y_m"][p]) for p in CURVED),
                         fmt(d["zeta_min"], 3), fmt(d["delay_margin_s"], 3), fmt(d["gain_margin"], 3),
                         length_text(d["basin_e_y_m"]), f"{length_text(d['proof']['e_y_m'])} ({d['proof']['grade']})",
                         fmt(d["kappa_preview_m"], 3), d["reference_rule"]])
        g = robust.bsrvh
        sec.table(["design", "accuracy", "RMSE_y [mm] S / circle / 8", "zeta_min", "delay margin [s]",
                   "gain margin", "simulated e_y basin [mm]", "proved e_y [mm] (grade)", "preview [m]",
                   "reference rule"], rows,
                  f"N = {n}. Robust gains (analysis/data/robust_n{n}.toml): K_ct = {g.K_ct:.3g}, K_soft = "
                  f"{g.K_soft:.3g}, K_head = {g.K_head:.3g}, K_psi = [{', '.join(f'{k:.3g}' for k in g.K_psi)}]. "
                  f"Paper targets (m): " + ", ".join(f"{paper_row('bsrvh', p, n)['rmse_y_m']:g}" for p in CURVED)
                  + ". Margins of the loop broken at the steering input, straight line; damping at the straight "
                  "line and the paper's circle; the proof is interval arithmetic (model ct, straight line) with a "
                  f"budget of {report_proof_settings(n).max_boxes:,} boxes, the same on any machine.")
        stress_rows = []
        for k, case in enumerate(designs[0]["stress"]):
            row = [case["case"]]
            for d in designs:
                c = d["stress"][k]
                row.append(f"{c['status']}, {c['completion_pct']:.1f} %, {length_text(c['rmse_y_m'])} mm, "
                           f"{max(c['psi_max_deg']):.1f} deg")
            stress_rows.append(row)
        sec.table(["case", *[f"{d['label']}: status, completion, RMSE_y, max |psi|" for d in designs]],
                  stress_rows, f"N = {n}: stress cases (circle path; analysis/studies/stress.py).")
        runs = {**designs[0].pop("_runs"), **designs[1].pop("_runs")}
        for f in write_reproduction_figures(SimpleNamespace(runs=runs), ctx.fig_dir, prefix=f"robust_N{n}_"):
            name = f.rsplit("/", 1)[-1]
            sec.figure(f"figures/{name}", f"N = {n}: the paper's law and gains against bsrvh-ff with the robust "
                       f"gains on the {name.split('_trajectories_')[-1].rsplit('_N', 1)[0]} path: the last trailer "
                       "over the reference, e_y and psi_N (the Figs. 3-6 counterparts)."
                       if "trajectories" in name else f"N = {n}: the Fig. 7 counterpart of the robust set.")
        data[f"N{n}_designs"] = designs
    sec.data = data
    ctx.results["robust"] = data
    return sec
