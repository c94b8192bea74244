"""Seeded nonlinear Monte Carlo of a robustness factor on the three curved paths (batch simulator, Dask).

At each value of a factor (:data:`MC_VALUES`, the factor applied as in
:func:`analysis.studies.robustness.factor_config`; for ``noise`` one sensing level at a time), ``runs``
simulations of each curved path (:data:`CURVED_PATHS`) start from the path start, the chain straight on the
tangent, displaced sideways by a Gaussian offset of standard deviation ``mc_e_y0_sigma_m``; with sensing noise
run ``b`` draws its noise from ``sensing.seed + b``. Per value and path: the completion rate and the median and
95th percentile of RMSE_y (over every run, also those that jackknife or time out: the RMSE of the part driven)
and of the largest hitch angle.

Each (value, path) batch is one task: in this process (numba threads over the runs) or on a Dask cluster
(``client``).

Examples
--------
>>> from analysis.config.params import load_config
>>> from analysis.config.methods import RobustnessSettings
>>> pt = mc_point(load_config(), "circular", RobustnessSettings(runs=4))
>>> pt["runs"], pt["completion_rate"]
(4, 1.0)
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from analysis.config.methods import RobustnessSettings
from analysis.config.params import Config
from analysis.errors import ConfigError

__all__ = ["CURVED_PATHS", "MC_VALUES", "mc_config", "mc_point", "monte_carlo"]

#: The paths of the Monte Carlo: the paper's three curved paths.
CURVED_PATHS = ("s-curve", "circular", "figure-eight")

#: Factor values of the Monte Carlo, in the factor's unit (noise: ``(sigma_psi_deg, sigma_pos_m)``).
MC_VALUES: dict[str, tuple] = {
    "offset": (-0.6, -0.3, 0.0, 0.3, 0.6),
    "lag": (0.0, 0.05, 0.1, 0.2),
    "delay": (0.0, 0.1, 0.2, 0.4),
    "speed": (0.2, 0.4, 0.8),
    "mismatch": (0.8, 0.9, 1.0, 1.1, 1.25),
    "slip": (0.0, 0.5, 1.0, 2.0, 5.0),  # the bound of the per-run random slip, deg
    "noise": ((0.0, 0.0), (0.5, 0.0), (1.0, 0.0), (2.0, 0.0), (0.0, 0.02), (0.0, 0.05), (0.0, 0.10)),
    "profile": (("constant", 0.0), ("ramp", 0.5), ("sine", 0.25), ("sine", 0.5), ("stop-and-go", 0.5),
                ("stop-and-go", 0.9)),
}
#: Period of the speed profiles of the ``profile`` factor, s.
PROFILE_PERIOD_S = 60.0


def mc_config(cfg: Config, name: str, value, settings: RobustnessSettings) -> Config:
    """``cfg`` with the factor at ``value``; ``noise`` sets hitch-angle and position noise, seeded."""
    from analysis.studies.robustness import factor_config

    if name == "noise":
        psi, pos = value
        return cfg.with_overrides({"sensing": {"noise_hitch_deg": float(psi), "noise_pos_m": float(pos),
                                               "seed": int(settings.seed)}})
    if name == "slip":  # Monte Carlo: a random slip per run and axle, bounded by the value
        return cfg.with_overrides({"slip": {"random_deg": float(value)}, "sensing": {"seed": int(settings.seed)}})
    if name == "profile":
        prof, amp = value
        return cfg.with_overrides({"speed": {"profile": prof, "amplitude": float(amp), "period_s": PROFILE_PERIOD_S}})
    return factor_config(cfg, name, float(value))


def _value_dict(name: str, value) -> dict:
    if name == "noise":
        return dict(sigma_psi_deg=float(value[0]), sigma_pos_m=float(value[1]))
    if name == "profile":
        return dict(profile=str(value[0]), amplitude=float(value[1]), period_s=PROFILE_PERIOD_S)
    return dict(value=float(value))


def mc_point(cfg: Config, path: str, settings: RobustnessSettings) -> dict:
    """``settings.runs`` seeded runs of ``path`` under ``cfg`` (module docstring): rates and percentiles."""
    from analysis.sim.loop import COMPLETED
    from analysis.sim.simulate import default_initial_state, make_setup, simulate_batch

    setup = make_setup(cfg, path)
    s0 = default_initial_state(setup)
    rng = np.random.default_rng([settings.seed, CURVED_PATHS.index(path) if path in CURVED_PATHS else 99])
    e0 = rng.normal(0.0, settings.mc_e_y0_sigma_m, settings.runs)
    th = float(setup.path.theta[0])
    states = np.repeat(s0[None, :], settings.runs, axis=0)
    states[:, 0] += -math.sin(th) * e0
    states[:, 1] += math.cos(th) * e0
    res = simulate_batch(cfg, setup.path, states)
    done = res.status == COMPLETED
    psi = res.psi_max_deg.max(axis=1)
    rmse = res.rmse_y_m
    q = lambda a, p: float(np.percentile(a, p))  # noqa: E731
    return dict(path=path, runs=int(settings.runs), completion_rate=float(np.mean(done)),
                rmse_median_m=q(rmse, 50), rmse_p95_m=q(rmse, 95), psi_max_median_deg=q(psi, 50),
                psi_max_p95_deg=q(psi, 95), statuses={k: int(np.sum(np.array(res.status_names) == k))
                                                       for k in sorted(set(res.status_names))})


def _task(cfg_dict: dict, path: str, settings: RobustnessSettings) -> dict:
    """A Dask task: one (value, path) batch from a plain configuration dict."""
    from analysis.config.params import _build

    return mc_point(_build(cfg_dict), path, settings)


def monte_carlo(cfg: Config, name: str, settings: RobustnessSettings | None = None, values: tuple | None = None,
                paths: tuple = CURVED_PATHS, client=None,
                progress: Callable[[int, int], None] | None = None) -> list[dict]:
    """The Monte Carlo of factor ``name`` for ``cfg``: one dict per value, with a result per path.

    Values that the configuration rejects (an offset beyond a trailer length) are listed with their
    ``error``. ``progress(done, total)`` is called after each batch.
    """
    s = settings or RobustnessSettings()
    if name not in MC_VALUES:
        raise ConfigError(f"--factor {name!r}: unknown factor; choose one of {', '.join(MC_VALUES)}")
    vals = MC_VALUES[name] if values is None else values
    jobs, out = [], []
    for v in vals:
        entry = dict(_value_dict(name, v), paths={})
        out.append(entry)
        try:
            c = mc_config(cfg, name, v, s)
        except ConfigError as exc:
            entry["error"] = str(exc)
            continue
        for p in paths:
            jobs.append((entry, p, c))
    total = len(jobs)
    if client is None:
        for k, (entry, p, c) in enumerate(jobs):
            entry["paths"][p] = mc_point(c, p, s)
            if progress:
                progress(k + 1, total)
    else:
        from distributed import as_completed

        futures = {client.submit(_task, c.to_dict(), p, s, pure=False): (entry, p) for entry, p, c in jobs}
        for k, fut in enumerate(as_completed(futures)):
            entry, p = futures[fut]
            entry["paths"][p] = fut.result()
            if progress:
                progress(k + 1, total)
    for entry in out:  # paths in their fixed order
        entry["paths"] = {p: entry["paths"][p] for p in paths if p in entry["paths"]}
    return out

