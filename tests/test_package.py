"""Package-level behaviour: cheap import, and numba's cache directory keyed on the sources."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(code: str, **env) -> str:
    e = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    e.update(env)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, env=e, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


@pytest.mark.parametrize("numba_first", [False, True])
def test_numba_cache_dir_is_keyed_even_if_numba_was_imported_first(numba_first):
    """The keyed directory is used whether or not numba was imported before analysis."""
    code = ("import numba\n" if numba_first else "") + (
        "import analysis, analysis.model.kernel\n"
        "from numba.core import config\n"
        "print(config.CACHE_DIR == analysis._numba_cache_dir(), analysis.model.kernel.wrap._cache._cache_path)")
    same, path = _run(code).split(" ", 1)
    assert same == "True"
    assert path.startswith(os.path.join(analysis_cache_base(), "bsrvh", "numba"))


def analysis_cache_base() -> str:
    return os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")


def test_user_cache_dir_is_respected(tmp_path):
    path = _run("import analysis.model.kernel; print(analysis.model.kernel.wrap._cache._cache_path)",
                NUMBA_CACHE_DIR=str(tmp_path))
    assert path.startswith(str(tmp_path))


def test_import_does_no_heavy_work():
    """Importing analysis must not import sympy, casadi or numba (they load with the modules that use them)."""
    loaded = _run("import sys, analysis, analysis.config.params\n"
                  "print(','.join(m for m in ('sympy', 'casadi', 'numba', 'matplotlib') if m in sys.modules))")
    assert loaded == ""
