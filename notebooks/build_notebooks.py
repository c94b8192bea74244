"""Write the notebooks of ``notebooks/`` from the cell sources below, without outputs.

The notebooks are generated so that they stay clean (no outputs, no execution counts) and reviewable
as Python; ``tests/test_notebooks.py`` checks both and executes each one headless.

Usage::

    .venv/bin/python notebooks/build_notebooks.py          # rewrite the .ipynb files
    .venv/bin/python notebooks/build_notebooks.py --check  # exit 1 if a file differs from its source
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).resolve().parent

GAIN_MARGINS = [
    ("md", """# Gain margins of BS-RVH, live

Move the sliders: the BS-RVH gains (Eqs. 15-17) and the tractor speed v0 update

1. the eigenvalues of the closed loop linearised about the straight-path equilibrium,
2. a Hurwitz map over (K_head, K_ct) with the current point marked,
3. the margins with the loop broken at the steering input,
4. a simulated response on the straight path from a small lateral offset.

The linear analysis is the one compiled model, `analysis.model.closed_loop.ClosedLoop(cfg).with_gains(...).linearize()`
(AD Jacobian about the straight-path equilibrium), with `analysis.linear.margins.margins` (python-control margins,
exact continuous-time and Euler gain intervals, delay steps); the simulation is `analysis.sim.simulate.simulate`.
Grids are kept small so that the notebook runs headless in CI in a few seconds."""),
    ("code", """import math

import ipywidgets as widgets
import matplotlib.pyplot as plt
import numpy as np
from IPython.display import display

from analysis.config.params import load_config
from analysis.config.paths import builtin_path
from analysis.linear.margins import margins
from analysis.linear.stability import hurwitz_verdict
from analysis.model.closed_loop import ClosedLoop
from analysis.sim.simulate import default_initial_state, make_setup, simulate

