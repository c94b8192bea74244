"""Reference paths: straight, S-curve, circular, figure-eight, and user CSV paths.

Every path is given in the travel direction of the last trailer, as arrays ``x, y`` (m),
``theta`` (rad, tangent in the travel direction), ``s`` (m, arc length) and ``kappa`` (1/m, signed,
positive to the left). The built-in paths are defined by *curvature profiles*: sequences of straight
lines, clothoids (curvature linear in arc length) and arcs, so their curvature is continuous by
construction. The profiles are integrated exactly for the heading (piecewise quadratic) and with a
fine composite Simpson rule for the position. Dimensions and their reasons are in docs/paths.md.

Examples
--------
>>> p = builtin_path("circular", ds=0.05)
>>> round(p.length, 2), round(float(abs(p.kappa).max()), 4)
(113.39, 0.0645)
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass
from pathlib import Path as FsPath

import numpy as np

from analysis.config.methods import PathDimensions
from analysis.errors import ConfigError

__all__ = ["BUILTIN_PATHS", "DEFAULT_DIMENSIONS", "ReferencePath", "Segment", "builtin_path", "from_profile",
           "load_csv_path", "path_from_waypoints"]


@dataclass(frozen=True)
class Segment:
    """A piece of a curvature profile: ``length`` m with curvature going linearly ``k0 -> k1`` (1/m)."""

    length: float
    k0: float
    k1: float


@dataclass(frozen=True, eq=False)
class ReferencePath:
    """A resampled reference path (arrays share one index ``j``).

    Attributes
    ----------
    name : str
    x, y : numpy.ndarray
        Positions, m.
    theta : numpy.ndarray
        Tangent heading in the travel direction, rad (continuous, not wrapped).
    s : numpy.ndarray
        Cumulative arc length, m, ``s[0] = 0``.
    kappa : numpy.ndarray
        Signed curvature, 1/m.
    """

    name: str
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    s: np.ndarray
    kappa: np.ndarray

    @property
    def length(self) -> float:
        """Total arc length, m."""
        return float(self.s[-1])

    @property
    def n_points(self) -> int:
        return int(self.s.size)

    def to_dict(self) -> dict:
        return dict(name=self.name, length_m=self.length, n_points=self.n_points,
                    kappa_max_inv_m=float(np.abs(self.kappa).max()))

    def to_csv(self) -> str:
        """CSV text with the header ``x,y,theta,s,kappa``."""
        rows = ["x,y,theta,s,kappa"]
        for a in zip(self.x, self.y, self.theta, self.s, self.kappa):
            rows.append(",".join(f"{v:.10g}" for v in a))
        return "\n".join(rows) + "\n"


def from_profile(name: str, segments: list[Segment], ds: float, x0: float = 0.0, y0: float = 0.0,
                 theta0: float = 0.0) -> ReferencePath:
    """Integrate a curvature profile into a path sampled every ``ds`` m (last sample at the end).

    Examples
    --------
    >>> p = from_profile("quarter", [Segment(math.pi / 2 * 10.0, 0.1, 0.1)], ds=0.01)
    >>> round(float(p.x[-1]), 6), round(float(p.y[-1]), 6), round(float(p.theta[-1]), 6)
    (10.0, 10.0, 1.570796)
    """
    total = sum(seg.length for seg in segments)
    n = max(2, int(math.ceil(total / ds)) + 1)
    s = np.linspace(0.0, total, n)
    edges = np.concatenate([[0.0], np.cumsum([seg.length for seg in segments])])
    # heading at segment starts
    th_start = [theta0]
    for seg in segments:
        th_start.append(th_start[-1] + seg.length * (seg.k0 + seg.k1) / 2.0)

    def kappa_theta(sv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        idx = np.clip(np.searchsorted(edges, sv, side="right") - 1, 0, len(segments) - 1)
        u = sv - edges[idx]
        k0 = np.array([seg.k0 for seg in segments])[idx]
        k1 = np.array([seg.k1 for seg in segments])[idx]
        ln = np.array([seg.length for seg in segments])[idx]
        rate = (k1 - k0) / ln
        kap = k0 + rate * u
        th = np.asarray(th_start)[idx] + k0 * u + 0.5 * rate * u * u
        return kap, th

    kappa, theta = kappa_theta(s)
    # Positions: composite Simpson between consecutive samples (midpoint heading is exact).
    _, th_mid = kappa_theta(0.5 * (s[1:] + s[:-1]))
    h = np.diff(s)
    dx = h / 6.0 * (np.cos(theta[:-1]) + 4.0 * np.cos(th_mid) + np.cos(theta[1:]))
    dy = h / 6.0 * (np.sin(theta[:-1]) + 4.0 * np.sin(th_mid) + np.sin(theta[1:]))
    x = x0 + np.concatenate([[0.0], np.cumsum(dx)])
    y = y0 + np.concatenate([[0.0], np.cumsum(dy)])
    return ReferencePath(name, x, y, theta, s, kappa)


# --- Built-in path dimensions (docs/paths.md explains each number) -------------------------------
#: The default dimensions; the module-level names below are read from it (the numbers live in
#: :class:`analysis.config.methods.PathDimensions` only).
DEFAULT_DIMENSIONS = PathDimensions()
#: Straight path length, m.
STRAIGHT_LENGTH_M = DEFAULT_DIMENSIONS.straight_length_m
#: One clothoid length (m) for every curvature transition of every path (docs/paths.md, sensitivity).
CLOTHOID_M = DEFAULT_DIMENSIONS.clothoid_m
#: Radii (m) of the S-curve, circular and figure-eight arcs (:class:`PathDimensions`).
S_RADIUS_M, C_RADIUS_M, F_RADIUS_M = (DEFAULT_DIMENSIONS.s_radius_m, DEFAULT_DIMENSIONS.c_radius_m,
                                      DEFAULT_DIMENSIONS.f_radius_m)
#: S-curve: turn per arc (deg) and straight lead-in / lead-out (m).
S_TURN_DEG, S_LEAD_M = DEFAULT_DIMENSIONS.s_turn_deg, DEFAULT_DIMENSIONS.s_lead_m
#: Circular: turn (deg) and straight lead-in (m).
C_TURN_DEG, C_LEAD_M = DEFAULT_DIMENSIONS.c_turn_deg, DEFAULT_DIMENSIONS.c_lead_m
#: Figure-eight: half-angle between the two diagonals (deg).
F_HALF_ANGLE_DEG = DEFAULT_DIMENSIONS.f_half_angle_deg
S_CLOTHOID_M = C_CLOTHOID_M = F_CLOTHOID_M = CLOTHOID_M


def _turn(radius: float, turn_deg: float, clothoid: float, sign: float) -> list[Segment]:
    """Clothoid-in, arc, clothoid-out turning ``turn_deg`` in total (sign +1 left, -1 right)."""
    k = sign / radius
    arc = math.radians(turn_deg) * radius - clothoid  # each clothoid turns clothoid / (2 R)
    if arc <= 0:
        raise ValueError("clothoids longer than the turn")
    return [Segment(clothoid, 0.0, k), Segment(arc, k, k), Segment(clothoid, k, 0.0)]


def _straight(d: PathDimensions) -> list[Segment]:
    return [Segment(d.straight_length_m, 0.0, 0.0)]


def _s_curve(d: PathDimensions) -> list[Segment]:
    k, c = 1.0 / d.s_radius_m, d.clothoid_m
    arc = math.radians(d.s_turn_deg) * d.s_radius_m - c  # in: half clothoid, reversal: two halves
    return [Segment(d.s_lead_m, 0.0, 0.0), Segment(c, 0.0, k), Segment(arc, k, k),
            Segment(2 * c, k, -k), Segment(arc, -k, -k), Segment(c, -k, 0.0),
            Segment(d.s_lead_m, 0.0, 0.0)]


def _circular(d: PathDimensions) -> list[Segment]:
    k = 1.0 / d.c_radius_m
    arc = math.radians(d.c_turn_deg) * d.c_radius_m - d.clothoid_m / 2.0
    return [Segment(d.c_lead_m, 0.0, 0.0), Segment(d.clothoid_m, 0.0, k), Segment(arc, k, k)]


def _figure_eight_lobe(d: PathDimensions, sign: float) -> list[Segment]:
    return _turn(d.f_radius_m, 180.0 + 2.0 * d.f_half_angle_deg, d.clothoid_m, sign)


def _figure_eight_diagonal(d: PathDimensions = DEFAULT_DIMENSIONS) -> float:
    """Half-length of each diagonal so that the symmetric lobes close through the crossing (m)."""
    lobe = from_profile("lobe", _figure_eight_lobe(d, -1.0), ds=0.005, theta0=math.radians(d.f_half_angle_deg))
    # A symmetric lobe is mirror-symmetric about its mid-normal (horizontal here): the exit lies
    # on the mirrored diagonal if the entry is at height |dy| / 2 on the first one.
    return abs(float(lobe.y[-1])) / 2.0 / math.sin(math.radians(d.f_half_angle_deg))


def _figure_eight(d: PathDimensions) -> tuple[list[Segment], float, float, float]:
    half = _figure_eight_diagonal(d)
    phi = math.radians(d.f_half_angle_deg)
    segs = [Segment(2 * half, 0.0, 0.0), *_figure_eight_lobe(d, -1.0), Segment(2 * half, 0.0, 0.0),
            *_figure_eight_lobe(d, +1.0)]
    # start at the lower-left end of the first diagonal, crossing at the origin
    return segs, -half * math.cos(phi), -half * math.sin(phi), phi


BUILTIN_PATHS = ("straight", "s-curve", "circular", "figure-eight")


def builtin_path(name: str, ds: float, dims: PathDimensions | None = None) -> ReferencePath:
    """One of :data:`BUILTIN_PATHS`, sampled every ``ds`` m.

    Parameters
    ----------
    name : str
        One of :data:`BUILTIN_PATHS`.
    ds : float
        Sampling step, m.
    dims : PathDimensions, optional
        Lengths (m), radii (m) and turns (deg) of the paths; default :data:`DEFAULT_DIMENSIONS`.

    Raises
    ------
    ConfigError
        For an unknown name, or ``dims`` that is not a :class:`PathDimensions`.
    """
    d = DEFAULT_DIMENSIONS if dims is None else dims
    if not isinstance(d, PathDimensions):
        raise ConfigError(f"dims = {dims!r}: must be an analysis.config.methods.PathDimensions")
    if name == "straight":
        return from_profile(name, _straight(d), ds)
    if name == "s-curve":
        return from_profile(name, _s_curve(d), ds)
    if name == "circular":
        return from_profile(name, _circular(d), ds)
    if name == "figure-eight":
        segs, x0, y0, th0 = _figure_eight(d)
        return from_profile(name, segs, ds, x0, y0, th0)
    raise ConfigError(f"--path {name!r}: unknown path; choose one of {', '.join(BUILTIN_PATHS)} or a FILE.csv")


#: Limits on what can be a reference path (every path, built-in or from a file, passes through them).
MAX_COORDINATE_M = 1e6  # |x|, |y|: beyond, a 0.01 m step is lost in the rounding of the coordinates
MAX_LENGTH_M = 1e5  # total length
MIN_LENGTH_M = 1.0  # total length (a shorter path "completes" in a few steps)
MAX_RESAMPLED_POINTS = 2_000_000  # length / ds
MAX_CORNER_DEG = 135.0  # turn between consecutive waypoint segments: a cusp needs a direction change
MAX_CSV_BYTES = 64 << 20
_NUMBER = re.compile(r"\s*[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?\s*|\s*[+-]?(inf|nan)\s*", re.IGNORECASE)


def _check_polyline(name: str, x: np.ndarray, y: np.ndarray, seg: np.ndarray, ds: float) -> None:
    """Reject what cannot be a reference path: extreme coordinates or spans, cusps, too short or too long."""
    big = np.flatnonzero((np.abs(x) > MAX_COORDINATE_M) | (np.abs(y) > MAX_COORDINATE_M))
    if big.size:
        raise ConfigError(f"path {name}: waypoint {int(big[0]) + 1} lies beyond +-{MAX_COORDINATE_M:g} m "
                          "(shift the path towards the origin)")
    length = float(seg.sum())
    if not MIN_LENGTH_M <= length <= MAX_LENGTH_M:
        raise ConfigError(f"path {name}: length {length:.4g} m; must be in [{MIN_LENGTH_M:g}, {MAX_LENGTH_M:g}] m")
    if length / ds > MAX_RESAMPLED_POINTS:
        raise ConfigError(f"path {name}: {length:.4g} m at run.path_ds_m = {ds:g} m gives {length / ds:.3g} points; "
                          f"at most {MAX_RESAMPLED_POINTS:.0e} (raise run.path_ds_m)")
    if seg.size >= 2:
        h = np.arctan2(np.diff(y), np.diff(x))
        turn = np.abs(np.degrees(np.arctan2(np.sin(np.diff(h)), np.cos(np.diff(h)))))
        cusp = np.flatnonzero(turn > MAX_CORNER_DEG)
        if cusp.size:
            k = int(cusp[0])
            raise ConfigError(f"path {name}: the path turns by {turn[k]:.1f} deg at waypoint {k + 2}; at most "
                              f"{MAX_CORNER_DEG:g} deg between segments (a cusp needs a change of direction)")


def path_from_waypoints(name: str, x: np.ndarray, y: np.ndarray, ds: float) -> ReferencePath:
    """Resample waypoints every ``ds`` m along the polyline, with curvature from a smoothing fit.

    The polyline is resampled by arc length, headings come from central differences of the
    resampled points and curvature from the derivative of the unwrapped heading, smoothed over a
    window of about 1 m so that polyline corners do not produce spikes.

    Raises
    ------
    ConfigError
        Fewer than two distinct points, non-finite values, a zero-length segment, or a polyline that
        cannot be a reference (:func:`_check_polyline`: coordinates beyond ``MAX_COORDINATE_M``, length
        outside ``[MIN_LENGTH_M, MAX_LENGTH_M]``, more than ``MAX_RESAMPLED_POINTS`` points, a corner
        sharper than ``MAX_CORNER_DEG``), each naming the waypoint.
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    if x.size < 2:
        raise ConfigError(f"path {name}: needs at least two distinct waypoints, got {x.size}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        k = int(np.flatnonzero(~(np.isfinite(x) & np.isfinite(y)))[0])
        raise ConfigError(f"path {name}: waypoint {k + 1} is not finite (x, y must be finite numbers in m)")
    seg = np.hypot(np.diff(x), np.diff(y))
    if np.any(seg <= 1e-9):
        k = int(np.flatnonzero(seg <= 1e-9)[0])
        raise ConfigError(f"path {name}: waypoints {k + 1} and {k + 2} coincide (zero-length segment)")
    _check_polyline(name, x, y, seg, ds)
    s_raw = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(3, int(math.ceil(s_raw[-1] / ds)) + 1)
    s = np.linspace(0.0, s_raw[-1], n)
    xs = np.interp(s, s_raw, x)
    ys = np.interp(s, s_raw, y)
    theta = np.unwrap(np.arctan2(np.gradient(ys, s), np.gradient(xs, s)))
    kappa = np.gradient(theta, s)
    w = max(1, int(round(1.0 / ds)))
    if w > 1 and kappa.size > w:
        kernel = np.ones(w) / w
        kappa = np.convolve(np.pad(kappa, (w // 2, w - 1 - w // 2), mode="edge"), kernel, mode="valid")
    return ReferencePath(name, xs, ys, theta, s, kappa)


def load_csv_path(path: str | FsPath, ds: float) -> ReferencePath:
    """Load a user path from a CSV of ``x,y`` waypoints (m); a header row ``x,y`` (or ``x_m,y_m``) is optional.

    Raises
    ------
    ConfigError
        Unreadable file, malformed rows, or an invalid polyline.
    """
    p = FsPath(path)
    try:
        with open(p, "rb") as fh:
            raw = fh.read(MAX_CSV_BYTES + 1)
        if len(raw) > MAX_CSV_BYTES:
            raise ConfigError(f"--path {path}: larger than {MAX_CSV_BYTES >> 20} MiB of waypoints")
        text = raw.decode("utf-8-sig")  # a byte-order mark, as spreadsheets write it, is accepted
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"--path {path}: cannot read CSV ({getattr(exc, 'strerror', None) or exc})") from None
    xs, ys = [], []
    reader = csv.reader(text.splitlines())
    try:
        rows = list(reader)
    except csv.Error as exc:
        raise ConfigError(f"--path {path}: line {reader.line_num}: malformed CSV ({exc})") from None
    for lineno, row in enumerate(rows, start=1):
        if not row or all(not c.strip() for c in row):
            continue
        if lineno == 1 and row[0].strip().lower() in ("x", "x_m"):
            continue
        if len(row) < 2:
            raise ConfigError(f"--path {path}: line {lineno} has {len(row)} column(s); need x,y in m")
        bad = next((k for k, c in enumerate(row) if not _NUMBER.fullmatch(c)), None)
        if bad is not None:
            cell = row[bad] if len(row[bad]) <= 40 else row[bad][:40] + "..."
            what = "is not two numbers x,y in m" if bad < 2 else f"column {bad + 1} {cell!r} is not a number"
            shown = ",".join(row) if len(",".join(row)) <= 80 else ",".join(row)[:80] + "..."
            raise ConfigError(f"--path {path}: line {lineno}: {shown!r} {what}")
        xs.append(float(row[0]))
        ys.append(float(row[1]))
    return path_from_waypoints(p.stem, np.array(xs), np.array(ys), ds)


def resolve_path(spec: str, ds: float) -> ReferencePath:
    """A built-in path by name, or a CSV file by its path (``*.csv``)."""
    if spec.lower().endswith(".csv"):
        return load_csv_path(spec, ds)
    return builtin_path(spec, ds)
