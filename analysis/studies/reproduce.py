"""Reproduction of the paper's tables: runs each (controller, path, N) and sets it beside the paper.

Examples
--------
>>> from analysis.config.params import load_config
>>> rep = reproduce_table2(load_config(), controllers=("bsrvh",), paths=("straight",))
>>> rep.rows[0].status
'completed'
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from analysis.studies.paper import FIG7, paper_row
from analysis.config.params import Config
from analysis.config.paths import BUILTIN_PATHS, builtin_path
from analysis.sim.simulate import SimResult, simulate

__all__ = ["PAPER_REDUCTION_PCT", "ReproductionResult", "ReproductionRow", "fig7_numbers", "reproduce_table2",
           "reproduce_table3"]

#: Controllers of Table 2, in the paper's order (those not yet registered are skipped).
TABLE2_CONTROLLERS = ("dse", "curv", "bsrvh")

#: BS-RVH's RMSE_y reduction against CURV as stated in Section 4.3 (%), per curved path.
PAPER_REDUCTION_PCT = {"s-curve": 93.4, "circular": 93.0, "figure-eight": 93.2}


@dataclass(frozen=True)
class ReproductionRow:
    """One run beside the paper's values (``paper`` is ``None`` where the paper has none)."""

    controller: str
    path: str
    trailers: int
    status: str
    rmse_y_m: float
    psi_max_deg: list
    completion_pct: float
    jackknife: bool
    saturation_residual_max: list
    paper: dict | None
    rmse_reduction_vs_curv_pct: float | None = None

    def to_dict(self) -> dict:
        """The ``reproduce --json`` row; BS-RVH rows with a CURV run also carry the RMSE reduction (%)."""
        d = dict(controller=self.controller, path=self.path, trailers=self.trailers, status=self.status,
                 rmse_y_m=self.rmse_y_m, psi_max_deg=self.psi_max_deg, completion_pct=self.completion_pct,
                 jackknife=self.jackknife, saturation_residual_max=self.saturation_residual_max,
                 paper=self.paper)
        if self.rmse_reduction_vs_curv_pct is not None:
            d["rmse_reduction_vs_curv_pct"] = self.rmse_reduction_vs_curv_pct
            d["paper_rmse_reduction_vs_curv_pct"] = PAPER_REDUCTION_PCT.get(self.path) if self.trailers == 2 else None
        return d


@dataclass(frozen=True, eq=False)
class ReproductionResult:
    """Rows of a reproduction and the runs behind them (``runs`` keyed like the rows)."""

    rows: list
    runs: dict = field(repr=False)

    def to_dict(self) -> list:
        return [r.to_dict() for r in self.rows]

    def to_text(self, fig7: bool = True) -> str:
        """A fixed-width table: ours, then the paper's value in brackets and the difference.

        ``fig7=False`` leaves out the Fig. 7 numbers (the paper gives them for N = 2 only).
        """
        head = (f"{'path':<13}{'ctrl':<7}{'N':>2} {'status':<10}{'RMSE_y [m]':>24} "
                + "".join(f"{'|psi_' + str(i) + '|max [deg]':>24}" for i in (1, 2, 3)) + f"{'C [%]':>17}")
        lines = [head, "-" * len(head)]
        for r in self.rows:
            p = r.paper
            rm = f"{r.rmse_y_m:.4f}" + (f" ({p['rmse_y_m']:.3f}, {100 * (r.rmse_y_m / p['rmse_y_m'] - 1):+.0f}%)" if p else "")
            cells = []
            for i in range(3):
                if i < len(r.psi_max_deg):
                    c = f"{r.psi_max_deg[i]:.2f}"
                    if p:
                        c += f" ({p['psi_max_deg'][i]:.2f}, {r.psi_max_deg[i] - p['psi_max_deg'][i]:+.2f})"
                else:
                    c = "-"
                cells.append(f"{c:>24}")
            comp = f"{r.completion_pct:.2f}" + (f" ({p['completion_pct']:.2f})" if p else "")
            lines.append(f"{r.path:<13}{r.controller:<7}{r.trailers:>2} {r.status:<10}{rm:>24} {''.join(cells)}{comp:>17}")
        if any(r.trailers == 2 for r in self.rows):
            lines.append("ours (paper, difference); the paper did not tabulate the straight path for N = 2.")
        else:
            lines.append("ours (paper, difference); Table 3's '<0.001' entries are shown as 0.001.")
        red = [r for r in self.rows if r.rmse_reduction_vs_curv_pct is not None and r.path != "straight"]
        if red:
            lines.append("")
            lines.append("BS-RVH RMSE_y reduction against CURV, 1 - RMSE_BS-RVH / RMSE_CURV:")
            for r in red:
                paper = PAPER_REDUCTION_PCT.get(r.path) if r.trailers == 2 else None
                ptxt = f" (paper {paper:.1f} %)" if paper is not None else ""
                lines.append(f"  {r.path:<13}{r.rmse_reduction_vs_curv_pct:6.1f} %{ptxt}")
        fig7 = self.fig7() if fig7 else None
        if fig7 is not None:
            lines.append("")
            lines.append("Fig. 7 (BS-RVH, figure-eight): body-axis velocity ranges and peak |dv_i/dt| (finite differences)")
            for i, (lo, hi) in enumerate(fig7["v_range_m_s"]):
                paper = FIG7.get(f"v{i}_range_m_s")
                ptxt = f"  (paper [{paper[0]:.4f}, {paper[1]:.4f}])" if paper else ""
                lines.append(f"  v_{i} in [{lo:.4f}, {hi:.4f}] m/s{ptxt};  peak |a_{i}| = {fig7['accel_peak_m_s2'][i]:.2e} m/s^2")
            lines.append(f"  paper: peak |a| within +-{FIG7['accel_peak_m_s2']:.1e} m/s^2")
        return "\n".join(lines)

    def fig7(self) -> dict | None:
        """:func:`fig7_numbers` of the BS-RVH figure-eight run, if there is one."""
        for (ctrl, path_name, _n), res in self.runs.items():
            if ctrl == "bsrvh" and path_name == "figure-eight":
                return fig7_numbers(res)
        return None


