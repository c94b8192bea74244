"""``bsrvh check``: passes on the embedded default, fails (exit 1) on a configuration it must reject."""

from __future__ import annotations

import json
from importlib import resources

import numpy as np
import pytest

from analysis.linear.stability import hurwitz_verdict
from analysis.model.closed_loop import ClosedLoop
from analysis.cli import main
from analysis.config.params import load_config

CARRIED_OVER_N3 = str(resources.files("analysis.config.data").joinpath("carried_over_n3.toml"))


def test_default_configuration_passes(capsys):
    code = main(["check", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["passed"] is True
    names = {c["name"] for c in out["checks"]}
    assert {"symbolic.eq20.stage1", "symbolic.eq26", "hurwitz.straight", "hurwitz.circular.kappa_max_right",
            "bounds.figure-eight.stage2", "saturation.circular"} <= names
    for c in out["checks"]:
        assert set(c) == {"name", "passed", "value", "limit", "evidence"}


@pytest.mark.slow
def test_carried_over_n3_gains_fail(capsys):
    """N = 3 with the N = 2 gains carried over (K_psi3 = 1): the linear analysis finds it unstable."""
    code = main(["check", "--config", CARRIED_OVER_N3, "--json"])
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert code == 1 and out["passed"] is False
    failing = {c["name"] for c in out["checks"] if not c["passed"]}
    assert "hurwitz.straight" in failing
    assert "check failed: " in captured.err and "hurwitz.straight" in captured.err.splitlines()[-1]


def test_verdicts_three_valued():
    def verdict(cfg):
        m = ClosedLoop(cfg)
        return hurwitz_verdict(np.linalg.eigvals(m.jacobian(np.zeros(m.n_states), 0.0)))

    v2, m2 = verdict(load_config())
    assert v2 == "stable" and m2 == pytest.approx(-0.02607, abs=1e-4)
    v3, m3 = verdict(load_config(CARRIED_OVER_N3))
    assert v3 == "unstable" and m3 == pytest.approx(0.297, abs=2e-3)


def test_bad_input_exit_2(capsys, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[bsrvh]\nK_head = -1.0\n")
    assert main(["check", "--config", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bsrvh.K_head" in err[0]


def test_embedded_n3_default_passes_the_gate(capsys):
    """``bsrvh check --trailers 3`` failed on the limsup form measured while a stage still remembered the
    transient from before the final window (1.052 and 1.002 on the S-curve); the windowed bound always held."""
    code = main(["check", "--json", "--trailers", "3"])
    out = json.loads(capsys.readouterr().out)
    failing = [c["name"] for c in out["checks"] if not c["passed"]]
    assert code == 0 and not failing, failing
    stage1 = next(c for c in out["checks"] if c["name"] == "bounds.s-curve.stage1")
    assert stage1["value"] == pytest.approx(0.730, abs=0.01)
