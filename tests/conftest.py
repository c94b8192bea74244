"""Shared fixtures. Tests that take more than ~10 s are marked ``slow``; CI still runs them."""

from __future__ import annotations

import os

import pytest

# every test builds its report sections afresh (and the CLI subprocesses inherit this); the memo's own test turns
# it back on with a private cache folder
os.environ["BSRVH_REPORT_MEMO"] = "0"

from analysis.config.params import load_config


@pytest.fixture(scope="session")
def cfg2():
    """The embedded default: Table 1, Section 3.3 gains, N = 2."""
    return load_config()


@pytest.fixture(scope="session")
def cfg3():
    """The embedded N = 3 default (Section 4.4)."""
    return load_config(trailers=3)
