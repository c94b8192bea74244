"""numba's on-disk cache is hit by a new process: no kernel is compiled twice.

Before the fix, the parallel batch kernel closed over the step-loop dispatcher; numba keys a closure's cache entry
on its pickled cells and a dispatcher pickles with a per-process random id, so every new process recompiled the
batch (about 5 s of every ``roa``, ``tune`` and report run) and appended one more entry to the cache index (12
entries were found after 12 runs).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = """
from analysis.config.params import load_config
from analysis.sim.simulate import simulate, simulate_batch
cfg = load_config()
simulate(cfg, "straight")
simulate_batch(cfg, "straight").status
"""


def _entries(cache: Path) -> list[str]:
    return sorted(p.relative_to(cache).as_posix() for p in cache.rglob("*.nbc"))


@pytest.mark.slow
def test_second_process_compiles_nothing(tmp_path):
    # a private cache: the suite's other workers compile their own kernels into the shared one meanwhile
    cache = tmp_path / "numba"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    for _ in range(2):  # the first run fills the cold cache
        subprocess.run([sys.executable, "-c", SCRIPT], cwd=ROOT, env=env, check=True, timeout=600)
    before = _entries(cache)
    subprocess.run([sys.executable, "-c", SCRIPT], cwd=ROOT, env=env, check=True, timeout=600)
    added = sorted(set(_entries(cache)) - set(before))
    assert added == [], f"recompiled in a new process: {added}"
