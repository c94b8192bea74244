"""Markdown tables of docs/robustness.md from the JSON of ``bsrvh robustness --figures DIR``.

Usage: ``.venv/bin/python docs/gen_robustness_tables.py DIR [DIR ...]`` (each ``DIR/robustness.json``, as written
by ``bsrvh robustness --factor F --figures DIR``); prints the tables on stdout.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from analysis.studies.robustness_study import mc_label  # noqa: E402 - the CLI's own label


def _f(v, nd=4):
    return "–" if v is None else f"{v:.{nd}g}"


def envelope_rows(entry: dict) -> list[str]:
    rows = []
    for name, c in entry["controllers"].items():
        if "linear_limit" not in c:
            continue
        for side in ("lower", "upper"):
            lin, eu, sim = c["linear_limit"][side], c["euler_limit"][side], c["simulated_limit"][side]
            if side == "lower" and entry["factor"] in ("delay", "lag"):  # one-sided factors
                continue
            curves = " / ".join(_f(cur["linear_limit"][side]) for cur in c.get("curves", {}).values())
            agree = c["agreement"][side]
            rows.append(f"| {entry['factor']} [{entry['unit']}] | {name} | {side} | {_f(c['nominal'])} | {_f(lin)} | "
                        f"{_f(eu)} | {_f(sim)} | {'–' if agree is None else f'{agree * 100:.1f} %'} | {curves or '–'} |")
    return rows


def mc_rows(entry: dict) -> list[str]:
    rows = []
    for name, c in entry["controllers"].items():
        for r in c.get("monte_carlo", []):
            label = mc_label(r)
            if "error" in r:
                rows.append(f"| {entry['factor']} | {name} | {label} | {r['error']} | | |")
                continue
            cells = [f"{p['completion_rate'] * 100:.1f} % / {p['rmse_median_m'] * 1e3:.3g} / {p['rmse_p95_m'] * 1e3:.3g}"
                     f" / {p['psi_max_p95_deg']:.1f}" for p in r["paths"].values()]
            rows.append(f"| {entry['factor']} | {name} | {label} | " + " | ".join(cells) + " |")
    return rows


def offaxle_rows(entry: dict) -> list[str]:
    rows = []
    for name, c in entry["controllers"].items():
        for r in c.get("offaxle_comparison", []):
            cells = [f"{p['status']} {p['completion_pct']:.1f} % / {p['rmse_y_m'] * 1e3:.3g}" for p in r["paths"].values()]
            rows.append(f"| {r['a_m']:+g} | {name} | {r['law']} | " + " | ".join(cells) + " |")
    return rows


def main(argv: list[str]) -> int:
    entries = []
    for d in argv:
        entries += json.loads((Path(d) / "robustness.json").read_text(encoding="utf-8"))
    print("| factor | gains | side | nominal | limit CT | limit Euler map | limit simulated | sim vs Euler | "
          "CT limit at kappa = +1/15.5 / -1/15.5 |")
    print("|---|---|---|---|---|---|---|---|---|")
    for e in entries:
        print("\n".join(envelope_rows(e)))
    print()
    print("| factor | gains | value | S-curve: completion / RMSE_y median / p95 [mm] / psi_max p95 [deg] | circle | "
          "figure-eight |")
    print("|---|---|---|---|---|---|")
    for e in entries:
        print("\n".join(mc_rows(e)))
    print()
    print("| a [m] | gains | law | S-curve: status, completion / RMSE_y [mm] | circle | figure-eight |")
    print("|---|---|---|---|---|---|")
    for e in entries:
        print("\n".join(offaxle_rows(e)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
