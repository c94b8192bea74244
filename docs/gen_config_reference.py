"""Generate the configuration reference and the CLI reference blocks of docs/user_guide.md.

The configuration reference comes from :func:`analysis.config.params.config_reference` (the dataclass
metadata: unit, allowed range, meaning); the CLI reference from the argparse parser of
:mod:`analysis.cli` (every registered subcommand and option). ``tests/test_docs.py`` regenerates
both and compares, so the guide cannot drift from the code.

Usage::

    .venv/bin/python docs/gen_config_reference.py          # print the blocks
    .venv/bin/python docs/gen_config_reference.py --write  # replace them in docs/user_guide.md
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

GUIDE = Path(__file__).with_name("user_guide.md")
BLOCKS = ("config-reference", "cli-reference")


def _cell(s: str) -> str:
    return str(s).replace("|", "\\|")


def config_block() -> str:
    """Markdown table of every configuration key, grouped by TOML section."""
    from analysis.config.params import config_reference

    out, section = [], None
    for row in config_reference():
        sec = row["key"].split(".", 1)[0]
        if sec != section:
            section = sec
            out += ["", f"**[{sec}]**", "", "| key | unit | allowed | meaning |", "|---|---|---|---|"]
        out.append(f"| `{row['key']}` | {_cell(row['unit'])} | {_cell(row['allowed'])} | {_cell(row['meaning'])} |")
    return "\n".join(out).strip("\n")


def cli_block() -> str:
    """Markdown reference of every subcommand: usage line and one row per option."""
    from analysis.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    helps = {c.dest: c.help for c in sub._choices_actions}
    out = []
    for name, p in sub.choices.items():
        usage = " ".join(p.format_usage().split())
        usage = usage.removeprefix("usage: ")
        out += [f"### `bsrvh {name}`", "", helps.get(name, "") + ".", "", "```text", usage, "```", "",
                "| option | meaning | default |", "|---|---|---|"]
        for a in p._actions:
            if isinstance(a, argparse._HelpAction):
                continue
            flag = ", ".join(a.option_strings) or (a.metavar or a.dest)
            if a.metavar and a.option_strings:
                flag += f" {a.metavar}"
            elif a.choices and a.option_strings:
                flag += " {" + ",".join(map(str, a.choices)) + "}"
            default = "" if a.default in (None, False, argparse.SUPPRESS) else f"`{a.default}`"
            out.append(f"| `{_cell(flag)}` | {_cell(a.help or '')} | {default} |")
        out.append("")
    return "\n".join(out).strip("\n")


def generated() -> dict:
    return {"config-reference": config_block(), "cli-reference": cli_block()}


def splice(text: str, blocks: dict) -> str:
    """Replace each ``<!-- NAME:begin -->`` … ``<!-- NAME:end -->`` block of ``text``."""
    for name, body in blocks.items():
        pat = re.compile(rf"(<!-- {name}:begin -->\n).*?(<!-- {name}:end -->)", re.S)
        if not pat.search(text):
            raise SystemExit(f"{GUIDE}: missing <!-- {name}:begin/end --> markers")
        text = pat.sub(lambda m: m.group(1) + body + "\n" + m.group(2), text)
    return text


def main(argv: list | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="replace the blocks in docs/user_guide.md")
    args = ap.parse_args(argv)
    blocks = generated()
    if args.write:
        GUIDE.write_text(splice(GUIDE.read_text(encoding="utf-8"), blocks), encoding="utf-8")
        print(GUIDE)
    else:
        for name in BLOCKS:
            print(f"<!-- {name} -->\n{blocks[name]}\n")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    sys.exit(main())
