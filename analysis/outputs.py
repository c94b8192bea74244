"""Safe outputs: every file the tool writes goes through a temporary sibling and a rename, and every
output option is checked before the computation that fills it.

Examples
--------
>>> import tempfile, os
>>> d = tempfile.mkdtemp()
>>> write_text_atomic(os.path.join(d, "a.toml"), "x = 1")
>>> sorted(os.listdir(d))
['a.toml']
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["jsonable", "prepare_figure_dir", "prepare_figure_file", "prepare_series_file", "write_series",
           "write_text_atomic"]


def write_text_atomic(path: str, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary sibling and a rename: never a half-written file."""
    import os
    import tempfile

    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".bsrvh-", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def prepare_figure_file(name: str | None, option: str = "--plot") -> None:
    """Check a figure file option before any computation: a name with a figure extension in a writable folder."""
    if name is None:
        return
    import os

    from analysis.errors import ConfigError
    from analysis.plotting import check_figure_name

    if not name.strip():
        raise ConfigError(f"{option} '': must name a file ending in .png, .pdf or .svg")
    check_figure_name(name, option)
    if os.path.isdir(name):
        raise ConfigError(f"{option} {name}: is a directory")
    parent = os.path.dirname(os.path.abspath(name))
    if not os.path.isdir(parent):
        raise ConfigError(f"{option} {name}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise ConfigError(f"{option} {name}: directory {parent} is not writable")


def prepare_figure_dir(name: str | None, option: str = "--figures") -> None:
    """Create a figure folder before any computation and prove it writable (uniquely named probe)."""
    if name is None:
        return
    import os
    import tempfile

    from analysis.errors import ConfigError

    if not name.strip():
        raise ConfigError(f"{option} '': must name a directory")
    try:
        os.makedirs(name, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=name, prefix=".bsrvh-probe-"):
            pass
    except OSError as exc:
        raise ConfigError(f"{option} {name}: cannot write there ({exc.strerror or exc})") from None


#: File types a time series may be written as.
SERIES_SUFFIXES = (".csv", ".npz")


def prepare_series_file(name: str | None, option: str = "--out") -> None:
    """Check a time-series output option before the run: ``.csv`` or ``.npz`` in a writable folder."""
    if name is None:
        return
    import os

    from analysis.errors import ConfigError

    if not name.strip() or not name.lower().endswith(SERIES_SUFFIXES):
        raise ConfigError(f"{option} {name!r}: must name a file ending in .csv or .npz")
    parent = os.path.dirname(os.path.abspath(name))
    if os.path.isdir(name) or not os.path.isdir(parent) or not os.access(parent, os.W_OK):
        raise ConfigError(f"{option} {name}: cannot write there (is the folder {parent} there and writable?)")


def write_series(path: str, columns: dict) -> None:
    """Write named equal-length columns as CSV (header = the names, units in them) or ``.npz``, atomically."""
    import io
    import os
    import tempfile

    import numpy as np

    if path.lower().endswith(".npz"):
        fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(path)), prefix=".bsrvh-", suffix=".npz")
        os.close(fd)
        try:
            np.savez_compressed(tmp, **{k: np.asarray(v) for k, v in columns.items()})
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)
        return
    buf = io.StringIO()
    data = np.column_stack([np.asarray(v, dtype=float) for v in columns.values()])
    np.savetxt(buf, data, delimiter=",", header=",".join(columns), comments="", fmt="%.17g")
    write_text_atomic(path, buf.getvalue())


def jsonable(x: Any) -> Any:
    """Plain JSON types; NaN/inf become ``None``, complex numbers ``[re, im]``, arrays lists."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(float(x)) else None
    if isinstance(x, (complex, np.complexfloating)):
        return [jsonable(x.real), jsonable(x.imag)]
    return x
