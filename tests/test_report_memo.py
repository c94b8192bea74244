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
    # the same values read from a file: the configuration section prints the file's path and SHA-256
    prov = {2: {"source": "/tmp/a.toml", "sha256": "c006d3", "differs_from_default": {}}}
    assert k != memo.section_key("roa", cfgs, "digest", prov)
    assert memo.section_key("roa", cfgs, "digest", prov) == memo.section_key("roa", cfgs, "digest", dict(prov))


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
    before = memo.current_digest()
    toml = tmp_path / "analysis" / "data" / "robust_n2.toml"
    toml.write_bytes(toml.read_bytes() + b"\n")
    assert memo.current_digest() != before
    monkeypatch.setenv("NUMBA_OPT", "0")  # numerical code generation changes too
    after = memo.current_digest()
    assert after != before and memo.current_digest() == after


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
    stored = (private_memo / "v1" / "k1.pkl").read_bytes()
    (private_memo / "v1" / "k1.pkl").write_bytes(stored[:-1] + bytes([stored[-1] ^ 1]))  # one bit flipped
    assert memo.load("v1/k1") is None  # its SHA-256 no longer matches: a miss, not a wrong section
    assert memo.store("v1/k1", sec, {}, str(tmp_path / "out"))
    assert memo.store("v2/k1", sec, {}, str(tmp_path / "out"))  # another code version: the previous one is kept
    assert memo.store("v3/k1", sec, {}, str(tmp_path / "out"))  # a third: the oldest goes
    assert sorted(os.listdir(private_memo)) == ["v2", "v3"]
    assert not [f for d in ("v2", "v3") for f in os.listdir(private_memo / d) if f.startswith(".tmp-")]


def test_nothing_is_stored_when_the_code_changed_during_the_build(private_memo, tmp_path, monkeypatch):
    monkeypatch.setattr(memo, "current_digest", lambda: "edited since import")
    assert not memo.store("v/k", Section("a", "A"), {}, str(tmp_path))
    assert memo.load("v/k") is None


def test_what_cannot_be_pickled_is_not_stored_and_timed_proofs_are_flagged(private_memo, tmp_path):
    out = str(tmp_path)
    assert not memo.reproducible({"proofs": [{"budget": {"stopped_by": "time"}}]})
    assert not memo.reproducible({"proofs": [{"budget": {"reproducible": False}}]})
    assert memo.reproducible({"proofs": [{"budget": {"stopped_by": "boxes", "reproducible": True}}]})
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


@pytest.fixture
def stand_ins(monkeypatch):
    calls: list = []
    steps = [(k, _stand_in(k, calls)) for k in ("derivation", "robustness", "tables")]
    monkeypatch.setattr(report_sections, "STEPS", steps)
    seen: list = []
    monkeypatch.setattr(report_findings, "findings_section",
                        lambda ctx: seen.append(dict(ctx.results)) or Section("findings", "Findings"))
    monkeypatch.setattr(build, "summary_section", lambda ctx, f: Section("summary", "Summary"))
    return calls, seen, steps


def _run(tmp_path, name, **kw):
    out = tmp_path / name
    (out / "figures").mkdir(parents=True)
    return build.build_report({2: load_config()}, str(out), progress=False, **kw), out


@pytest.mark.parametrize("parallel", [False, True])
def test_a_second_identical_build_reuses_every_section(private_memo, tmp_path, stand_ins, parallel):
    """Serial, and with the offloaded sections in the worker process: the second build rebuilds nothing, gives the
    same sections, results and figure bytes, and a build with the memo off gives the same report too (a hit equals
    a recompute)."""
    calls, seen, _ = stand_ins
    first, out1 = _run(tmp_path, "first", parallel=parallel)
    assert first.meta["sections_reused"] == []
    n_first = len(calls)
    assert n_first == (3 if not parallel else 2)  # with parallel=True "robustness" ran in the worker
    second, out2 = _run(tmp_path, "second", parallel=parallel)
    assert len(calls) == n_first  # nothing rebuilt
    assert second.meta["sections_reused"] == ["derivation", "robustness", "tables"]
    assert second.meta["section_times_s"] == first.meta["section_times_s"]  # the times of the build that computed
    assert [(s.key, s.blocks, s.data) for s in second.sections] == [(s.key, s.blocks, s.data) for s in first.sections]
    assert seen[1] == seen[0]  # the findings see the same results, the shared dictionary's items included
    # an offloaded section hands back its own key only (build.py), so its in-place additions stay in the worker
    assert set(seen[1]["shared"]) == ({"derivation", "tables"} if parallel else {"derivation", "robustness", "tables"})
    for k in ("derivation", "robustness", "tables"):
        assert (out2 / "figures" / f"{k}.png").read_bytes() == (out1 / "figures" / f"{k}.png").read_bytes()
    os.environ["BSRVH_REPORT_MEMO"] = "0"
    try:
        fresh, _ = _run(tmp_path, "fresh", parallel=parallel)
    finally:
        os.environ["BSRVH_REPORT_MEMO"] = "1"
    assert [(s.key, s.blocks, s.data) for s in fresh.sections] == [(s.key, s.blocks, s.data) for s in first.sections]
    assert seen[-1] == seen[0]


def test_partial_hits_recompute_and_recompute_stores(private_memo, tmp_path, stand_ins):
    calls, seen, _ = stand_ins
    _run(tmp_path, "first", parallel=False)
    key = memo.section_key("robustness", {2: load_config()}, memo.code_digest(),
                           {2: __import__("analysis.config.provenance", fromlist=["provenance"]).provenance(
                               load_config())})
    (private_memo / f"{key}.pkl").unlink()  # one entry lost
    second, _ = _run(tmp_path, "second", parallel=False)
    assert calls[3:] == ["robustness"] and second.meta["sections_reused"] == ["derivation", "tables"]
    assert seen[1] == seen[0]
    third, _ = _run(tmp_path, "third", parallel=False, memo=False)  # --recompute: builds all and stores them
    assert calls[4:] == ["derivation", "robustness", "tables"] and third.meta["sections_reused"] == []
    fourth, _ = _run(tmp_path, "fourth", parallel=False)
    assert len(calls) == 7 and len(fourth.meta["sections_reused"]) == 3


def test_a_proof_cut_short_by_time_stops_the_storing(private_memo, tmp_path, stand_ins, monkeypatch):
    """A section during which a certificate stopped on its wall-time limit is not stored, nor is any later one (it
    may read that proof); the earlier ones are."""
    from analysis.roa.interval import certify

    calls, _seen, steps = stand_ins
    timed = steps[1][1]

    def robustness(ctx):
        certify.TIME_STOPS += 1
        return timed(ctx)

    monkeypatch.setattr(report_sections, "STEPS", [steps[0], ("robustness", robustness), steps[2]])
    _run(tmp_path, "first", parallel=False)
    second, _ = _run(tmp_path, "second", parallel=False)
    assert second.meta["sections_reused"] == ["derivation"]
    assert calls[3:] == ["robustness", "tables"]
    monkeypatch.setenv("BSRVH_REPORT_MEMO", "0")
    third, _ = _run(tmp_path, "third", parallel=False)
    assert third.meta["sections_reused"] == [] and len(calls) == 8
