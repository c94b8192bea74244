"""Reference paths: continuity, geometry as documented in docs/paths.md, CSV loading and its errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

import analysis.config.paths as P
from analysis.cli import main
from analysis.config.params import load_config
from analysis.errors import ConfigError
from analysis.config.paths import BUILTIN_PATHS, builtin_path, load_csv_path, path_from_waypoints, resolve_path
from analysis.sim.simulate import make_setup, simulate

CFG = load_config()
DS = CFG.run.path_ds_m  # 0.01 m
L2 = CFG.vehicle.L_m[1]

#: Radius (m) of the arcs of each curved path, from the module constants docs/paths.md explains.
RADIUS = {"s-curve": P.S_RADIUS_M, "circular": P.C_RADIUS_M, "figure-eight": P.F_RADIUS_M}
#: Clothoid length (m) of each curved path (the S-curve reversal is 2 x this long and spans 2 kappa).
CLOTHOID = {"s-curve": P.S_CLOTHOID_M, "circular": P.C_CLOTHOID_M, "figure-eight": P.F_CLOTHOID_M}
#: Table 2, BS-RVH |psi_2|max (deg): the radii are chosen so that atan(L_2 / R) equals these.
TABLE2_PSI2 = {"s-curve": 8.82, "circular": 9.16, "figure-eight": 5.58}


@pytest.fixture(scope="module", params=BUILTIN_PATHS)
def path(request):
    return builtin_path(request.param, DS)


def max_clothoid_rate(name: str) -> float:
    """Largest |dkappa/ds| of a built-in path, 1/m^2 (0 for the straight path)."""
    if name == "straight":
        return 0.0
    return (1.0 / RADIUS[name]) / CLOTHOID[name]


def wrap(a):
    return np.arctan2(np.sin(a), np.cos(a))


# --- every built-in path ----------------------------------------------------------------------


def test_documented_dimensions_are_the_module_constants():
    assert P.CLOTHOID_M == 12.0
    assert P.S_CLOTHOID_M == P.C_CLOTHOID_M == P.F_CLOTHOID_M == P.CLOTHOID_M
    assert (P.S_RADIUS_M, P.C_RADIUS_M, P.F_RADIUS_M) == (16.1, 15.5, 25.6)
    assert P.STRAIGHT_LENGTH_M == 60.0
    assert (P.S_TURN_DEG, P.S_LEAD_M, P.C_TURN_DEG, P.C_LEAD_M, P.F_HALF_ANGLE_DEG) == (90.0, 15.0, 360.0, 10.0, 45.0)
    assert DS == 0.01


def test_curvature_is_continuous(path):
    """Consecutive samples differ by at most one clothoid slope times ds.

    A curvature *step* of 1/R would show up as a jump of 1/R (~0.06 /m), four orders of magnitude
    above the bound (~5e-5 /m). The 1e-12 covers float rounding of kappa ~ 0.06.
    """
    dk = np.abs(np.diff(path.kappa))
    bound = max_clothoid_rate(path.name) * DS
    assert dk.max() <= bound * (1 + 1e-9) + 1e-12
    if path.name != "straight":
        # the slope is the documented one, not something gentler: some step reaches the bound
        # within the one-sample slack of sampling a clothoid that starts between two samples
        assert dk.max() >= 0.99 * bound


def test_heading_matches_positions(path):
    """The chord direction of consecutive samples equals the mean of their tangent headings.

    For a curve with heading theta(s) quadratic in s (clothoid; linear on arcs), the chord of a step
    h points along theta at mid-step up to rate h^2 / 24, and the mean of the end headings differs
    from the mid-step heading by rate h^2 / 8; so the difference is at most rate h^2 / 8
    (~7e-8 rad here, exactly 0 on lines and arcs). 1e-9 rad covers the rounding of positions
    accumulated over ~35 000 steps (|x| < 50 m, eps 1e-16 -> ~1e-12 m per 0.01 m step).
    """
    chord = np.arctan2(np.diff(path.y), np.diff(path.x))
    mean = 0.5 * (path.theta[1:] + path.theta[:-1])
    err = np.abs(wrap(chord - mean)).max()
    assert err <= max_clothoid_rate(path.name) * DS**2 / 8 + 1e-9


def test_heading_rate_is_curvature(path):
    """d theta / ds = kappa: the trapezoid rule on kappa reproduces the heading increments.

    It is exact where kappa is linear over the step; a step that straddles a segment boundary (a
    kink of kappa, slope change <= the clothoid rate) is off by at most rate h^2 / 8 (~7e-8 rad).
    """
    dth = np.diff(path.theta)
    trap = np.diff(path.s) * 0.5 * (path.kappa[1:] + path.kappa[:-1])
    assert np.abs(dth - trap).max() <= max_clothoid_rate(path.name) * DS**2 / 8 + 1e-12


def test_arc_length_is_uniform(path):
    """s starts at 0 and steps uniformly by total / ceil(total / ds), i.e. within ds^2 / total of ds."""
    h = np.diff(path.s)
    assert path.s[0] == 0.0
    assert np.ptp(h) <= 1e-10
    assert 0.0 <= DS - h.mean() <= DS**2 / path.length + 1e-12
    # and s is the true arc length of the sampled curve (chord ~ arc to kappa^2 h^3 / 24)
    chords = np.hypot(np.diff(path.x), np.diff(path.y))
    assert np.abs(chords - h).max() <= 1e-9


def test_path_is_sampled_to_its_end(path):
    assert path.n_points == math.ceil(path.length / DS) + 1
    assert np.all(np.isfinite(path.x) & np.isfinite(path.y) & np.isfinite(path.theta) & np.isfinite(path.kappa))


@pytest.mark.parametrize("name", ["s-curve", "circular", "figure-eight"])
def test_radius_gives_table2_psi2(name):
    """On-axle equilibrium psi_2 = atan(L_2 / R_2) equals Table 2's BS-RVH |psi_2|max.

    The radii are given to 0.1 m; d psi / dR = L / (R^2 + L^2) is < 0.01 rad/m here, so rounding
    R by 0.05 m moves psi_2 by < 0.03 deg.
    """
    p = builtin_path(name, DS)
    R = 1.0 / float(np.abs(p.kappa).max())
    assert R == pytest.approx(RADIUS[name], rel=1e-12)
    assert math.degrees(math.atan(L2 / R)) == pytest.approx(TABLE2_PSI2[name], abs=0.03)


def test_straight():
    p = builtin_path("straight", DS)
    assert p.length == pytest.approx(60.0, abs=1e-12)
    assert np.all(p.kappa == 0.0) and np.all(p.theta == 0.0)
    assert np.abs(p.y).max() == 0.0


def test_s_curve_geometry():
    p = builtin_path("s-curve", DS)
    R, c, lead = P.S_RADIUS_M, P.S_CLOTHOID_M, P.S_LEAD_M
    # 15 m lead-in, left 90 deg, reversal clothoid, right 90 deg, 15 m lead-out
    assert p.length == pytest.approx(2 * lead + 2 * (math.pi / 2 * R + c), abs=1e-9)
    lead_in = p.s <= lead
    assert np.all(p.kappa[lead_in] == 0.0)
    assert np.all(np.abs(p.kappa[p.s >= p.length - lead]) <= 1e-12)
    assert p.theta.max() == pytest.approx(math.pi / 2, abs=1e-9)  # the left turn is 90 deg
    assert p.theta[-1] == pytest.approx(0.0, abs=1e-9)  # and the right turn undoes it
    assert p.kappa.max() == pytest.approx(1 / R) and p.kappa.min() == pytest.approx(-1 / R)
    # reversal clothoid: kappa goes +1/R -> -1/R linearly over 2 c, centred at the path middle
    mid = np.abs(p.s - p.length / 2) <= c - DS
    ref = -(p.s[mid] - p.length / 2) / (c * R)
    assert np.abs(p.kappa[mid] - ref).max() <= 1e-9
    assert abs(p.kappa[np.argmin(np.abs(p.s - p.length / 2))]) <= 1 / (c * R) * DS
    # point-symmetric about the middle: end offset lateral = longitudinal displacement from the turns
    assert p.y[-1] == pytest.approx(p.x[-1] - 2 * lead, abs=1e-6)


def test_circular_geometry():
    p = builtin_path("circular", DS)
    R, c, lead = P.C_RADIUS_M, P.C_CLOTHOID_M, P.C_LEAD_M
    assert p.length == pytest.approx(lead + c + 2 * math.pi * R - c / 2, abs=1e-9)
    assert p.theta[-1] - p.theta[0] == pytest.approx(2 * math.pi, abs=1e-9)  # a full 360 deg turn
    assert np.all(p.kappa[p.s <= lead] == 0.0)
    arc = p.s >= lead + c
    assert np.abs(p.kappa[arc] - 1 / R).max() <= 1e-12
    # the arc part lies on a circle of radius R
    xa, ya = p.x[arc], p.y[arc]
    cx, cy = xa[0] - R * math.sin(p.theta[arc][0]), ya[0] + R * math.cos(p.theta[arc][0])
    assert np.abs(np.hypot(xa - cx, ya - cy) - R).max() <= 1e-6


def test_figure_eight_crosses_itself_at_the_origin_and_closes():
    p = builtin_path("figure-eight", DS)
    r = np.hypot(p.x, p.y)
    near = np.flatnonzero(r <= DS)  # samples within one step of the origin
    first = near[p.s[near] < p.length / 2]
    second = near[p.s[near] > p.length / 2]
    assert first.size and second.size
    j1, j2 = first[np.argmin(r[first])], second[np.argmin(r[second])]
    assert r[j1] <= DS / 2 + 1e-9 and r[j2] <= DS / 2 + 1e-9  # the origin lies between two samples
    # the two passes cross at right angles (diagonals at +45 and -45 deg) ...
    assert math.degrees(wrap(p.theta[j1])) == pytest.approx(45.0, abs=1e-6)
    assert abs(math.degrees(wrap(p.theta[j2]))) == pytest.approx(135.0, abs=1e-6)
    # ... and far apart in arc length, far beyond the 2 m reference-point window
    assert p.s[j2] - p.s[j1] > 100.0
    assert p.s[j2] - p.s[j1] > 50 * CFG.run.window_points * DS
    # closed: the end is the start, with the same heading
    assert math.hypot(p.x[-1] - p.x[0], p.y[-1] - p.y[0]) <= 1e-6
    assert abs(wrap(p.theta[-1] - p.theta[0])) <= 1e-9
    # lobes of 270 deg each, right then left
    assert p.theta.min() == pytest.approx(math.radians(45 - 270), abs=1e-9)
    assert p.theta.max() == pytest.approx(math.radians(45), abs=1e-9)
    assert float(np.abs(p.kappa).max()) == pytest.approx(1 / P.F_RADIUS_M)
    # symmetric about the y axis (the lobes mirror each other through the crossing)
    assert p.x.max() == pytest.approx(-p.x.min(), abs=1e-6)


def test_figure_eight_diagonal_half_length():
    d = P._figure_eight_diagonal()
    p = builtin_path("figure-eight", DS)
    lobe = 1.5 * math.pi * P.F_RADIUS_M + P.F_CLOTHOID_M  # 270 deg with two half-turning clothoids
    assert p.length == pytest.approx(4 * d + 2 * lobe, abs=1e-9)
    assert math.hypot(p.x[0], p.y[0]) == pytest.approx(d, abs=1e-9)


def test_figure_eight_reference_index_never_jumps_during_a_run():
    """|v_2| dt = 0.008 m per step < 1 sample, so j advances 0 or 1 per step; 5 allows for transients."""
    res = simulate(CFG, builtin_path("figure-eight", DS))
    dj = np.diff(res.j)
    assert dj.min() >= 0
    assert dj.max() <= 5
    assert res.metrics.completion_pct >= 99.5
    assert res.metrics.status == "completed"


def test_t_max_is_path_dependent():
    for name in BUILTIN_PATHS:
        p = builtin_path(name, DS)
        su = make_setup(CFG, p)
        assert su.t_max == pytest.approx(min(CFG.run.t_max_s, CFG.run.t_max_factor * p.length / abs(CFG.run.v0_m_s)))
    # the longest path, the figure-eight, is 345 m: 1.5 * 345 / 0.4 = 1292 s, just under 1300 s
    assert make_setup(CFG, builtin_path("figure-eight", DS)).t_max < CFG.run.t_max_s


def test_unknown_builtin():
    with pytest.raises(ConfigError) as ei:
        builtin_path("eight", DS)
    msg = str(ei.value)
    assert "\n" not in msg and "'eight'" in msg and all(n in msg for n in BUILTIN_PATHS)


# --- CSV paths --------------------------------------------------------------------------------

R_CIRCLE = 10.0
H_CIRCLE = 0.25  # waypoint spacing along the circle, m


def circle_waypoints():
    t = np.arange(0.0, 1.5 * math.pi, H_CIRCLE / R_CIRCLE)
    return R_CIRCLE * np.cos(t), R_CIRCLE * np.sin(t)


def write_csv(tmp_path, rows, header=True, name="user.csv"):
    p = tmp_path / name
    lines = (["x,y"] if header else []) + [",".join(str(v) for v in r) for r in rows]
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return p


@pytest.mark.parametrize("header", [True, False])
def test_csv_circle_resamples_with_right_curvature(tmp_path, header):
    x, y = circle_waypoints()
    p = load_csv_path(write_csv(tmp_path, zip(x, y), header), DS)
    assert p.name == "user"
    # resampled uniformly along the polyline (whose length is the chord sum)
    h = np.diff(p.s)
    assert np.ptp(h) <= 1e-10 and 0 <= DS - h.mean() <= DS**2 / p.length + 1e-12
    assert p.length == pytest.approx(np.hypot(np.diff(x), np.diff(y)).sum(), rel=1e-12)
    # state tolerance: the samples lie on the polyline, i.e. inside the circle by at most the
    # sagitta h^2 / (8 R) = 0.78 mm, and the heading is the chord's, off the tangent by <= h / (2 R)
    r = np.hypot(p.x, p.y)
    sag = H_CIRCLE**2 / (8 * R_CIRCLE)
    assert r.max() <= R_CIRCLE + 1e-9 and r.min() >= R_CIRCLE - sag - 1e-9
    tangent = np.arctan2(p.y, p.x) + math.pi / 2
    assert np.abs(wrap(p.theta - tangent)).max() <= H_CIRCLE / (2 * R_CIRCLE) + 1e-9
    # curvature 1/R away from the ends (the 1 m smoothing window sees a one-sided polyline there);
    # averaging a polyline's turn over >= 4 chords gives 1/R to O(h^2 / R^2) ~ 6e-4 relative
    inner = (p.s > 1.5) & (p.s < p.length - 1.5)
    assert np.abs(p.kappa[inner] * R_CIRCLE - 1.0).max() <= 1e-3


def test_csv_header_is_optional(tmp_path):
    x, y = circle_waypoints()
    a = load_csv_path(write_csv(tmp_path, zip(x, y), True, "a.csv"), DS)
    b = load_csv_path(write_csv(tmp_path, zip(x, y), False, "b.csv"), DS)
    for k in ("x", "y", "theta", "s", "kappa"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))


def test_csv_extra_numeric_columns_and_blank_lines_are_fine(tmp_path):
    """Numeric extra columns (as ``bsrvh path --csv`` writes theta, s, kappa) are ignored; text columns are not."""
    p = tmp_path / "extra.csv"
    p.write_text("x,y,theta\n0,0,0\n\n10,0,0\n", encoding="utf-8")
    path = load_csv_path(p, DS)
    assert path.length == pytest.approx(10.0) and np.abs(path.kappa).max() <= 1e-12
    p.write_text("x,y,comment\n0,0,a\n\n10,0,b\n", encoding="utf-8")  # was accepted silently
    with pytest.raises(ConfigError, match=r"line 2: .*column 3 'a' is not a number"):
        load_csv_path(p, DS)


@pytest.mark.parametrize("text, needles", [
    ("0,0\n10,0\n0,0.1\n", ["turns by", "waypoint 2", "at most 135 deg"]),  # a 180 deg reversal (cusp)
    ("0,0\n1e7,0\n", ["beyond +-1e+06 m"]),
    ("0,0\n100000,0\n200000,0\n", ["length 2e+05 m"]),
    ("1e15,0\n1e15,1\n", ["waypoint 1 lies beyond"]),
    ("0,0\n1e-8,0\n", ["length 1e-08 m", "[1, 100000] m"]),
    ("0,0\n1_0,0\n", ["line 2", "not two numbers"]),  # Python's float() read 1_0 as 10
    ("0,0\n" + "9" * 200_000 + ",0\n", ["line 2"]),  # a 200 kB field: was _csv.Error
], ids=["cusp", "span-1e7", "too-long", "far-from-origin", "nanometre", "underscore", "huge-field"])
def test_what_cannot_be_a_reference_path_is_rejected(tmp_path, text, needles):
    test_bad_csv(tmp_path, text, needles)


def test_csv_with_a_byte_order_mark_is_accepted(tmp_path):
    """Spreadsheets write a UTF-8 BOM; it used to make the header unreadable."""
    f = tmp_path / "bom.csv"
    f.write_bytes("\ufeffx,y\n0,0\n10,0\n".encode("utf-8"))
    assert load_csv_path(f, DS).length == pytest.approx(10.0)


def test_builtin_path_csv_reloads_as_user_path(tmp_path):
    """``bsrvh path circular --csv`` output is a valid user CSV with the same geometry."""
    ref = builtin_path("circular", 0.1)
    f = tmp_path / "circ.csv"
    f.write_text(ref.to_csv(), encoding="utf-8")
    p = load_csv_path(f, 0.1)
    assert p.length == pytest.approx(ref.length, abs=1e-3)  # 0.1 m chords of R 15.5: 2e-6 relative
    arc = (p.s > P.C_LEAD_M + P.C_CLOTHOID_M + 1.0) & (p.s < p.length - 1.0)
    assert np.abs(p.kappa[arc] * P.C_RADIUS_M - 1.0).max() <= 1e-3


@pytest.mark.parametrize("text, needles", [
    ("x,y\n0,0\n", ["at least two", "got 1"]),
    ("x,y\n", ["at least two", "got 0"]),
    ("0,0\n1,0\n1,0\n2,0\n", ["waypoints 2 and 3", "coincide"]),
    ("0,0\n0,0\n", ["coincide"]),
    ("0,0\nnan,1\n2,0\n", ["waypoint 2", "finite"]),
    ("0,0\n1,inf\n2,0\n", ["waypoint 2", "finite"]),
    ("0,0\n1,-inf\n", ["waypoint 2", "finite"]),
    ("0,0\n1,abc\n2,0\n", ["line 2", "two numbers"]),
    ("x,y\n0,0\n1,\n", ["line 3", "two numbers"]),
    ("0\n1\n2\n", ["line 1", "1 column"]),
], ids=["one-point", "no-points", "duplicate-consecutive", "two-same", "nan", "inf", "minus-inf", "non-numeric",
        "empty-cell", "one-column"])
def test_bad_csv(tmp_path, text, needles):
    f = tmp_path / "bad.csv"
    f.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError) as ei:
        load_csv_path(f, DS)
    msg = str(ei.value)
    assert "\n" not in msg and len(msg) < 300, msg
    for n in needles:
        assert n in msg, msg


def test_missing_csv(tmp_path):
    f = tmp_path / "missing.csv"
    with pytest.raises(ConfigError) as ei:
        resolve_path(str(f), DS)
    msg = str(ei.value)
    assert "\n" not in msg and str(f) in msg and "cannot read" in msg


def test_non_utf8_csv(tmp_path):
    f = tmp_path / "latin.csv"
    f.write_bytes(b"x,y\n0,0\n1,0\xe9\n")
    with pytest.raises(ConfigError) as ei:
        load_csv_path(f, DS)
    assert "\n" not in str(ei.value) and "cannot read" in str(ei.value)


def test_waypoints_api_validates_too():
    with pytest.raises(ConfigError):
        path_from_waypoints("w", np.array([0.0, 1.0]), np.array([0.0, np.nan]), DS)
    p = path_from_waypoints("w", np.array([0.0, 3.0]), np.array([0.0, 4.0]), DS)
    assert p.length == pytest.approx(5.0) and np.allclose(p.theta, math.atan2(4, 3))


def test_resolve_path_dispatches_on_extension(tmp_path):
    f = write_csv(tmp_path, [(0, 0), (5, 0)], name="two.CSV")
    assert resolve_path(str(f), DS).length == pytest.approx(5.0)
    assert resolve_path("straight", DS).name == "straight"


# --- bsrvh path NAME --csv --------------------------------------------------------------------


@pytest.mark.parametrize("name", BUILTIN_PATHS)
def test_cli_path_csv_parses_back(capsys, name):
    assert main(["path", name, "--csv"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0] == "x,y,theta,s,kappa"
    data = np.loadtxt(lines[1:], delimiter=",")
    ref = builtin_path(name, DS)
    assert data.shape == (ref.n_points, 5)
    # written with 10 significant digits: relative 5e-10 of values up to ~350
    for k, col in enumerate(("x", "y", "theta", "s", "kappa")):
        np.testing.assert_allclose(data[:, k], getattr(ref, col), rtol=1e-9, atol=1e-9)


def test_cli_path_csv_n3_uses_the_n3_resolution(capsys):
    assert main(["path", "straight", "--trailers", "3", "--csv"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "x,y,theta,s,kappa"
    assert len(lines) - 1 == builtin_path("straight", load_config(trailers=3).run.path_ds_m).n_points
