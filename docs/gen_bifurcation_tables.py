"""The Markdown tables of docs/bifurcation.md from the JSON of ``bsrvh bifurcation --json``.

Usage: ``.venv/bin/python docs/gen_bifurcation_tables.py FILE.json [FILE.json ...]`` (each the output of one
``bsrvh bifurcation --param NAME --range A B --json``); prints one row per file on stdout.
"""

from __future__ import annotations

import json
import sys


def _g(v, nd=4):
    return "–" if v is None else f"{v:.{nd}g}"


def row(entry: dict) -> str:
    hopf = "; ".join(f"{_g(h['value'], 5)} (ω {_g(h['omega_rad_s'])}, ℓ₁ {_g(h['l1'], 3)}, {h['criticality']})"
                     for h in entry["hopf_points"]) or "none in range"
    fold = (entry["boundary"] or {}).get("cycle_fold")
    o = entry["nominal_orbit"]
    orbit = "–" if o is None else (f"{1e3 * o['amplitudes']['e_y']:.3g} mm, {o['period_s']:.3g} s, "
                                   f"{max(abs(complex(*m)) for m in o['multipliers']):.3g}")
    df = entry["describing_function"]
    dft = "–" if df is None else f"{1e3 * df['amplitude_e_y_m']:.3g} mm, {df['omega_rad_s']:.3g} rad/s"
    rng = f"[{entry['values'][0]:g}, {entry['values'][-1]:g}]"
    return (f"| {entry['label']} | {entry['param']} [{entry['unit']}] | {_g(entry['nominal'])} | {rng} | {hopf} | "
            f"{'–' if fold is None else _g(fold['param_value'], 5)} | {orbit} | {dft} | {entry['wall_time_s']:.0f} s |")


def main(paths: list[str]) -> None:
    print("| gains | parameter | nominal | range | Hopf point (ω rad/s, ℓ₁, kind) | fold of cycles | orbit at nominal: "
          "e_y amplitude, period, max multiplier | describing function: e_y amplitude, ω | wall time |")
    print("|---|---|---|---|---|---|---|---|---|")
    for p in paths:
        for entry in json.load(open(p, encoding="utf-8")):
            print(row(entry))


if __name__ == "__main__":
    main(sys.argv[1:])
