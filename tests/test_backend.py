"""Library ``plot()`` methods draw with the caller's matplotlib backend; only the CLI chooses one.

Before the fix every ``plot()`` called ``matplotlib.use("Agg")``, which silently switched Jupyter's
inline backend off. The test selects the non-Agg ``svg`` backend and checks each plot keeps it.
"""

from __future__ import annotations

import subprocess
import sys

SCRIPT = r"""
import matplotlib
matplotlib.use("svg")
from analysis.config.params import load_config
from analysis.linear.gainmap import gain_map
from analysis.linear.linearize import linearize
from analysis.sim.simulate import simulate
cfg = load_config()
figs = [linearize(cfg).plot(), simulate(cfg, "straight").plot(),
        gain_map(cfg, "K_head", "K_psi1", (0.2, 3.0), (0.5, 4.0), n=6).plot()]
import matplotlib.figure
assert all(isinstance(f, matplotlib.figure.Figure) for f in figs), figs
print(matplotlib.get_backend())
"""


def test_plot_methods_keep_the_callers_backend():
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().lower() == "svg"


def test_cli_chooses_agg_without_overriding_the_user(monkeypatch):
    import os

    from analysis.cli import main

    monkeypatch.delenv("MPLBACKEND", raising=False)
    assert main(["--version"]) == 0
    assert os.environ["MPLBACKEND"] == "Agg"
    monkeypatch.setenv("MPLBACKEND", "svg")
    main(["--version"])
    assert os.environ["MPLBACKEND"] == "svg"
