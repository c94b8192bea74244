"""``bsrvh config --dump`` and the logging flags."""

from __future__ import annotations

import logging

from analysis.cli import main
from analysis.config.params import load_config


def test_dump_is_the_effective_configuration_and_reads_back(tmp_path, capsys):
    over = tmp_path / "over.toml"
    over.write_text("[bsrvh]\nK_head = 0.8\n")
    assert main(["config", "--dump", "--config", str(over)]) == 0
    text = capsys.readouterr().out
    dumped = tmp_path / "dumped.toml"
    dumped.write_text(text)
    assert load_config(dumped) == load_config(over)
    assert load_config(dumped).bsrvh.K_head == 0.8
    assert main(["config", "--dump", "--trailers", "3"]) == 0
    assert "L_m = [2.5, 2.5, 2.5]" in capsys.readouterr().out


def test_quiet_and_verbose_set_the_package_log_level():
    assert main(["-v", "config", "--dump"]) == 0
    assert logging.getLogger("analysis").level == logging.DEBUG
    assert main(["-q", "config", "--dump"]) == 0
    assert logging.getLogger("analysis").level == logging.ERROR
    assert main(["config", "--dump"]) == 0
    assert logging.getLogger("analysis").level == logging.WARNING
