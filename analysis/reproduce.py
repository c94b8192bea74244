"""Reproduction of the paper's tables: runs each (controller, path, N) and sets it beside the paper.

Examples
--------
>>> from analysis.params import load_config
>>> rep = reproduce_table2(load_config(), controllers=("bsrvh",), paths=("straight",))
>>> rep.rows[0].status
'completed'
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .paper import paper_row
from .params import Config
from .paths import BUILTIN_PATHS, builtin_path
from .simulate import SimResult, simulate

__all__ = ["ReproductionResult", "ReproductionRow", "reproduce_table2"]

#: Controllers of Table 2, in the paper's order (those not yet registered are skipped).
TABLE2_CONTROLLERS = ("dse", "curv", "bsrvh")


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

    def to_dict(self) -> dict:
        return dict(controller=self.controller, path=self.path, trailers=self.trailers, status=self.status,
                    rmse_y_m=self.rmse_y_m, psi_max_deg=self.psi_max_deg, completion_pct=self.completion_pct,
                    jackknife=self.jackknife, saturation_residual_max=self.saturation_residual_max,
                    paper=self.paper)


@dataclass(frozen=True, eq=False)
class ReproductionResult:
    """Rows of a reproduction and the runs behind them (``runs`` keyed like the rows)."""

    rows: list
    runs: dict = field(repr=False)

    def to_dict(self) -> list:
        return [r.to_dict() for r in self.rows]

    def to_text(self) -> str:
        """A fixed-width table: ours, then the paper's value in brackets and the difference."""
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
        lines.append("ours (paper, difference); the paper did not tabulate the straight path for N = 2.")
        return "\n".join(lines)


def _row(res: SimResult, controller: str, path: str, N: int) -> ReproductionRow:
    m = res.metrics
    return ReproductionRow(controller=controller, path=path, trailers=N, status=m.status, rmse_y_m=m.rmse_y_m,
                           psi_max_deg=list(m.psi_max_deg), completion_pct=m.completion_pct, jackknife=m.jackknife,
                           saturation_residual_max=list(m.saturation_residual_max), paper=paper_row(controller, path, N))


def reproduce_table2(cfg: Config, controllers: tuple = TABLE2_CONTROLLERS, paths: tuple = BUILTIN_PATHS,
                     progress=None) -> ReproductionResult:
    """Run every registered controller of ``controllers`` on every path of ``paths`` with ``cfg``."""
    from .controllers import CONTROLLERS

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
    return ReproductionResult(rows=rows, runs=runs)
