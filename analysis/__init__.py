"""bsrvh numeric analysis package.

numba's on-disk cache does not notice when a *called* compiled function changes in another file,
so a stale cache could silently run old code. The cache directory is therefore keyed on a hash
of every source file under ``analysis/`` that holds compiled code: any change to any of them
starts a fresh cache. This must run before numba is imported, hence here.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

__version__ = "0.1.0"


def _numba_cache_dir() -> str:
    here = Path(__file__).resolve().parent
    h = hashlib.sha256(__version__.encode())
    for f in sorted(here.rglob("*.py")):
        text = f.read_bytes()
        if b"njit" in text:
            h.update(f.relative_to(here).as_posix().encode())
            h.update(text)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "bsrvh", "numba", h.hexdigest()[:16])


def simulator_compiled() -> bool:
    """True if numba's disk cache already holds the simulator's recorded loop (a new process loads it in about a
    second instead of compiling it for 10-20 s)."""
    import glob

    return bool(glob.glob(os.path.join(os.environ.get("NUMBA_CACHE_DIR", ""), "sim_*", "loop.*.nbi")))


if "NUMBA_CACHE_DIR" not in os.environ:
    os.environ["NUMBA_CACHE_DIR"] = _numba_cache_dir()
    if "numba" in sys.modules:
        # numba was imported first (e.g. ``import numba`` earlier in a notebook) and has already read
        # its environment; without this its cache would go to __pycache__ with numba's own, weaker
        # invalidation. The cache locator reads config.CACHE_DIR when a function is decorated, which
        # happens after this line.
        from numba.core import config as _numba_config

        _numba_config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]


#: The public Python API: ``from analysis import load_config, ClosedLoop, simulate, ...``. Loaded on first use,
#: so that ``import analysis`` stays light (no sympy, casadi, numba or matplotlib until a name is used).
_API = {
    "ConfigError": "analysis.errors",
    "Config": "analysis.config.params",
    "load_config": "analysis.config.params",
    "builtin_path": "analysis.config.paths",
    "resolve_path": "analysis.config.paths",
    "ClosedLoop": "analysis.model.closed_loop",
    "simulate": "analysis.sim.simulate",
    "simulate_batch": "analysis.sim.simulate",
    "linearize": "analysis.linear.linearize",
    "assess": "analysis.linear.stability",
    "margins": "analysis.linear.margins",
    "estimate_roa": "analysis.roa.estimate",
}
__all__ = ["__version__", *sorted(_API)]


def __getattr__(name: str):
    if name in _API:
        import importlib

        value = getattr(importlib.import_module(_API[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'analysis' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))
