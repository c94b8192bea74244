"""The figure of :class:`analysis.nonlinear.bifurcation.BifurcationResult`: bifurcation diagram, the critical pair,
the nominal orbit over the simulated basin, and the describing-function Nyquist plot.

Colours are the Okabe-Ito palette (colour-blind safe). Stable branches are solid, unstable ones dashed; filled
markers are stable orbits, open ones unstable.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["plot_bifurcation"]

BLUE, ORANGE, GREEN, VERMILION, GREY, SKY = "#0072B2", "#E69F00", "#009E73", "#D55E00", "#777777", "#56B4E9"


def _diagram(ax, res) -> None:
    v = res.values
    stable = res.branch["spectral_abscissa"] < 0
    for mask, ls, lab in ((stable, "-", "equilibrium, stable"), (~stable, "--", "equilibrium, unstable")):
        y = np.where(mask, 0.0, np.nan)
        ax.plot(v, y, color="k", ls=ls, lw=1.6, label=lab)
    for fam, colour, name in (("basin", VERMILION, "orbit around the equilibrium"), ("hopf", BLUE,
                                                                                     "orbit born at the Hopf point")):
        rows = [o for o in res.orbits if o["family"] == fam]
        if not rows:
            continue
        x = np.array([o["param_value"] for o in rows])
        a = 1e3 * np.array([o["amplitude_e_y_m"] for o in rows])
        st = np.array([o["stable"] for o in rows])
        ax.plot(x, a, color=colour, lw=1.0, ls="--" if not st.any() else "-", alpha=0.6)
        ax.plot(x[st], a[st], "o", color=colour, ms=4, label=f"{name}, stable")
        ax.plot(x[~st], a[~st], "o", mfc="white", color=colour, ms=4, label=f"{name}, unstable")
    arc = [o for o in res.orbits if o["family"] == "arclength"]  # in the order of travel, through the fold
    if arc:
        _arclength(ax, arc)
        ax.plot([], [], color="k", lw=1.2, label="pseudo-arclength through the fold (solid: stable, dashed: unstable)")
        _fold_inset(ax, res, arc)
    df = [d for d in res.df if d is not None]
    if df:
        ax.plot([d["param_value"] for d in df], [1e3 * d["amplitude_e_y_m"] for d in df], ":", color=GREEN, lw=1.5,
                label="describing-function prediction")
    fold = (res.boundary or {}).get("cycle_fold")
    if fold:
        ax.plot([fold["param_value"]], [1e3 * fold["amplitude_e_y_m"]], "X", color="k", ms=9, zorder=6,
                label=f"fold of cycles at {fold['param_value']:.4g}")
    if res.param == "delay":  # no orbit of the delay equation is computed: its normal form's cycle at each Hopf point
        for h in res.hopf_points:
            t = np.linspace(0.0, 1.0, 60) ** 2 * 0.05 * (v[-1] - v[0])  # dense at the Hopf point, where |z| ~ sqrt
            dp = np.r_[-t[::-1], t]
            amp = [h.normal_form_amplitude(d) for d in dp]
            keep = np.array([a is not None for a in amp])
            if keep.any():
                y = 1e3 * np.array([a[0] for a, k in zip(amp, keep) if k])
                unstable = h.criticality == "subcritical"
                ax.plot(h.value + dp[keep], y, color=BLUE, ls="--" if unstable else "-", lw=1.4,
                        label=f"normal form's cycle (smooth delay equation), {'unstable' if unstable else 'stable'}")
    for h in res.hopf_points:
        ax.plot([h.value], [0.0], "*", color=ORANGE, ms=13, mec="k", zorder=5,
                label=f"Hopf, {h.criticality}" + ("" if h.l1 is None else f" (l1 = {h.l1:.3g})"))
    ax.axvline(res.nominal, color=GREY, lw=0.8)
    ax.set_ylabel("e_y amplitude [mm]")
    ax.set_title(f"{res.label}: equilibrium and periodic orbits against {res.param}")
    ax.legend(fontsize=7, loc="upper left")


def _arclength(ax, arc: list[dict]) -> None:
    for k in range(len(arc) - 1):
        st = arc[k]["stable"] and arc[k + 1]["stable"]
        ax.plot([arc[k]["param_value"], arc[k + 1]["param_value"]],
                [1e3 * arc[k]["amplitude_e_y_m"], 1e3 * arc[k + 1]["amplitude_e_y_m"]], color="k",
                ls="-" if st else "--", lw=1.2, zorder=4)


def _fold_inset(ax, res, arc: list[dict]) -> None:
    """A zoom on the Hopf point and the fold of cycles, which are a fraction of a percent apart."""
    fold = (res.boundary or {}).get("cycle_fold")
    xs = [h.value for h in res.hopf_points] + ([fold["param_value"]] if fold else [])
    if len(xs) < 2:
        xs = [o["param_value"] for o in arc]
    lo, hi = min(xs), max(xs)
    pad = 0.5 * (hi - lo) + 1e-12
    ins = ax.inset_axes([0.60, 0.13, 0.38, 0.42], zorder=10)  # above the main axes' markers
    _arclength(ins, arc)
    for fam, colour in (("basin", VERMILION), ("hopf", BLUE)):
        rows = [o for o in res.orbits if o["family"] == fam and lo - pad <= o["param_value"] <= hi + pad]
        for o in rows:
            ins.plot([o["param_value"]], [1e3 * o["amplitude_e_y_m"]], "o", color=colour, ms=4,
                     mfc=colour if o["stable"] else "white")
    if fold:
        ins.plot([fold["param_value"]], [1e3 * fold["amplitude_e_y_m"]], "X", color="k", ms=8, zorder=6)
    for h in res.hopf_points:
        if lo - pad <= h.value <= hi + pad:
            ins.plot([h.value], [0.0], "*", color=ORANGE, ms=11, mec="k", zorder=5)
    ins.axhline(0.0, color="k", lw=1.0)
    ins.set_xlim(lo - pad, hi + pad)
    shown = [1e3 * o["amplitude_e_y_m"] for o in res.orbits if lo - pad <= o["param_value"] <= hi + pad]
    ins.set_ylim(-0.05 * max(shown, default=1.0), 1.15 * max(shown, default=1.0))
    ins.tick_params(labelsize=7)
    ins.ticklabel_format(axis="x", useOffset=False)
    ins.text(0.03, 0.95, "zoom: the Hopf point and the fold", transform=ins.transAxes, fontsize=7, va="top")


def _pair(ax, res) -> None:
    v = res.values
    ax.plot(v, res.branch["re"], color=BLUE, label="Re of the critical pair")
    ax.plot(v, res.branch["spectral_abscissa"], color=GREY, ls=":", label="spectral abscissa")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.axvline(res.nominal, color=GREY, lw=0.8)
    for h in res.hopf_points:
        ax.plot([h.value], [0.0], "*", color=ORANGE, ms=11, mec="k")
    ax.set_xlabel(f"{res.param} [{res.unit}]")
    ax.set_ylabel("Re lambda [1/s]")
    ax.legend(fontsize=7)


def _orbit(ax, res) -> None:
    from matplotlib.colors import ListedColormap

    m = res.basin_map
    if m is not None:
        conv = (m["classes"] == 1).astype(float)
        ax.pcolormesh(1e3 * m["e_y_m"], 1e3 * m["e_theta_rad"], conv.T, cmap=ListedColormap(["#eeeeee", SKY]),
                      vmin=0.0, vmax=1.0, shading="nearest")
        ax.plot([], [], "s", color=SKY, ms=8, label="simulator converges from (e_y, e_theta, psi = 0)")
        ax.plot([], [], "s", color="#dddddd", ms=8, label="simulator jackknifes")
    o = res.nominal_orbit
    if o is not None:
        ax.plot(1e3 * o.samples[:, 0], 1e3 * o.samples[:, 1], color=VERMILION, lw=1.8, zorder=3,
                label=f"{'stable' if o.stable else 'unstable'} orbit, T = {o.period_s:.3g} s (projection)")
    e = res.euler_orbit
    if e is not None:
        # about 60 iterates, under the continuous-time line: with every 3rd of a 662-step orbit (the robust gains)
        # the dots covered the line they are compared with
        k = max(3, len(e.samples) // 60)
        ax.plot(1e3 * e.samples[::k, 0], 1e3 * e.samples[::k, 1], ".", color="black", ms=3.0, zorder=2,
                label=f"Euler map (dt {e.dt_s:g} s): Poincare fixed point's iterates, every {k}th")
    b = res.boundary.get("simulated_basin_e_y_m") if res.boundary else None
    if b is not None:
        ax.axvline(1e3 * b, color=BLUE, ls="--", lw=1, label=f"simulated basin along e_y, {1e3 * b:.3g} mm")
        ax.axvline(-1e3 * b, color=BLUE, ls="--", lw=1)
    ax.set_xlabel("e_y [mm]")
    ax.set_ylabel("e_theta [mrad]")
    ax.set_title("the orbit at the nominal value (projected; on it psi != 0) over the simulated basin", fontsize=10)
    ax.legend(fontsize=7, loc="upper right")


def _delay_roots(ax, res) -> None:
    """The rightmost characteristic roots of the delay equation at each delay of the range, coloured by the delay."""
    from analysis.model.closed_loop import ClosedLoop
    from analysis.nonlinear.hopf_delay import characteristic_roots, closed_loop_delay_field, linear_parts

    A, Bd = linear_parts(*closed_loop_delay_field(ClosedLoop(res.cfg)))
    roots = [characteristic_roots(A, Bd, float(t), count=6) for t in res.values]  # at T = 0 only n roots
    T = np.concatenate([np.full(len(r), t) for r, t in zip(roots, res.values)])
    r = np.concatenate(roots)
    sc = ax.scatter(r.real, r.imag, c=T, s=9, cmap="viridis")
    ax.figure.colorbar(sc, ax=ax, label=f"delay [{res.unit}]")
    ax.axvline(0.0, color="k", lw=0.6)
    for h in res.hopf_points:
        ax.plot([0.0, 0.0], [h.omega_rad_s, -h.omega_rad_s], "*", color=ORANGE, ms=13, mec="k", zorder=5,
                label=f"Hopf at {h.value:.4g} s: +-{h.omega_rad_s:.4g}j rad/s")
    ax.set_xlim(max(-3.0, float(r.real.min()) - 0.1), float(r.real.max()) + 0.3)
    ax.set_ylim(-6.0, 6.0)
    ax.set_xlabel("Re lambda [1/s]")
    ax.set_ylabel("Im lambda [rad/s]")
    ax.set_title("rightmost roots of det(lambda I - A - B_d exp(-lambda T)) over the delay range", fontsize=10)
    if res.hopf_points:
        ax.legend(fontsize=7, loc="upper left")


def _nyquist(ax, res) -> None:
    from analysis.linear.linearize import linearize
    from analysis.model.closed_loop import ClosedLoop
    from analysis.nonlinear.describing import angle_df, loop_response, steering_df

    lin = linearize(ClosedLoop(res.cfg), 0.0)
    T = res.nominal if res.param == "delay" else 0.0
    w = np.logspace(-1.5, 1.2, 1500)
    L = np.array([loop_response(lin, x, T)[0] for x in w])
    ax.plot(L.real, L.imag, color=BLUE, lw=1.2, label="L(jw), w > 0")
    dmax, rate = math.radians(res.cfg.limits.delta_max_deg), math.radians(res.cfg.limits.delta_rate_max_deg_s)
    A = dmax * np.logspace(0.0, 1.5, 200)
    ax.plot(-1.0 / np.array([angle_df(a, dmax) for a in A]), np.zeros(A.size), color=ORANGE, lw=3, alpha=0.7,
            label="-1/N(A), angle limit")
    d = res.describing_function
    if d is not None:
        Nr = np.array([steering_df(a, d.omega_rad_s, dmax, rate) for a in A])
        ax.plot((-1.0 / Nr).real, (-1.0 / Nr).imag, color=GREEN, ls="--", lw=1.2,
                label=f"-1/N(A, w), angle + rate limit at w = {d.omega_rad_s:.3g}")
        p = -1.0 / d.N
        ax.plot([p.real], [p.imag], "o", color=VERMILION, ms=8, mfc="none", mew=2,
                label=f"predicted cycle: A = {d.amplitude_rad:.3g} rad, w = {d.omega_rad_s:.3g} rad/s")
    ax.plot([-1], [0], "k+", ms=10)
    ax.set_xlim(-3.0, 1.0)
    ax.set_ylim(-2.0, 2.0)
    ax.set_xlabel("Re")
    ax.set_ylabel("Im")
    ax.set_title("describing function at the steering input", fontsize=10)
    ax.legend(fontsize=7, loc="lower left")


def plot_bifurcation(res):
    """The four panels of ``res`` in one figure (returned; no backend is chosen)."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 2, figsize=(13, 9), layout="constrained")
    _diagram(ax[0, 0], res)
    _pair(ax[1, 0], res)
    ax[1, 0].sharex(ax[0, 0])
    if res.param == "delay":  # no orbit of the delay equation is computed: its characteristic roots instead
        _delay_roots(ax[0, 1], res)
    else:
        _orbit(ax[0, 1], res)
    _nyquist(ax[1, 1], res)
    return fig
