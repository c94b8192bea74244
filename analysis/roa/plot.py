"""Figures of :mod:`analysis.roa.estimate`: a 2-D slice of the simulated basin with the Lyapunov estimate over it."""

from __future__ import annotations

import numpy as np

__all__ = ["plot_slice"]

_LABELS = {"e_y": "e_y [m]", "e_theta": "e_theta [rad]"}


def _label(name: str) -> str:
    return _LABELS.get(name, f"{name.replace('psi', 'psi_')} [rad]")


def plot_slice(res, sl: dict, out_png: str | None = None):
    """Classes on the slice grid (green converged, red jackknifed, grey timeout), ``{V <= c}`` over it.

    The solid curve is the Lyapunov estimate's level ``c`` (optimised and sampled, not proved) (full loop with saturations), the dashed one the
    saturation-free level; both are the ellipsoid's section with the slice plane through ``x*``.
    """
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    i, j = sl["axes"]
    a, b, cls = sl["a"], sl["b"], sl["classes"]
    ly = res.lyap
    fig, ax = plt.subplots(figsize=(6.6, 4.0), dpi=100)
    cmap = ListedColormap(["#4daf4a", "#e41a1c", "#999999"])
    da, db = a[1] - a[0], b[1] - b[0]
    ax.imshow(cls - 1, origin="lower", cmap=cmap, vmin=0, vmax=2, aspect="auto", interpolation="nearest",
              extent=(a[0] - da / 2, a[-1] + da / 2, b[0] - db / 2, b[-1] + db / 2))
    # ellipse sections
    t = np.linspace(0, 2 * np.pi, 400)
    Ps = ly.P[np.ix_([i, j], [i, j])]
    Lc = np.linalg.cholesky(Ps)
    circle = np.vstack([np.cos(t), np.sin(t)])
    for level, style, lab in ((ly.level, "k-", "Lyapunov estimate V <= c\n(optimised, sampled; not proved)"),
                              (ly.level_free, "k--", "saturation-free level")):
        e = np.linalg.solve(Lc.T, circle * np.sqrt(level))
        ax.plot(ly.x_eq[i] + e[0], ly.x_eq[j] + e[1], style, lw=1.4, label=lab)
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
