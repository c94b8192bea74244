"""Figures of a robustness study: the linear envelope with the simulated limits, and the Monte Carlo.

Both take a :class:`analysis.studies.robustness_study.RobustnessResult` and return a matplotlib figure (or
``None`` when the study has no such part); they never choose a backend.
"""

from __future__ import annotations

__all__ = ["envelope_figure", "monte_carlo_figure"]

_CURVE_STYLE = {"straight": ("k", "-"), "+": ("tab:blue", "--"), "-": ("tab:red", ":")}


def envelope_figure(res):
    """Largest real part and delay margin against the factor, per gain set; limits marked.

    Solid: straight line; dashed / dotted: ``kappa = +-1/15.5``. Vertical lines: the continuous-time linear limit
    (grey) and the Euler map's (green); diamonds: the simulated limit on the straight line.
    """
    import matplotlib.pyplot as plt

    names = [n for n, c in res.controllers.items() if "envelope" in c]
    if not names:
        return None
    fig, axes = plt.subplots(2, len(names), figsize=(5.2 * len(names), 6.0), dpi=110, squeeze=False, sharex="col")
    for col, name in enumerate(names):
        c = res.controllers[name]
        series = [("straight", c["envelope"])] + [(k[0], v["envelope"]) for k, v in c.get("curves", {}).items()]
        for key, pts in series:
            color, ls = _CURVE_STYLE[key]
            label = "straight" if key == "straight" else f"$\\kappa$ = {key}1/15.5"
            ok = [p for p in pts if p["max_re"] is not None]
            xs = [p["value"] for p in ok]
            axes[0, col].plot(xs, [p["max_re"] for p in ok], color=color, ls=ls, marker=".", ms=3, label=label)
            dm = [p for p in ok if p["delay_margin_s"] is not None]
            axes[1, col].plot([p["value"] for p in dm], [p["delay_margin_s"] for p in dm], color=color, ls=ls,
                              marker=".", ms=3, label=label)
        for side in ("lower", "upper"):
            for key, color, lab in (("linear_limit", "0.5", "linear limit (CT)"),
                                    ("euler_limit", "tab:green", "linear limit (Euler map)")):
                v = c[key].get(side)
                if v is not None:
                    for ax in axes[:, col]:
                        ax.axvline(v, color=color, lw=1.0, label=lab if side == "upper" or
                                   c[key].get("upper") is None else None)
            v = c["simulated_limit"].get(side)
            if v is not None:
                axes[0, col].plot([v], [0.0], "D", color="tab:orange", ms=7, mec="k",
                                  label="simulated limit (straight)" if side == "upper" or
                                  c["simulated_limit"].get("upper") is None else None)
        axes[0, col].axhline(0.0, color="k", lw=0.6)
        axes[0, col].set_ylabel("max Re $\\lambda$ [1/s]")
        axes[1, col].set_ylabel("delay margin [s]")
        axes[1, col].set_xlabel(f"{res.factor} [{res.unit}]")
        axes[0, col].set_title(f"{name}, N = {res.trailers}: {res.factor}", fontsize=10)
        for ax in axes[:, col]:
            ax.grid(alpha=0.3)
        axes[0, col].legend(fontsize=7, loc="best")
    grade = "linear: exact eigenvalues; simulated: bisected growth-rate sign (sampled)"
    fig.suptitle(f"Stability envelope of the factor '{res.factor}' ({grade})", fontsize=10)
    fig.tight_layout()
    return fig


def monte_carlo_figure(res):
    """Completion rate and 95th-percentile RMSE_y against the factor value, per path and gain set (sampled)."""
    import matplotlib.pyplot as plt

    names = [n for n, c in res.controllers.items() if c.get("monte_carlo")]
    if not names:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(10.4, 3.8), dpi=110)
    markers = {"s-curve": "o", "circular": "s", "figure-eight": "^"}
    colors = {"s-curve": "tab:blue", "circular": "tab:orange", "figure-eight": "tab:green"}
    styles = ["-", "--", ":"]
    for k, name in enumerate(names):
        rows = [r for r in res.controllers[name]["monte_carlo"] if "error" not in r]
        if res.factor == "noise":
            labels = [f"{r['sigma_psi_deg']:g}°" if r["sigma_pos_m"] == 0 else f"{r['sigma_pos_m'] * 100:g} cm"
                      for r in rows]
            xs = list(range(len(rows)))
        elif res.factor == "profile":
            labels = [f"{r['profile']} {r['amplitude']:g}" for r in rows]
            xs = list(range(len(rows)))
        else:
            labels = None
            xs = [r["value"] for r in rows]
        paths = list(rows[0]["paths"]) if rows else []
        for p in paths:
            rate = [r["paths"][p]["completion_rate"] * 100 for r in rows]
            p95 = [r["paths"][p]["rmse_p95_m"] for r in rows]
            style = dict(ls=styles[k % 3], marker=markers.get(p, "."), color=colors.get(p), label=f"{name}, {p}",
                         mfc="none" if k else None)
            # noise: hitch-angle and position levels are separate series (no line between the two kinds)
            cut = [j for j in range(1, len(rows)) if res.factor == "noise" and rows[j]["sigma_pos_m"] > 0
                   and rows[j - 1]["sigma_pos_m"] == 0]
            for lo, hi in zip([0, *cut], [*cut, len(rows)]):
                axes[0].plot(xs[lo:hi], rate[lo:hi], **style)
                axes[1].semilogy(xs[lo:hi], p95[lo:hi], **style)
                style.pop("label", None)
        if labels is not None:
            for ax in axes:
                ax.set_xticks(xs, labels, rotation=30, fontsize=8)
    unit = {"noise": "sigma_psi or sigma_pos", "profile": "speed profile, amplitude (period 60 s)"}.get(
        res.factor, f"{res.factor} [{res.unit}]")
    runs = res.settings.runs
    axes[0].set_ylabel("completion [%]")
    axes[1].set_ylabel("RMSE$_y$, 95th percentile [m]")
    for ax in axes:
        ax.set_xlabel(unit)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="best")
    fig.suptitle(f"Monte Carlo, {runs} seeded runs per point and path (sampled), N = {res.trailers}", fontsize=10)
    fig.tight_layout()
    return fig
