"""Types and helpers shared by the report's builder, sections, findings and writers.

This module imports none of :mod:`analysis.report.build`, :mod:`analysis.report.sections` or
:mod:`analysis.report.findings`; they all import from it.

Examples
--------
>>> sec = Section("demo", "Demo")
>>> sec.text("hello").to_dict()["blocks"][0]
{'kind': 'text', 'text': 'hello'}
>>> omitted("x", "X", "nothing to show for N = 4").available
False
>>> eig_text([[-1.0, 2.0], [-1.0, -2.0], [-3.0, 0.0]])
'-1 ± 2j, -3'
>>> interval_text(0.9220711, None)
'0.9221 (-0.70 dB) … >1000'
"""

from __future__ import annotations

import math
import os
from concurrent.futures import Future
from dataclasses import dataclass, field
from importlib import resources
from typing import Any, Callable

import numpy as np

from analysis.config.methods import ROASettings
from analysis.config.params import Config, load_config
from analysis.outputs import jsonable

__all__ = ["CARRIED_OVER_LABEL", "CARRIED_OVER_N3", "CURVED", "Context", "GAIN_SCAN", "REFERENCE_RULES", "ROA_SETTINGS", "Report",
           "Section", "carried_over_n3", "eig_text", "estimate_roa", "fmt", "interval_text", "jsonable",
           "linear_cases", "omitted"]

#: Settings of the region-of-attraction runs in the report (smaller than ``bsrvh roa``'s defaults; the other
#: fields are :class:`~analysis.config.methods.ROASettings`' defaults).
ROA_SETTINGS = ROASettings(grid=15, samples=120, starts=8, verify_samples=8000, seed=0)
#: Names of the two reference-point rules, keyed by ``run.interpolate_reference``.
REFERENCE_RULES = {False: "nearest-sample reference", True: "interpolated reference pose"}
#: The paper's Table 1 is the N = 2 default; the N = 3 default carries tuned gains. This file holds
#: the N = 3 configuration with the N = 2 gains carried over stage by stage instead.
CARRIED_OVER_N3 = "carried_over_n3.toml"
#: Case label of the N = 3 chain with the N = 2 gains carried over (see :func:`linear_cases`).
CARRIED_OVER_LABEL = "N = 3 (N = 2 gains carried over)"
#: The curved built-in paths (Table 2 and Table 3 rows).
CURVED = ("s-curve", "circular", "figure-eight")
#: Loop-gain factors scanned by :func:`analysis.linear.margins.exact_gain_interval`.
GAIN_SCAN = (1e-3, 1e3)


@dataclass
class Section:
    """One report section: ordered display blocks plus the JSON ``data`` behind them.

    Attributes
    ----------
    key : str
        Anchor and JSON key of the section.
    title : str
        Heading.
    available : bool
        False for a section with nothing to show for the configurations given (see :func:`omitted`).
    note : str
        Why the section is empty (shown instead of its content).
    blocks : list
        Display blocks (``dict`` with ``kind`` text / pre / table / equations / figure).
    data : dict
        The numbers behind the blocks, written to ``report.json``.
    """

    key: str
    title: str
    available: bool = True
    note: str = ""
    blocks: list = field(default_factory=list)
    data: dict = field(default_factory=dict)

    def text(self, text: str) -> "Section":
        """Append a paragraph (backticks mark code)."""
        self.blocks.append(dict(kind="text", text=text))
        return self

    def pre(self, text: str) -> "Section":
        """Append preformatted text."""
        self.blocks.append(dict(kind="pre", text=text))
        return self

    def table(self, headers: list, rows: list, caption: str = "") -> "Section":
        """Append a table; every cell is converted with ``str``."""
        self.blocks.append(dict(kind="table", headers=[str(h) for h in headers],
                                rows=[[str(c) for c in r] for r in rows], caption=caption))
        return self

    def equations(self, title: str, eqs: list, open_: bool = True) -> "Section":
        """Append a collapsible list of :class:`derivations.summary.Equation` objects."""
        self.blocks.append(dict(kind="equations", title=title, items=[e.to_dict() for e in eqs], open=open_))
        return self

    def figure(self, file: str, caption: str) -> "Section":
        """Append a figure (``file`` relative to the output directory)."""
        self.blocks.append(dict(kind="figure", file=file, caption=caption))
        return self

    def to_dict(self) -> dict:
        """Plain-JSON form (see :func:`jsonable`)."""
        return dict(key=self.key, title=self.title, available=self.available, note=self.note,
                    blocks=self.blocks, data=jsonable(self.data))


def omitted(key: str, title: str, reason: str) -> Section:
    """A section with nothing to show for the configurations given; ``reason`` says why.

    Parameters
    ----------
    key, title : str
        As for :class:`Section`.
    reason : str
        One sentence, shown in place of the content.
    """
    return Section(key, title, available=False, note=reason)


@dataclass
class Report:
    """All sections plus run metadata (wall times in s)."""

    sections: list
    meta: dict

    def to_dict(self) -> dict:
        """Plain-JSON form: ``meta`` and the sections' dicts."""
        return dict(meta=jsonable(self.meta), sections=[s.to_dict() for s in self.sections])


