"""The report's section memo (analysis.report.memo): an unchanged section is reused with its figures and results;
any change of code, configuration or section gives another key; what cannot be reproduced is not stored."""

from __future__ import annotations

import os

import pytest

import analysis.report.build as build
from analysis.config.params import load_config
from analysis.report import findings as report_findings
from analysis.report import memo
from analysis.report import sections as report_sections
from analysis.report.context import Section


@pytest.fixture
def private_memo(monkeypatch, tmp_path):
    """The memo on, in a folder of this test's own."""
    monkeypatch.setenv("BSRVH_REPORT_MEMO", "1")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    return tmp_path / "cache" / "bsrvh" / "report"


def test_keys_change_with_section_configuration_and_code():
    cfgs = {2: load_config()}
    k = memo.section_key("roa", cfgs, "digest")
    assert k == memo.section_key("roa", {2: load_config()}, "digest")  # the same inputs: the same key
    assert k != memo.section_key("margins", cfgs, "digest")
    assert k != memo.section_key("roa", cfgs, "other code")
    tuned = {2: load_config().with_overrides({"bsrvh": {"K_head": 1.0000001}})}
    assert k != memo.section_key("roa", tuned, "digest")
    assert k != memo.section_key("roa", {**cfgs, 3: load_config(trailers=3)}, "digest")


def test_code_digest_covers_every_package_file(monkeypatch, tmp_path):
    """A copy of the tree with one byte changed in a data file has another digest (the check can fail: a digest of
    the .py files alone would not see it)."""
    import shutil
    from pathlib import Path

    root = Path(memo.__file__).resolve().parents[2]
    for pkg in ("analysis", "derivations"):
        shutil.copytree(root / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    fake = tmp_path / "analysis" / "report" / "memo.py"
    monkeypatch.setattr(memo, "__file__", str(fake))
    memo.code_digest.cache_clear()
    try:
        before = memo.code_digest()
        toml = tmp_path / "analysis" / "data" / "robust_n2.toml"
        toml.write_bytes(toml.read_bytes() + b"\n")
        memo.code_digest.cache_clear()
        assert memo.code_digest() != before
    finally:
        monkeypatch.undo()
        memo.code_digest.cache_clear()


def test_changes_are_what_a_section_added():
    shared, kept = {"a": 1}, {"x": 0}
    results = {"shared": shared, "kept": kept, "old": 1}
    before = memo.snapshot(results)
    shared["b"] = 2  # added in place
    results["old"] = 3  # replaced
    results["new"] = [4]  # created
    new, merged = memo.changes(before, results)
    assert new == {"old": 3, "new": [4]} and merged == {"shared": {"b": 2}}
    target = {"shared": {"a": 1}, "kept": {"x": 0}, "old": 1}
    memo.MemoEntry(section=None, results=new, merged=merged).apply(target)
    assert target == results


def test_store_and_load_round_trip(private_memo, tmp_path):
    (tmp_path / "out" / "figures").mkdir(parents=True)
    (tmp_path / "out" / "figures" / "a.png").write_bytes(b"\x89PNG fake")
    sec = Section("a", "A").text("hello").figure("figures/a.png", "a figure")
    assert memo.store("v1/k1", sec, {"a": {"x": 1.5}}, str(tmp_path / "out"))
    e = memo.load("v1/k1")
    assert e.section == sec and e.results == {"a": {"x": 1.5}}
    memo.restore(e, str(tmp_path / "new"))
    assert (tmp_path / "new" / "figures" / "a.png").read_bytes() == b"\x89PNG fake"
    assert memo.load("v1/absent") is None
    (private_memo / "v1" / "broken.pkl").write_bytes(b"not a pickle")
    assert memo.load("v1/broken") is None
    assert memo.store("v2/k1", sec, {}, str(tmp_path / "out"))  # another code version: the old one is removed
    assert memo.load("v1/k1") is None and sorted(os.listdir(private_memo)) == ["v2"]


def test_what_cannot_be_reproduced_or_pickled_is_not_stored(private_memo, tmp_path):
    out = str(tmp_path)
    timed = Section("roa", "R", data={"proofs": [{"budget": {"stopped_by": "time", "reproducible": False}}]})
    assert not memo.store("v/k2", timed, {}, out) and memo.load("v/k2") is None
    counted = Section("roa", "R", data={"proofs": [{"budget": {"stopped_by": "boxes", "reproducible": True}}]})
    assert memo.store("v/k3", counted, {}, out)
    assert not memo.store("v/k4", Section("x", "X"), {"f": lambda: 0}, out)  # a closure does not pickle
    assert not memo.store("v/k5", Section("x", "X").figure("figures/missing.png", ""), {}, out)


def _stand_in(key: str, calls: list):
    def fn(ctx):
        import matplotlib.pyplot as plt

        calls.append(key)
        fig, ax = plt.subplots(figsize=(2, 2))
        ax.plot([0, 1], [0, len(key)])
        path = ctx.fig(fig, f"{key}.png")
        prior = sum(v["value"] for k, v in ctx.results.items() if k != "shared")  # later sections read earlier ones
        ctx.results[key] = dict(value=len(key) + prior)
        ctx.results.setdefault("shared", {})[key] = prior  # a dictionary every section adds to, in place
        return Section(key=key, title=key.title(), data=dict(n=len(key))).figure(path, key)
    return fn


def test_a_second_identical_build_reuses_every_section(private_memo, tmp_path, monkeypatch):
    calls: list = []
    steps = [(k, _stand_in(k, calls)) for k in ("derivation", "robustness", "tables")]
    monkeypatch.setattr(report_sections, "STEPS", steps)
    seen = []
    monkeypatch.setattr(report_findings, "findings_section",
                        lambda ctx: seen.append(dict(ctx.results)) or Section("findings", "Findings"))
    monkeypatch.setattr(build, "summary_section", lambda ctx, f: Section("summary", "Summary"))

    def run(name, **kw):
        out = tmp_path / name
        (out / "figures").mkdir(parents=True)
        return build.build_report({2: load_config()}, str(out), progress=False, parallel=False, **kw), out

    first, out1 = run("first")
    assert calls == ["derivation", "robustness", "tables"] and first.meta["sections_reused"] == []
    second, out2 = run("second")
    assert calls == ["derivation", "robustness", "tables"]  # nothing rebuilt
    assert second.meta["sections_reused"] == ["derivation", "robustness", "tables"]
    assert [(s.key, s.blocks, s.data) for s in second.sections] == [(s.key, s.blocks, s.data) for s in first.sections]
    assert seen[1] == seen[0]  # the findings see the same results, the shared dictionary's items included
    assert set(seen[1]["shared"]) == {"derivation", "robustness", "tables"}
    for k in ("derivation", "robustness", "tables"):
        assert (out2 / "figures" / f"{k}.png").read_bytes() == (out1 / "figures" / f"{k}.png").read_bytes()
    third, _ = run("third", memo=False)  # --recompute
    assert calls[3:] == ["derivation", "robustness", "tables"] and third.meta["sections_reused"] == []
    monkeypatch.setenv("BSRVH_REPORT_MEMO", "0")
    run("fourth")
    assert len(calls) == 9
    assert os.listdir(private_memo)
