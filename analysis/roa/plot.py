"""Figures of :mod:`analysis.roa.estimate`: a 2-D slice of the simulated basin with the Lyapunov estimate over it."""

from __future__ import annotations

import numpy as np

__all__ = ["plot_certified", "plot_slice"]

#: Okabe-Ito colours (colour-blind safe): converged, jackknifed, timeout.
CLASS_COLOURS = ["#0072B2", "#D55E00", "#999999"]

_LABELS = {"e_y": "e_y [m]", "e_theta": "e_theta [rad]"}


def _label(name: str) -> str:
    return _LABELS.get(name, f"{name} [rad]")


def plot_slice(res, sl: dict, out_png: str | None = None):
    """Classes on the slice grid (blue converged, vermillion jackknifed, grey timeout), ``{V <= c}`` over it.

    The solid curve is the Lyapunov estimate's level ``c`` (optimised and sampled, not proved) (full loop with saturations), the dashed one the
    saturation-free level; both are the ellipsoid's section with the slice plane through ``x*``.
    """
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    i, j = sl["axes"]
    a, b, cls = sl["a"], sl["b"], sl["classes"]
    ly = res.lyap
    fig, ax = plt.subplots(figsize=(6.6, 4.0), dpi=100)
    cmap = ListedColormap(CLASS_COLOURS)
    da, db = a[1] - a[0], b[1] - b[0]
    ax.imshow(cls - 1, origin="lower", cmap=cmap, vmin=0, vmax=2, aspect="auto", interpolation="nearest",
              extent=(a[0] - da / 2, a[-1] + da / 2, b[0] - db / 2, b[-1] + db / 2))
    # ellipse sections
    for level, style, lab in ((ly.level, "k-", "Lyapunov estimate V <= c\n(optimised, sampled; not proved)"),
                              (ly.level_free, "k--", "saturation-free level")):
        e = _section(ly.P, ly.x_eq, i, j, level)
        ax.plot(e[0], e[1], style, lw=1.4, label=lab)
    ax.plot(ly.x_eq[i], ly.x_eq[j], "k+", ms=8)
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in cmap.colors]
    h, l = ax.get_legend_handles_labels()
    ax.legend(handles + h, ["converged", "jackknifed", "timeout / not settled"] + l, fontsize=7, loc="upper left",
              bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    ax.set_xlabel(_label(res.names[i]))
    ax.set_ylabel(_label(res.names[j]))
    kap = "" if ly.kappa == 0 else f", kappa = {ly.kappa:.4f} 1/m"
    ax.set_title(f"BS-RVH basin, {res.equilibrium} equilibrium (N = {res.N}{kap})", fontsize=9)
    fig.tight_layout()
    if out_png:
        from analysis.plotting import savefig

        savefig(fig, out_png)  # checks the extension, always closes
        return out_png
    return fig


def _section(P: np.ndarray, x_eq: np.ndarray, i: int, j: int, level: float) -> np.ndarray:
    """Points (2, 400) of the section of ``{(x - x_eq)^T P (x - x_eq) <= level}`` with the (i, j) plane through x_eq."""
    t = np.linspace(0, 2 * np.pi, 400)
    Lc = np.linalg.cholesky(P[np.ix_([i, j], [i, j])])
    e = np.linalg.solve(Lc.T, np.vstack([np.cos(t), np.sin(t)]) * np.sqrt(level))
    return np.array([x_eq[i] + e[0], x_eq[j] + e[1]])


def plot_certified(res, certs: list, out_dir: str | None = None) -> list:
    """The simulated basin of each slice of ``res`` (:class:`analysis.roa.estimate.ROAResult`) with the
    optimised estimate and every proved set of ``certs`` (:class:`analysis.roa.interval.certify.Certificate`).

    Each set is drawn as its section with the slice plane through ``x*`` (a steering state held at its
    equilibrium value), and its legend entry states its grade. Returns the figures, or the PNG paths
    (``roa_<equilibrium>_<axes>_proved.png``) when ``out_dir`` is given.
    """
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    out = []
    styles = ["-", "--", "-.", ":"]
    for sl in res.slices:
        i, j = sl["axes"]
        a, b, cls = sl["a"], sl["b"], sl["classes"]
        fig, ax = plt.subplots(figsize=(7.2, 4.2), dpi=100)
        cmap = ListedColormap(CLASS_COLOURS)
        da, db = a[1] - a[0], b[1] - b[0]
        ax.imshow(cls - 1, origin="lower", cmap=cmap, vmin=0, vmax=2, aspect="auto", interpolation="nearest",
                  extent=(a[0] - da / 2, a[-1] + da / 2, b[0] - db / 2, b[-1] + db / 2), alpha=0.55)
        ly = res.lyap
        e = _section(ly.P, ly.x_eq, i, j, ly.level)
        ax.plot(e[0], e[1], color="#E69F00", lw=1.6, label=f"estimate c = {ly.level:.3g}\n(grade: optimised, Q = I)")
        for k, c in enumerate(certs):
            if c.level <= 0:
                continue
            e = _section(c.P, c.x_eq, i, j, c.level)
            ax.plot(e[0], e[1], "k" + styles[k % len(styles)], lw=1.8,
                    label=f"proved, model {c.model}\nV: {c.quadratic.label}, c = {c.level:.3g}\n(grade: {c.grade})")
        ax.plot(ly.x_eq[i], ly.x_eq[j], "k+", ms=8)
        handles = [plt.Rectangle((0, 0), 1, 1, color=col, alpha=0.55) for col in CLASS_COLOURS]
        h, l = ax.get_legend_handles_labels()
        ax.legend(handles + h, ["simulated: converged", "simulated: jackknifed", "simulated: timeout"] + l,
                  fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
        ax.set_xlabel(_label(res.names[i]))
        ax.set_ylabel(_label(res.names[j]))
        kap = "" if ly.kappa == 0 else f", kappa = {ly.kappa:.4f} 1/m"
        ax.set_title(f"Proved region of attraction over the simulated basin ({res.equilibrium}, N = {res.N}{kap})",
                     fontsize=9)
        fig.tight_layout()
        if out_dir:
            from analysis.plotting import savefig

            name = f"roa_{res.equilibrium}_{res.names[i]}_{res.names[j]}_proved.png"
            out.append(savefig(fig, f"{out_dir}/{name}") or f"{out_dir}/{name}")
        else:
            out.append(fig)
    return out
