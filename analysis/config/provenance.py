"""Where a configuration came from: its file and hash, every value that differs from the embedded default,
and the package version and commit, for reports and JSON outputs.

Examples
--------
>>> from analysis.config.params import load_config
>>> p = provenance(load_config())
>>> p["source"], p["differs_from_default"], p["paper_setup"]
('embedded default', {}, True)
"""

from __future__ import annotations

import hashlib
import os
import subprocess
from typing import Any

from analysis.config.params import Config, load_config

__all__ = ["package_provenance", "provenance"]


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}.{k}" if prefix else k
        out.update(_flat(v, key) if isinstance(v, dict) else {key: v})
    return out


def provenance(cfg: Config, path: str | None = None) -> dict[str, Any]:
    """Source, SHA-256 of the file, and ``{key: {"value", "default"}}`` for every value unlike the default.

    ``paper_setup`` is true only for the embedded N = 2 default (the paper's Table 1 and Section 3.3);
    the embedded N = 3 default carries our tuned gains (the paper gives none).
    """
    try:
        default = load_config(trailers=cfg.N)
    except Exception:  # noqa: BLE001 - no embedded default for this N: everything is the user's
        default = None
    diffs: dict = {}
    if default is not None:
        a, b = _flat(cfg.to_dict()), _flat(default.to_dict())
        diffs = {k: dict(value=a[k], default=b[k]) for k in a if a[k] != b.get(k)}
    out: dict[str, Any] = dict(source="embedded default" if path is None else os.path.abspath(path), sha256=None,
                               differs_from_default=diffs, paper_setup=cfg.N == 2 and default is not None and not diffs)
    if path is not None:
        with open(path, "rb") as fh:
            out["sha256"] = hashlib.sha256(fh.read()).hexdigest()
    return out


def package_provenance() -> dict[str, Any]:
    """``{"version", "commit"}``: the package version and the git commit, or how it was installed."""
    from analysis import __version__

    here = os.path.dirname(os.path.abspath(__file__))
    commit = None
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=5,
                             cwd=here)
        commit = out.stdout.strip() or None
        if commit:
            dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                                   text=True, timeout=5, cwd=here).stdout.strip()
            commit += " (with uncommitted changes)" if dirty else ""
    except (OSError, subprocess.SubprocessError):
        commit = None
    return dict(version=__version__, commit=commit or "installed package (no git checkout)")
