"""Report section: why the basin is millimetres (Hopf points, the periodic orbit that bounds the basin, the
describing function), for the paper's gains and the shipped robust ``bsrvh-ff`` point, N = 2.

Built from :class:`analysis.nonlinear.bifurcation.BifurcationResult` objects in ``K_head`` (:data:`RANGES`), with
:data:`REPORT_SETTINGS` (21 values instead of the CLI's 41); ``bsrvh bifurcation`` covers every parameter and
docs/bifurcation.md tabulates them.
"""

from __future__ import annotations

from analysis.config.methods import BifurcationSettings
from analysis.report.context import Context, Section, omitted, length_text

__all__ = ["DELAY_RANGE", "RANGES", "REPORT_SETTINGS", "bifurcation_section"]

#: K_head range per gain set (1/s): around each nominal value, wide enough to reach the Hopf point.
RANGES = {"bsrvh": (0.3, 1.5), "bsrvh-ff-robust": (0.02, 0.6)}
#: Steering-delay range of the delay Hopf table (s).
DELAY_RANGE = (0.0, 1.0)
#: Fewer parameter values than the CLI's default.
REPORT_SETTINGS = BifurcationSettings(points=21, map_grid=31)


def bifurcation_section(ctx: Context) -> Section:
    """Table and figure per gain set (N = 2)."""
    from analysis.nonlinear.bifurcation import bifurcation_study
    from analysis.studies.robustness_study import gain_sets

    title = "Nonlinear dynamics: Hopf points, the orbit that bounds the basin, the describing function"
    if 2 not in ctx.cfgs:
        return omitted("bifurcation", title, "The report analyses N = 2 only; run `bsrvh bifurcation --trailers N`.")
    sec = Section("bifurcation", title)
    sec.text("The equilibrium's slow pair is followed in K_head over the exact Jacobian; a Hopf point is a sign change "
             "of its real part, classified by the first Lyapunov coefficient l1 (AD derivatives to third order; l1 < 0 "
             "supercritical). Periodic orbits of the continuous-time model with the steering-angle limit are found "
             "by shooting (CVODES) and continued in K_head; their Floquet multipliers give their stability. Where the "
             "orbit around the equilibrium ends in a fold of cycles, pseudo-arclength continuation goes round the "
             "fold onto the orbit born at the Hopf point (drawn black; the zoom shows both). The "
             "simulator's own Euler map (dt = run.dt_s, with the steering state and rate limit of Eq. (28)) has "
             "its orbit as the fixed point of a Poincare map on a hyperplane (crossings interpolated). The "
             "describing function of the angle and rate limits at the steering input predicts the cycle from the "
             "linear loop. 'Bounds the basin': the orbit displaced along its unstable Floquet direction converges to "
             "the equilibrium on one side and jackknifes on the other.")
    rows, data, figures = [], {}, []
    for label, cfg in gain_sets(ctx.cfgs[2], "both").items():
        ctx.progress(f"bifurcation: {label}")
        lo, hi = RANGES[label]
        res = bifurcation_study(cfg, "K_head", lo, hi, label=label, settings=REPORT_SETTINGS)
        d = res.to_dict()
        data[label] = d
        hopf = "; ".join(f"{h.value:.4g} (w {h.omega_rad_s:.3g} rad/s, l1 {h.l1:+.3g}, {h.criticality})"
                         for h in res.hopf_points if h.l1 is not None) or "none in range"
        o, e, df, b = res.nominal_orbit, res.euler_orbit, res.describing_function, res.boundary
        fold = b.get("cycle_fold")
        mm = lambda x: length_text(x, unit=True)  # noqa: E731
        rows.append([label, f"{res.nominal:.4g}", hopf, "-" if fold is None else f"{fold['param_value']:.5g}",
                     "-" if o is None else f"{mm(o.amplitude(0))}, T {o.period_s:.3g} s, max |mu| "
                                           f"{max(abs(o.multipliers)):.3g}",
                     "-" if e is None else f"{mm(e.amplitude(0))}, T {e.period_s:.3g} s, max |mu| "
                                           f"{max(abs(e.multipliers)):.3g}",
                     "-" if df is None else f"{mm(df.amplitude_e_y_m)}, w {df.omega_rad_s:.3g} rad/s",
                     f"{mm(b.get('simulated_basin_e_y_m'))} / {mm(b.get('ct_basin_e_y_m'))}",
                     "/".join("yes" if t.get("bounds_basin") else "no" for t in (b, b.get("euler_map", {})))])
        figures.append((ctx.fig(res.plot(), f"bifurcation_K_head_{label}.png"),
                        f"{label}, N = 2: the equilibrium and the orbits against K_head (Hopf point and fold of "
                        "cycles marked), the critical pair, the orbit at the nominal gains over the simulated basin in "
                        "(e_y, e_theta), and the describing function against the loop's Nyquist curve."))
    delay_rows = []
    for label, cfg in gain_sets(ctx.cfgs[2], "both").items():  # the steering delay: a delay differential equation
        ctx.progress(f"bifurcation: {label}, delay")
        res = bifurcation_study(cfg, "delay", *DELAY_RANGE, label=label, settings=REPORT_SETTINGS)
        data[f"{label}_delay"] = dict(hopf_points=[h.to_dict() for h in res.hopf_points])
        for h in res.hopf_points:
            delay_rows.append([label, f"{h.value:.6g} s", f"{h.omega_rad_s:.4g} rad/s", f"{h.crossing_speed:+.4g}",
                               f"{h.l1:+.4g}", h.criticality])
        if not res.hopf_points:
            delay_rows.append([label, f"none in {DELAY_RANGE}", "-", "-", "-", "-"])
    sec.table([
        "gains", "K_head", "Hopf point in K_head", "fold of cycles", "CT orbit at nominal: e_y amplitude, period, "
        "multiplier", "Euler-map orbit (Poincare fixed point)", "describing function",
        "basin along e_y: simulator / CT model", "orbit bounds the basin: CT / Euler map"],
        rows, "N = 2, straight line. The e_y amplitude of the orbit is smaller than the basin's extent "
        "along the e_y axis: the orbit carries hitch angles (psi_1 up to 0.11 rad at the paper's gains), while the "
        "axis starts with the chain straight; the axis meets the orbit's stable manifold further out.")
    sec.table(["gains", "Hopf point in the steering delay T*", "omega", "dRe(lambda)/dT [1/s^2]", "l1", "kind"],
              delay_rows, "N = 2, straight line. With a steering delay the loop is the delay differential equation "
              "x'(t) = G(x(t), x(t - T)); its roots come from a Chebyshev collocation of the generator polished by "
              "Newton, T* is the delay margin of the loop broken at the steering input, and l1 is the DDE "
              "centre-manifold coefficient (checked against Wright's equation and a simulation of the delay "
              "equation, docs/bifurcation.md). l1 > 0: even the smooth loop has an unstable cycle just below T*.")
    for file, caption in figures:
        sec.figure(file, caption)
    sec.data = data
    ctx.results["bifurcation"] = data
    return sec