def fmt(x: Any, digits: int = 4) -> str:
    """Compact number formatting for tables (``-`` for None)."""
    if x is None:
        return "-"
    if isinstance(x, (list, tuple)):
        return ", ".join(fmt(v, digits) for v in x)
    if isinstance(x, (complex, np.complexfloating)):
        return f"{x.real:.{digits}g} {'+' if x.imag >= 0 else '-'} {abs(x.imag):.{digits}g}j"
    if isinstance(x, (float, np.floating)):
        return f"{x:.{digits}g}"
    return str(x)


def length_text(x_m: float | None, unit: bool = False) -> str:
    """A length given in m, for tables: ``-`` for None or non-finite; otherwise millimetres to 3 significant
    figures (whole millimetres from 1 m up). ``unit=True`` appends the unit and switches to metres from 1 m up.

    Examples
    --------
    >>> length_text(0.000934), length_text(1.7283), length_text(0.0225, unit=True), length_text(1.7283, unit=True)
    ('0.934', '1728', '22.5 mm', '1.73 m')
    """
    if x_m is None or not math.isfinite(x_m):
        return "-"
    if unit:
        return f"{x_m:.3g} m" if abs(x_m) >= 1.0 else f"{1e3 * x_m:.3g} mm"
    return f"{1e3 * x_m:.3g}" if abs(x_m) < 1.0 else f"{1e3 * x_m:.0f}"


def interval_text(lo: float | None, hi: float | None, digits: int = 4) -> str:
    """A loop-gain interval ``lo … hi``; an open end (``None``) shows as beyond the scanned range."""
    k_min, k_max = GAIN_SCAN
    from analysis.linear.margins import gain_db

    db = lambda k: f" ({gain_db(k):+.2f} dB)" if k > 0 and math.isfinite(k) else ""  # noqa: E731
    low = fmt(lo, digits) + db(lo) if lo is not None else f"<{k_min:g}"
    high = fmt(hi, digits) + db(hi) if hi is not None else f">{k_max:g}"
    return f"{low} … {high}"


def eig_text(pairs: list, digits: int = 4) -> str:
    """``[[re, im], ...]`` (or complex) as ``a +- bj`` text, conjugate pairs merged."""
    vals = [complex(*p) if isinstance(p, (list, tuple)) else complex(p) for p in pairs]
    out, seen = [], set()
    for k, z in enumerate(vals):
        if k in seen:
            continue
        if abs(z.imag) > 1e-12:
            mate = next((m for m in range(k + 1, len(vals)) if m not in seen and abs(vals[m] - z.conjugate()) < 1e-9), None)
            if mate is not None:
                seen.add(mate)
                out.append(f"{z.real:.{digits}g} ± {abs(z.imag):.{digits}g}j")
                continue
        out.append(fmt(z, digits) if abs(z.imag) > 1e-12 else f"{z.real:.{digits}g}")
    return ", ".join(out)


def carried_over_n3() -> Config:
    """The N = 3 configuration with the N = 2 gains carried over stage by stage."""
    path = resources.files("analysis.config.data").joinpath(CARRIED_OVER_N3)
    return load_config(str(path), 3)


def linear_cases(cfgs: dict) -> list[tuple[str, Config]]:
    """``(label, Config)`` of the linear analysis: each configured N, plus the N = 2 gains carried over to N = 3.

    Parameters
    ----------
    cfgs : dict
        ``{N: Config}`` of the report.
    """
    cases = [(f"N = {n}" + (" (embedded, tuned)" if n == 3 else " (paper gains)"), cfgs[n]) for n in sorted(cfgs)]
    if 3 in cfgs:
        cases.append((CARRIED_OVER_LABEL, carried_over_n3()))
    return cases


def estimate_roa(cfg: Config, equilibrium: str):
    """Region-of-attraction estimate of ``cfg`` at ``equilibrium`` with the report's :data:`ROA_SETTINGS`."""
    from analysis.roa.estimate import estimate_roa as _estimate

    return _estimate(cfg, equilibrium, settings=ROA_SETTINGS, progress=False)


class Context:
    """Configurations, output directory and the result objects shared between sections.

    Parameters
    ----------
    cfgs : dict
        ``{N: Config}``.
    out_dir : str
        Output directory; figures go to ``out_dir/figures``.
    progress : callable
        Called with a short status text.

    Attributes
    ----------
    results : dict
        Result objects stored by the sections (the findings read them).
    worker : concurrent.futures.Future or None
        The N = 3 region of attraction and CasADi check, run in a worker process.
    """

    def __init__(self, cfgs: dict, out_dir: str, progress: Callable[[str], None]):
        self.cfgs = cfgs
        self.out_dir = out_dir
        self.fig_dir = os.path.join(out_dir, "figures")
        self.progress = progress
        self.results: dict = {}
        self.provenance: dict = {}  # {N: analysis.config.provenance.provenance(...)}
        self.worker: Future | None = None

    def fig(self, fig_or_path, name: str) -> str:
        """Save a matplotlib figure (or adopt a written file) as ``figures/<name>``; returns the relative path."""
        from analysis.plotting import savefig

        target = os.path.join(self.fig_dir, name)
        if isinstance(fig_or_path, str):
            if os.path.abspath(fig_or_path) != os.path.abspath(target):
                os.replace(fig_or_path, target)
        else:
            savefig(fig_or_path, target)
        return f"figures/{name}"
