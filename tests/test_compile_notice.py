"""The first simulating command on a fresh machine says that it is compiling (it was silent for 10-60 s)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTICE = "compiling the simulator"


@pytest.mark.slow
def test_notice_on_an_empty_cache_only(tmp_path):
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path)}
    env.pop("NUMBA_CACHE_DIR", None)
    argv = [sys.executable, "-m", "analysis", "simulate", "--path", "straight"]
    first = subprocess.run(argv, capture_output=True, text=True, cwd=ROOT, env=env, timeout=600)
    assert first.returncode == 0 and NOTICE in first.stderr
    second = subprocess.run(argv, capture_output=True, text=True, cwd=ROOT, env=env, timeout=600)
    assert second.returncode == 0 and NOTICE not in second.stderr
    quiet = subprocess.run([sys.executable, "-m", "analysis", "-q", "config", "--dump"], capture_output=True,
                           text=True, cwd=ROOT, env=env, timeout=600)
    assert NOTICE not in quiet.stderr


def test_bad_input_on_an_empty_cache_is_one_line(tmp_path):
    """The notice waits for valid input: a bad configuration on a fresh machine still gets one line and exit 2
    (it printed the notice first, two lines, before the notice was deferred)."""
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path)}
    env.pop("NUMBA_CACHE_DIR", None)
    bad = tmp_path / "bad.toml"
    bad.write_text("[run]\ndt = 0.02\n", encoding="utf-8")
    argv = [sys.executable, "-m", "analysis", "simulate", "--path", "straight", "--config", str(bad)]
    res = subprocess.run(argv, capture_output=True, text=True, cwd=ROOT, env=env, timeout=600)
    assert res.returncode == 2
    assert res.stderr.splitlines() == [res.stderr.strip()] and "run.dt: unknown key" in res.stderr
