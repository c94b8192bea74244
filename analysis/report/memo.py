"""On-disk memo of report sections: an unchanged section is reused, not recomputed.

A section's output is a deterministic function of the configurations it is built from and of the code: every
study is seeded, and the region-of-attraction proofs have box-count budgets (their wall-time limit is a safety
net only; a section whose proof stopped on it is not stored). The memo therefore keys each section on

- the section's key;
- the TOML of every configuration of the report;
- the bytes of every file of the ``analysis`` and ``derivations`` packages (code and embedded data);
- the versions of Python and of the numerical libraries.

Any change to any of these starts a fresh entry, so a stale section cannot be loaded. An entry holds the
:class:`analysis.report.context.Section`, what the section added to ``ctx.results`` (read by later sections and by
the findings: the entries it created or replaced, and the items it added to dictionaries that were already there,
such as the shared cache of linearisations) and the bytes of its figures. A section whose results cannot be
pickled is simply not stored. Entries live in ``$XDG_CACHE_HOME/bsrvh/report/<code digest>/`` (default
``~/.cache``); the first entry a build stores removes the folders of other code versions, so the memo holds one
version (about 150 MB for the default report). ``bsrvh report --recompute`` (or ``BSRVH_REPORT_MEMO=0``) builds
every section afresh. The report states which sections were reused.

Examples
--------
>>> from analysis.config.params import load_config
>>> key = section_key("margins", {2: load_config()}, code_digest())
>>> key.startswith(code_digest()[:16] + "/"), len(key)
(True, 81)
"""

from __future__ import annotations

import functools
import hashlib
import os
import pickle
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["MemoEntry", "changes", "code_digest", "enabled", "load", "memo_dir", "reproducible", "restore",
           "section_key", "snapshot", "store"]

_LIBRARIES = ("numpy", "scipy", "sympy", "casadi", "control", "numba", "matplotlib")


@dataclass
class MemoEntry:
    """A stored section: the :class:`Section`, the ``ctx.results`` entries it created or replaced (``results``), the
    items it added to existing dictionaries of ``ctx.results`` (``merged``: ``{key: {item: value}}``) and its
    figures (``{relative path: bytes}``)."""

    section: object
    results: dict = field(default_factory=dict)
    merged: dict = field(default_factory=dict)
    figures: dict = field(default_factory=dict)

    def apply(self, results: dict) -> None:
        """Put the entry's results into ``results`` (a build's ``ctx.results``) as building the section would."""
        results.update(self.results)
        for k, items in self.merged.items():
            results.setdefault(k, {}).update(items)


def snapshot(results: dict) -> dict:
    """``{key: (object, item keys or None)}`` of ``ctx.results`` before a section runs (see :func:`changes`)."""
    return {k: (v, frozenset(v) if isinstance(v, dict) else None) for k, v in results.items()}


def changes(before: dict, results: dict) -> tuple[dict, dict]:
    """``(results, merged)`` that a section made to ``ctx.results`` since ``before = snapshot(...)``: the entries it
    created or replaced, and the items it added to a dictionary that was already there."""
    new, merged = {}, {}
    for k, v in results.items():
        old = before.get(k)
        if old is None or old[0] is not v:
            new[k] = v
        elif old[1] is not None and isinstance(v, dict) and set(v) - old[1]:
            merged[k] = {i: v[i] for i in set(v) - old[1]}
    return new, merged


@functools.lru_cache(maxsize=None)
def code_digest() -> str:
    """sha256 over every file of the ``analysis`` and ``derivations`` packages and the library versions."""
    import importlib.metadata as md

    root = Path(__file__).resolve().parents[2]
    h = hashlib.sha256(f"{sys.version_info[:3]}".encode())
    for lib in _LIBRARIES:
        try:
            h.update(f"|{lib}={md.version(lib)}".encode())
        except md.PackageNotFoundError:
            h.update(f"|{lib}=-".encode())
    for pkg in ("analysis", "derivations"):
        for f in sorted((root / pkg).rglob("*")):
            if f.is_file() and "__pycache__" not in f.parts:
                h.update(f.relative_to(root).as_posix().encode())
                h.update(f.read_bytes())
    return h.hexdigest()


