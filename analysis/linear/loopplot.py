"""Bode and Nyquist plots of the loop broken at the steering input, with the open-loop unstable poles marked.

The loop is :meth:`analysis.linear.linearize.Linearization.loop`, ``L = -K (sI - A_ol)^-1 B`` under negative unit
feedback. In reverse the plant is open-loop unstable, so the closed loop is stable only if the Nyquist curve
encircles -1 counter-clockwise once per unstable open-loop pole (``Z = N + P = 0``). The figure shows this count,
from python-control's ``nyquist_response`` (which indents the contour around the poles at the origin). The loop
is *conditionally* stable: lowering the gain below the lower gain margin loses the encirclements.

Examples
--------
>>> from analysis.config.params import load_config
>>> from analysis.linear.linearize import linearize
>>> c = nyquist_count(linearize(load_config()))
>>> c["open_loop_rhp_poles"], c["encirclements"], c["closed_loop_rhp_poles"]
(2, -2, 0)
"""

from __future__ import annotations

import numpy as np

__all__ = ["loop_figure", "nyquist_count"]


def nyquist_count(lin) -> dict:
    """Open-loop right-half-plane poles ``P``, encirclements of -1 ``N`` (clockwise positive) and ``Z = N + P``."""
    import control

    poles = np.linalg.eigvals(lin.A_ol)
    rhp = poles[poles.real > 1e-9]
    n = int(control.nyquist_response(lin.loop()).count)
    return dict(open_loop_rhp_poles=int(rhp.size), rhp_poles=[[float(p.real), float(p.imag)] for p in rhp],
                encirclements=n, closed_loop_rhp_poles=n + int(rhp.size))


def loop_figure(lin, margins=None):
    """Bode magnitude and phase, and the Nyquist curve near -1, of ``lin``'s loop; returns the Figure.

    ``margins`` (an :class:`analysis.linear.margins.Margins`) marks the gain and phase crossovers.
    """
    import control
    from matplotlib.figure import Figure

    L = lin.loop()
    w = np.logspace(-3, 2, 1500)
    H = np.squeeze(L(1j * w))
    c = nyquist_count(lin)
    fig = Figure(figsize=(12, 5.2), layout="constrained")
    gs = fig.add_gridspec(2, 2, width_ratios=[1.1, 1.0])
    a_m, a_p, a_n = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[1, 0]), fig.add_subplot(gs[:, 1])
    a_m.semilogx(w, 20 * np.log10(np.abs(H)), color="#0072B2")
    a_m.axhline(0.0, color="k", lw=0.7)
    a_m.set_ylabel("|L| [dB]")
    phase = np.degrees(np.unwrap(np.angle(H)))
    a_p.semilogx(w, phase, color="#0072B2")
    lo, hi = float(phase.min()), float(phase.max())
    for k in range(int(np.floor((lo + 180.0) / 360.0)), int(np.ceil((hi + 180.0) / 360.0)) + 1):
        if lo - 30.0 <= -180.0 + 360.0 * k <= hi + 30.0:  # the -180 deg lines (mod 360) the phase reaches
            a_p.axhline(-180.0 + 360.0 * k, color="k", lw=0.5, ls=":")
    a_p.set_ylabel("phase of L [deg]")
    a_p.set_xlabel("frequency [rad/s]")
    if margins is not None:
        for wc in margins.gain_crossovers_rad_s:
            if wc:
                a_m.axvline(wc, color="#D55E00", lw=0.8, ls="--")
                a_p.axvline(wc, color="#D55E00", lw=0.8, ls="--", label=f"gain crossover {wc:.3g} rad/s")
        for wp in margins.phase_crossovers_rad_s:
            if wp:
                a_m.axvline(wp, color="#009E73", lw=0.8, ls="--")
                a_p.axvline(wp, color="#009E73", lw=0.8, ls="--", label=f"phase crossover {wp:.3g} rad/s")
        if a_p.get_legend_handles_labels()[0]:
            a_p.legend(fontsize=8)
    a_m.set_title("Bode, loop broken at the steering input")
    resp = np.asarray(control.nyquist_response(L).response)
    a_n.plot(resp.real, resp.imag, color="#0072B2", lw=1.2, label="L(jw), w > 0")
    a_n.plot(resp.real, -resp.imag, color="#0072B2", lw=0.8, ls="--", label="w < 0")
    a_n.plot([-1.0], [0.0], "x", color="#D55E00", ms=10, mew=2, label="-1")
    a_n.set_xlim(-3.0, 1.0)
    a_n.set_ylim(-2.0, 2.0)
    a_n.set_aspect("equal")
    a_n.axhline(0.0, color="k", lw=0.5)
    a_n.axvline(0.0, color="k", lw=0.5)
    poles = ", ".join(f"{re:.3g}{im:+.3g}j" if im else f"{re:.3g}" for re, im in c["rhp_poles"]) or "none"
    a_n.set_title(f"Nyquist near -1: open-loop unstable poles P = {c['open_loop_rhp_poles']} ({poles} 1/s),\n"
                  f"encirclements N = {c['encirclements']} (clockwise +), closed-loop Z = N + P = "
                  f"{c['closed_loop_rhp_poles']}", fontsize=9)
    a_n.set_xlabel("Re L")
    a_n.set_ylabel("Im L")
    a_n.legend(fontsize=8, loc="lower left")
    return fig
