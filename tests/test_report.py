"""``bsrvh report``: bad input gives one line and exit 2; the writers produce self-contained output.

The full report (about two minutes on the 2-core CI machine) is not run here; `bsrvh report` is the
README's main job.
"""

from __future__ import annotations

import json

import pytest

from analysis.cli import main
from analysis.report.build import Report, Section, jsonable, optional_module, unavailable
from analysis.report.render import to_html, to_markdown, write_report


def test_unwritable_out_is_exit_2(capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["report", "--out", str(blocker / "sub"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--out" in err[0]


def test_bad_config_is_exit_2(capsys, tmp_path):
    assert main(["report", "--config", str(tmp_path / "missing.toml"), "--out", str(tmp_path)]) == 2
    assert "--config" in capsys.readouterr().err


def test_missing_module_section_says_so():
    assert optional_module("analysis.no_such_module") is None
    s = unavailable("x", "X", "analysis.no_such_module")
    assert not s.available and "not available in this build" in s.note and not s.blocks


def test_writers_are_self_contained(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    (tmp_path / "figures").mkdir()
    fig, ax = plt.subplots()
    ax.plot([0, 1])
    fig.savefig(tmp_path / "figures" / "a.png")
    plt.close(fig)
    sec = Section("s", "S").text("x < y").table(["a"], [[1.5]]).figure("figures/a.png", "cap")
    rep = Report([sec, unavailable("u", "U", "analysis.nothing")], {"build_time_s": 0.1, "trailers": [2]})
    paths = write_report(rep, str(tmp_path))
    html = open(paths[0], encoding="utf-8").read()
    assert "data:image/png;base64," in html and 'src="figures/' not in html
    assert "<script" not in html and "<link" not in html  # no external assets
    assert "not available in this build" in html and "x &lt; y" in html
    assert "![cap](figures/a.png)" in to_markdown(rep)
    data = json.load(open(paths[2], encoding="utf-8"))
    assert data["sections"][1]["available"] is False


def test_jsonable_has_no_nan():
    assert jsonable({"a": float("nan"), "b": [1 + 2j], "c": (1, 2)}) == {"a": None, "b": [[1.0, 2.0]], "c": [1, 2]}
