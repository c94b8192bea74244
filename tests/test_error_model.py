"""Every compiled function uses numpy's error model (inf/NaN, no ZeroDivisionError), also where laws are inlined."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_njit_declares_the_numpy_error_model():
    """``inline="always"`` compiles the callee with the caller's flags, so every caller must say it too."""
    missing = []
    for f in sorted((ROOT / "analysis").rglob("*.py")):
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.FunctionDef):
                continue
            for dec in node.decorator_list:
                name = dec.func if isinstance(dec, ast.Call) else dec
                if getattr(name, "id", None) != "njit":
                    continue
                kw = {k.arg: k.value for k in dec.keywords} if isinstance(dec, ast.Call) else {}
                em = kw.get("error_model")
                if not (isinstance(em, ast.Constant) and em.value == "numpy"):
                    missing.append(f"{f.relative_to(ROOT)}:{node.lineno} {node.name}")
    assert not missing, "njit without error_model='numpy': " + ", ".join(missing)
