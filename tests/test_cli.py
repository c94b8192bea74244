"""The ``bsrvh`` CLI contract: JSON keys, outputs, and exit code 2 with one stderr line on bad input."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from analysis.cli import main
from analysis.config.paths import BUILTIN_PATHS

SIMULATE_KEYS = {"status": str, "rmse_y_m": float, "psi_max_deg": list, "completion_pct": float,
                 "duration_s": float, "steps": int, "saturation_residual_max": list}
REPRODUCE_KEYS = {"controller", "path", "trailers", "status", "rmse_y_m", "psi_max_deg", "completion_pct",
                  "jackknife", "paper"}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def assert_bad_input(capsys, *argv, needles=()):
    """Exit 2, nothing on stdout, exactly one line on stderr, starting ``bsrvh: error:``."""
    code, out, err = run(capsys, *argv)
    assert code == 2, (code, out, err)
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("bsrvh: error: "), err
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


def check_simulate_json(d: dict, N: int) -> None:
    for k, typ in SIMULATE_KEYS.items():
        assert k in d, k
        assert isinstance(d[k], typ) and not isinstance(d[k], bool), (k, d[k])
    assert d["status"] in {"completed", "jackknife", "timeout"}
    assert len(d["psi_max_deg"]) == N and len(d["saturation_residual_max"]) == N
    assert all(isinstance(v, float) and math.isfinite(v) for v in d["psi_max_deg"] + d["saturation_residual_max"])
    assert 0.0 <= d["completion_pct"] <= 100.0
    assert d["steps"] >= 1 and d["duration_s"] == pytest.approx(d["steps"] * 0.02)
    # any extra keys are the documented run context only
    assert set(d) - set(SIMULATE_KEYS) <= {"controller", "path", "trailers"}


# --- simulate ---------------------------------------------------------------------------------


def test_simulate_json_straight(capsys):
    code, out, err = run(capsys, "simulate", "--path", "straight", "--json")
    assert code == 0, err
    d = json.loads(out)
    check_simulate_json(d, 2)
    assert d["status"] == "completed" and d["rmse_y_m"] < 1e-3
    assert d.get("path", "straight") == "straight" and d.get("trailers", 2) == 2


def test_simulate_json_n3(capsys):
    code, out, err = run(capsys, "simulate", "--path", "straight", "--trailers", "3", "--json")
    assert code == 0, err
    d = json.loads(out)
    check_simulate_json(d, 3)
    assert d["duration_s"] == pytest.approx(d["steps"] * 0.02)


def test_simulate_text_output(capsys):
    code, out, err = run(capsys, "simulate", "--path", "straight")
    assert code == 0 and err == ""
    assert "completed" in out and "RMSE_y" in out


def test_simulate_config_override(capsys, tmp_path):
    cfg = tmp_path / "slow.toml"
    cfg.write_text("[run]\nv0_m_s = -0.8\n", encoding="utf-8")
    code, out, _ = run(capsys, "simulate", "--path", "straight", "--config", str(cfg), "--json")
    assert code == 0
    d = json.loads(out)
    # twice as fast: the 60 m path (99.5 % of it, plus the 5 m chain) takes about half the time
    code, out2, _ = run(capsys, "simulate", "--path", "straight", "--json")
    assert d["steps"] == pytest.approx(json.loads(out2)["steps"] / 2, rel=0.01)


def test_simulate_csv_path(capsys, tmp_path):
    f = tmp_path / "line.csv"
    f.write_text("x,y\n0,0\n20,0\n", encoding="utf-8")
    code, out, err = run(capsys, "simulate", "--path", str(f), "--json")
    assert code == 0, err
    d = json.loads(out)
    check_simulate_json(d, 2)
    assert d["status"] == "completed"


def test_simulate_plot_writes_png(capsys, tmp_path):
    png = tmp_path / "run.png"
    code, out, err = run(capsys, "simulate", "--path", "straight", "--plot", str(png), "--json")
    assert code == 0, err
    check_simulate_json(json.loads(out), 2)
    assert png.read_bytes()[:8] == PNG_MAGIC
    assert png.stat().st_size > 10_000  # a real figure, not an empty canvas


def test_plot_unsupported_extension_is_bad_input(capsys, tmp_path):
    assert_bad_input(capsys, "simulate", "--path", "straight", "--plot", str(tmp_path / "out.txt"))


def test_plot_without_extension_writes_the_named_file(capsys, tmp_path):
    out = tmp_path / "figure"
    code, _, _ = run(capsys, "simulate", "--path", "straight", "--plot", str(out))
    assert code == 2 or (out.is_file() and out.read_bytes()[:8] == PNG_MAGIC)


# --- path -------------------------------------------------------------------------------------


def test_path_csv(capsys):
    code, out, err = run(capsys, "path", "s-curve", "--csv")
    assert code == 0 and err == ""
    lines = out.splitlines()
    assert lines[0] == "x,y,theta,s,kappa"
    data = np.loadtxt(lines[1:], delimiter=",")
    assert data.shape[1] == 5 and np.all(np.isfinite(data))
    assert data[0, 3] == 0.0 and np.all(np.diff(data[:, 3]) > 0)


# --- reproduce --------------------------------------------------------------------------------


def test_reproduce_json(capsys):
    code, out, err = run(capsys, "reproduce", "--json")
    assert code == 0, err
    rows = json.loads(out)
    assert isinstance(rows, list) and rows
    assert {r["trailers"] for r in rows} == {2, 3}  # Table 2 and Table 3
    t3 = [r for r in rows if r["trailers"] == 3]
    assert {(r["controller"], r["path"]) for r in t3} == {("bsrvh", p) for p in BUILTIN_PATHS}
    for r in rows:
        assert REPRODUCE_KEYS <= set(r), set(r) ^ REPRODUCE_KEYS
        assert isinstance(r["controller"], str) and r["path"] in BUILTIN_PATHS
        assert r["status"] in {"completed", "jackknife", "timeout"}
        assert isinstance(r["rmse_y_m"], float) and isinstance(r["completion_pct"], float)
        assert isinstance(r["psi_max_deg"], list) and len(r["psi_max_deg"]) == r["trailers"]
        assert isinstance(r["jackknife"], bool) and r["jackknife"] == (r["status"] == "jackknife")
        assert r["paper"] is None or isinstance(r["paper"], dict)
    bs = {r["path"]: r for r in rows if r["controller"] == "bsrvh" and r["trailers"] == 2}
    assert set(bs) == set(BUILTIN_PATHS)
    assert bs["straight"]["paper"] is None  # the paper did not tabulate it for N = 2
    for name in ("s-curve", "circular", "figure-eight"):
        assert bs[name]["paper"]["rmse_y_m"] > 0


def test_reproduce_text(capsys):
    code, out, _ = run(capsys, "reproduce")
    assert code == 0 and "Table 2" in out and "figure-eight" in out


# --- bad input: exit 2 and one line on stderr -------------------------------------------------


@pytest.mark.parametrize("argv, needles", [
    (["simulate", "--path", "nowhere"], ["nowhere", "unknown path"]),
    (["path", "nowhere", "--csv"], ["nowhere", "unknown path"]),
    (["simulate", "--path", "straight", "--controller", "pid"], ["pid", "unknown controller"]),
    (["simulate", "--path", "straight", "--trailers", "0"], ["--trailers 0"]),
    (["simulate", "--path", "straight", "--trailers", "-1"], ["--trailers -1"]),
    (["simulate", "--path", "straight", "--trailers", "x"], ["--trailers", "'x'"]),
    (["simulate", "--path", "straight", "--trailers", "4"], ["--trailers 4", "--config"]),
    (["path", "straight", "--trailers", "4", "--csv"], ["--trailers 4"]),
    (["simulate"], ["--path"]),
    (["path", "straight"], ["--csv"]),
    (["path", "--csv"], ["NAME"]),
    ([], ["COMMAND"]),
    (["frobnicate"], ["frobnicate"]),
    (["simulate", "--path", "straight", "--bogus"], ["--bogus"]),
], ids=["unknown-path", "path-unknown-path", "unknown-controller", "trailers-0", "trailers-minus-1", "trailers-x",
        "trailers-4-no-config", "path-trailers-4", "simulate-no-path", "path-no-csv", "path-no-name", "no-command",
        "unknown-command", "unknown-option"])
def test_bad_arguments(capsys, argv, needles):
    assert_bad_input(capsys, *argv, needles=needles)


def test_config_missing(capsys, tmp_path):
    f = tmp_path / "none.toml"
    assert_bad_input(capsys, "simulate", "--path", "straight", "--config", str(f), needles=[str(f), "cannot read"])


def test_config_malformed(capsys, tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[run\ndt_s = 0.02\n", encoding="utf-8")
    assert_bad_input(capsys, "simulate", "--path", "straight", "--config", str(f), needles=["malformed TOML"])


def test_config_unknown_key(capsys, tmp_path):
    f = tmp_path / "key.toml"
    f.write_text("[run]\ndt = 0.02\n", encoding="utf-8")
    assert_bad_input(capsys, "simulate", "--path", "straight", "--config", str(f), needles=["run.dt", "unknown key"])


def test_config_out_of_range_on_reproduce(capsys, tmp_path):
    f = tmp_path / "v0.toml"
    f.write_text("[run]\nv0_m_s = 0.4\n", encoding="utf-8")
    assert_bad_input(capsys, "reproduce", "--config", str(f), needles=["run.v0_m_s"])


def test_config_trailers_mismatch(capsys, tmp_path):
    f = tmp_path / "n3.toml"
    f.write_text("[vehicle]\nL_m = [2.5, 2.5, 2.5]\n", encoding="utf-8")
    assert_bad_input(capsys, "simulate", "--path", "straight", "--config", str(f), "--trailers", "2")


def test_bad_csv_path(capsys, tmp_path):
    f = tmp_path / "one.csv"
    f.write_text("x,y\n0,0\n", encoding="utf-8")
    assert_bad_input(capsys, "simulate", "--path", str(f), needles=["two distinct"])
    assert_bad_input(capsys, "simulate", "--path", str(tmp_path / "missing.csv"), needles=["cannot read"])


def test_unwritable_plot_location(capsys, tmp_path):
    png = tmp_path / "no" / "such" / "dir" / "run.png"
    assert_bad_input(capsys, "simulate", "--path", "straight", "--plot", str(png), needles=[str(png)])
    assert not png.exists()


def test_plot_onto_a_file_as_directory(capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x", encoding="utf-8")
    assert_bad_input(capsys, "simulate", "--path", "straight", "--plot", str(blocker / "run.png"))


def test_help_exits_0(capsys):
    code, out, _ = run(capsys, "--help")
    assert code == 0 and "simulate" in out


# --- installed console script and import cost -------------------------------------------------


def _bsrvh_script() -> str:
    here = Path(sys.executable).parent / "bsrvh"
    if here.exists():
        return str(here)
    found = shutil.which("bsrvh")
    if found is None:
        pytest.fail("the bsrvh console script is not installed next to the interpreter nor on PATH")
    return found


def test_console_script_runs():
    proc = subprocess.run([_bsrvh_script(), "simulate", "--path", "straight", "--json"], capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    check_simulate_json(json.loads(proc.stdout), 2)


def test_console_script_bad_input_exit_2():
    proc = subprocess.run([_bsrvh_script(), "simulate", "--path", "nowhere"], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 2 and proc.stdout == ""
    assert len(proc.stderr.splitlines()) == 1 and "Traceback" not in proc.stderr


def test_cli_import_does_not_load_numba_or_sympy():
    """``import analysis.cli`` and building the parser (what ``bsrvh --help`` does) stay cheap."""
    code = ("import sys, analysis.cli as c; c.build_parser(); "
            "print(' '.join(sorted({m.split('.')[0] for m in sys.modules} & {'numba', 'sympy', 'casadi', 'control'})))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == [], f"analysis.cli pulled in: {proc.stdout.strip()}"
