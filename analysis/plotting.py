"""Figures (matplotlib; the backend is the caller's: only the CLI chooses one): trajectories over the reference path, hitch angles, steering.

Imported lazily by ``plot()`` methods so that importing the package stays cheap.
"""

from __future__ import annotations

import numpy as np

__all__ = ["PLOT_POINTS", "plot_indices", "plot_run", "plot_series", "savefig"]

BODY_COLOURS = ["tab:red", "tab:blue", "tab:green", "tab:purple", "tab:brown", "tab:pink"]


def _plt():
    import matplotlib.pyplot as plt

    return plt


#: File types a figure may be written as.
FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


def check_figure_name(name: str, option: str = "--plot") -> None:
    """Reject a figure file name whose extension matplotlib would not write as named."""
    from analysis.errors import ConfigError

    if not str(name).lower().endswith(FIGURE_SUFFIXES):
        raise ConfigError(f"{option} {name}: the file name must end in {', '.join(FIGURE_SUFFIXES)}")


def savefig(fig, out_png: str) -> None:
    """Save atomically (temporary sibling, then rename) and close; the caller turns an OSError into one line."""
    import os
    import tempfile

    try:
        check_figure_name(out_png)
        suffix = os.path.splitext(out_png)[1]
        fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(out_png)), prefix=".bsrvh-", suffix=suffix)
        os.close(fd)
        try:
            fig.savefig(tmp, dpi=130, bbox_inches="tight", format=suffix[1:].lower())
            os.replace(tmp, out_png)
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)
    finally:
        _plt().close(fig)


#: Points per drawn curve: two per bin (its minimum and maximum) for about 1500 bins, which is more than the pixel
#: columns of any figure here at 130 dpi; the full series stay in the result objects and the JSON.
PLOT_POINTS = 3000