BASE = load_config()  # paper Table 1, Section 3.3 gains, N = 2
PATH = builtin_path("straight", BASE.run.path_ds_m)
OFFSET_M = 0.002  # lateral start offset of the simulated response (inside the basin, see region_of_attraction.ipynb)
GRID = 9  # Hurwitz-map resolution per axis"""),
    ("code", """def model_at(K_ct, K_soft, K_head, K_psi1, K_psi2, v0):
    \"\"\"The closed-loop model of the base configuration at speed v0 with the slider gains.\"\"\"
    cfg = BASE.with_overrides({"run": {"v0_m_s": v0}})
    return ClosedLoop(cfg).with_gains(K_ct=K_ct, K_soft=K_soft, K_head=K_head, K_psi1=K_psi1, K_psi2=K_psi2)


def hurwitz_map(model, heads, cts):
    \"\"\"max Re(lambda) over a (K_head, K_ct) grid, the other gains from the model.\"\"\"
    out = np.empty((len(cts), len(heads)))
    for a, kc in enumerate(cts):
        for b, kh in enumerate(heads):
            out[a, b] = model.with_gains(K_ct=float(kc), K_head=float(kh)).linearize().eigenvalues_ct.real.max()
    return out


def num(x, spec=".4g"):
    \"\"\"A margin value, or "n/a" where python-control or the scan gives none.\"\"\"
    return "n/a" if x is None else format(x, spec)


def fmt_interval(iv):
    return "[" + ", ".join("beyond the scan" if k is None else num(k) for k in iv) + "]"


def analyse(K_ct=1.0, K_soft=0.5, K_head=1.0, K_psi1=2.0, K_psi2=1.0, v0=-0.4):
    model = model_at(K_ct, K_soft, K_head, K_psi1, K_psi2, v0)
    lin = model.linearize()
    m = margins(lin)
    ev = lin.eigenvalues_ct
    verdict, max_re = hurwitz_verdict(ev)
    print("eigenvalues [1/s]:", ", ".join(f"{z.real:.4f}{z.imag:+.4f}j" for z in ev))
    print(f"Hurwitz: {verdict}; decay rate {-max_re:.4f} 1/s; min damping {min(d['damping'] for d in lin.modes):.4f}")
    if not m.nominal_stable:
        print("margins: none (the nominal loop is not Hurwitz)")
    else:
        print(f"loop-gain interval {fmt_interval(m.gain_interval)} (Euler at dt = {m.dt:g} s: "
              f"{fmt_interval(m.gain_interval_dt)}); phase margin {num(m.phase_margin_deg, '.1f')} deg; "
              f"delay margin {num(m.delay_margin_s, '.3g')} s ({num(m.delay_steps_dt, 'd')} Euler steps)")
    heads = np.geomspace(0.1, 5.0, GRID)
    cts = np.geomspace(0.1, 5.0, GRID)
    hm = hurwitz_map(model, heads, cts)
    cfg = model.cfg
    setup = make_setup(cfg, PATH)
    s0 = default_initial_state(setup)
    s0[:2] += OFFSET_M * np.array([-math.sin(PATH.theta[0]), math.cos(PATH.theta[0])])
    res = simulate(cfg, PATH, initial_state=s0)
    fig, ax = plt.subplots(1, 3, figsize=(15, 4))
    ax[0].plot(ev.real, ev.imag, "x", ms=9)
    ax[0].axvline(0, color="k", lw=0.8)
    ax[0].set(xlabel="Re [1/s]", ylabel="Im [1/s]", title="closed-loop eigenvalues (straight path)")
    pc = ax[1].pcolormesh(heads, cts, hm, cmap="RdYlGn_r", vmin=-0.5, vmax=0.5, shading="nearest")
    ax[1].contour(heads, cts, hm, levels=[0.0], colors="k")
    ax[1].plot(K_head, K_ct, "k*", ms=12)
    ax[1].set(xscale="log", yscale="log", xlabel="K_head [1/s]", ylabel="K_ct [1/s]", title="max Re(lambda): Hurwitz below 0")
    fig.colorbar(pc, ax=ax[1])
    ax[2].plot(res.t, res.e_y * 1e3, label="e_y [mm]")
    for i in (1, 2):
        ax[2].plot(res.t, np.degrees(res.psi[:, i]), label=f"psi_{i} [deg]")
    ax[2].set(xlabel="t [s]", title=f"straight path from {OFFSET_M * 1e3:g} mm: {res.metrics.status}")
    ax[2].legend()
    fig.tight_layout()
    plt.show()
    return lin, m"""),
    ("md", "The sliders (with a live kernel every change re-runs `analyse`):"),
    ("code", """sliders = dict(
    K_ct=widgets.FloatLogSlider(value=1.0, base=10, min=-1, max=0.7, step=0.05, description="K_ct"),
    K_soft=widgets.FloatLogSlider(value=0.5, base=10, min=-1, max=0.7, step=0.05, description="K_soft"),
    K_head=widgets.FloatLogSlider(value=1.0, base=10, min=-1, max=0.7, step=0.05, description="K_head"),
    K_psi1=widgets.FloatLogSlider(value=2.0, base=10, min=-1, max=1, step=0.05, description="K_psi1"),
    K_psi2=widgets.FloatLogSlider(value=1.0, base=10, min=-1, max=1, step=0.05, description="K_psi2"),
    v0=widgets.FloatSlider(value=-0.4, min=-2.0, max=-0.05, step=0.05, description="v0 [m/s]"),
)
out = widgets.interactive_output(analyse, sliders)
display(widgets.VBox([widgets.HBox(list(sliders.values())[:3]), widgets.HBox(list(sliders.values())[3:]), out]))"""),
    ("md", "The same analysis at the paper's gains, as a static cell (so that a headless run shows it too):"),
    ("code", """lin, m = analyse()
assert lin.hurwitz and m.nominal_stable, "the paper's N = 2 gains are Hurwitz on the straight path"
"""),
]

