"""build_report's second worker: the offloaded sections give the same report as a serial build.

The real sections take minutes; these stand-ins exercise the mechanism: order of work, results handed back to
the calling process (the findings read them), figures written by the worker into the same folder, and a
failure in the worker raised in the caller.
"""

from __future__ import annotations

import os

import pytest

import analysis.report.build as build
from analysis.config.params import load_config
from analysis.report import findings as report_findings
from analysis.report import sections as report_sections
from analysis.report.context import Section


def _section(key: str):
    def fn(ctx):
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(2, 2))
        ax.plot([0, 1], [0, len(key)])
        path = ctx.fig(fig, f"{key}.png")
        ctx.results[key] = dict(pid=os.getpid(), value=len(key) * 1.5)
        return Section(key=key, title=key.title(), blocks=[dict(kind="figure", src=path)], data=dict(n=len(key)))
    return fn


def _failing(ctx):
    raise RuntimeError("a section failed in the worker")


@pytest.fixture
def stand_ins(monkeypatch):
    steps = [("derivation", _section("derivation")), ("robustness", _section("robustness")),
             ("bifurcation", _section("bifurcation")), ("tables", _section("tables"))]
    monkeypatch.setattr(report_sections, "STEPS", steps)
    seen = {}

    def findings(ctx):
        seen.update({k: v["value"] for k, v in ctx.results.items()})
        seen["_worker"] = sorted(k for k, v in ctx.results.items() if v["pid"] != os.getpid())
        return Section(key="findings", title="Findings")

    monkeypatch.setattr(report_findings, "findings_section", findings)
    monkeypatch.setattr(build, "summary_section", lambda ctx, f: Section(key="summary", title="Summary"))
    return seen


def _build(tmp_path, name, parallel):
    out = tmp_path / name
    (out / "figures").mkdir(parents=True)
    rep = build.build_report({2: load_config(trailers=2)}, str(out), progress=False, parallel=parallel)
    return rep, out


def test_offloaded_sections_equal_the_serial_build(tmp_path, stand_ins):
    serial, out_s = _build(tmp_path, "serial", False)
    seen_serial = dict(stand_ins)
    assert seen_serial.pop("_worker") == []
    stand_ins.clear()
    par, out_p = _build(tmp_path, "parallel", True)
    assert stand_ins.pop("_worker") == sorted(build.OFFLOADED)  # built in the other process
    assert [s.key for s in par.sections] == [s.key for s in serial.sections]
    assert [(s.blocks, s.data) for s in par.sections] == [(s.blocks, s.data) for s in serial.sections]
    assert stand_ins == seen_serial and set(stand_ins) == {"derivation", "robustness", "bifurcation", "tables"}
    assert sorted(os.listdir(out_p / "figures")) == sorted(os.listdir(out_s / "figures"))
    assert set(par.meta["section_times_s"]) >= set(build.OFFLOADED)


def test_a_failure_in_the_worker_is_raised(tmp_path, stand_ins, monkeypatch):
    steps = [(k, _failing if k == "bifurcation" else fn) for k, fn in report_sections.STEPS]
    monkeypatch.setattr(report_sections, "STEPS", steps)
    with pytest.raises(RuntimeError, match="failed in the worker"):
        _build(tmp_path, "failing", True)
