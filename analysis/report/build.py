"""``bsrvh report``: the stability report (HTML, Markdown and JSON) built from the result objects.

Every section is filled from a result object's ``to_dict()`` / ``plot()`` (or its fields): the
report formats, it does not recompute what a result object holds. A section whose module has not
landed says "not available in this build" instead of showing numbers. Sections, in order:

configuration; derivation summary (:mod:`derivations.summary`, LaTeX); Table 2 and Table 3 beside the
paper (:mod:`analysis.studies.reproduce`); equilibria; linearisation and Hurwitz (Eq. 23 against the full
chain); margins; ultimate bounds and saturation (:mod:`analysis.bounds.trajectory`); region of attraction
(:mod:`analysis.roa.estimate`); CasADi validation (:mod:`analysis.roa.casadi_check`); findings
(:mod:`analysis.report.findings`).

The N = 3 region of attraction and CasADi check run in one worker process from the start (building
the N = 3 CasADi loop alone takes most of a minute), the rest in the calling process.

Examples
--------
>>> sec = Section("demo", "Demo")
>>> sec.text("hello").to_dict()["blocks"][0]
{'kind': 'text', 'text': 'hello'}
>>> unavailable("x", "X", "analysis.nothing").available
False
"""

from __future__ import annotations

import importlib
import math
import os
import time
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass, field
from importlib import resources
from multiprocessing import get_context
from typing import Any, Callable

import numpy as np

from analysis.config.params import Config, config_reference, load_config

from analysis.errors import ConfigError

__all__ = ["Report", "Section", "build_report", "jsonable", "optional_module", "unavailable"]

#: Settings of the region-of-attraction runs in the report (smaller than ``bsrvh roa``'s defaults).
ROA_SETTINGS = dict(grid=15, samples=120, starts=8, verify_samples=8000, seed=0)
#: Names of the two reference-point rules, keyed by ``run.interpolate_reference``.
REFERENCE_RULES = {False: "nearest-sample reference", True: "interpolated reference pose"}
#: The paper's Table 1 is the N = 2 default; the N = 3 default carries the tuned gains (issue #8).
CARRIED_OVER_N3 = "carried_over_n3.toml"


@dataclass
class Section:
    """One report section: ordered display blocks plus the JSON ``data`` behind them."""

    key: str
    title: str
    available: bool = True
    note: str = ""
    blocks: list = field(default_factory=list)
    data: dict = field(default_factory=dict)

    def text(self, text: str) -> "Section":
        self.blocks.append(dict(kind="text", text=text))
        return self

    def pre(self, text: str) -> "Section":
        self.blocks.append(dict(kind="pre", text=text))
        return self

    def table(self, headers: list, rows: list, caption: str = "") -> "Section":
        self.blocks.append(dict(kind="table", headers=[str(h) for h in headers],
                                rows=[[str(c) for c in r] for r in rows], caption=caption))
        return self

    def equations(self, title: str, eqs: list, open_: bool = True) -> "Section":
        self.blocks.append(dict(kind="equations", title=title, items=[e.to_dict() for e in eqs], open=open_))
        return self

    def figure(self, file: str, caption: str) -> "Section":
        self.blocks.append(dict(kind="figure", file=file, caption=caption))
        return self

    def to_dict(self) -> dict:
        return dict(key=self.key, title=self.title, available=self.available, note=self.note,
                    blocks=self.blocks, data=jsonable(self.data))


def unavailable(key: str, title: str, what: str) -> Section:
    """A section whose module is missing: it says so and shows no numbers."""
    return Section(key, title, available=False, note=f"not available in this build ({what} has not landed)")


@dataclass
class Report:
    """All sections plus run metadata (wall times in s)."""

    sections: list
    meta: dict

    def to_dict(self) -> dict:
        return dict(meta=jsonable(self.meta), sections=[s.to_dict() for s in self.sections])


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


def optional_module(name: str):
    """Import ``name`` if it exists in this build, else ``None`` (other import errors propagate)."""
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name and (name == exc.name or name.startswith(exc.name + ".")):
            return None
        raise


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


# ----------------------------------------------------------------------------- context


class Context:
    """Configurations, output directory and the result objects shared between sections."""

    def __init__(self, cfgs: dict, out_dir: str, progress: Callable[[str], None]):
        self.cfgs = cfgs
        self.out_dir = out_dir
        self.fig_dir = os.path.join(out_dir, "figures")
        self.progress = progress
        self.results: dict = {}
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


def _carried_over_n3() -> Config:
    path = resources.files("analysis.config.data").joinpath(CARRIED_OVER_N3)
    return load_config(str(path), 3)