DERIVATION = [
    ("md", """# The BS-RVH derivation, step by step

Everything comes from `derivations/` (sympy): the chain kinematics are *derived* from the hitch
geometry and the no-slip constraints, the law (Eqs. 13-18) is built on the derived velocities and
heading rates, and Section 2.5's identities are checked with `sympy.simplify`. N = 2 here; every
function takes N."""),
    ("code", """import sympy as sp
from IPython.display import Math, display

from derivations.bounds import hitch_error_identities, lyapunov_bound, saturation_residual_identities
from derivations.bsrvh import bsrvh_law
from derivations.kinematics import derive_chain
from derivations.summary import chain_form_residual, derivation_equations

N = 2
kin = derive_chain(N)"""),
    ("md", "## 1. Chain kinematics (Eqs. 2-12), derived\nThe state and its time derivative:"),
    ("code", """display(Math(r"\\dot{q} = " + sp.latex(kin.rhs)))
for i in range(1, N + 1):
    display(Math(rf"v_{{{i}}} = " + sp.latex(sp.trigsimp(kin.velocities[i]))))"""),
    ("md", "The compact forms v_i = v_{i-1} cos psi_i and theta_i' = v_{i-1} sin(psi_i) / L_i equal the derived ones:"),
    ("code", """r = chain_form_residual(N)
print(f"max |derived - compact| at random states: {r:.2e}")
assert r < 1e-12"""),
    ("md", "## 2. The law (Eqs. 13-18), stage by stage from the rear"),
    ("code", """for e in derivation_equations(N):
    if e.key.startswith("law."):
        print(f"{e.label}: {e.title}")
        display(Math(e.latex))"""),
    ("md", "## 3. Section 2.5: hitch-error dynamics (Eq. 20), Lyapunov bound (Eqs. 21-22), saturation residual (Eq. 26)"),
    ("code", """eq20 = [sp.simplify(e) for e in hitch_error_identities(N)]
print("Eq. (20), e' - (-K e + psi_d' + d) per stage:", eq20)
assert all(e == 0 for e in eq20)
lb = lyapunov_bound()
display(Math(r"V = " + sp.latex(lb.V) + r",\\quad \\dot V = " + sp.latex(lb.V_dot) + r" \\leq " + sp.latex(lb.V_dot_bound)))
display(Math(r"\\limsup |e| \\leq " + sp.latex(lb.ultimate_bound)))
eq26 = saturation_residual_identities(N)
print("Eq. (26) identities:", eq26)
assert all(e == 0 for e in eq26)"""),
    ("md", "## 4. Eq. (23), the reduced terminal-trailer loop (once `derivations.error_dynamics` provides it)"),
    ("code", """from derivations.summary import eq23_polynomial

p23 = eq23_polynomial(N)
if p23 is None:
    print("Eq. (23): not available in this build (derivations.error_dynamics.reduced_terminal_model has not landed)")
else:
    display(Math(r"p(\\lambda) = " + sp.latex(p23)))"""),
]

ROA = [
    ("md", """# Region of attraction of BS-RVH (N = 2, paper gains)

`analysis.roa.estimate.estimate_roa`: a quadratic Lyapunov inner estimate {V <= c} (V from the
linearisation, c from a CasADi/IPOPT multi-start NLP on the saturated loop, verified by sampling),
held against batched simulations from sampled initial states. Small settings here (a few seconds);
`bsrvh roa` uses more. See docs/roa.md."""),
    ("code", """import matplotlib.pyplot as plt

from analysis.config.params import load_config
from analysis.roa.estimate import estimate_roa

cfg = load_config()
res = estimate_roa(cfg, "straight", grid=9, samples=40, starts=4, verify_samples=2000, progress=False)
d = res.to_dict()
print("Lyapunov level c:", d["lyapunov_level"])
print("estimate extent (optimised, not proved):", d["estimate_axis_extent"])
print("simulated extent:", d["simulated_axis_extent"])
print("sampled:", d["sampled"], "failures inside the estimate:", d["inside_estimate_failures"])
assert d["inside_estimate_failures"] == 0"""),
    ("md", "Slices of the simulated basin (green converged, red jackknifed) with the estimate drawn over it:"),
    ("code", """figs = res.plot(None)
plt.show()"""),
    ("md", """How conservative is the estimate? Simulated over estimated extent, per axis
(e_y, e_theta, psi_2, psi_1). The estimate is optimised and sampled, not proved; `bsrvh roa --method interval`
proves a region (docs/roa_proof.md):"""),
    ("code", """print([round(c, 1) if c is not None else None for c in d["details"]["conservatism"]])"""),
]

