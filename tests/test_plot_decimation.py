"""Decimated figures draw the same picture: plot_indices against the full series, pixel by pixel.

The report's trajectory figures drew every sample (43 163 steps on the figure-eight, several curves per panel);
:func:`analysis.plotting.plot_indices` keeps each bin's minimum and maximum. The rendered PNG must match the full
one; a plain stride decimation, which drops the peaks of the chattering steering, must not (a check that can fail).
"""

from __future__ import annotations

import io

import numpy as np
import pytest

import analysis.plotting as plotting
from analysis.config.params import load_config
from analysis.sim.simulate import simulate

#: A pixel "differs" when a colour channel moves by more than this (0..1).
PIXEL_TOL = 0.1
#: Share of differing pixels allowed for the decimated figure, %; measured 0.0 % at the report's 130 dpi.
DECIMATED_MAX_PCT = 0.5


@pytest.fixture(scope="module")
def run():
    return simulate(load_config(), "figure-eight", "bsrvh")


def _render(res, indices) -> np.ndarray:
    import matplotlib.image as mpimg
    import matplotlib.pyplot as plt

    original = plotting.plot_indices
    plotting.plot_indices = indices
    try:
        fig = plotting.plot_run(res)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=130)
        plt.close(fig)
    finally:
        plotting.plot_indices = original
    buf.seek(0)
    return mpimg.imread(buf)[..., :3]


def _differing_pct(a: np.ndarray, b: np.ndarray) -> float:
    return float((np.abs(a - b).max(axis=2) > PIXEL_TOL).mean() * 100.0)


def test_decimated_figure_matches_the_full_one(run):
    full = _render(run, lambda *s, max_points=0: np.arange(len(s[0])))
    decimated = _render(run, plotting.plot_indices)
    assert run.metrics.steps > 10 * plotting.PLOT_POINTS  # the decimation is at work
    assert _differing_pct(full, decimated) < DECIMATED_MAX_PCT


def test_stride_decimation_is_caught(run):
    """Every k-th sample only (no envelope): the steering band loses its peaks, and the comparison sees it."""
    full = _render(run, lambda *s, max_points=0: np.arange(len(s[0])))
    stride = _render(run, lambda *s, max_points=0: np.arange(0, len(s[0]), max(1, len(s[0]) // 1500)))
    assert _differing_pct(full, stride) > 2 * DECIMATED_MAX_PCT


def test_plot_indices_keep_extremes_and_ends():
    rng = np.random.default_rng(3)
    y = rng.normal(size=50_001)
    idx = plotting.plot_indices(y, max_points=1000)
    assert idx[0] == 0 and idx[-1] == y.size - 1 and np.all(np.diff(idx) > 0)
    assert y[idx].max() == y.max() and y[idx].min() == y.min() and idx.size <= 1100
    assert np.array_equal(plotting.plot_indices(y[:500]), np.arange(500))  # short series: every sample
