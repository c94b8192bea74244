"""A report built with --config says so: the file, its hash, every value unlike the default, version and commit.

Before, a report built from another vehicle still said "Embedded defaults ... the paper's Table 1" and
printed ``commit None`` when not run from a git checkout.
"""

from __future__ import annotations

import hashlib

from analysis.config.params import load_config
from analysis.config.provenance import package_provenance, provenance
from analysis.report.context import Context
from analysis.report.sections import config_section


def test_provenance_names_file_hash_and_differences(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text("[vehicle]\nL0_m = 3.0\n")
    p = provenance(load_config(f), str(f))
    assert p["source"] == str(f) and p["sha256"] == hashlib.sha256(f.read_bytes()).hexdigest()
    assert p["differs_from_default"] == {"vehicle.L0_m": {"value": 3.0, "default": 2.65}}
    assert p["paper_setup"] is False
    assert provenance(load_config())["paper_setup"] is True
    assert provenance(load_config(trailers=3))["paper_setup"] is False  # our tuned gains, not the paper's


def test_configuration_section_does_not_claim_the_paper_setup(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text("[bsrvh]\nK_head = 0.8\n")
    cfg = load_config(f)
    ctx = Context({2: cfg}, str(tmp_path), lambda s: None)
    ctx.provenance = {2: provenance(cfg, str(f))}
    text = " ".join(b.get("text", "") for b in config_section(ctx).blocks if b.get("kind") == "text")
    assert "Embedded defaults" not in text and str(f) in text and "bsrvh.K_head = 0.8 (default 1)" in text
    assert "not the paper's setup" in text


def test_package_provenance_never_says_none():
    p = package_provenance()
    assert p["version"] and p["commit"] and p["commit"] != "None"
