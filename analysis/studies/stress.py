"""Stress cases beyond the paper's nominal runs: a curvature step, shifted and turned starts, a faster reverse.

Every case runs the recorded simulator (:func:`analysis.sim.simulate.simulate`) with the configuration's law:

- ``curvature step``: the circle of the built-in ``circular`` path entered straight from its lead-in, without
  the clothoid (curvature 0 -> 1/15.5 1/m in one sample);
- ``offset 0.1 / 0.25 / 0.5 m``: the ``circular`` path from a chain shifted sideways (to the left of the
  travel direction) by that much, straight and tangent;
- ``heading 5 / 10 deg``: the ``circular`` path from the chain turned about the last axle by that angle;
- ``v0 = -0.8 m/s``: the ``circular`` path at twice the paper's reverse speed.

Examples
--------
>>> from analysis.config.params import load_config
>>> r = stress_cases(load_config(), cases=("offset 0.1 m",))
>>> r.rows[0]["status"]
'jackknife'
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from analysis.config.feasibility import InfeasiblePathWarning
from analysis.config.params import Config
from analysis.config.paths import DEFAULT_DIMENSIONS, Segment, builtin_path, from_profile
from analysis.model.controllers import law_of
from analysis.model.coordinates import absolute_from_error, hitch_offsets

__all__ = ["CASES", "StressResult", "circle_with_curvature_step", "stress_cases"]

#: Case names, in table order.
CASES = ("curvature step", "offset 0.1 m", "offset 0.25 m", "offset 0.5 m", "heading 5 deg", "heading 10 deg",
         "v0 = -0.8 m/s")


def circle_with_curvature_step(ds: float):
    """The built-in circle's lead-in and arc with no clothoid between them (a curvature step), sampled every ``ds`` m."""
    d = DEFAULT_DIMENSIONS
    k = 1.0 / d.c_radius_m
    return from_profile("circular-step", [Segment(d.c_lead_m, 0.0, 0.0),
                                          Segment(math.radians(d.c_turn_deg) * d.c_radius_m, k, k)], ds)


def _start(cfg: Config, path, offset_m: float = 0.0, heading_rad: float = 0.0) -> np.ndarray:
    """The default start (last axle at the path start, chain tangent) shifted left by ``offset_m`` and turned
    about the last axle by ``heading_rad``: the error state ``(e_y, e_theta) = (offset_m, -heading_rad)`` with a
    straight chain, at the path's first pose (:func:`analysis.model.coordinates.absolute_from_error`)."""
    x = np.zeros((1, cfg.N + 2))
    x[0, :2] = offset_m, -heading_rad
    L = np.array([cfg.vehicle.L0_m, *cfg.vehicle.L_m], dtype=float)
    ref = (float(path.x[0]), float(path.y[0]), float(path.theta[0]))
    return absolute_from_error(x, L, ref, cfg.run.reverse, hitch_offsets(cfg))[0]


@dataclass(frozen=True, eq=False)
class StressResult:
    """Rows ``{case, path, status, completion_pct, rmse_y_m, psi_max_deg}`` of one configuration."""

    law: str
    trailers: int
    rows: list
    runs: dict

    def to_dict(self) -> dict:
        return dict(law=self.law, trailers=self.trailers, rows=self.rows)

    def plot(self):
        """Lateral error of the last trailer against arc length, one line per case."""
        from matplotlib.figure import Figure

        fig = Figure(figsize=(9, 4.5), layout="constrained")
        ax = fig.add_subplot()
        for case, res in self.runs.items():
            s = res.setup.path.s[np.clip(res.j, 0, res.setup.path.n_points - 1)]
            ax.plot(s, res.e_y, lw=1, label=f"{case}: {res.metrics.status}")
        ax.set_xlabel("reference arc length s (m)")
        ax.set_ylabel("e_y (m)")
        ax.set_title(f"{self.law}, N = {self.trailers}: stress cases")
        ax.legend(fontsize=7, ncol=2)
        return fig


def stress_cases(cfg: Config, cases: tuple = CASES) -> StressResult:
    """Run the stress ``cases`` (module docstring) with ``cfg``'s law and gains."""
    from analysis.sim.simulate import simulate

    ds = cfg.run.path_ds_m
    circle = builtin_path("circular", ds)
    rows, runs = [], {}
    for case in cases:
        c, path, s0 = cfg, circle, None
        if case == "curvature step":
            path = circle_with_curvature_step(ds)
        elif case.startswith("offset"):
            s0 = _start(cfg, circle, offset_m=float(case.split()[1]))
        elif case.startswith("heading"):
            s0 = _start(cfg, circle, heading_rad=math.radians(float(case.split()[1])))
        elif case.startswith("v0"):
            c = cfg.with_overrides({"run": {"v0_m_s": -0.8}})
        else:
            raise ValueError(f"stress case {case!r}: choose from {', '.join(CASES)}")
        with warnings.catch_warnings():  # the step is infeasible on purpose (bsrvh path --check says so)
            warnings.simplefilter("ignore", InfeasiblePathWarning)
            res = simulate(c, path, "bsrvh", initial_state=s0)
        m = res.metrics
        runs[case] = res
        rows.append(dict(case=case, path=path.name, status=m.status, completion_pct=float(m.completion_pct),
                         rmse_y_m=float(m.rmse_y_m), psi_max_deg=[float(v) for v in m.psi_max_deg]))
    return StressResult(law=law_of(cfg), trailers=cfg.N, rows=rows, runs=runs)
