"""The docs cannot drift from the code: generated blocks are regenerated here and compared.

- docs/user_guide.md: the configuration reference (from ``config_reference()``, i.e. the dataclass
  metadata) and the CLI reference (from the argparse parser);
- docs/theory.md: the equations (from ``derivations.summary``, sympy LaTeX).

To update after a change: ``.venv/bin/python docs/gen_config_reference.py --write`` and
``.venv/bin/python docs/gen_theory.py --write``.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
sys.path.insert(0, str(DOCS))

import gen_config_reference  # noqa: E402
import gen_theory  # noqa: E402


def _block(text: str, name: str) -> str:
    m = re.search(rf"<!-- {name}:begin -->\n(.*?)\n<!-- {name}:end -->", text, re.S)
    assert m, f"missing <!-- {name}:begin/end --> block"
    return m.group(1)


@pytest.fixture(scope="module")
def guide() -> str:
    return (DOCS / "user_guide.md").read_text(encoding="utf-8")


def test_config_reference_matches_dataclasses(guide):
    assert _block(guide, "config-reference") == gen_config_reference.config_block(), (
        "docs/user_guide.md configuration reference is stale: run .venv/bin/python docs/gen_config_reference.py --write")


def test_every_config_key_documented_with_unit_and_range(guide):
    from analysis.config.params import config_reference

    block = _block(guide, "config-reference")
    for row in config_reference():
        line = next((ln for ln in block.splitlines() if ln.startswith(f"| `{row['key']}` |")), None)
        assert line is not None, f"{row['key']} missing from the configuration reference"
        assert f"| {row['unit'].replace('|', chr(92) + '|')} |" in line and row["allowed"].replace("|", "\\|") in line


def test_cli_reference_matches_parser(guide):
    assert _block(guide, "cli-reference") == gen_config_reference.cli_block(), (
        "docs/user_guide.md CLI reference is stale: run .venv/bin/python docs/gen_config_reference.py --write")


def test_theory_equations_match_derivation():
    text = (DOCS / "theory.md").read_text(encoding="utf-8")
    assert _block(text, "equations") == gen_theory.equations_block(), (
        "docs/theory.md equations are stale: run .venv/bin/python docs/gen_theory.py --write")


def test_docs_links_resolve():
    for page in ("user_guide.md", "theory.md", "assumptions.md", "findings.md"):
        text = (DOCS / page).read_text(encoding="utf-8")
        for target in re.findall(r"\]\(([^)#]+\.md)\)", text):
            assert (DOCS / target).exists(), f"docs/{page} links to missing docs/{target}"


def test_python_api_example_runs(guide):
    """The user guide's Python API example is a doctest (config -> model -> StateSpace -> margins -> simulation)."""
    import doctest

    block = _block(guide, "python-api").replace("```python", "").replace("```", "")
    test = doctest.DocTestParser().get_doctest(block, {}, "user_guide.python-api", "docs/user_guide.md", 0)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    runner.run(test)
    assert runner.failures == 0 and runner.tries >= 10


def test_package_root_api_is_lazy_and_complete():
    import analysis

    for name in analysis.__all__:
        assert getattr(analysis, name) is not None


def test_findings_page_states_the_report_verdicts():
    """#17: docs/findings.md said "holds" where the report said "partly" and "3 mm" where it probed 0.3 m. Its
    table is now generated from a report's findings (docs/gen_findings.py -> docs/figures/findings.json)."""
    import json

    import gen_findings

    data = json.loads(gen_findings.JSON.read_text(encoding="utf-8"))
    page = gen_findings.page_table(gen_findings.PAGE.read_text(encoding="utf-8"))
    assert page == gen_findings.table(data["findings"])
    assert {f["verdict"] for f in data["findings"]} <= {"holds", "partly", "does not hold"}
    assert gen_findings.table(data["findings"][:-1]) != page  # the comparison can fail


def test_findings_claims_are_the_ones_the_report_checks():
    """Every claim in docs/figures/findings.json is one the findings code states (no claim left from an old
    report); claims are compared on their text up to the first number, which f-strings may fill in."""
    import json

    import gen_findings

    source = "".join((ROOT / "analysis" / "report" / f).read_text(encoding="utf-8") for f in ("findings.py", "robust.py"))
    flat = re.sub(r'"\s*\n\s*(f?)"', "", source)  # join implicitly concatenated literals
    for f in json.loads(gen_findings.JSON.read_text(encoding="utf-8"))["findings"]:
        stem = re.split(r"\d", f["claim"], maxsplit=1)[0][:40]
        assert stem in flat, f["claim"]
