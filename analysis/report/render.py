"""Writers of ``bsrvh report``: one self-contained HTML file, Markdown with ``figures/*.png``, JSON.

The HTML embeds every figure as a base64 PNG and has no external assets (no CDN, no MathJax, no script): the
equations are typeset as MathML, converted from sympy's LaTeX by ``latex2mathml`` and rendered natively by the
browser (Chromium >= 109, Firefox, Safari), with the LaTeX source one click away. The Markdown keeps ``$$ ... $$``
blocks.

Examples
--------
>>> from analysis.report.context import Report, Section
>>> rep = Report([Section("s", "S").text("a < b")], {"build_time_s": 1.0})
>>> "a &lt; b" in to_html(rep, ".")
True
>>> to_markdown(rep).splitlines()[0]
'# BS-RVH stability report'
"""

from __future__ import annotations

import base64
import html
import json
import os
import re

from analysis.report.context import Report

__all__ = ["mathml", "to_html", "to_markdown", "write_report"]


def mathml(latex: str) -> str:
    """``latex`` (as ``sympy.latex`` writes it) as a display MathML element.

    Examples
    --------
    >>> mathml(r"\\dot{\\theta}_{2} = \\frac{v_{1}}{L_{2}}")[:60]
    '<math xmlns="http://www.w3.org/1998/Math/MathML" display="bl'
    """
    from latex2mathml.converter import convert

    return convert(latex, display="block")

_CSS = """
body{font-family:-apple-system,'Segoe UI',Helvetica,Arial,sans-serif;margin:0;color:#1d1d1f;background:#fafafa}
main{max-width:1240px;margin:0 auto;padding:24px 32px 64px;background:#fff}
h1{font-size:26px;margin:8px 0 4px} h2{font-size:20px;border-bottom:2px solid #ddd;padding-bottom:4px;margin-top:36px}
h3{font-size:15px;margin:18px 0 6px}
p{line-height:1.45;max-width:1100px} code{background:#f0f0f3;padding:0 3px;border-radius:3px;font-size:90%}
table{border-collapse:collapse;margin:8px 0 4px;font-size:12.5px;display:block;overflow-x:auto;max-width:100%}
th,td{border:1px solid #d5d5d8;padding:3px 7px;text-align:left;vertical-align:top}
th{background:#f3f3f6;position:sticky;top:0} tr:nth-child(even) td{background:#fbfbfd}
caption{caption-side:bottom;text-align:left;font-size:12px;color:#555;padding:4px 0}
pre{background:#f6f6f8;border:1px solid #e2e2e6;padding:6px 8px;overflow-x:auto;font-size:12px;white-space:pre}
pre.tex{white-space:pre-wrap;word-break:break-word;margin:2px 0 6px}
.eq{overflow-x:auto;padding:4px 2px 2px;font-size:17px} .eq math{display:block;math-style:normal}
details.src summary{font-size:11px;color:#666;cursor:pointer} details.src{margin:0 0 10px}
.eq-head{font-size:13px;margin-top:8px} .eq-head b{color:#0b5394}
figure{margin:12px 0 20px} figure img{max-width:100%;border:1px solid #e4e4e8}
figcaption{font-size:12px;color:#555}
.na{background:#fff4e5;border-left:4px solid #f0a020;padding:8px 12px;margin:8px 0}
.meta{color:#555;font-size:13px} nav{font-size:13px;margin:10px 0 0;line-height:1.7}
nav a{margin-right:12px;white-space:nowrap}
.v-holds{background:#e3f6e5!important;font-weight:600} .v-partly{background:#fff6d6!important;font-weight:600}
.v-does-not-hold{background:#fde4e4!important;font-weight:600}
details>summary{cursor:pointer;font-weight:600;margin:10px 0 4px}
"""


def _inline(text: str) -> str:
    """Escape, then render `code` spans."""
    return re.sub(r"`([^`]+)`", r"<code>\1</code>", html.escape(text))


def _img(out_dir: str, rel: str) -> str:
    """The PNG ``out_dir/rel`` as a base64 data URI."""
    with open(os.path.join(out_dir, rel), "rb") as fh:
        return "data:image/png;base64," + base64.b64encode(fh.read()).decode("ascii")


