"""``bsrvh warmup`` (#20): every stage runs and is timed; a second call finds the caches warm."""

from __future__ import annotations

import json

import pytest

from analysis.cli import main
from analysis.config.params import load_config
from analysis.errors import ConfigError
from analysis.sim.warmup import STAGES, warmup


def test_cli_runs_every_stage(capsys):
    assert main(["warmup", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [s["stage"] for s in out["stages"]] == list(STAGES)
    assert all(s["wall_s"] >= 0.0 for s in out["stages"]) and out["trailers"] == 2
    # the simulator's disk cache holds the loops now
    assert warmup(load_config(), stages=("batch kernel",)).cache_was_warm


def test_unknown_stage_is_one_clear_error():
    with pytest.raises(ConfigError, match="choose from"):
        warmup(load_config(), stages=("gpu",))
