"""``bsrvh report``: bad input gives one line and exit 2; the writers produce self-contained output.

The full report (about two minutes on the 2-core CI machine) is not run here; `bsrvh report` is the
README's main job.
"""

from __future__ import annotations

import json


from analysis.cli import main
from analysis.report.context import Report, Section, jsonable, omitted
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


def test_omitted_section_says_why():
    s = omitted("x", "X", "nothing to show for N = 4")
    assert not s.available and s.note == "nothing to show for N = 4" and not s.blocks


def test_no_import_circle():
    """context imports neither build, sections nor findings; sections and findings do not import build."""
    import ast
    import importlib.util

    def imported(mod: str) -> set:
        tree = ast.parse(open(importlib.util.find_spec(mod).origin, encoding="utf-8").read())
        names = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                names.add(node.module)
                names.update(f"{node.module}.{a.name}" for a in node.names)
            elif isinstance(node, ast.Import):
                names.update(a.name for a in node.names)
        return names

    report = {f"analysis.report.{m}" for m in ("build", "sections", "findings")}
    assert not imported("analysis.report.context") & report
    for mod in ("analysis.report.sections", "analysis.report.findings", "analysis.report.render"):
        assert "analysis.report.build" not in imported(mod)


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
    rep = Report([sec, omitted("u", "U", "no such run for N = 4")], {"build_time_s": 0.1, "trailers": [2]})
    paths = write_report(rep, str(tmp_path))
    html = open(paths[0], encoding="utf-8").read()
    assert "data:image/png;base64," in html and 'src="figures/' not in html
    assert "<script" not in html and "<link" not in html  # no external assets
    assert "no such run for N = 4" in html and "x &lt; y" in html
    assert "![cap](figures/a.png)" in to_markdown(rep)
    data = json.load(open(paths[2], encoding="utf-8"))
    assert data["sections"][1]["available"] is False


def test_jsonable_has_no_nan():
    assert jsonable({"a": float("nan"), "b": [1 + 2j], "c": (1, 2)}) == {"a": None, "b": [[1.0, 2.0]], "c": [1, 2]}


def test_one_margins_table_from_the_linearization(monkeypatch, tmp_path):
    """The margins section shows one linear-margins table, one row per case, from margins(linearize(cfg))."""
    import analysis.linear.crosscheck as cc
    from analysis.config.params import load_config
    from analysis.linear.linearize import linearize
    from analysis.linear.margins import margins
    from analysis.report import sections
    from analysis.report.context import Context

    class _Stub:  # the nonlinear cross-check takes minutes; its own tests cover it
        def __init__(self, cfg, lin, m):
            self.m = m

        def to_dict(self):
            return dict(gain_interval_linear_dt=list(self.m.gain_interval_dt), gain_interval_sim=[None, None],
                        gain_notes=["", ""], delay_steps_linear=self.m.delay_steps_dt, delay_steps_sim=None)

    monkeypatch.setattr(cc, "crosscheck", _Stub)
    cfg = load_config(trailers=2)
    (tmp_path / "figures").mkdir()
    sec = sections._margins(Context({2: cfg}, str(tmp_path), lambda s: None))
    tables = [b for b in sec.blocks if b["kind"] == "table" and "gain margins" in b["headers"]]
    assert len(tables) == 1 and "LOWER gain margin" in tables[0]["caption"]
    kappas = (0.0, sections.KAPPA_ARC, -sections.KAPPA_ARC)
    assert [r[1] for r in tables[0]["rows"]] == [sections.fmt(k, 4) for k in kappas]
    for k in kappas:
        assert sec.data["margins"][sections.case_key("N = 2 (paper gains)", k)] == margins(linearize(cfg, k)).to_dict()
    assert set(sec.data) == {"margins", "crosscheck", "nyquist"}
    # #17: the Nyquist count of the straight case: 2 unstable open-loop poles, 2 counter-clockwise encirclements
    nq = sec.data["nyquist"][sections.case_key("N = 2 (paper gains)", 0.0)]
    assert (nq["open_loop_rhp_poles"], nq["encirclements"], nq["closed_loop_rhp_poles"]) == (2, -2, 0)
    assert any(b["kind"] == "figure" and "Nyquist" in b["caption"] for b in sec.blocks)


def test_equations_are_typeset_as_mathml_offline():
    """#17: the report showed 28 equations as raw LaTeX; now MathML (no script, no font download)."""
    from derivations.summary import derivation_equations

    eqs = derivation_equations(2)
    page = to_html(Report([Section("derivation", "D").equations("N = 2", eqs)], {"build_time_s": 0.0}), ".")
    assert page.count('<math xmlns="http://www.w3.org/1998/Math/MathML" display="block">') == len(eqs) >= 28
    assert "<script" not in page and "<link" not in page and "http" not in page.replace(
        "http://www.w3.org/1998/Math/MathML", "")
    assert "<mfrac>" in page and "<msub>" in page  # structure, not LaTeX text in a <pre>
    assert r"\frac" in page  # the LaTeX source stays one click away (details)


def test_summary_comes_first_with_verdicts_figures_and_setup():
    from analysis.config.params import load_config
    from analysis.config.provenance import provenance
    from analysis.report.context import Context
    from analysis.report.summary import summary_section

    cfg = load_config(trailers=2)
    ctx = Context({2: cfg}, ".", lambda s: None)
    ctx.provenance = {2: provenance(cfg, None)}
    ctx.results["robust"] = {"N2_designs": [dict(label="paper gains, bsrvh", hurwitz=True, zeta_min=0.0213,
                                                 slowest_decay_1_s=0.0261, gain_margin=0.922, phase_margin_deg=48.1,
                                                 delay_margin_s=0.469, basin_e_y_m=0.00234,
                                                 proof=dict(grade="proved-interval", e_y_m=0.000178))]}
    findings = Section("findings", "F")
    findings.data = {"findings": [dict(claim="a", verdict="holds", source="x"),
                                  dict(claim="b", verdict="does not hold", source="y"),
                                  dict(claim="c", verdict="partly", source="z")]}
    sec = summary_section(ctx, findings)
    assert sec.data["verdict_counts"] == {"holds": 1, "partly": 1, "does not hold": 1}
    verdicts, figures = [b for b in sec.blocks if b["kind"] == "table"]
    assert [r[1] for r in verdicts["rows"]] == ["holds", "partly", "does not hold"]
    assert figures["rows"][0][-2:] == ["2.34 mm", "0.178 mm (proved-interval)"]
    assert "the paper's setup" in sec.blocks[-1]["text"]
    assert sec.data["key_figures"][0]["basin_e_y_m"] == 0.00234
