"""The report's first section: the verdicts, the key figures and how this run's setup differs from the paper's.

Built last, from what the other sections stored: the findings (:func:`analysis.report.findings.findings_section`),
the paper-gains and robust designs of the robust-variant section (``ctx.results["robust"]``: linear figures,
simulated basin and interval proof per design) and the provenance of each configuration. It recomputes nothing.
"""

from __future__ import annotations

import math
from collections import Counter

from analysis.report.context import Context, Section, fmt, length_text

__all__ = ["summary_section"]

#: Verdict words of the findings, in display order.
VERDICTS = ("holds", "partly", "does not hold")


def _proved(proof: dict) -> str:
    grade = proof.get("grade", "-")
    e_y = proof.get("e_y_m")
    return f"{length_text(e_y, unit=True)} ({grade})" if e_y else f"none proved in the report's budget ({grade})"


def _margin(x, unit: str = "") -> str:
    if x is None:
        return "∞"
    return "∞" if not math.isfinite(x) else f"{x:.3g}{unit}"


def _setup_text(ctx: Context) -> str:
    prov = getattr(ctx, "provenance", {}) or {}
    parts = []
    for n in sorted(ctx.cfgs):
        p = prov.get(n)
        if p is None or p["source"] == "embedded default":
            parts.append(f"N = {n}: the embedded default ("
                         + ("the paper's Table 1 and Section 3.3 gains: the paper's setup)" if n == 2 else
                            "Section 4.4's vehicle with gains from `bsrvh tune`: the paper gives no N = 3 gains)"))
        else:
            diffs = p["differs_from_default"]
            parts.append(f"N = {n}: {p['source']}, {len(diffs)} value(s) differ from the embedded default ("
                         + ", ".join(f"{k} = {fmt(d['value'])}" for k, d in list(diffs.items())[:6])
                         + (", ..." if len(diffs) > 6 else "") + "); "
                         + ("the paper's setup" if p["paper_setup"] else
                            "not the paper's setup, so comparisons with the paper's tables compare a different "
                            "vehicle or controller"))
    return "Setup. " + "; ".join(parts) + ". The configuration section lists every value."


def summary_section(ctx: Context, findings: Section) -> Section:
    """The summary shown first: verdict counts and list, key figures per design, the setup against the paper's."""
    sec = Section("summary", "Summary")
    items = findings.data.get("findings", [])
    count = Counter(f["verdict"] for f in items)
    sec.text(f"Of the {len(items)} claims checked, {count.get('holds', 0)} hold, {count.get('partly', 0)} hold in "
             f"part and {count.get('does not hold', 0)} do not hold (details and evidence: the findings section, "
             "last).")
    order = {v: i for i, v in enumerate(VERDICTS)}
    rows = [[f["claim"], f["verdict"], f["source"]] for f in sorted(items, key=lambda f: order.get(f["verdict"], 9))]
    sec.table(["claim", "verdict", "evidence in"], rows)
    robust = ctx.results.get("robust") or {}
    key_rows, figures = [], []
    for n in sorted(ctx.cfgs):
        for d in robust.get(f"N{n}_designs", []):
            proof = d.get("proof") or {}
            figures.append(dict(N=n, design=d["label"], **{k: d[k] for k in (
                "hurwitz", "zeta_min", "slowest_decay_1_s", "gain_margin", "phase_margin_deg", "delay_margin_s",
                "basin_e_y_m")}, proved_e_y_m=proof.get("e_y_m"), proof_grade=proof.get("grade")))
            key_rows.append([f"N = {n}", d["label"], "yes" if d["hurwitz"] else "no", f"{d['zeta_min']:.3g}",
                             f"{d['slowest_decay_1_s']:.3g}", _margin(d["gain_margin"]),
                             _margin(d["phase_margin_deg"], "°") if d["hurwitz"] else "-",
                             _margin(d["delay_margin_s"], " s") if d["hurwitz"] else "-",
                             length_text(d["basin_e_y_m"], unit=True), _proved(proof)])
    if key_rows:
        sec.table(["N", "design", "Hurwitz", "ζ min", "slowest decay [1/s]", "GM (lower, < 1)", "PM", "DM",
                   "basin e_y (sampled)", "e_y of the proved set (grade)"], key_rows,
                  "Key figures per design, straight line, loop broken at the steering input. The reversing loop is "
                  "open-loop unstable, so the gain margin is a lower one (the loop gain may fall to GM before "
                  "instability). Basin: the largest lateral offset from which the simulated chain converges; "
                  "proved set: the e_y extent of the Lyapunov sublevel set proved invariant by interval "
                  "arithmetic (robust-variant section).")
    sec.text(_setup_text(ctx))
    sec.data = dict(verdict_counts={v: count.get(v, 0) for v in VERDICTS}, key_figures=figures)
    return sec
