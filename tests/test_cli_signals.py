"""CLI conventions: one error prefix, --version, python -m analysis, Ctrl-C and a closed pipe without traceback."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.signals import popen_interruptible

from analysis.cli import main

ROOT = Path(__file__).resolve().parents[1]
BSRVH = [sys.executable, "-m", "analysis"]


def test_error_prefix_is_not_doubled(capsys):
    assert main(["simulate"]) == 2  # a subcommand's parser error: before, "bsrvh: error: bsrvh simulate: ..."
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("bsrvh: error: simulate: ") and "error: bsrvh" not in err[0]
    assert main(["simulate", "--path", "straight", "--bogus"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0] == "bsrvh: error: unrecognized arguments: --bogus"


def test_version_and_module_entry():
    out = subprocess.run([*BSRVH, "--version"], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0 and out.stdout.strip().startswith("bsrvh ")


def test_closed_pipe_is_silent():
    """``bsrvh path ... --csv | head``: before, a 'Broken pipe' error line and exit 2."""
    p = subprocess.Popen([*BSRVH, "path", "figure-eight", "--csv"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         cwd=ROOT)
    p.stdout.close()
    err = p.stderr.read().decode()
    assert p.wait(timeout=120) == 141 and err == ""


_PYRUN_KI = """
import ctypes, sys
run = ctypes.pythonapi.PyRun_String  # what an extension module does while it is imported
run.restype, run.argtypes = ctypes.py_object, [ctypes.c_char_p, ctypes.c_int, ctypes.py_object, ctypes.py_object]
try:
    run(b"raise KeyboardInterrupt", 257, {}, {})  # 257: Py_file_input
except KeyboardInterrupt:
    pass  # handled, as the CLI handles it
if sys.argv[1:] == ["forget"]:
    from analysis import interrupt
    interrupt.forget_unhandled()
sys.exit(130)
"""


@pytest.mark.parametrize(("forget", "expected"), [(False, -signal.SIGINT), (True, 130)])
def test_handled_interrupt_exits_130_under_python_m(tmp_path, forget, expected):
    """A KeyboardInterrupt that passed through ``PyRun_String`` and was then caught.

    CPython remembers it, and a ``python -m`` run then dies by SIGINT (-2) whatever exit status it returns: this is
    the unforgotten case, the failure CI saw once in 15 interrupts during the imports. ``forget_unhandled`` (which
    the CLI calls on 130) gives the exit status back.
    """
    (tmp_path / "pyrun_ki.py").write_text(_PYRUN_KI)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-m", "pyrun_ki", *(["forget"] if forget else [])], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == expected, out.stderr[-500:]


@pytest.mark.slow
@pytest.mark.parametrize("after_s", [1.5, 4.0, 8.0])
def test_ctrl_c_gives_one_line_and_130(after_s):
    """At any phase (imports, symbolic build, IPOPT level search, compiled batch): one line, exit 130, promptly.

    Before analysis.interrupt, 4 s and 12 s in were swallowed by CasADi and by an llvmlite callback (exit 0).
    """
    p = popen_interruptible([*BSRVH, "roa", "--grid", "61", "--samples", "5000"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, cwd=ROOT)
    time.sleep(after_s)
    p.send_signal(signal.SIGINT)
    t0 = time.monotonic()
    _, err = p.communicate(timeout=120)
    text = err.decode()
    assert p.returncode == 130, text[-500:]
    # as a terminal shows it: a carriage return (the progress bar redrawing or clearing itself) restarts the line
    lines = [ln.split("\r")[-1] for ln in text.splitlines()]
    lines = [ln for ln in lines if ln.strip()]
    assert "Traceback" not in text and "WARNING" not in text and lines[-1].strip() == "bsrvh: interrupted"
    assert time.monotonic() - t0 < 15.0  # a compiled batch chunk or one IPOPT solve, not the rest of the run
