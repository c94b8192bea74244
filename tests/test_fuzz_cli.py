"""Fuzz suite: generated bad or extreme inputs through the CLI never give a traceback, a hang or a wrong code.

Every example runs ``analysis.cli.main(argv)`` in-process and asserts that it *returns* an exit code
(0 ok, 1 a failing verdict, 2 bad input) instead of raising, and that a bad input is one line on stderr.
Three generators: TOML configurations (values of every field: huge, tiny, negative, NaN, wrong types,
nested, unknown keys) through ``config --dump``; CSV reference paths (cusps, extreme spans, text,
BOM, empty cells) through ``path FILE --csv``; and argument lists for ``linearize``, ``simulate``,
``roa`` and ``path``, mixing real option names with garbage values.

CI runs ``BSRVH_FUZZ_EXAMPLES`` (default 100) examples per generator. The long run:

    BSRVH_FUZZ_EXAMPLES=1000 .venv/bin/python -m pytest -q tests/test_fuzz_cli.py
"""

from __future__ import annotations

import math
import os

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from analysis.cli import main
from analysis.config.params import config_reference

N_EXAMPLES = int(os.environ.get("BSRVH_FUZZ_EXAMPLES", "100"))
FUZZ = settings(max_examples=N_EXAMPLES, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-308, 5e-324, 1e308, -1e308, 1e39, -5.0, -20.0, 100.0, 1e-9]),
    st.integers(min_value=-10**40, max_value=10**40),
)
VALUES = st.one_of(NUMBERS, st.booleans(), st.text(max_size=8), st.lists(NUMBERS, max_size=25))
KEYS = [r["key"] for r in config_reference()]


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    return "[" + ", ".join(_toml_value(x) for x in v) + "]"


def _run(argv, capsys) -> int:
    code = main(argv)  # an exception escaping here is the failure this suite looks for
    err = capsys.readouterr().err
    assert code in (0, 1, 2), (argv, code)
    if code == 2:
        lines = [ln for ln in err.splitlines() if ln.startswith("bsrvh: error:")]
        assert len(lines) == 1 and "Traceback" not in err, (argv, err[-500:])
    return code


@FUZZ
@given(st.lists(st.tuples(st.sampled_from(KEYS + ["vehicle.unknown", "nosuch.key", "run"]), VALUES),
                min_size=1, max_size=4),
       st.sampled_from(["", "[[vehicle]]\n", "x = [" * 50 + "]" * 50 + "\n", "\ufeff"]))
def test_fuzzed_configurations(tmp_path, capsys, pairs, prefix):
    tables: dict = {}
    for key, value in pairs:
        sec, _, name = key.partition(".")
        tables.setdefault(sec, {})[name or "x"] = value
    text = prefix + "".join(f"[{s}]\n" + "".join(f"{k} = {_toml_value(v)}\n" for k, v in kv.items())
                            for s, kv in tables.items())
    f = tmp_path / "fuzz.toml"
    f.write_text(text, encoding="utf-8")
    _run(["config", "--dump", "--config", str(f)], capsys)


ROWS = st.lists(st.tuples(NUMBERS, NUMBERS), min_size=0, max_size=30)


@FUZZ
@given(ROWS, st.sampled_from(["x,y\n", "", "\ufeffx,y\n", "x;y\n"]),
       st.sampled_from(["", ",a", ",1_0", ",", ",,"]))
def test_fuzzed_csv_paths(tmp_path, capsys, rows, header, extra):
    f = tmp_path / "fuzz.csv"
    f.write_text(header + "".join(f"{x!r},{y!r}{extra}\n" for x, y in rows), encoding="utf-8")
    _run(["path", str(f), "--csv"], capsys)


GARBAGE = st.one_of(st.sampled_from(["", "nan", "inf", "-inf", "1e-300", "5e-324", "-1", "0", "1e400", "abc",
                                     "1_0", "/dev/zero", "/nonexistent/x.png", "/tmp", "x.txt", "20", "21", "-0"]),
                    NUMBERS.map(str))
OPTIONS = {
    "linearize": ["--equilibrium", "--curvature", "--trailers", "--config", "--figures"],
    "simulate": ["--path", "--trailers", "--controller", "--config", "--plot", "--out"],
    "roa": ["--grid", "--samples", "--seed", "--kappa", "--curvature", "--trailers", "--equilibrium"],
    "path": ["--trailers", "--config"],
}


@FUZZ
@given(st.sampled_from(sorted(OPTIONS)).flatmap(
    lambda cmd: st.tuples(st.just(cmd), st.lists(st.tuples(st.sampled_from(OPTIONS[cmd]), GARBAGE),
                                                 min_size=1, max_size=3))))
def test_fuzzed_arguments(tmp_path, monkeypatch, capsys, cmd_opts):
    monkeypatch.chdir(tmp_path)  # garbage such as ``--figures -1`` is a valid folder name: create it there
    cmd, opts = cmd_opts
    argv = [cmd]
    if cmd == "path":
        argv += ["nowhere-path"]
    if cmd == "roa":  # keep any run that the garbage happens to allow small
        argv += ["--no-progress", "--grid", "3", "--samples", "2"]
    for name, value in opts:
        argv += [name, value]
    if cmd == "simulate" and "--path" not in argv:
        argv += ["--path", "nowhere"]
    _run(argv, capsys)