def _row(res: SimResult, controller: str, path: str, N: int) -> ReproductionRow:
    m = res.metrics
    return ReproductionRow(controller=controller, path=path, trailers=N, status=m.status, rmse_y_m=m.rmse_y_m,
                           psi_max_deg=list(m.psi_max_deg), completion_pct=m.completion_pct, jackknife=m.jackknife,
                           saturation_residual_max=list(m.saturation_residual_max), paper=paper_row(controller, path, N))


def fig7_numbers(res: SimResult) -> dict:
    """Fig. 7 quantities of a run: signed body-axis velocity ranges and derived accelerations.

    Returns ``v_range_m_s`` (per body, ``[min, max]`` m/s), ``accel_peak_m_s2`` (per body, the peak of
    ``|(v_i(k+1) - v_i(k)) / dt|``) and the time of each peak ``accel_peak_t_s`` (s).
    """
    v = res.vel
    a = np.diff(v, axis=0) / res.setup.dt
    k = np.abs(a).argmax(axis=0)
    return dict(v_range_m_s=[[float(v[:, i].min()), float(v[:, i].max())] for i in range(v.shape[1])],
                accel_peak_m_s2=[float(abs(a[k[i], i])) for i in range(v.shape[1])],
                accel_peak_t_s=[float(res.t[k[i]]) for i in range(v.shape[1])])


def _add_reductions(rows: list) -> list:
    """Set ``rmse_reduction_vs_curv_pct`` on every BS-RVH row whose path also has a CURV row."""
    curv = {(r.path, r.trailers): r.rmse_y_m for r in rows if r.controller == "curv"}
    out = []
    for r in rows:
        base = curv.get((r.path, r.trailers))
        if r.controller == "bsrvh" and base is not None and base > 0.0:
            r = replace(r, rmse_reduction_vs_curv_pct=float(100.0 * (1.0 - r.rmse_y_m / base)))
        out.append(r)
    return out


def reproduce_table2(cfg: Config, controllers: tuple = TABLE2_CONTROLLERS, paths: tuple = BUILTIN_PATHS,
                     progress=None) -> ReproductionResult:
    """Run every registered controller of ``controllers`` on every path of ``paths`` with ``cfg``."""
    from analysis.model.controllers import CONTROLLERS

    rows, runs = [], {}
    ctrls = [c for c in controllers if c in CONTROLLERS]
    for path_name in paths:
        path = builtin_path(path_name, cfg.run.path_ds_m)
        for c in ctrls:
            res = simulate(cfg, path, c)
            rows.append(_row(res, c, path_name, cfg.N))
            runs[(c, path_name, cfg.N)] = res
            if progress is not None:
                progress(f"{c} {path_name} N={cfg.N}")
    return ReproductionResult(rows=_add_reductions(rows), runs=runs)


def reproduce_table3(cfg: Config | None = None, paths: tuple = BUILTIN_PATHS, progress=None) -> ReproductionResult:
    """Table 3: BS-RVH with three trailers on every path, beside the paper (Section 4.4).

    Parameters
    ----------
    cfg : Config, optional
        An N = 3 configuration; default the embedded one (``analysis/config/data/paper_n3.toml``, whose
        K_psi3 is our carry-over, not the paper's).
    """
    from analysis.config.params import load_config
    from analysis.errors import ConfigError

    cfg = load_config(trailers=3) if cfg is None else cfg
    if cfg.N != 3:
        raise ConfigError(f"Table 3 is for N = 3 trailers; the configuration has N = {cfg.N}")
    return reproduce_table2(cfg, controllers=("bsrvh",), paths=paths, progress=progress)
