"""Generate the equation block of docs/theory.md from :mod:`derivations.summary` (sympy LaTeX).

``tests/test_docs.py`` regenerates the block and compares, so the equations in the theory page are
always the ones the code derives.

Usage::

    .venv/bin/python docs/gen_theory.py          # print the block
    .venv/bin/python docs/gen_theory.py --write  # replace it in docs/theory.md
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gen_config_reference import splice  # noqa: E402  (same marker convention)

THEORY = Path(__file__).with_name("theory.md")
#: Number of trailers of the generated equations (the recursion is the same for every N).
N_SHOWN = 2
#: Left out of this page: Eq. (23) belongs to the linearisation (issue #4, docs/linearization.md); the
#: report's derivation summary shows it once derivations.error_dynamics provides it.
EXCLUDED = ("hurwitz.",)


def equations_block() -> str:
    """The generated Markdown: every equation of :func:`derivations.summary.derivation_equations`."""
    from derivations.summary import chain_form_residual, equations_markdown

    if not chain_form_residual(N_SHOWN) < 1e-12:
        raise SystemExit("the compact chain forms do not match the derived kinematics")
    head = (f"Generated for N = {N_SHOWN} by `docs/gen_theory.py` from `derivations/summary.py`. The compact chain "
            "forms agree with the derived expressions to better than 1e-12 at random states.\n")
    return head + "\n" + equations_markdown(N_SHOWN, EXCLUDED).rstrip("\n")


def main(argv: list | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="replace the block in docs/theory.md")
    args = ap.parse_args(argv)
    block = equations_block()
    if args.write:
        THEORY.write_text(splice(THEORY.read_text(encoding="utf-8"), {"equations": block}), encoding="utf-8")
        print(THEORY)
    else:
        print(block)
    return 0


if __name__ == "__main__":
    sys.exit(main())