def plot_indices(*series: np.ndarray, max_points: int = PLOT_POINTS) -> np.ndarray:
    """Sample indices that draw the same picture as all of ``series`` (equal-length 1-D arrays) with few points.

    The samples are cut into bins of equal count; each bin keeps the index of the minimum and of the maximum of
    every series, and the first and last sample are always kept. A curve drawn through these points covers the
    same pixels as the full one at the figure's resolution: a chattering steering signal keeps its envelope, a
    spike its peak, and a jackknife its end point. Fewer than ``max_points`` samples are all kept.

    Examples
    --------
    >>> t = np.linspace(0.0, 100.0, 100_001)
    >>> y = np.sin(t) + (t == 50.0) * 5.0  # one spike
    >>> idx = plot_indices(y)
    >>> idx.size < 3100, float(y[idx].max()) == float(y.max()), int(idx[-1]) == t.size - 1
    (True, True, True)
    """
    n = int(np.asarray(series[0]).shape[0])
    per_series = max(2, max_points // max(1, len(series)))
    if n <= per_series * len(series):
        return np.arange(n)
    size = -(-2 * n // per_series)  # samples per bin, rounded up
    bins = n // size
    keep = [np.array([0, n - 1])]
    starts = np.arange(bins) * size
    for y in series:
        body = np.asarray(y, dtype=float)[: bins * size].reshape(bins, size)
        finite = np.where(np.isfinite(body), body, 0.0)
        keep += [starts + np.argmin(finite, axis=1), starts + np.argmax(finite, axis=1)]
    keep.append(np.arange(bins * size, n))  # the last, partial bin in full (fewer than ``size`` samples)
    return np.unique(np.concatenate(keep))


def plot_series(ax, t: np.ndarray, y: np.ndarray, *args, **kwargs):
    """``ax.plot(t, y, ...)`` through :func:`plot_indices`: the same picture from at most :data:`PLOT_POINTS`
    points (for ``x(t), y(t)`` curves, ``t`` is the x series)."""
    t, y = np.asarray(t), np.asarray(y)
    k = plot_indices(t, y) if t.ndim == 1 and t.size and not _increasing(t) else plot_indices(y)
    return ax.plot(t[k], y[k], *args, **kwargs)


def _increasing(t: np.ndarray) -> bool:
    """A time axis (strictly increasing): its per-bin extremes are the bin ends, so only ``y`` needs bins."""
    return bool(t.size < 3 or np.all(np.diff(t) > 0))


def draw_trajectories(ax, res, label_prefix: str = "", bodies: str = "all") -> None:
    """Reference path and every body's axle trajectory on ``ax`` (equal aspect, m)."""
    p = res.setup.path
    plot_series(ax, p.x, p.y, color="0.6", lw=3.0, alpha=0.6, label="reference", zorder=1)
    pos = res.pos
    N = res.setup.N
    idx = range(N + 1) if bodies == "all" else [N]
    for i in idx:
        name = "tractor" if i == 0 else f"trailer {i}"
        plot_series(ax, pos[:, i, 0], pos[:, i, 1], color=BODY_COLOURS[i % len(BODY_COLOURS)], lw=1.0,
                    label=f"{label_prefix}{name}", zorder=2)
    ax.plot(pos[0, N, 0], pos[0, N, 1], "ko", ms=4)
    ax.annotate("Start", (pos[0, N, 0], pos[0, N, 1]), textcoords="offset points", xytext=(4, 4), fontsize=8)
    ax.plot(pos[-1, N, 0], pos[-1, N, 1], "ks", ms=4)
    ax.annotate("End", (pos[-1, N, 0], pos[-1, N, 1]), textcoords="offset points", xytext=(4, -10), fontsize=8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)


def plot_run(res, out_png: str | None = None):
    """One run: trajectories (left), hitch angles, steering and lateral error over time (right)."""
    plt = _plt()
    fig = plt.figure(figsize=(12, 6.5))
    gs = fig.add_gridspec(3, 2, width_ratios=[1.25, 1.0])
    ax = fig.add_subplot(gs[:, 0])
    draw_trajectories(ax, res)
    m = res.metrics
    ax.set_title(f"{res.setup.controller.upper()} on {res.setup.path.name}, N = {res.setup.N}: {m.status}, "
                 f"RMSE_y = {m.rmse_y_m:.4f} m, C = {m.completion_pct:.2f} %", fontsize=9)
    ax.legend(fontsize=8, loc="best")
    t = res.t
    a1 = fig.add_subplot(gs[0, 1])
    psi = np.degrees(res.psi)
    for i in range(1, res.setup.N + 1):
        plot_series(a1, t, psi[:, i], color=BODY_COLOURS[i % len(BODY_COLOURS)], lw=0.9, label=f"psi_{i}")
    a1.set_ylabel("hitch angle [deg]")
    a1.legend(fontsize=8, ncol=3)
    a1.grid(True, alpha=0.3)
    a2 = fig.add_subplot(gs[1, 1], sharex=a1)
    plot_series(a2, t, np.degrees(res.delta_cmd), color="0.6", lw=0.7, label="delta_cmd")
    plot_series(a2, t, np.degrees(res.delta), color="k", lw=0.9, label="delta (applied)")
    a2.set_ylabel("steering [deg]")
    a2.legend(fontsize=8)
    a2.grid(True, alpha=0.3)
    a3 = fig.add_subplot(gs[2, 1], sharex=a1)
    plot_series(a3, t, res.e_y * 100.0, color="tab:orange", lw=0.9)
    a3.set_ylabel("e_y [cm]")
    a3.set_xlabel("t [s]")
    a3.grid(True, alpha=0.3)
    fig.tight_layout()
    if out_png:
        savefig(fig, out_png)
    return fig


def plot_steering_comparison(runs: dict, out_png: str | None = None, window_s: tuple = (40.0, 60.0)):
    """Steering of several runs of one path (e.g. the two reference rules), full run and a zoom.

    ``runs`` maps a label to a :class:`analysis.sim.simulate.SimResult`. Top: applied steering over the
    whole run; bottom: commanded (thin) and applied (thick) steering in ``window_s`` (s).
    """
    plt = _plt()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 6.5))
    colours = ("tab:red", "tab:blue", "tab:green", "tab:purple")
    for (label, res), c in zip(runs.items(), colours):
        plot_series(a1, res.t, np.degrees(res.delta), color=c, lw=0.8, label=f"{label}: rate-limited on "
                    f"{res.chatter.rate_limited_pct:.0f} % of steps")
        sel = (res.t >= window_s[0]) & (res.t <= window_s[1])  # the zoom: every sample
        a2.plot(res.t[sel], np.degrees(res.delta_cmd[sel]), color=c, lw=0.6, alpha=0.6, label=f"{label}: delta_cmd")
        a2.plot(res.t[sel], np.degrees(res.delta[sel]), color=c, lw=1.4, label=f"{label}: delta (applied)")
    first = next(iter(runs.values()))
    a1.set_title(f"{first.setup.controller.upper()} on {first.setup.path.name}, N = {first.setup.N}: steering",
                 fontsize=10)
    a1.set_ylabel("applied steering [deg]")
    a1.set_xlabel("t [s]")
    a1.axvspan(*window_s, color="0.9", zorder=0)
    a1.legend(fontsize=8)
    a2.set_ylabel("steering [deg]")
    a2.set_xlabel("t [s]  (zoom on the shaded window)")
    a2.legend(fontsize=7, ncol=2)
    for a in (a1, a2):
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    if out_png:
        savefig(fig, out_png)
    return fig
