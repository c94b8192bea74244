"""The report never loses or mixes files: staged build, unique probe, no empty --out, clean Ctrl-C.

Before: ``report --out DIR`` deleted a user file ``DIR/.write-test`` (the probe's fixed name), ``--out ''``
wrote into the working directory, and an interrupted report left the previous report.html/.md/.json
beside new figures, looking complete.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.signals import popen_interruptible

from analysis.cli import main
from analysis.report.build import OUTPUTS, check_out_dir, staged_output

ROOT = Path(__file__).resolve().parents[1]


def _previous_report(d: Path) -> dict:
    (d / "figures").mkdir(parents=True)
    (d / "figures" / "old.png").write_bytes(b"old figure")
    for name in OUTPUTS[1:]:
        (d / name).write_text(f"previous {name}")
    (d / ".write-test").write_text("a user file")
    (d / "notes.txt").write_text("another user file")
    return {p.relative_to(d).as_posix(): p.read_bytes() for p in d.rglob("*") if p.is_file()}


def _snapshot(d: Path) -> dict:
    return {p.relative_to(d).as_posix(): p.read_bytes() for p in d.rglob("*") if p.is_file()}


def test_probe_never_touches_user_files(tmp_path):
    before = _previous_report(tmp_path)
    check_out_dir(str(tmp_path))
    assert _snapshot(tmp_path) == before


def test_empty_out_is_rejected(capsys):
    assert main(["report", "--out", ""]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["bsrvh: error: --out '': must name a directory (default: report)"]


def test_failed_build_leaves_the_previous_report(tmp_path):
    before = _previous_report(tmp_path)
    with pytest.raises(RuntimeError):
        with staged_output(str(tmp_path)) as stage:
            (Path(stage) / "figures" / "new.png").write_bytes(b"new")
            raise RuntimeError("section failed")
    assert _snapshot(tmp_path) == before  # no new figure beside the old report, no staging folder left
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".bsrvh-")]


def test_complete_build_replaces_only_its_outputs(tmp_path):
    _previous_report(tmp_path)
    with staged_output(str(tmp_path)) as stage:
        (Path(stage) / "figures" / "new.png").write_bytes(b"new")
        for name in OUTPUTS[1:]:
            (Path(stage) / name).write_text(f"new {name}")
    after = _snapshot(tmp_path)
    assert after["figures/new.png"] == b"new" and "figures/old.png" not in after
    assert after["report.json"] == b"new report.json"
    assert after[".write-test"] == b"a user file" and after["notes.txt"] == b"another user file"
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".bsrvh-")]


@pytest.mark.slow
def test_interrupted_report_leaves_the_previous_one(tmp_path):
    before = _previous_report(tmp_path)
    p = popen_interruptible([sys.executable, "-m", "analysis", "report", "--out", str(tmp_path), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    time.sleep(8.0)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err.decode()[-500:]
    assert _snapshot(tmp_path) == before
    assert not [q for q in os.listdir(tmp_path) if q.startswith(".bsrvh-")]