def section_key(key: str, cfgs: dict, digest: str) -> str:
    """The memo key of section ``key`` for the configurations ``{N: Config}`` and the code ``digest``:
    ``"<digest[:16]>/<sha256>"``, the entry's path under :func:`memo_dir` without its suffix."""
    h = hashlib.sha256(f"{digest}|{key}".encode())
    for n in sorted(cfgs):
        h.update(f"|N={n}|".encode())
        h.update(cfgs[n].to_toml().encode())
    return f"{digest[:16]}/{h.hexdigest()}"


def memo_dir() -> Path:
    """``$XDG_CACHE_HOME/bsrvh/report`` (created on first write)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "bsrvh" / "report"


def enabled() -> bool:
    """False when ``BSRVH_REPORT_MEMO=0``."""
    return os.environ.get("BSRVH_REPORT_MEMO", "1") != "0"


def load(key: str) -> MemoEntry | None:
    """The entry stored under ``key``, or None (absent, unreadable or from another layout)."""
    path = memo_dir() / f"{key}.pkl"
    try:
        with open(path, "rb") as fh:
            entry = pickle.load(fh)
    except (OSError, EOFError, pickle.UnpicklingError, AttributeError, ImportError, TypeError, ValueError):
        return None
    return entry if isinstance(entry, MemoEntry) else None


def reproducible(obj) -> bool:
    """False if ``obj`` (nested dicts and lists) holds a proof budget that stopped on its wall-time limit
    (``stopped_by == "time"`` or ``reproducible == False``): such a result depends on the machine's load."""
    if isinstance(obj, dict):
        if obj.get("stopped_by") == "time" or obj.get("reproducible") is False:
            return False
        return all(reproducible(v) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return all(reproducible(v) for v in obj)
    return True


_pruned: set = set()


def _prune(version: str) -> None:
    """Remove the folders of other code versions (once per process and version)."""
    import shutil

    if version in _pruned:
        return
    _pruned.add(version)
    try:
        for d in memo_dir().iterdir():
            if d.is_dir() and d.name != version:
                shutil.rmtree(d, ignore_errors=True)
    except OSError:
        pass


def store(key: str, section, results: dict, out_dir: str, merged: dict | None = None) -> bool:
    """Store ``section`` with its ``results`` and the bytes of its figures (read from ``out_dir``); False if the
    section or its results cannot be pickled or the cache cannot be written (the report goes on either way).

    The file is written to a temporary name and renamed, so a reader never sees half an entry.
    """
    if not reproducible(getattr(section, "data", {})):
        return False
    figures = {}
    for block in getattr(section, "blocks", []):
        if block.get("kind") == "figure" and "file" in block:
            try:
                figures[block["file"]] = Path(out_dir, block["file"]).read_bytes()
            except OSError:
                return False
    try:
        blob = pickle.dumps(MemoEntry(section=section, results=results, merged=merged or {}, figures=figures),
                            protocol=pickle.HIGHEST_PROTOCOL)
    except Exception:  # noqa: BLE001 - any object that does not pickle (CasADi, closures): not stored
        return False
    path = memo_dir() / f"{key}.pkl"
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        _prune(path.parent.name)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-")
        with os.fdopen(fd, "wb") as fh:
            fh.write(blob)
        os.replace(tmp, path)
    except OSError:
        return False
    return True


def restore(entry: MemoEntry, out_dir: str) -> None:
    """Write the entry's figures into ``out_dir`` (the paths are relative, under ``figures/``)."""
    for rel, data in entry.figures.items():
        target = Path(out_dir, rel)
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
