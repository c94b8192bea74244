"""On-disk memo of slow symbolic derivations, keyed on the derivation sources.

Deriving the N = 3 error dynamics takes ~11 s of sympy work in every process that needs them
(``bsrvh linearize --trailers 3``, the report, the tests). :func:`disk_cached` stores a factory's
result with :mod:`pickle` in ``$XDG_CACHE_HOME/bsrvh/sympy/<hash>/`` (default ``~/.cache``), where
``<hash>`` covers the text of every ``derivations/*.py`` file and the sympy and Python versions: any
change to a derivation starts a fresh cache, so a stale result cannot be loaded.

Loading rebuilds the stored expressions with sympy's automatic evaluation switched off. They were
stored in evaluated (canonical) form, so the rebuilt trees are structurally equal (``==``) to a
fresh derivation (``tests/test_derivation_cache.py``), at ~0.01 s instead of seconds of
re-canonicalisation. Set ``BSRVH_SYMPY_CACHE=0`` to bypass the disk (always derive).

Examples
--------
>>> @disk_cached
... def double(n: int) -> int:
...     return 2 * n
>>> double.uncached(21)  # the plain function; ``double(21)`` would also write the cache entry
42
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import os
import pickle
import sys
import tempfile
from pathlib import Path
from typing import Callable, TypeVar

import sympy as sp
from sympy.functions.elementary.miscellaneous import MinMaxBase

__all__ = ["cache_dir", "disk_cached", "memoised"]

T = TypeVar("T")


@functools.lru_cache(maxsize=None)
def cache_dir() -> Path:
    """Directory of this source version's cached derivations (created on first write)."""
    here = Path(__file__).resolve().parent
    h = hashlib.sha256(f"{sp.__version__}|{sys.version_info[:2]}".encode())
    for f in sorted(here.glob("*.py")):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "bsrvh" / "sympy" / h.hexdigest()[:16]


def memoised(fn: Callable[..., T]) -> Callable[..., T]:
    """In-process memo of a derivation factory on its bound arguments with defaults applied.

    :func:`functools.lru_cache` keys on the call's spelling, so ``f(6)`` and ``f(6, False)`` were two entries and
    the N = 6 chain was derived twice in one process (10 s each). The memo is ``wrapper.cache``.
    """
    sig = inspect.signature(fn)
    memo: dict = {}

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        bound = sig.bind(*args, **kwargs)
        bound.apply_defaults()
        key = tuple(bound.arguments.items())
        if key not in memo:
            memo[key] = fn(*args, **kwargs)
        return memo[key]

    wrapper.cache = memo
    return wrapper


class _Unpickler(pickle.Unpickler):
    """Rebuilds ``Min`` and ``Max`` without sorting their arguments again.

    sympy pickles an expression as its class and its arguments, and unpickling calls the class. With evaluation
    off, ``Min`` and ``Max`` still sort their arguments (``ordered``, by ``default_sort_key``), which costs more the
    larger they are: loading ``closed_loop(6)`` took 4.8 s against 7.7 s to derive it. The arguments were stored
    in that sorted order, so they are used as they come (``tests/test_derivation_cache.py``: equal to a fresh
    derivation).
    """

    def find_class(self, module: str, name: str):
        cls = super().find_class(module, name)
        if isinstance(cls, type) and issubclass(cls, MinMaxBase):
            return _stored_order(cls)
        return cls


@functools.lru_cache(maxsize=None)
def _stored_order(cls: type) -> type:
    """A stand-in whose construction returns a ``cls`` (``Min`` or ``Max``) with the arguments as given."""

    class StoredOrder:
        def __new__(_, *args):
            obj = sp.Expr.__new__(cls, *args)
            obj._argset = frozenset(args)  # as MinMaxBase.__new__ sets it
            return obj

    return StoredOrder


def _enabled() -> bool:
    return os.environ.get("BSRVH_SYMPY_CACHE", "1") != "0"


def disk_cached(fn: Callable[..., T]) -> Callable[..., T]:
    """Decorate a derivation factory whose arguments are plain values (ints, bools) to memo it on disk.

    The file name is the function name and its bound arguments with defaults applied, so
    ``f(3)`` and ``f(3, True)`` share an entry. Unreadable or corrupt entries are re-derived and
    overwritten. If the entry cannot be written (unwritable directory, a result pickle cannot
    store) the result is still returned and no partial file is left.
    """
    sig = inspect.signature(fn)

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        if not _enabled():
            return fn(*args, **kwargs)
        bound = sig.bind(*args, **kwargs)
        bound.apply_defaults()
        key = "-".join([fn.__name__, *(f"{k}={v!r}" for k, v in bound.arguments.items())])
        path = cache_dir() / f"{key}.pkl"
        try:
            with open(path, "rb") as fh, sp.evaluate(False):
                return _Unpickler(fh).load()
        except FileNotFoundError:
            pass
        except Exception:  # corrupt or incompatible entry: derive again and overwrite it
            pass
        out = fn(*args, **kwargs)
        tmp_name = None
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.NamedTemporaryFile("wb", dir=path.parent, delete=False, suffix=".tmp") as tmp:
                tmp_name = tmp.name
                pickle.dump(out, tmp, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp_name, path)  # atomic: concurrent writers (pytest-xdist) cannot tear a file
            tmp_name = None
        except Exception:  # unwritable directory, or a result pickle cannot store: keep the result anyway
            pass
        finally:
            if tmp_name is not None and os.path.exists(tmp_name):
                os.unlink(tmp_name)
        return out

    wrapper.uncached = fn  # the plain derivation, for tests
    return wrapper
