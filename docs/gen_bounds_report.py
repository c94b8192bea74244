"""Generate the tables of docs/bounds.md: Eq. (22) on the nominal Table 2 runs and stress scenarios.

Run: ``.venv/bin/python docs/gen_bounds_report.py``  (about 10 s).
"""

from __future__ import annotations

from analysis.bounds.trajectory import DEFAULT_WINDOW_S, trajectory_bounds
from analysis.config.params import load_config
from analysis.config.paths import BUILTIN_PATHS, builtin_path
from analysis.sim.simulate import default_initial_state, make_setup, simulate


def run(cfg, path_name, shift_m=0.0):
    path = builtin_path(path_name, cfg.run.path_ds_m)
    s0 = default_initial_state(make_setup(cfg, path))
    s0[1] += shift_m  # the whole chain shifted sideways, straight and parallel to the path
    res = simulate(cfg, path, initial_state=s0)
    return res, trajectory_bounds(res)


def row(label, res, rep):
    m = res.metrics
    out = []
    for s in rep.stages:
        out.append(f"| {label} | {m.status} ({m.completion_pct:.1f} %) | {s.i} | {s.eq20_residual_max:.1e} | "
                   f"{'yes' if s.bound_holds else 'NO'} | {s.tightness_ratio:.3f} | {s.tightness_ratio_final:.3g} | "
                   f"{s.w_bar_max:.3g} | {s.saturation_residual_max:.3g} | {100 * s.saturated_fraction:.1f} |")
    return out


def main() -> None:
    cfg = load_config()
    head = ("| run | status (C) | stage i | max Eq. (20) residual [rad] | windowed bound holds | tightness "
            "max abs(e)/bound | limsup ratio (final window) | max w [rad/s] | max abs(d_i,sat) [rad/s] | saturated steps [%] |\n"
            "|---|---|---|---|---|---|---|---|---|---|")
    print(f"Window for wbar: {DEFAULT_WINDOW_S:g} s.\n\n### Nominal runs (BS-RVH, N = 2, Table 1)\n\n{head}")
    for name in BUILTIN_PATHS:
        print("\n".join(row(name, *run(cfg, name))))
    print(f"\n### Stress scenarios (saturation active)\n\n{head}")
    scenarios = [
        ("straight, chain shifted 2 mm", cfg, "straight", 0.002),
        ("straight, chain shifted 0.3 m", cfg, "straight", 0.3),
        ("circular, psi_max = 8 deg", cfg.with_overrides({"limits": {"psi_cmd_max_deg": [8.0, 8.0]}}), "circular", 0.0),
        ("straight, psi_max = 20 deg, shifted 1 m", cfg.with_overrides({"limits": {"psi_cmd_max_deg": [20.0, 20.0]}}),
         "straight", 1.0),
        ("s-curve, v0 = -0.8 m/s", cfg.with_overrides({"run": {"v0_m_s": -0.8}}), "s-curve", 0.0),
    ]
    for label, c, p, sh in scenarios:
        print("\n".join(row(label, *run(c, p, sh))))


if __name__ == "__main__":
    main()
