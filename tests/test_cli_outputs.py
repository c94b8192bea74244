"""Output options are checked before any computation, and figure folders are created by every command.

Before: ``simulate --plot ''`` was accepted (and wrote nothing), ``linearize --figures afile`` and an
unwritable ``tune --plot`` failed only after the whole computation, and ``roa --figures`` refused a
folder that did not exist yet while ``linearize --figures`` created it.
"""

from __future__ import annotations

import json
import re
import time

import pytest

from analysis.cli import main


def _fails_fast(capsys, argv, needle, limit_s=5.0):
    t0 = time.perf_counter()
    assert main(argv) == 2
    assert time.perf_counter() - t0 < limit_s  # rejected before the computation
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err


def test_empty_plot_name_is_rejected(capsys):
    _fails_fast(capsys, ["simulate", "--path", "straight", "--plot", ""], "--plot '': must name a file")


@pytest.mark.parametrize("argv", [
    ["linearize", "--figures", "{f}"],
    ["roa", "--figures", "{f}"],
    ["reproduce", "--figures", "{f}"],
])
def test_figures_that_is_a_file_fails_before_the_computation(tmp_path, capsys, argv):
    f = tmp_path / "afile"
    f.write_text("x")
    _fails_fast(capsys, [a.format(f=f) for a in argv], "--figures")


def test_plot_in_a_missing_folder_fails_before_the_run(tmp_path, capsys):
    for argv in (["simulate", "--path", "straight"], ["validate"], ["tune", "--budget", "1", "--dask", "off"]):
        _fails_fast(capsys, [*argv, "--plot", str(tmp_path / "nope" / "x.png")], "does not exist")


def test_roa_creates_its_figures_folder(tmp_path):
    d = tmp_path / "new" / "figs"
    assert main(["roa", "--grid", "3", "--samples", "2", "--no-progress", "--figures", str(d)]) == 0
    assert d.is_dir() and any(d.glob("*.png"))
    assert not list(d.glob(".bsrvh-*"))  # figures are written through temporary siblings, none left


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_simulate_exports_the_time_series_with_units(tmp_path, suffix):
    import numpy as np

    from analysis.config.params import load_config
    from analysis.sim.simulate import simulate

    out = tmp_path / f"run{suffix}"
    assert main(["simulate", "--path", "straight", "--out", str(out)]) == 0
    ref = simulate(load_config(), "straight").series()
    if suffix == ".csv":
        header = out.read_text().splitlines()[0].split(",")
        assert header == list(ref) and header[0] == "t_s" and "e_y_m" in header  # units in every name
        got = np.loadtxt(out, delimiter=",", skiprows=1)
        assert np.array_equal(got, np.column_stack([np.asarray(v, float) for v in ref.values()]))  # %.17g: exact
    else:
        got = np.load(out)
        assert all(np.array_equal(got[k], v) for k, v in ref.items())


_COMPLEX_TEXT = re.compile(r"^\(?[-+]?[0-9.e+-]+[-+][0-9.e]+j\)?$")


def _complex_strings(x, where="") -> list:
    """Paths of JSON strings that spell a complex number (the one format is ``[re, im]``)."""
    if isinstance(x, dict):
        return [p for k, v in x.items() for p in _complex_strings(v, f"{where}.{k}")]
    if isinstance(x, list):
        return [p for i, v in enumerate(x) for p in _complex_strings(v, f"{where}[{i}]")]
    return [where] if isinstance(x, str) and _COMPLEX_TEXT.match(x.replace(" ", "")) else []


@pytest.mark.parametrize("argv", [["roa", "--grid", "3", "--samples", "2", "--no-progress", "--json"],
                                  ["linearize", "--json"]])
def test_json_writes_complex_numbers_as_re_im_pairs(capsys, argv):
    """Before, ``roa --json`` wrote eigenvalues as ``"(-0.026+1.046j)"`` while the others wrote ``[re, im]``."""
    assert main(argv) == 0
    data = json.loads(capsys.readouterr().out)
    assert _complex_strings(data) == []
    assert _complex_strings({"x": "(-0.026+1.046j)"}) == [".x"]  # the check can fail
