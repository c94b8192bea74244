"""On-disk memo of report sections: an unchanged section is reused, not recomputed.

A section's numbers are a deterministic function of the configurations it is built from and of the code: every
study is seeded, and the region-of-attraction proofs have box-count budgets. Their wall-time limit is a safety net
only; a section during which a proof stopped on it is not stored, and neither is any later section of that build
(it may read that proof). Timings inside a reused section (a certificate's ``wall_s``, the benchmark's us/step)
are those of the build that computed it. The memo keys each section on

- the section's key;
- the TOML of every configuration of the report, and their provenance (the ``--config`` path and SHA-256 the
  configuration section prints);
- the bytes of every file of the ``analysis`` and ``derivations`` packages (code and embedded data), hashed when
  this module is imported and again before each store: a section is not stored if a file changed meanwhile;
- the versions of Python and of the numerical libraries, the CPU model, and the ``NUMBA_*`` and ``MPLCONFIGDIR``
  environment variables.

An entry holds the :class:`analysis.report.context.Section`, what the section added to ``ctx.results`` (read by
later sections and by the findings: the entries it created or replaced, and the items it added to dictionaries
that were already there, such as the shared cache of linearisations), the bytes of its figures and its build time.
A section whose results cannot be pickled is not stored. Entries are written atomically, with a SHA-256 of their
bytes that is checked on load (a damaged entry is a miss). They live in
``$XDG_CACHE_HOME/bsrvh/report/<code digest>/`` (default ``~/.cache``); storing under a new digest removes the
folders of all but the most recent other version, so the memo holds at most two code versions (126 MB each for the
default report). ``bsrvh report --recompute`` builds every section afresh and stores it again;
``BSRVH_REPORT_MEMO=0`` neither reads nor writes the memo. The report states which sections were reused.

Examples
--------
>>> from analysis.config.params import load_config
>>> key = section_key("margins", {2: load_config()}, code_digest())
>>> key.startswith(code_digest()[:16] + "/"), len(key)
(True, 81)
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import platform
import shutil
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["MemoEntry", "changes", "code_digest", "current_digest", "enabled", "load", "memo_dir", "reproducible",
           "restore", "section_key", "snapshot", "store"]

_LIBRARIES = ("numpy", "scipy", "sympy", "casadi", "control", "numba", "llvmlite", "matplotlib", "pillow",
              "python-flint", "mpmath")


@dataclass
class MemoEntry:
    """A stored section.

    Attributes
    ----------
    section : analysis.report.context.Section
    results : dict
        The ``ctx.results`` entries the section created or replaced.
    merged : dict
        ``{key: {item: value}}``: the items it added to dictionaries of ``ctx.results`` that already existed.
    figures : dict
        ``{path relative to the output folder: PNG bytes}``.
    seconds : float
        The section's build time when it was computed (s).
    """

    section: Any
    results: dict = field(default_factory=dict)
    merged: dict = field(default_factory=dict)
    figures: dict = field(default_factory=dict)
    seconds: float = 0.0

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


def current_digest() -> str:
    """sha256 over every file of ``analysis`` and ``derivations`` as they are on disk now, the library versions, the
    CPU model and the environment variables that change numerical code or figures."""
    import importlib.metadata as md

    root = Path(__file__).resolve().parents[2]
    h = hashlib.sha256(f"{sys.version_info[:3]}|{platform.machine()}|{_cpu_name()}".encode())
    for lib in _LIBRARIES:
        try:
            h.update(f"|{lib}={md.version(lib)}".encode())
        except md.PackageNotFoundError:
            h.update(f"|{lib}=-".encode())
    env = sorted((k, v) for k, v in os.environ.items() if k.startswith("NUMBA_") and k != "NUMBA_CACHE_DIR"
                 or k == "MPLCONFIGDIR")
    h.update(json.dumps(env).encode())
    for pkg in ("analysis", "derivations"):
        for f in sorted((root / pkg).rglob("*")):
            if f.is_file() and "__pycache__" not in f.parts:
                h.update(f.relative_to(root).as_posix().encode())
                h.update(f.read_bytes())
    return h.hexdigest()


def _cpu_name() -> str:
    try:
        import llvmlite.binding as llvm

        return llvm.get_host_cpu_name()
    except Exception:  # noqa: BLE001 - llvmlite missing or unable: the machine name is still in the key
        return "-"


_DIGEST_AT_IMPORT = current_digest()


def code_digest() -> str:
    """The digest of the code this process imported (:func:`current_digest` when this module was imported)."""
    return _DIGEST_AT_IMPORT


def section_key(key: str, cfgs: dict, digest: str, provenance: dict | None = None) -> str:
    """The memo key of section ``key`` for the configurations ``{N: Config}``, their ``provenance`` (``{N: dict}``,
    :func:`analysis.config.provenance.provenance`) and the code ``digest``: ``"<digest[:16]>/<sha256>"``, the
    entry's path under :func:`memo_dir` without its suffix."""
    h = hashlib.sha256(f"{digest}|{key}".encode())
    for n in sorted(cfgs):
        h.update(f"|N={n}|".encode())
        h.update(cfgs[n].to_toml().encode())
        h.update(json.dumps((provenance or {}).get(n), sort_keys=True, default=str).encode())
    return f"{digest[:16]}/{h.hexdigest()}"


