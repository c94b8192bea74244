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