BIFURCATION = [
    ("md", """# Why the basin is millimetres: Hopf point, periodic orbit, describing function

At the paper's gains the closed loop (N = 2, straight line) is Hurwitz with a barely damped pair, and its basin is
about 2.3 mm of lateral offset. This notebook follows the pair in K_head to its Hopf point, classifies it by the
first Lyapunov coefficient, finds the periodic orbit of the continuous-time model with the steering-angle limit by
shooting, and compares it with the describing-function prediction (`analysis.nonlinear`, `bsrvh bifurcation`,
docs/bifurcation.md). Grids are small so that the notebook runs headless in CI."""),
    ("code", """import math

import matplotlib.pyplot as plt
import numpy as np

from analysis.config.params import load_config
from analysis.linear.linearize import linearize
from analysis.model.closed_loop import ClosedLoop
from analysis.nonlinear.hopf import hopf_points
from analysis.nonlinear.describing import predict_limit_cycle

cfg = load_config()
(h,) = hopf_points(cfg, "K_head", np.linspace(0.3, 1.5, 25))
print(f"Hopf point at K_head = {h.value:.5f} 1/s, omega = {h.omega_rad_s:.4f} rad/s, l1 = {h.l1:+.4f} ({h.criticality})")"""),
    ("md", """The describing function of the angle limit (then the rate limit) at the steering input: the loop is only
conditionally stable (lower gain margin 0.92), so the cycle sits where the saturation has lowered the effective gain
to the gain margin."""),
    ("code", """lin = linearize(cfg)
d = predict_limit_cycle(lin, math.radians(cfg.limits.delta_max_deg), math.radians(cfg.limits.delta_rate_max_deg_s))
print(f"predicted cycle: delta_cmd amplitude {d.amplitude_rad:.3f} rad, omega {d.omega_rad_s:.4f} rad/s, "
      f"e_y amplitude {1e3 * d.amplitude_e_y_m:.3f} mm, N = {abs(d.N):.4f}")"""),
    ("md", "The whole analysis in K_head (11 values; the CLI uses 41), with its figure:"),
    ("code", """from analysis.config.methods import BifurcationSettings
from analysis.nonlinear.bifurcation import bifurcation_study

res = bifurcation_study(cfg, "K_head", 0.3, 1.5, settings=BifurcationSettings(points=11, map_grid=15))
print(res.to_text())
fig = res.plot()
plt.show()"""),
    ("md", """With a steering delay T the loop is a delay differential equation, x'(t) = G(x(t), x(t - T)). Its Hopf point is
the delay margin, and its first Lyapunov coefficient comes from the DDE centre-manifold reduction
(`analysis.nonlinear.hopf_delay`). Unlike every Hopf point in a gain, it is subcritical even without the saturation:"""),
    ("code", """from analysis.nonlinear.hopf_delay import characteristic_roots, closed_loop_delay_field, delay_hopf, linear_parts

G, x, y, x_eq = closed_loop_delay_field(ClosedLoop(cfg))
h = delay_hopf(G, x, y, x_eq, 0.47, 1.79)
print(f"T* = {h.delay_s:.6f} s, omega = {h.omega_rad_s:.4f} rad/s, l1 = {h.l1:+.4f} ({h.criticality})")
print("normal form's unstable cycle 1 ms below T*: e_y amplitude", f"{1e3 * h.amplitude(-1e-3)[0]:.3f} mm")
A, Bd = linear_parts(G, x, y, x_eq)
print("rightmost roots at T*:", np.round(characteristic_roots(A, Bd, h.delay_s, count=4), 4))"""),
]

NOTEBOOKS = {"gain_margins.ipynb": GAIN_MARGINS, "derivation.ipynb": DERIVATION,
             "region_of_attraction.ipynb": ROA, "bifurcation.ipynb": BIFURCATION}


def build(cells: list) -> nbformat.NotebookNode:
    """A v4 notebook with the ``python3`` kernel and no outputs."""
    nb = new_notebook(cells=[new_markdown_cell(src) if kind == "md" else new_code_cell(src) for kind, src in cells])
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nb.metadata["language_info"] = {"name": "python"}
    for k, c in enumerate(nb.cells):
        c["id"] = f"cell-{k:02d}"  # stable ids: regenerating gives identical files
    return nb


def render(name: str) -> str:
    return nbformat.writes(build(NOTEBOOKS[name])) + "\n"


def main(argv: list | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if a notebook differs from its source here")
    args = ap.parse_args(argv)
    stale = []
    for name in NOTEBOOKS:
        path = HERE / name
        text = render(name)
        if args.check:
            if not path.exists() or path.read_text(encoding="utf-8") != text:
                stale.append(name)
        else:
            path.write_text(text, encoding="utf-8")
            print(path)
    if stale:
        print("stale notebooks (run notebooks/build_notebooks.py): " + ", ".join(stale), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