def memo_dir() -> Path:
    """``$XDG_CACHE_HOME/bsrvh/report`` (created on first write)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "bsrvh" / "report"


def enabled() -> bool:
    """False when ``BSRVH_REPORT_MEMO=0``."""
    return os.environ.get("BSRVH_REPORT_MEMO", "1") != "0"


def load(key: str) -> MemoEntry | None:
    """The entry stored under ``key``, or None: absent, unreadable, damaged (its SHA-256 differs) or another layout."""
    try:
        data = (memo_dir() / f"{key}.pkl").read_bytes()
        if hashlib.sha256(data[32:]).digest() != data[:32]:
            return None
        entry = pickle.loads(data[32:])
    except Exception:  # noqa: BLE001 - any failure to read an entry is a miss, never a failed build
        return None
    return entry if isinstance(entry, MemoEntry) else None


def reproducible(obj: Any) -> bool:
    """False if ``obj`` (nested dicts and lists) holds a proof budget that stopped on its wall-time limit
    (``stopped_by == "time"`` or ``reproducible == False``): such a result depends on the machine's load."""
    if isinstance(obj, dict):
        if obj.get("stopped_by") == "time" or obj.get("reproducible") is False:
            return False
        return all(reproducible(v) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return all(reproducible(v) for v in obj)
    return True


def _prune(version: str) -> None:
    """Remove the folders of other code versions but the most recently written one."""
    try:
        others = sorted((d for d in memo_dir().iterdir() if d.is_dir() and d.name != version),
                        key=lambda d: d.stat().st_mtime)
    except OSError:
        return
    for d in others[:-1]:
        shutil.rmtree(d, ignore_errors=True)


def store(key: str, section: Any, results: dict, out_dir: str, merged: dict | None = None,
          seconds: float = 0.0) -> bool:
    """Store ``section`` with its ``results``, ``merged`` items, build time and the bytes of its figures (read from
    ``out_dir``).

    Returns
    -------
    bool
        False, with nothing written, if the code on disk no longer matches the code this process imported, if a
        figure is missing, if the section or its results cannot be pickled, or if the cache cannot be written (the
        report goes on either way).
    """
    if current_digest() != code_digest():
        return False
    figures = {}
    for block in getattr(section, "blocks", []):
        if block.get("kind") == "figure" and "file" in block:
            try:
                figures[block["file"]] = Path(out_dir, block["file"]).read_bytes()
            except OSError:
                return False
    try:
        blob = pickle.dumps(MemoEntry(section=section, results=results, merged=merged or {}, figures=figures,
                                      seconds=float(seconds)), protocol=pickle.HIGHEST_PROTOCOL)
    except Exception:  # noqa: BLE001 - any object that does not pickle (CasADi, closures): not stored
        return False
    path = memo_dir() / f"{key}.pkl"
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        _prune(path.parent.name)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-")
        with os.fdopen(fd, "wb") as fh:
            fh.write(hashlib.sha256(blob).digest())
            fh.write(blob)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        tmp = None
    except OSError:
        return False
    finally:
        if tmp is not None:  # failed or interrupted before the rename: leave no partial file
            try:
                os.unlink(tmp)
            except OSError:
                pass
    return True


def restore(entry: MemoEntry, out_dir: str) -> None:
    """Write the entry's figures into ``out_dir`` (the paths are relative, under ``figures/``)."""
    for rel, data in entry.figures.items():
        target = Path(out_dir, rel)
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
