"""Gain-space Hurwitz maps: the stable region over two gains (the others fixed), straight-path equilibrium.

For every grid point the closed-loop Jacobian (the one model's AD Jacobian, evaluated for the whole grid
of parameter vectors in one mapped CasADi call) gives the
largest real part of the eigenvalues; independently the Routh first column (symbolic in the gains
for ``N <= 2``, :func:`analysis.linear.stability.straight_routh`; numeric ``np.poly`` for larger ``N``)
gives the Hurwitz verdict. :attr:`GainMap.agreement` is the fraction of grid points where the two
agree; disagreements can only sit on the boundary (``|max Re| <`` :data:`BOUNDARY_TOL`).

Examples
--------
>>> from analysis.config.params import load_config
>>> gm = gain_map(load_config(), "K_head", "K_psi1", (0.2, 3.0), (0.5, 4.0), n=12)
>>> gm.agreement, gm.paper_point_stable
(1.0, True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from analysis.model.closed_loop import ClosedLoop
from analysis.config.params import Config
from analysis.errors import ConfigError
from analysis.linear.stability import SYMBOLIC_ROUTH_MAX_N, routh_first_column, straight_routh

__all__ = ["BOUNDARY_TOL", "GainMap", "gain_map"]

#: Grid points with |max Re lambda| below this (1/s) count as on the boundary.
BOUNDARY_TOL = 1e-6


@dataclass(frozen=True, eq=False)
class GainMap:
    """Hurwitz map over gains ``x_name`` (columns) and ``y_name`` (rows).

    Attributes
    ----------
    xs, ys : numpy.ndarray
        Grid values of the two gains (their units: 1/s or m/s).
    max_real : numpy.ndarray
        ``(len(ys), len(xs))`` largest real part of the CT eigenvalues, 1/s.
    routh : numpy.ndarray
        ``(n_rows, len(ys), len(xs))`` Routh first column.
    routh_source : str
        ``"symbolic"`` or ``"numeric"``.
    paper_point : tuple
        The configuration's values of the two gains.
    """

    cfg: Config
    x_name: str
    y_name: str
    xs: np.ndarray
    ys: np.ndarray
    max_real: np.ndarray
    routh: np.ndarray
    routh_source: str
    paper_point: tuple
    paper_max_real: float

    @property
    def eig_stable(self) -> np.ndarray:
        return self.max_real < 0

    @property
    def routh_stable(self) -> np.ndarray:
        return np.all(self.routh > 0, axis=0)

    @property
    def agreement(self) -> float:
        """Fraction of grid points where the Routh and eigenvalue verdicts agree."""
        return float(np.mean(self.eig_stable == self.routh_stable))

    @property
    def disagreements_off_boundary(self) -> int:
        """Disagreeing points that are *not* within :data:`BOUNDARY_TOL` of the imaginary axis (should be 0)."""
        bad = (self.eig_stable != self.routh_stable) & (np.abs(self.max_real) >= BOUNDARY_TOL)
        return int(np.sum(bad))

    @property
    def paper_point_stable(self) -> bool:
        return bool(self.paper_max_real < 0)

    def to_dict(self, data: bool = True) -> dict:
        d = dict(x=self.x_name, y=self.y_name, trailers=self.cfg.N, paper_point=list(self.paper_point),
                 paper_max_real=self.paper_max_real, paper_point_stable=self.paper_point_stable,
                 stable_fraction=float(np.mean(self.eig_stable)), agreement=self.agreement,
                 disagreements_off_boundary=self.disagreements_off_boundary, routh_source=self.routh_source)
        if data:
            d.update(xs=self.xs.tolist(), ys=self.ys.tolist(), max_real=self.max_real.tolist(),
                     routh_stable=self.routh_stable.astype(int).tolist())
        return d

    def save_csv(self, path: str) -> None:
        """Long-format CSV: ``x, y, max_real, eig_stable, routh_stable, routh_1..routh_n``."""
        X, Y = np.meshgrid(self.xs, self.ys)
        cols = [X.ravel(), Y.ravel(), self.max_real.ravel(), self.eig_stable.ravel().astype(float),
                self.routh_stable.ravel().astype(float), *[r.ravel() for r in self.routh]]
        head = [self.x_name, self.y_name, "max_real_inv_s", "eig_stable", "routh_stable",
                *[f"routh_{i}" for i in range(len(self.routh))]]
        np.savetxt(path, np.column_stack(cols), delimiter=",", header=",".join(head), comments="", fmt="%.8g")

    def plot(self, out_png: str | None = None):
        """Colour: max Re(lambda); black: eigenvalue boundary; dashed: each Routh entry = 0; star: the config."""
        import matplotlib.pyplot as plt
        from matplotlib.colors import TwoSlopeNorm

        fig, ax = plt.subplots(figsize=(5.0, 3.9), dpi=100)
        lim = float(np.nanmax(np.abs(np.clip(self.max_real, -1.0, 1.0)))) or 1.0
        mesh = ax.pcolormesh(self.xs, self.ys, np.clip(self.max_real, -lim, lim), cmap="RdBu_r", shading="auto",
                             norm=TwoSlopeNorm(0.0, -lim, lim))
        fig.colorbar(mesh, ax=ax, label="max Re $\\lambda$ [1/s]")
        ax.contour(self.xs, self.ys, self.max_real, levels=[0.0], colors="k", linewidths=3.0)
        colors = ["tab:green", "tab:orange", "tab:purple", "tab:brown", "tab:olive", "tab:cyan"]
        handles = [plt.Line2D([], [], color="k", lw=3.0, label="eigenvalue boundary")]
        earlier_ok = np.ones(self.max_real.shape, dtype=bool)
        for i, r in enumerate(self.routh):
            # row i is only meaningful where rows 0..i-1 are positive (elsewhere it has poles)
            shown = np.where(earlier_ok & np.isfinite(r), r, np.nan)
            earlier_ok &= r > 0
            if not (np.nanmin(shown, initial=np.inf) < 0 < np.nanmax(shown, initial=-np.inf)):
                continue
            c = colors[i % len(colors)]
            ax.contour(self.xs, self.ys, shown, levels=[0.0], colors=c, linestyles="--", linewidths=1.5, zorder=3)
            handles.append(plt.Line2D([], [], color=c, ls="--", label=f"Routh row {i} = 0"))
        ax.plot(*self.paper_point, marker="*", ms=14, color="gold", mec="k", ls="none")
        handles.append(plt.Line2D([], [], marker="*", ms=11, color="gold", mec="k", ls="none", label="configuration"))
        ax.legend(handles=handles, fontsize=7, loc="upper right", framealpha=0.85)
        ax.set_xlabel(self.x_name)
        ax.set_ylabel(self.y_name)
        ax.set_title(f"Hurwitz region, N = {self.cfg.N}, straight path, v0 = {self.cfg.run.v0_m_s:g} m/s", fontsize=9)
        fig.tight_layout()
        if out_png:
            from analysis.plotting import savefig

            savefig(fig, out_png)  # checks the extension, always closes
        return fig


def _names(cfg: Config) -> list[str]:
    return ["K_ct", "K_soft", "K_head", *[f"K_psi{i}" for i in range(1, cfg.N + 1)]]


def gain_map(cfg: Config, x_name: str, y_name: str, x_range: tuple, y_range: tuple, n: int = 81) -> GainMap:
    """Hurwitz map over two gains on an ``n x n`` grid (straight-path equilibrium).

    Raises
    ------
    ConfigError
        Unknown or equal gain names, or a range that is not positive and increasing.
    """
    names = _names(cfg)
    for nm in (x_name, y_name):
        if nm not in names:
            raise ConfigError(f"gain {nm!r}: unknown; choose two of {', '.join(names)}")
    if x_name == y_name:
        raise ConfigError("gain map: the two gains must differ")
    for nm, (lo, hi) in ((x_name, x_range), (y_name, y_range)):
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
            raise ConfigError(f"range of {nm} = ({lo}, {hi}): must be finite with 0 < low < high")
    xs = np.linspace(*x_range, n)
    ys = np.linspace(*y_range, n)
    X, Y = np.meshgrid(xs, ys)
    model = ClosedLoop(cfg)
    zero = np.zeros(model.n_states)
    Js = model.jacobian_batch(zero, 0.0, model.parameter_batch(**{x_name: X, y_name: Y}))
    max_real = np.array([np.max(np.linalg.eigvals(A).real) for A in Js]).reshape(X.shape)
    numeric_routh = [routh_first_column(np.real(np.poly(A))) for A in Js] if cfg.N > SYMBOLIC_ROUTH_MAX_N else []
    if cfg.N <= SYMBOLIC_ROUTH_MAX_N:
        _, routh = straight_routh(cfg, {x_name: X, y_name: Y})
        src = "symbolic"
    else:
        routh = np.moveaxis(np.array(numeric_routh).reshape(*X.shape, -1), -1, 0)
        src = "numeric"
    values = dict(zip(model.gain_names, model.gains))
    pp = (float(values[x_name]), float(values[y_name]))
    A0 = model.jacobian(zero, 0.0, saturated=False)
    return GainMap(cfg=cfg, x_name=x_name, y_name=y_name, xs=xs, ys=ys, max_real=max_real, routh=routh,
                   routh_source=src, paper_point=pp, paper_max_real=float(np.max(np.linalg.eigvals(A0).real)))
