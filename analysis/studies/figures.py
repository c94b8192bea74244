"""Counterparts of the paper's Figs. 3-7 from a reproduction (drawn from stored runs; nothing is recomputed).

- Figs. 3-5 (straight, S-curve, circular): the last trailer of every controller over the reference
  path in one panel, with its lateral error and last hitch angle over time beside it.
- Fig. 6 (figure-eight): one column per controller (every body), as the paper separates them.
- Fig. 7: BS-RVH on the figure-eight, signed body-axis velocities, hitch angles and the derived
  longitudinal accelerations ``(v_i(k+1) - v_i(k)) / dt`` of every body.
- Fig. 8 (Table 3, N = 3): BS-RVH, one panel per path with the reference and the tractor and every
  trailer, :func:`write_fig8`.
"""

from __future__ import annotations

import os

import numpy as np

from analysis.plotting import BODY_COLOURS, _plt, draw_trajectories, plot_series, savefig

__all__ = ["fig8_figure", "write_fig8", "write_reproduction_figures"]

FIG_NUMBER = {"straight": 3, "s-curve": 4, "circular": 5, "figure-eight": 6}
CTRL_COLOURS = {"dse": "tab:red", "curv": "tab:blue", "bsrvh": "tab:green", "bsrvh-ff": "#0072B2",
                "paper gains, bsrvh": "#E69F00", "embedded N = 3 gains, bsrvh": "#E69F00", "robust, bsrvh-ff": "#0072B2"}
CTRL_LABEL = {"dse": "DSE", "curv": "CURV", "bsrvh": "BS-RVH", "bsrvh-ff": "bsrvh-ff"}


def _label(ctrl: str, res) -> str:
    m = res.metrics
    return f"{CTRL_LABEL.get(ctrl, ctrl)}: {m.status}, RMSE_y {m.rmse_y_m:.3f} m, C {m.completion_pct:.1f} %"


def _overlay_figure(runs: list, path_name: str, N: int):
    """Last trailer of every controller over the reference (left); e_y and psi_N over time (right)."""
    plt = _plt()
    fig = plt.figure(figsize=(13, 6.2))
    gs = fig.add_gridspec(2, 2, width_ratios=[1.35, 1.0])
    ax = fig.add_subplot(gs[:, 0])
    p = runs[0][1].setup.path
    plot_series(ax, p.x, p.y, color="0.55", lw=4.0, alpha=0.5, label="reference", zorder=1)
    a_e = fig.add_subplot(gs[0, 1])
    a_p = fig.add_subplot(gs[1, 1], sharex=a_e)
    for ctrl, res in runs:
        c = CTRL_COLOURS.get(ctrl, "#009E73" if ctrl.startswith("configured") else "k")
        pos = res.pos[:, N]
        plot_series(ax, pos[:, 0], pos[:, 1], color=c, lw=1.3, label=_label(ctrl, res), zorder=2)
        if res.metrics.jackknife:
            ax.plot(pos[-1, 0], pos[-1, 1], "x", color=c, ms=10, mew=2.5, zorder=3)
        plot_series(a_e, res.t, res.e_y, color=c, lw=1.0, label=CTRL_LABEL.get(ctrl, ctrl))
        plot_series(a_p, res.t, np.degrees(res.psi[:, N]), color=c, lw=1.0, label=CTRL_LABEL.get(ctrl, ctrl))
    start = runs[0][1].pos[0, N]
    ax.plot(*start, "ko", ms=5, zorder=4)
    ax.annotate("Start", start, textcoords="offset points", xytext=(5, 5), fontsize=9)
    end = (p.x[-1], p.y[-1])
    ax.plot(*end, "ks", ms=5, zorder=4)
    ax.annotate("End (path)", end, textcoords="offset points", xytext=(6, 6), fontsize=9)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title(f"trailer {N} axle trajectories (x: jackknife)", fontsize=10)
    a_e.set_ylabel(f"e_y of trailer {N} [m]")
    a_e.grid(True, alpha=0.3)
    a_e.legend(fontsize=8)
    a_p.set_ylabel(f"psi_{N} [deg]")
    a_p.set_xlabel("t [s]")
    a_p.grid(True, alpha=0.3)
    fig.suptitle(f"Fig. {FIG_NUMBER.get(path_name, '')} counterpart: {path_name}, N = {N}", fontsize=12)
    fig.tight_layout()
    return fig