def _worker_n3(cfg: Config, roa: bool, casadi: bool) -> dict:
    """The N = 3 heavy part (ROA straight and CasADi checks), run in a separate process."""
    out: dict = {}
    if roa:
        from analysis.roa.estimate import estimate_roa

        s = ROA_SETTINGS
        out["roa"] = {"straight": estimate_roa(cfg, "straight", grid=s["grid"], samples=s["samples"], seed=s["seed"],
                                               progress=False, starts=s["starts"], verify_samples=s["verify_samples"])}
    if casadi:
        from analysis.roa.casadi_check import validate

        out["validate"] = validate(cfg)
    return out


# ----------------------------------------------------------------------------- build


def resolve_configs(config_path: str | None) -> dict:
    """``{N: Config}``: the embedded N = 2 and N = 3 defaults, the one of ``--config``'s N replaced by it."""
    cfgs = {2: load_config(trailers=2), 3: load_config(trailers=3)}
    if config_path is not None:
        user = load_config(config_path)
        if user.N in cfgs:
            cfgs[user.N] = user
        else:
            cfgs = {user.N: user}
    return cfgs


def check_out_dir(out_dir: str) -> None:
    """Create ``out_dir/figures`` or raise a one-line :class:`ConfigError`."""
    try:
        os.makedirs(os.path.join(out_dir, "figures"), exist_ok=True)
        probe = os.path.join(out_dir, ".write-test")
        with open(probe, "w", encoding="utf-8") as fh:
            fh.write("")
        os.remove(probe)
    except OSError as exc:
        raise ConfigError(f"--out {out_dir}: cannot write there ({exc.strerror or exc})") from None


def build_report(cfgs: dict, out_dir: str, progress: bool = True, parallel: bool = True) -> Report:
    """Build every section for the configurations ``{N: Config}``, writing figures into ``out_dir/figures``.

    Parameters
    ----------
    cfgs : dict
        ``{N: Config}`` (see :func:`resolve_configs`).
    out_dir : str
        Output directory (must exist and be writable; :func:`check_out_dir`).
    progress : bool
        Show a tqdm bar on stderr.
    parallel : bool
        Run the N = 3 region of attraction and CasADi checks in a worker process.
    """
    from tqdm import tqdm

    from analysis.report import findings as report_findings
    from analysis.report import sections as report_sections

    t0 = time.perf_counter()
    steps = report_sections.STEPS
    bar = tqdm(total=len(steps) + 1, desc="bsrvh report", unit="section", disable=not progress, leave=True)
    ctx = Context(cfgs, out_dir, lambda s: bar.set_postfix_str(s, refresh=True))
    pool = None
    if parallel and 3 in cfgs and (optional_module("analysis.roa.estimate") or optional_module("analysis.roa.casadi_check")):
        pool = ProcessPoolExecutor(max_workers=1, mp_context=get_context("fork"))
        ctx.worker = pool.submit(_worker_n3, cfgs[3], optional_module("analysis.roa.estimate") is not None,
                                 optional_module("analysis.roa.casadi_check") is not None)
    sections, times = [], {}
    try:
        for key, fn in steps:
            t1 = time.perf_counter()
            ctx.progress(key)
            sections.append(fn(ctx))
            times[key] = round(time.perf_counter() - t1, 2)
            bar.update(1)
        t1 = time.perf_counter()
        ctx.progress("findings")
        sections.append(report_findings.findings_section(ctx))
        times["findings"] = round(time.perf_counter() - t1, 2)
        bar.update(1)
        order = {k: i for i, k in enumerate([*report_sections.DISPLAY, "findings"])}
        sections.sort(key=lambda sec: order.get(sec.key, len(order)))
    finally:
        bar.close()
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)
    meta = dict(trailers=sorted(cfgs), section_times_s=times, build_time_s=round(time.perf_counter() - t0, 2),
                configs={str(n): c.to_dict() for n, c in cfgs.items()}, commit=_commit())
    return Report(sections=sections, meta=meta)


def _commit() -> str | None:
    """The git commit of the working tree, if there is one (for provenance only)."""
    import subprocess

    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=5,
                             cwd=os.path.dirname(os.path.abspath(__file__)))
        return out.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def config_section(ctx: Context) -> Section:
    """Every configuration key with its unit, allowed range and the value for each N."""
    sec = Section("configuration", "Configuration")
    ns = sorted(ctx.cfgs)
    vals = {n: ctx.cfgs[n].to_dict() for n in ns}
    rows = []
    for ref in config_reference():
        sec_name, key = ref["key"].split(".", 1)
        rows.append([ref["key"], ref["unit"], *[fmt(vals[n][sec_name][key]) for n in ns], ref["meaning"]])
    sec.text("Embedded defaults: N = 2 is the paper's Table 1 with the Section 3.3 gains; N = 3 is Section 4.4 "
             "(L_3 = 2.5 m, v0 = -0.25 m/s) with gains found by `bsrvh tune`, because the paper gives none for "
             "N = 3 (see the Table 3 section and docs/three_trailers.md). Keys: docs/user_guide.md.")
    sec.table(["key", "unit", *[f"N = {n}" for n in ns], "meaning"], rows)
    sec.data = {str(n): vals[n] for n in ns}
    return sec
