"""Nearest-sample versus interpolated reference pose (``run.interpolate_reference``); table for docs/paths.md.

Run from the repository root::

    .venv/bin/python docs/gen_reference_rule.py

For every built-in path, N = 2 (BS-RVH, DSE, CURV) and N = 3 (BS-RVH), at the embedded defaults, it
prints one Markdown row per run pair: status, RMSE_y, |psi_i|max, the share of steps on which Eq. (28)'s
rate limit is active, the largest step of delta_cmd and the standard deviation of the applied steering
increments, each as ``point rule -> interpolated``. Runtime: a few seconds once numba's cache is warm.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from analysis.config.params import load_config  # noqa: E402
from analysis.config.paths import BUILTIN_PATHS, builtin_path  # noqa: E402
from analysis.sim.simulate import simulate  # noqa: E402


def main() -> int:
    print("| N | path | controller | status | RMSE_y [m] | abs psi max [deg] | rate-limited steps [%] "
          "| largest step of δ_cmd [deg] | std of Δδ [deg] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n in (2, 3):
        base = load_config(trailers=n)
        for name in BUILTIN_PATHS:
            for controller in (("bsrvh", "dse", "curv") if n == 2 else ("bsrvh",)):
                cells = []
                for interp in (False, True):
                    cfg = base.with_overrides({"run": {"interpolate_reference": interp}})
                    res = simulate(cfg, builtin_path(name, cfg.run.path_ds_m), controller)
                    m = res.metrics
                    cells.append((m.status, f"{m.rmse_y_m:.4f}", "/".join(f"{p:.2f}" for p in m.psi_max_deg),
                                  f"{res.chatter.rate_limited_pct:.1f}", f"{res.chatter.max_command_step_deg:.2f}",
                                  f"{res.chatter.increment_std_deg:.3f}"))
                row = [f"{a} → {b}" if a != b else a for a, b in zip(*cells)]
                print(f"| {n} | {name} | {controller} | " + " | ".join(row) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