def _panel_figure(runs: list, path_name: str, N: int):
    """One column per controller: every body's trajectory on top, hitch angles and steering below."""
    plt = _plt()
    n = len(runs)
    fig, axes = plt.subplots(3, n, figsize=(5.4 * n, 10.5), squeeze=False,
                             gridspec_kw=dict(height_ratios=[2.4, 1.0, 1.0]))
    for col, (ctrl, res) in enumerate(runs):
        ax = axes[0, col]
        draw_trajectories(ax, res)
        m = res.metrics
        ax.set_title(f"{CTRL_LABEL.get(ctrl, ctrl)}: {m.status}\nRMSE_y = {m.rmse_y_m:.3f} m, "
                     f"C = {m.completion_pct:.1f} %", fontsize=10)
        ax.legend(fontsize=7, loc="upper right")
        psi = np.degrees(res.psi)
        for i in range(1, N + 1):
            plot_series(axes[1, col], res.t, psi[:, i], color=BODY_COLOURS[i % len(BODY_COLOURS)], lw=0.9,
                        label=f"psi_{i}")
        axes[1, col].set_ylabel("hitch angle [deg]")
        axes[1, col].legend(fontsize=7, ncol=N)
        axes[1, col].grid(True, alpha=0.3)
        plot_series(axes[2, col], res.t, np.degrees(res.delta), "k", lw=0.8)
        axes[2, col].set_ylabel("steering delta [deg]")
        axes[2, col].set_xlabel("t [s]")
        axes[2, col].grid(True, alpha=0.3)
    fig.suptitle(f"Fig. {FIG_NUMBER.get(path_name, '')} counterpart: {path_name}, N = {N}", fontsize=12)
    fig.tight_layout()
    return fig


def _fig7_figure(res):
    """Velocities, hitch angles and derived accelerations of every body (BS-RVH, figure-eight).

    The accelerations get one panel per body so that no trace hides another.
    """
    plt = _plt()
    N = res.setup.N
    fig, axes = plt.subplots(3 + N, 1, figsize=(11, 3.0 * (3 + N)), sharex=True,
                             gridspec_kw=dict(height_ratios=[1.3, 1.3] + [1.0] * (N + 1)))
    t = res.t
    v = res.vel
    a = np.diff(v, axis=0) / res.setup.dt
    for i in range(N + 1):
        name = "tractor" if i == 0 else f"trailer {i}"
        c = BODY_COLOURS[i % len(BODY_COLOURS)]
        plot_series(axes[0], t, v[:, i], color=c, lw=1.0, label=f"v_{i} ({name})")
        ax = axes[2 + i]
        plot_series(ax, t[:-1], a[:, i], color=c, lw=0.6)
        ax.set_ylabel(f"dv_{i}/dt [m/s^2]\n({name})")
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
        peak = float(np.abs(a[:, i]).max())
        ax.set_title(f"derived longitudinal acceleration of the {name}: peak |a| = {peak:.2e} m/s^2",
                     fontsize=9, loc="right")
        lim = 1.1 * max(float(np.abs(a).max()), 1e-12)
        ax.set_ylim(-lim, lim)
    psi = np.degrees(res.psi)
    for i in range(1, N + 1):
        plot_series(axes[1], t, psi[:, i], color=BODY_COLOURS[i % len(BODY_COLOURS)], lw=1.0, label=f"psi_{i}")
    axes[0].set_ylabel("signed body-axis\nvelocity [m/s]")
    axes[0].ticklabel_format(axis="y", useOffset=False)
    axes[0].legend(fontsize=8, loc="upper left", ncol=N + 1)
    axes[1].set_ylabel("hitch angle [deg]")
    axes[1].legend(fontsize=8, loc="upper right", ncol=N)
    axes[-1].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"Fig. 7 counterpart: BS-RVH on the figure-eight, N = {N} (kinematic, v_0 = "
                 f"{res.setup.v0:g} m/s)", fontsize=12)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.975))
    return fig


