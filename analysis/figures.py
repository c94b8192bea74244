"""Counterparts of the paper's Figs. 3-6 (trajectories per path and controller) from a reproduction.

The figures are drawn from stored results; nothing is recomputed.
"""

from __future__ import annotations

import os

import numpy as np

from .plotting import BODY_COLOURS, _plt, draw_trajectories, savefig

__all__ = ["write_reproduction_figures"]

FIG_NUMBER = {"straight": 3, "s-curve": 4, "circular": 5, "figure-eight": 6}


def _path_figure(runs: list, path_name: str, N: int):
    """One column per controller: trajectories on top, hitch angles and steering below."""
    plt = _plt()
    n = len(runs)
    fig, axes = plt.subplots(3, n, figsize=(5.2 * n, 9.5), squeeze=False,
                             gridspec_kw=dict(height_ratios=[2.2, 1.0, 1.0]))
    for col, (ctrl, res) in enumerate(runs):
        ax = axes[0, col]
        draw_trajectories(ax, res)
        m = res.metrics
        ax.set_title(f"{ctrl.upper()}: {m.status}, RMSE_y = {m.rmse_y_m:.3f} m, C = {m.completion_pct:.1f} %",
                     fontsize=9)
        if col == 0:
            ax.legend(fontsize=7, loc="best")
        psi = np.degrees(res.psi)
        for i in range(1, N + 1):
            axes[1, col].plot(res.t, psi[:, i], color=BODY_COLOURS[i % len(BODY_COLOURS)], lw=0.8, label=f"psi_{i}")
        axes[1, col].set_ylabel("hitch angle [deg]")
        axes[1, col].legend(fontsize=7, ncol=N)
        axes[1, col].grid(True, alpha=0.3)
        axes[2, col].plot(res.t, np.degrees(res.delta), "k", lw=0.8)
        axes[2, col].set_ylabel("steering delta [deg]")
        axes[2, col].set_xlabel("t [s]")
        axes[2, col].grid(True, alpha=0.3)
    fig.suptitle(f"Fig. {FIG_NUMBER.get(path_name, '')} counterpart: {path_name}, N = {N}", fontsize=11)
    fig.tight_layout()
    return fig


def write_reproduction_figures(rep, out_dir: str) -> list:
    """Write one PNG per (path, N) into ``out_dir``; returns the file names."""
    os.makedirs(out_dir, exist_ok=True)
    groups: dict = {}
    for (ctrl, path_name, N), res in rep.runs.items():
        groups.setdefault((path_name, N), []).append((ctrl, res))
    written = []
    for (path_name, N), runs in groups.items():
        fig = _path_figure(runs, path_name, N)
        name = os.path.join(out_dir, f"trajectories_{path_name}_N{N}.png")
        savefig(fig, name)
        written.append(name)
    return written
