"""Sensitivity of BS-RVH (N = 2, Table 1) to the reference-path construction; tables for docs/paths.md.

Run from the repository root::

    .venv/bin/python docs/gen_path_sensitivity.py

It prints three Markdown tables:

(a) the clothoid length of every curvature transition, on the three curved paths, and (a2) the
    shortest ones again at ds = 0.001 m;
(b) the path resolution ds (with the reference-point window kept at 2 m of arc), on the circular path,
    with the default 12 m clothoids and with 8 m ones;
(c) a curvature step (clothoid length 0.05 m, i.e. no transition), the failure mode a new user meets.

The clothoid length is ``PathDimensions.clothoid_m`` (:mod:`analysis.config.methods`), changed with
:func:`dataclasses.replace` and passed to :func:`~analysis.config.paths.builtin_path`; nothing else of the
default configuration changes. Runtime: well under a minute once numba's
cache is warm.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from analysis.config.methods import PathDimensions  # noqa: E402
from analysis.config.params import load_config  # noqa: E402
from analysis.config.paths import DEFAULT_DIMENSIONS, builtin_path  # noqa: E402
from analysis.sim.simulate import simulate  # noqa: E402

CURVED = ("s-curve", "circular", "figure-eight")
CLOTHOIDS_M = (6.0, 8.0, 10.0, 12.0, 15.0, 20.0)
DS_M = (0.05, 0.02, 0.01, 0.005, 0.002, 0.001)
STEP_CLOTHOID_M = 0.05


def clothoid_length(c: float) -> PathDimensions:
    """The default path dimensions with every transition of every built-in path ``c`` m long."""
    return dataclasses.replace(DEFAULT_DIMENSIONS, clothoid_m=c)


def run(cfg, name: str, dims: PathDimensions = DEFAULT_DIMENSIONS) -> dict:
    path = builtin_path(name, cfg.run.path_ds_m, dims)
    res = simulate(cfg, path)
    m = res.metrics
    psi_max = np.radians(cfg.limits.psi_cmd_max_deg)
    # desired hitch angles relative to their limits psi_i,max (1.00 = saturated)
    psi_d = np.abs(res.psi_d[:, 1:]).max(axis=0) / psi_max if res.psi_d.shape[0] else np.zeros(cfg.N)
    rate_step = cfg.run.dt_s * math.radians(cfg.limits.delta_rate_max_deg_s)  # Eq. (28) per-step bound, rad
    return dict(status=m.status, rmse=m.rmse_y_m, psi=m.psi_max_deg, comp=m.completion_pct,
                dsat=max(m.saturation_residual_max), psi_d=psi_d,
                rate_limited_pct=float(100.0 * np.mean(np.abs(np.diff(res.delta)) >= 0.999 * rate_step)),
                dcmd_max_deg=float(np.degrees(np.abs(np.diff(res.delta_cmd)).max())),
                kmax=float(np.abs(path.kappa).max()))


def heading_gain(cfg) -> float:
    """Small-angle gain from e_theta to delta_cmd through the recursion (rad/rad), N = 2.

    e_theta -> theta_2,d: K_head; -> psi_2,d: L_2/|v|; -> theta_1,d: K_psi2; -> psi_1,d: L_1/|v0|;
    -> theta_0,d: K_psi1; -> tan delta: L_0/|v0| (|v_i| ~ |v0| at small hitch angles).
    """
    v, g, L = abs(cfg.run.v0_m_s), cfg.bsrvh, cfg.vehicle
    return g.K_head * (L.L_m[1] / v) * g.K_psi[1] * (L.L_m[0] / v) * g.K_psi[0] * (L.L0_m / v)


def fmt_psi(psi) -> str:
    return " / ".join(f"{v:.2f}" for v in psi)


def cells(r: dict) -> str:
    """The columns every table shares: status, RMSE_y, |psi_i|max, C_path."""
    return f"{r['status']} | {r['rmse']:.4f} | {fmt_psi(r['psi'])} | {r['comp']:.2f}"


def at_resolution(cfg, ds: float):
    """``cfg`` with paths sampled every ``ds`` m and the reference-point window kept at 2 m of arc."""
    return cfg.with_overrides({"run": {"path_ds_m": ds, "window_points": int(round(2.0 / ds))}})


def table_a(cfg, clothoids=CLOTHOIDS_M, paths=CURVED, ds: float | None = None) -> list[str]:
    """Clothoid length sweep; with ``ds`` at that resolution (window kept at 2 m of arc)."""
    if ds is not None:
        cfg = at_resolution(cfg, ds)
    out = ["| clothoid [m] | path | status | RMSE_y [m] | abs psi_1 / psi_2 max [deg] | C_path [%] | max abs d_sat [rad/s] |",
           "|---:|---|---|---:|---:|---:|---:|"]
    for c in clothoids:
        dims = clothoid_length(c)
        for name in paths:
            out.append(f"| {c:g} | {name} | {cells(r := run(cfg, name, dims))} | {r['dsat']:.3g} |")
    return out


def table_b(cfg) -> list[str]:
    G = heading_gain(cfg)
    out = [f"Small-angle gain e_theta -> delta_cmd: K_head K_psi2 K_psi1 L_2 L_1 L_0 / abs(v0)^3 = {G:.0f} rad/rad; "
           "a reference-point advance changes theta_ref by kappa ds, so delta_cmd jumps by about G kappa ds "
           f"(capped at 2 delta_max = {2 * cfg.limits.delta_max_deg:g} deg); the rate limit allows "
           f"{cfg.run.dt_s * cfg.limits.delta_rate_max_deg_s:.1f} deg per step.", "",
           "| clothoid [m] | ds [m] | window [points] | status | RMSE_y [m] | abs psi_1 / psi_2 max [deg] | "
           "C_path [%] | G kappa ds [deg] | max step of delta_cmd [deg] | steps at the rate limit [%] |",
           "|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|"]
    for c in (12.0, 8.0):
        dims = clothoid_length(c)
        for ds in DS_M:
            cfg_ds = at_resolution(cfg, ds)
            r = run(cfg_ds, "circular", dims)
            pred = min(math.degrees(G * r["kmax"] * ds), 2 * cfg.limits.delta_max_deg)
            out.append(f"| {c:g} | {ds:g} | {cfg_ds.run.window_points} | {cells(r)} | {pred:.1f} | "
                       f"{r['dcmd_max_deg']:.1f} | {r['rate_limited_pct']:.0f} |")
    return out


def table_c(cfg) -> list[str]:
    out = ["| path | status | RMSE_y [m] | abs psi_1 / psi_2 max [deg] | C_path [%] | "
           "max abs psi_1,d / psi_1,max, psi_2,d / psi_2,max | max abs d_sat [rad/s] |",
           "|---|---|---:|---:|---:|---:|---:|"]
    dims = clothoid_length(STEP_CLOTHOID_M)
    for name in CURVED:
        r = run(cfg, name, dims)
        out.append(f"| {name} | {cells(r)} | {' / '.join(f'{v:.2f}' for v in r['psi_d'])} | {r['dsat']:.3g} |")
    return out


def main() -> None:
    t0 = time.perf_counter()
    cfg = load_config()
    simulate(cfg, builtin_path("straight", cfg.run.path_ds_m))  # compile / load the numba cache first
    print(f"BS-RVH, N = {cfg.N}, Table 1 parameters (v0 = {cfg.run.v0_m_s} m/s, dt = {cfg.run.dt_s} s), "
          f"ds = {cfg.run.path_ds_m} m unless stated.\n")
    print("(a) Clothoid length of every curvature transition\n")
    print("\n".join(table_a(cfg)))
    print("\n(a2) The same at ds = 0.001 m (window 2000 points)\n")
    print("\n".join(table_a(cfg, (6.0, 8.0, 10.0), ("s-curve", "circular"), ds=0.001)))
    print("\n(b) Path resolution on the circular path (reference-point window = 2 m of arc)\n")
    print("\n".join(table_b(cfg)))
    print(f"\n(c) Curvature step: every transition {STEP_CLOTHOID_M:g} m long\n")
    print("\n".join(table_c(cfg)))
    print(f"\n(generated in {time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
