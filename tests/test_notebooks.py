"""The notebooks in ``notebooks/``: committed without outputs, in sync with their generator, and executing.

Execution uses nbclient with the ``python3`` kernel (ipykernel in the test environment) and is
marked slow; CI still runs it as part of the test command.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
NB_DIR = ROOT / "notebooks"
NOTEBOOKS = sorted(NB_DIR.glob("*.ipynb"))
EXPECTED = {"gain_margins.ipynb", "derivation.ipynb", "region_of_attraction.ipynb", "bifurcation.ipynb"}
#: Per-cell execution limit, s (each notebook takes 4-13 s here; the machine is shared). Override with
#: BSRVH_NB_TIMEOUT. Under heavy load we saw nbclient wait out the whole limit once for a late IOPub
#: idle message (the cell had finished), so the limit is kept well below minutes.
TIMEOUT_S = int(os.environ.get("BSRVH_NB_TIMEOUT", "90"))
#: Figures (image/png outputs) each notebook must show when executed: a library that switched the backend to
#: Agg (as plot() once did) leaves these cells without images.
MIN_FIGURES = {"gain_margins.ipynb": 1, "derivation.ipynb": 0, "region_of_attraction.ipynb": 2, "bifurcation.ipynb": 1}


def test_expected_notebooks_exist():
    assert EXPECTED <= {p.name for p in NOTEBOOKS}


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_committed_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.get("outputs") == [], f"{path.name}: a code cell has outputs"
            assert cell.get("execution_count") is None, f"{path.name}: a code cell has an execution count"


def test_notebooks_match_generator():
    sys.path.insert(0, str(NB_DIR))
    try:
        import build_notebooks
    finally:
        sys.path.pop(0)
    for name in build_notebooks.NOTEBOOKS:
        assert (NB_DIR / name).read_text(encoding="utf-8") == build_notebooks.render(name), (
            f"{name} differs from notebooks/build_notebooks.py; run .venv/bin/python notebooks/build_notebooks.py")


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_executes(path, tmp_path, monkeypatch):
    from nbclient import NotebookClient

    # the kernel must pick Jupyter's inline backend: an MPLBACKEND left by an in-process CLI test would win
    monkeypatch.delenv("MPLBACKEND", raising=False)
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(nb, timeout=TIMEOUT_S, kernel_name="python3",
                            resources={"metadata": {"path": str(ROOT)}})
    t0 = time.perf_counter()
    client.execute()
    took = time.perf_counter() - t0
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors, errors
    images = sum(1 for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
                 if "image/png" in o.get("data", {}))
    assert images >= MIN_FIGURES[path.name], f"{path.name}: {images} figures in the outputs"
    print(f"{path.name}: executed in {took:.1f} s, {images} figures")