def _html_block(b: dict, out_dir: str, findings: bool) -> str:
    """One display block as HTML; in the findings table the verdict cell gets a colour class."""
    k = b["kind"]
    if k == "text":
        return f"<p>{_inline(b['text'])}</p>"
    if k == "pre":
        return f"<pre>{html.escape(b['text'])}</pre>"
    if k == "table":
        head = "".join(f"<th>{html.escape(h)}</th>" for h in b["headers"])
        rows = []
        for r in b["rows"]:
            cells = []
            for j, c in enumerate(r):
                cls = f' class="v-{c.replace(" ", "-")}"' if findings and j == 1 else ""
                cells.append(f"<td{cls}>{_inline(c)}</td>")
            rows.append("<tr>" + "".join(cells) + "</tr>")
        cap = f"<caption>{_inline(b['caption'])}</caption>" if b.get("caption") else ""
        return f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"
    if k == "equations":
        items = "".join(f'<div class="eq-head"><b>{html.escape(e["label"])}</b> {html.escape(e["title"])} '
                        f'<code>{html.escape(e["key"])}</code></div><div class="eq">{mathml(e["latex"])}</div>'
                        f'<details class="src"><summary>LaTeX</summary><pre class="tex">{html.escape(e["latex"])}'
                        "</pre></details>" for e in b["items"])
        return f"<details{' open' if b.get('open', True) else ''}><summary>{html.escape(b['title'])}</summary>{items}</details>"
    if k == "figure":
        return (f'<figure><img alt="{html.escape(b["file"])}" src="{_img(out_dir, b["file"])}">'
                f"<figcaption>{_inline(b['caption'])}</figcaption></figure>")
    raise ValueError(f"unknown block kind {k!r}")


def _reused(m: dict) -> str:
    """The sentence naming the sections taken from the memo of an earlier identical build ('' if none)."""
    r = m.get("sections_reused") or []
    return ("" if not r else f" Reused unchanged from an earlier build of the same code and configurations "
            f"(analysis.report.memo; `bsrvh report --recompute` rebuilds them): {', '.join(r)}.")


def to_html(rep: Report, out_dir: str) -> str:
    """The whole report as one HTML page (figures read from ``out_dir`` and embedded)."""
    m = rep.meta
    nav = " ".join(f'<a href="#{s.key}">{html.escape(s.title.split(" (")[0])}</a>' for s in rep.sections)
    live = [s.title for s in rep.sections if s.available]
    parts = [f"<h1>BS-RVH stability report</h1><p class='meta'>N = {', '.join(map(str, m.get('trailers', [])))}; "
             f"bsrvh {html.escape(str(m.get('version')))}, commit {html.escape(str(m.get('commit')))}; sections built in {m.get('build_time_s', 0):.1f} s "
             f"({len(live)} of {len(rep.sections)} sections available). Reproduce with <code>bsrvh report</code>."
             f"{html.escape(_reused(m)).replace('`', '')}</p><nav>{nav}</nav>"]
    for s in rep.sections:
        parts.append(f'<section id="{s.key}"><h2>{html.escape(s.title)}</h2>')
        if not s.available:
            parts.append(f'<div class="na">{_inline(s.note)}</div>')
        for b in s.blocks:
            parts.append(_html_block(b, out_dir, s.key in ("findings", "summary")))
        parts.append("</section>")
    return ("<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>BS-RVH stability report</title>"
            f"<style>{_CSS}</style></head><body><main>{''.join(parts)}</main></body></html>\n")


def _md_cell(c: str) -> str:
    """A table cell safe inside a Markdown table row."""
    return c.replace("|", "\\|").replace("\n", " ")


def to_markdown(rep: Report) -> str:
    """The report as Markdown; figures are linked as ``figures/*.png``."""
    m = rep.meta
    out = ["# BS-RVH stability report", "",
           f"N = {', '.join(map(str, m.get('trailers', [])))}; bsrvh {m.get('version')}, commit {m.get('commit')}; sections built in "
           f"{m.get('build_time_s', 0):.1f} s. Reproduce with `bsrvh report`.{_reused(m)}", ""]
    for s in rep.sections:
        out += [f"## {s.title}", ""]
        if not s.available:
            out += [f"> {s.note}", ""]
        for b in s.blocks:
            k = b["kind"]
            if k == "text":
                out += [b["text"], ""]
            elif k == "pre":
                out += ["```", b["text"], "```", ""]
            elif k == "table":
                out.append("| " + " | ".join(_md_cell(h) for h in b["headers"]) + " |")
                out.append("|" + "---|" * len(b["headers"]))
                out += ["| " + " | ".join(_md_cell(c) for c in r) + " |" for r in b["rows"]]
                out += ["", f"*{b['caption']}*" if b.get("caption") else "", ""]
            elif k == "equations":
                out += [f"### {b['title']}", ""]
                for e in b["items"]:
                    out += [f"**{e['label']}** {e['title']} (`{e['key']}`)", "", "$$", e["latex"], "$$", ""]
            elif k == "figure":
                out += [f"![{b['caption']}]({b['file']})", "", f"*{b['caption']}*", ""]
    return "\n".join(out) + "\n"


def write_report(rep: Report, out_dir: str) -> list:
    """Write ``report.html``, ``report.md`` and ``report.json`` into ``out_dir``; returns their paths."""
    paths = [os.path.join(out_dir, f) for f in ("report.html", "report.md", "report.json")]
    with open(paths[0], "w", encoding="utf-8") as fh:
        fh.write(to_html(rep, out_dir))
    with open(paths[1], "w", encoding="utf-8") as fh:
        fh.write(to_markdown(rep))
    with open(paths[2], "w", encoding="utf-8") as fh:
        json.dump(rep.to_dict(), fh, indent=1, allow_nan=False)
        fh.write("\n")
    return paths
