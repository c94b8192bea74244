"""Reference-point rule: the paper's nearest sample, and the interpolated pose (run.interpolate_reference).

Tolerances: on a circle of radius R sampled every ds, the chords lie within the sagitta
ds^2 / (8 R) of the arc, so the interpolated pose must be within that of the circle and its e_y
within that of the true signed offset; its heading must equal the exact tangent of the nearest
circle point (the polar angle of the query point) to 1e-9 rad (measured 4.3e-12 at R = 15.5 m,
ds = 0.01 m; the sample rule is off by up to kappa ds / 2 = 3.2e-4 rad).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from analysis.model.kernel import nearest_in_window_bruteforce, reference_point
from analysis.config.paths import builtin_path
from analysis.sim.simulate import simulate

R = 15.5
DS = 0.01


def _circle(n: int = 3000):
    phi = np.arange(n) * DS / R
    return R * np.sin(phi), R - R * np.cos(phi), phi.copy()


def _reference(px, py, xs, ys, th, interpolate):
    j = nearest_in_window_bruteforce(px, py, xs, ys, 0, xs.size - 1)
    return reference_point(px, py, xs, ys, th, j, interpolate)


def test_point_rule_is_the_nearest_sample():
    xs, ys, th = _circle()
    for k in (0, 17, 1234, 2999):
        assert reference_point(xs[k] + 0.003, ys[k] - 0.002, xs, ys, th, k, False) == (xs[k], ys[k], th[k])


@settings(max_examples=300, deadline=None)
@given(angle=st.floats(0.05, 2999 * DS / R - 0.05), offset=st.floats(-0.3, 0.3))
def test_interpolated_pose_on_a_circle_is_the_exact_projection(angle, offset):
    xs, ys, th = _circle()
    r = R + offset
    px, py = r * math.sin(angle), R - r * math.cos(angle)
    xr, yr, thr = _reference(px, py, xs, ys, th, True)
    sagitta = DS**2 / (8 * R)
    assert abs(math.hypot(xr, yr - R) - R) <= sagitta + 1e-12
    assert abs(thr - angle) <= 1e-9  # the circle's tangent at the query point's polar angle
    e_y = -math.sin(thr) * (px - xr) + math.cos(thr) * (py - yr)
    assert abs(e_y + offset) <= sagitta + 1e-12  # left of the path (towards the centre) is positive


def test_the_circle_check_fails_for_the_point_rule():
    """The heading assertion above fails for the nearest sample: off by up to kappa ds / 2."""
    xs, ys, th = _circle()
    angle = (1000.5 * DS) / R  # half way between two samples
    px, py = (R + 0.1) * math.sin(angle), R - (R + 0.1) * math.cos(angle)
    thr = _reference(px, py, xs, ys, th, False)[2]
    assert abs(thr - angle) == pytest.approx(0.5 * DS / R, rel=1e-6)


@settings(max_examples=200, deadline=None)
@given(heading=st.floats(-math.pi, math.pi), along=st.floats(0.2, 19.8), offset=st.floats(-2.0, 2.0))
def test_interpolated_reference_on_a_straight_line_is_exact(heading, along, offset):
    """On a straight polyline the foot point is the orthogonal projection and e_y the signed distance."""
    s = np.arange(0.0, 20.0 + 1e-9, DS)
    c, sn = math.cos(heading), math.sin(heading)
    xs, ys, th = s * c, s * sn, np.full(s.size, heading)
    px, py = along * c - offset * sn, along * sn + offset * c
    xr, yr, thr = _reference(px, py, xs, ys, th, True)
    assert xr == pytest.approx(along * c, abs=1e-12) and yr == pytest.approx(along * sn, abs=1e-12)
    assert thr == heading
    assert -math.sin(thr) * (px - xr) + math.cos(thr) * (py - yr) == pytest.approx(offset, abs=1e-12)


def _max_heading_rate(interpolate: bool, r: float, step: float = 1e-4) -> float:
    """Largest |change of theta_r| / |change of polar angle| while the query point moves ``step`` m at a
    time along the circle of radius ``r`` (same centre as the path)."""
    xs, ys, th = _circle()
    dphi = step / r
    out = [_reference(r * math.sin(a), R - r * math.cos(a), xs, ys, th, interpolate)[2]
           for a in np.arange(1.0, 1.5, dphi)]
    return float(np.max(np.abs(np.diff(out)))) / dphi


@pytest.mark.parametrize("offset", [-0.3, 0.02, 0.3])
def test_interpolated_reference_moves_continuously(offset):
    """On both sides of the bend theta_r turns with the query point's polar angle (rate 1, measured
    1.00000007), never in jumps; bound 1.01."""
    assert _max_heading_rate(True, R + offset) <= 1.01


def test_continuity_check_fails_for_the_point_rule():
    """The same check fails for the nearest-sample rule: theta_r jumps by kappa ds = 6.5e-4 rad."""
    rate = _max_heading_rate(False, R + 0.02)
    assert rate > 1.01
    assert rate * 1e-4 / (R + 0.02) == pytest.approx(DS / R, rel=1e-9)


@pytest.mark.parametrize("path_name", ["s-curve", "circular", "figure-eight"])
def test_interpolated_reference_removes_steering_chatter(cfg2, path_name):
    """Measured (docs/paths.md): rate-limited steps 42-72 % -> 0 %, Table 2 metrics unchanged.

    Bounds: the interpolated runs may be rate-limited on at most 1 % of the steps and their largest
    step of delta_cmd must stay below 1 deg (measured 0.20-0.31 deg; the point rule: 9.5-15.6 deg);
    RMSE_y within 2 % and |psi_i|max within 0.5 deg of the point rule (measured 0.0 % and <= 0.1 deg).
    """
    path = builtin_path(path_name, cfg2.run.path_ds_m)
    point = simulate(cfg2, path)
    interp = simulate(cfg2.with_overrides({"run": {"interpolate_reference": True}}), path)
    assert interp.metrics.status == point.metrics.status == "completed"
    assert point.chatter.rate_limited_pct > 30.0
    assert interp.chatter.rate_limited_pct <= 1.0
    assert point.chatter.max_command_step_deg > 5.0
    assert interp.chatter.max_command_step_deg < 1.0
    assert interp.metrics.rmse_y_m == pytest.approx(point.metrics.rmse_y_m, rel=0.02)
    np.testing.assert_allclose(interp.metrics.psi_max_deg, point.metrics.psi_max_deg, atol=0.5)


def test_chatter_sustains_the_lightly_damped_pair(cfg2):
    """On the circle the slow pair decays as the Euler-discretised linearisation says only without chatter.

    Linearisation at kappa = 1/15.5: continuous-time pair -0.0207 +- 0.974j; the Euler map I + dt A
    has decay rate 0.0112 1/s. Measured from psi_1 over 70-280 s (docs/linearization.md): 0.0100 1/s
    with the interpolated pose, 0.0013 1/s with the nearest sample. Bounds: interpolated within 25 %
    of the Euler-DT rate; nearest sample below a third of it.
    """
    from analysis.linear.linearize import linearize
    from analysis.sim.metrics import oscillation_decay_rate

    lin = linearize(cfg2, kappa=1 / 15.5)
    ev = lin.eigenvalues_dt
    slow = ev[np.argmin(np.abs(np.abs(ev) - 1.0))]
    rate_dt = -math.log(abs(slow)) / cfg2.run.dt_s
    period = 2 * math.pi / abs(np.angle(slow) / cfg2.run.dt_s)
    path = builtin_path("circular", cfg2.run.path_ds_m)
    rates = {}
    for interp in (False, True):
        res = simulate(cfg2.with_overrides({"run": {"interpolate_reference": interp}}), path)
        rates[interp] = oscillation_decay_rate(res.t, res.psi[:, 1], period, 70.0)[0]
    assert rates[True] == pytest.approx(rate_dt, rel=0.25)
    assert rates[False] < rate_dt / 3.0
