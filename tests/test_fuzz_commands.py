"""Fuzz of the long-running commands' input checks: report, tune (both objectives), validate, check, reproduce,
robustness, bifurcation, benchmark and warmup.

These commands take minutes once their input is accepted, so the computation itself is replaced by a stub that
raises :class:`Reached`: an example passes if ``main`` returns 0, 1 or 2 (2 with exactly one ``bsrvh: error:``
line) or reaches the stub, and fails on any other exception (a traceback for the user). The values mix real option
names with garbage (huge, tiny, negative, NaN, non-numbers, unwritable paths, directories, /dev/zero). Runs
``BSRVH_FUZZ_EXAMPLES`` (default 100) examples; the long run is as for tests/test_fuzz_cli.py.
"""

from __future__ import annotations

import os

import pytest
from hypothesis import given
from hypothesis import strategies as st

from analysis.cli import main
from tests.test_fuzz_cli import FUZZ, GARBAGE


class Reached(Exception):
    """The input was accepted and the computation was about to start."""


def _stop(*_a, **_k):
    raise Reached


#: The functions each command computes with; replaced by :func:`_stop`.
STUBS = ["analysis.report.build.build_report", "analysis.studies.tune.tune_on_cluster",
         "analysis.studies.pareto.pareto_front", "analysis.roa.casadi_check.validate",
         "analysis.studies.check.run_checks", "analysis.studies.reproduce.reproduce_table2",
         "analysis.studies.robustness_study.robustness_study", "analysis.studies.sweep.dask_client",
         "analysis.nonlinear.bifurcation.bifurcation_study", "analysis.studies.benchmark.benchmark",
         "analysis.studies.benchmark.suite_paths", "analysis.sim.warmup.warmup"]

OPTIONS = {
    "report": ["--config", "--out", "--serial", "--no-progress"],
    "tune": ["--budget", "--seed", "--sigma", "--out", "--force", "--plot", "--workers", "--objective", "--trailers",
             "--config", "--controller", "--json"],
    "validate": ["--config", "--trailers", "--plot", "--json"],
    "check": ["--config", "--trailers", "--json"],
    "reproduce": ["--config", "--trailers", "--figures", "--table3-config", "--json"],
    "bifurcation": ["--param", "--range", "--points", "--controller", "--trailers", "--config", "--figures", "--json",
                    "--no-map"],
    "benchmark": ["--suite", "--controllers", "--trailers", "--config", "--factor", "--seed", "--json", "--figures",
                  "--export", "--no-progress", "--dask", "--workers"],
    "warmup": ["--trailers", "--config", "--json"],
    "robustness": ["--factor", "--controller", "--runs", "--seed", "--figures", "--workers", "--trailers",
                   "--config", "--json", "--no-curves"],
}
FLAGS = {"--serial", "--no-progress", "--force", "--json", "--no-curves", "--no-map"}
VALUES = st.one_of(GARBAGE, st.sampled_from(["pareto", "rmse", "bsrvh", "both", "robust", "delay", "noise", "K_head",
                                             "kappa", "v0", "K_psi1", "random3",
                                             "builtin", "lqr,bsrvh", "nmpc", "random0",
                                             "out.toml", "gains.toml", "report_dir", "figs", "2", "3", "1"]))


@pytest.fixture
def stubbed(monkeypatch, tmp_path):
    import importlib

    for target in STUBS:
        mod, name = target.rsplit(".", 1)
        monkeypatch.setattr(importlib.import_module(mod), name, _stop)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "gains.toml").write_text("[bsrvh]\nK_head = 0.7\n", encoding="utf-8")
    return tmp_path


@FUZZ
@given(st.sampled_from(sorted(OPTIONS)).flatmap(
    lambda cmd: st.tuples(st.just(cmd), st.lists(st.tuples(st.sampled_from(OPTIONS[cmd]), VALUES),
                                                 min_size=1, max_size=4))))
def test_fuzzed_long_commands(stubbed, capsys, cmd_opts):
    cmd, opts = cmd_opts
    argv = [cmd]
    for name, value in opts:
        argv += [name] if name in FLAGS else [name, value, value] if name == "--range" else [name, value]
    try:
        code = main(argv)
    except Reached:
        return
    err = capsys.readouterr().err
    assert code in (0, 1, 2), (argv, code)
    if code == 2:
        lines = [ln for ln in err.splitlines() if ln.startswith("bsrvh: error:")]
        assert len(lines) == 1 and "Traceback" not in err, (argv, err[-500:])


def test_the_stub_is_reached_on_valid_input(stubbed):
    """The check can fail the other way too: a valid command must get as far as its computation."""
    for argv in (["report", "--out", "r", "--no-progress"], ["tune", "--budget", "4"], ["validate"], ["check"],
                 ["robustness", "--factor", "delay"], ["bifurcation", "--param", "K_head", "--range", "0.3", "1.5"],
                 ["benchmark", "--suite", "builtin"], ["warmup"]):
        with pytest.raises(Reached):
            main(argv)
    assert os.path.isdir("r")