def write_reproduction_figures(rep, out_dir: str, prefix: str = "") -> list:
    """Write one PNG per (path, N) and the Fig. 7 counterpart into ``out_dir``; returns the file names.

    ``rep.runs`` maps ``(controller or label, path, N)`` to a run; ``prefix`` starts every file name. The Fig. 7
    counterpart is drawn for the ``bsrvh`` run, or with a ``prefix`` for the last run of the figure-eight."""
    os.makedirs(out_dir, exist_ok=True)
    groups: dict = {}
    for (ctrl, path_name, N), res in rep.runs.items():
        groups.setdefault((path_name, N), []).append((ctrl, res))
    written = []
    for (path_name, N), runs in groups.items():
        fig = _panel_figure(runs, path_name, N) if path_name == "figure-eight" else _overlay_figure(runs, path_name, N)
        name = os.path.join(out_dir, f"{prefix}fig{FIG_NUMBER.get(path_name, 0)}_trajectories_{path_name}_N{N}.png")
        savefig(fig, name)
        written.append(name)
        if path_name == "figure-eight":
            for ctrl, res in runs:
                if ctrl == "bsrvh" or (prefix and ctrl == runs[-1][0]):
                    name = os.path.join(out_dir, f"{prefix}fig7_{ctrl.split()[-1]}_figure-eight_N{N}.png")
                    savefig(_fig7_figure(res), name)
                    written.append(name)
    return written


def fig8_figure(runs: list, title: str = ""):
    """Fig. 8 counterpart: one panel per path (2 x 2 for four), reference and every body (m).

    ``runs`` is a list of (path name, SimResult) of BS-RVH runs.
    """
    plt = _plt()
    n = len(runs)
    cols = 2 if n > 1 else 1
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(6.2 * cols, 5.0 * rows), squeeze=False)
    for ax, (path_name, res) in zip(axes.flat, runs):
        draw_trajectories(ax, res)
        m = res.metrics
        N = res.setup.N
        if m.jackknife:
            end = res.pos[-1, N]
            ax.plot(end[0], end[1], "x", color="k", ms=11, mew=2.5, zorder=5, label="jackknife")
        psi = ", ".join(f"{x:.1f}" for x in m.psi_max_deg)
        ax.set_title(f"{path_name}: {m.status}, C = {m.completion_pct:.1f} %\nRMSE_y(trailer {N}) = "
                     f"{m.rmse_y_m:.3f} m, |psi|max = [{psi}] deg", fontsize=9)
        ax.legend(fontsize=7, loc="best")
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.suptitle(title or "Fig. 8 counterpart: BS-RVH, tractor and three trailers", fontsize=12)
    fig.tight_layout()
    return fig


def write_fig8(rep, out_dir: str, name: str = "fig8_bsrvh_N3.png", title: str = "") -> list:
    """Write the Fig. 8 counterpart from the BS-RVH runs with N >= 3 of ``rep``; returns the file names."""
    runs = [(path_name, res) for (ctrl, path_name, N), res in rep.runs.items() if ctrl == "bsrvh" and N >= 3]
    if not runs:
        return []
    os.makedirs(out_dir, exist_ok=True)
    out = os.path.join(out_dir, name)
    savefig(fig8_figure(runs, title), out)
    return [out]
