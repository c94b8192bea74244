"""``bsrvh report``: the stability report (HTML, Markdown and JSON) built from the result objects.

Every section is filled from a result object's ``to_dict()`` / ``plot()`` (or its fields): the
report formats, it does not recompute what a result object holds. Sections, in order:

summary (:mod:`analysis.report.summary`: verdicts, key figures, the setup against the paper's; built last);
configuration; derivation summary (:mod:`derivations.summary`, LaTeX); Table 2 and Table 3 beside the
paper (:mod:`analysis.studies.reproduce`); equilibria; linearisation and Hurwitz (Eq. 23 against the full
chain); margins; ultimate bounds and saturation (:mod:`analysis.bounds.trajectory`); region of attraction
(:mod:`analysis.roa.estimate`); the robust variant and robustness; the nonlinear dynamics
(:mod:`analysis.report.bifurcation`); CasADi validation (:mod:`analysis.roa.casadi_check`); findings
(:mod:`analysis.report.findings`). The section builders are in :mod:`analysis.report.sections`, the
shared types in :mod:`analysis.report.context`.

The N = 3 region of attraction and CasADi check run in one worker process from the start (building
the N = 3 CasADi loop alone takes most of a minute). The two longest sections that read nothing from the others,
:data:`OFFLOADED`, run in a second worker process; the rest run in the calling process. ``parallel=False``
(``--serial``) builds everything in the calling process, in the same order and with the same results.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from contextlib import contextmanager
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

from analysis.config.provenance import package_provenance, provenance
from analysis.config.params import Config, load_config
from analysis.errors import ConfigError
from analysis.report import findings as report_findings
from analysis.report import memo as report_memo
from analysis.report import sections as report_sections
from analysis.report.context import ROA_SETTINGS, Context, Report, estimate_roa
from analysis.report.summary import summary_section

__all__ = ["OUTPUTS", "ROA_SETTINGS", "build_report", "check_out_dir", "resolve_configs", "staged_output"]


def _worker_n3(cfg: Config) -> dict:
    """The N = 3 heavy part (region of attraction on the straight path, CasADi checks), run in a separate process."""
    from analysis.roa.casadi_check import validate

    return dict(roa={"straight": estimate_roa(cfg, "straight")}, validate=validate(cfg))


#: Sections built in the second worker (``parallel``): the two longest, which read nothing from other sections
#: (measured on a loaded machine: bifurcation 215 s and robustness 153 s of a 727 s build).
OFFLOADED = ("robustness", "bifurcation")


def _worker_sections(cfgs: dict, out_dir: str, keys: tuple) -> dict:
    """Build the sections ``keys`` in a worker process: ``{key: (Section, ctx.results[key] or None, seconds,
    proofs cut short on their wall-time limit)}``.

    The figures go to the same folder as the calling process's; the result data go back with the section.
    """
    from analysis.roa.interval import certify

    ctx = Context(cfgs, out_dir, lambda s: None)
    out = {}
    for key, fn in report_sections.STEPS:
        if key in keys:
            t, stops = time.perf_counter(), certify.TIME_STOPS
            sec = fn(ctx)
            out[key] = (sec, ctx.results.get(key), round(time.perf_counter() - t, 2), certify.TIME_STOPS - stops)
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


#: What the report writes into its output folder (and only these are replaced on a rerun).
OUTPUTS = ("figures", "report.html", "report.md", "report.json")


def check_out_dir(out_dir: str) -> None:
    """Create ``out_dir`` and prove it writable with a uniquely named temporary file, or raise a one-line error.

    The probe never takes a fixed name, so a user file in ``out_dir`` is never touched.
    """
    from analysis.outputs import prepare_figure_dir

    if not str(out_dir).strip():
        raise ConfigError("--out '': must name a directory (default: report)")
    prepare_figure_dir(out_dir, "--out")


@contextmanager
def staged_output(out_dir: str):
    """Build the report in a temporary sibling folder; on success move its outputs into ``out_dir``.

    An interrupted or failed build leaves ``out_dir`` as it was (the staging folder is removed), so a
    previous report is never mixed with new figures. On success only :data:`OUTPUTS` are replaced;
    any other file in ``out_dir`` is left alone. Yields the staging folder.
    """
    check_out_dir(out_dir)
    stage = tempfile.mkdtemp(dir=out_dir, prefix=".bsrvh-report-")
    os.makedirs(os.path.join(stage, "figures"))
    try:
        yield stage
        old = os.path.join(stage, ".previous-figures")
        target = os.path.join(out_dir, "figures")
        if os.path.isdir(target):
            os.replace(target, old)
        os.replace(os.path.join(stage, "figures"), target)
        for name in OUTPUTS[1:]:
            os.replace(os.path.join(stage, name), os.path.join(out_dir, name))
    finally:
        shutil.rmtree(stage, ignore_errors=True)


#: Sections that read the N = 3 worker's result.
WORKER_N3_SECTIONS = ("equilibria", "roa", "casadi")


def build_report(cfgs: dict, out_dir: str, progress: bool = True, parallel: bool = True,
                 config_path: str | None = None, memo: bool = True) -> Report:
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
        Run the N = 3 region of attraction and CasADi checks, and the :data:`OFFLOADED` sections, in two worker
        processes (module docstring).
    config_path : str, optional
        The ``--config`` file the configurations came from (named, hashed and diffed in the report).
    memo : bool
        Reuse the sections stored by an earlier build of the same code and configurations (False:
        ``--recompute``, build every section). Either way the sections built now are stored
        (:mod:`analysis.report.memo`); ``BSRVH_REPORT_MEMO=0`` neither reads nor writes. The findings and the
        summary are always rebuilt.
    """
    from tqdm import tqdm

    t0 = time.perf_counter()
    steps = report_sections.STEPS
    bar = tqdm(total=len(steps) + 1, desc="bsrvh report", unit="section", disable=not progress, leave=True)
    ctx = Context(cfgs, out_dir, lambda s: bar.set_postfix_str(s, refresh=True))
    user_n = load_config(config_path).N if config_path is not None else None  # the file is read once
    ctx.provenance = {n: provenance(c, config_path if n == user_n else None) for n, c in cfgs.items()}
    from analysis.roa.interval import certify

    storing = report_memo.enabled()
    keys = ({key: report_memo.section_key(key, cfgs, report_memo.code_digest(), ctx.provenance) for key, _ in steps}
            if storing else {})
    hits = ({k: e for k, e in ((k, report_memo.load(v)) for k, v in keys.items()) if e is not None}
            if memo and storing else {})
    tainted = False  # a proof cut short by its wall-time limit: this and every later section are not stored
    pool, offloaded = None, None
    todo_offloaded = tuple(k for k in OFFLOADED if k not in hits)
    if parallel:
        pool = ProcessPoolExecutor(max_workers=2, mp_context=get_context("fork"))
        if 3 in cfgs and any(k not in hits for k in WORKER_N3_SECTIONS):
            ctx.worker = pool.submit(_worker_n3, cfgs[3])
        if todo_offloaded:
            offloaded = pool.submit(_worker_sections, cfgs, out_dir, todo_offloaded)
    sections, times, completed, reused = [], {}, False, []
    try:
        for key, fn in steps:
            if offloaded is not None and key in todo_offloaded:
                continue  # collected below, after the calling process's own sections
            t1 = time.perf_counter()
            ctx.progress(key)
            if key in hits:
                report_memo.restore(hits[key], out_dir)
                sections.append(hits[key].section)
                hits[key].apply(ctx.results)
                reused.append(key)
                times[key] = hits[key].seconds  # the build time when it was computed
            else:
                before, stops = report_memo.snapshot(ctx.results), certify.TIME_STOPS
                sections.append(fn(ctx))
                times[key] = round(time.perf_counter() - t1, 2)
                tainted = tainted or certify.TIME_STOPS > stops or not report_memo.reproducible(sections[-1].data)
                if storing and not tainted:  # with what it added to ctx.results (later sections read it)
                    new, merged = report_memo.changes(before, ctx.results)
                    report_memo.store(keys[key], sections[-1], new, out_dir, merged, times[key])
            bar.update(1)
        if offloaded is not None:
            ctx.progress("waiting for " + ", ".join(todo_offloaded))
            for key, (sec, data, seconds, stops) in offloaded.result().items():
                sections.append(sec)
                if data is not None:
                    ctx.results[key] = data
                if storing and not tainted and not stops and report_memo.reproducible(sec.data):  # read no other
                    report_memo.store(keys[key], sec, {} if data is None else {key: data}, out_dir, None, seconds)
                times[key] = seconds  # the section's own build time, in the worker
                bar.update(1)
        t1 = time.perf_counter()
        ctx.progress("findings")
        sections.append(report_findings.findings_section(ctx))
        sections.append(summary_section(ctx, sections[-1]))
        times["findings"] = round(time.perf_counter() - t1, 2)
        bar.update(1)
        order = {k: i for i, k in enumerate(["summary", *report_sections.DISPLAY, "findings"])}
        sections.sort(key=lambda sec: order.get(sec.key, len(order)))
        completed = True
    finally:
        bar.close()
        if pool is not None:
            if not completed:  # interrupted or failed: stop the workers now, not at the interpreter's exit
                for proc in list((getattr(pool, "_processes", None) or {}).values()):  # public from Python 3.14
                    proc.terminate()
            pool.shutdown(wait=False, cancel_futures=True)
    meta = dict(trailers=sorted(cfgs), section_times_s=times, build_time_s=round(time.perf_counter() - t0, 2),
                sections_reused=reused,
                configs={str(n): c.to_dict() for n, c in cfgs.items()},
                provenance={str(n): p for n, p in ctx.provenance.items()}, **package_provenance())
    return Report(sections=sections, meta=meta)
