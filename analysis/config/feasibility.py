"""Path feasibility: the steering and hitch angles a reference path asks of the chain, against the limits.

The on-axle chain is differentially flat with the last axle as flat output: the last trailer's path
fixes every hitch angle and the steering. The check uses the **quasi-static flat map**, exact on lines
and arcs: at each station, with the last axle's curvature ``kappa_N`` (1/m), front-wards

    kappa_{i-1} = kappa_i / sqrt(1 + L_i^2 kappa_i^2)      (R_{i-1}^2 = R_i^2 + L_i^2),
    psi_i = s_v atan(L_i kappa_i),      delta = s_v atan(L_0 kappa_0),

with ``s_v = sign(v0)`` (-1 in reverse), the signs of :func:`derivations.equilibria.steady_turn`.
The last axle moves at ``u_N = |v0| prod_i cos(psi_i)`` (m/s), so the steering rate is
``delta_dot = (d delta / d s) u_N`` (rad/s), with ``d delta / d s`` the **one-sided (forward)
difference between consecutive samples**, ``(delta[j+1] - delta[j]) / (s[j+1] - s[j])`` with the mean
``u_N`` of the two samples, stored at station ``s[j]`` (the last sample repeats the last interval):
a change of ``delta`` between two samples has to happen while the last axle covers that interval.

Why quasi-static: the exact flat map is
``kappa_{i-1} = cos(psi_i) (kappa_i + L_i kappa_i' / (1 + L_i^2 kappa_i^2))``, so tracking with zero
error needs ``kappa`` in C^N for a bounded ``delta`` (about C^{N+1} for ``delta_dot``). The built-in
clothoid paths have only continuous curvature (piecewise-constant ``kappa'``): for N >= 2 the exact map
asks for impulsive steering at every clothoid/arc junction, which no tracking law achieves and which
the tracking error absorbs. The quasi-static map (the steady turn at the local curvature, plus the rate
of its change) is the standard practical requirement. A curvature *step* shows up as a ``delta_dot``
spike that the rate limit cannot follow; the continuity figures (largest ``|Delta kappa|`` between
samples and largest ``|d kappa / d s|``) are reported, with no threshold of their own.

Limits: ``|delta| <= delta_max``, ``|delta_dot| <= delta_rate_max``, ``|psi_i| <= min(psi_i,max,
psi_jk)``. Every finite ``kappa_N`` admits a finite steady turn (``R_{i-1} > R_i > 0``, ``|psi_i| < 90``
deg), so only a non-finite curvature is rejected (:class:`ConfigError`).

Examples
--------
>>> from analysis.config.params import load_config
>>> from analysis.config.paths import Segment, builtin_path, from_profile
>>> cfg = load_config()
>>> r = check_path(cfg, builtin_path("circular", cfg.run.path_ds_m))
>>> r.feasible, round(r.maxima["delta"][0] * 180 / 3.141592653589793, 2)
(True, 9.46)
>>> step = from_profile("step", [Segment(20, 0, 0), Segment(30, 1 / 15.5, 1 / 15.5)], cfg.run.path_ds_m)
>>> v = check_path(cfg, step).first_violation
>>> v.quantity, round(v.s_m, 2), v.unit
('delta_dot', 19.99, 'deg/s')
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from analysis.config.params import Config
from analysis.config.paths import ReferencePath
from analysis.errors import ConfigError

__all__ = ["InfeasiblePathWarning", "PathFeasibility", "Violation", "check_path", "infeasibility_warning"]


class InfeasiblePathWarning(UserWarning):
    """A reference path asks for more steering, steering rate or articulation than the limits allow."""


@dataclass(frozen=True)
class Violation:
    """The first station where one quantity exceeds its limit.

    Attributes
    ----------
    s_m : float
        Station (arc length of the last trailer's path), m.
    quantity : str
        ``"delta"``, ``"delta_dot"`` or ``"psi_i"`` (i = 1..N).
    value, limit : float
        ``|quantity|`` there and its limit, in ``unit``.
    unit : str
        ``"deg"`` or ``"deg/s"``.
    """

    s_m: float
    quantity: str
    value: float
    limit: float
    unit: str

    def to_dict(self) -> dict:
        return dict(s_m=self.s_m, quantity=self.quantity, value=self.value, limit=self.limit, unit=self.unit)

    def text(self) -> str:
        """``s = 19.99 m: |delta_dot| = 374.11 deg/s > 110 deg/s``."""
        return f"s = {self.s_m:.2f} m: |{self.quantity}| = {self.value:.2f} {self.unit} > {self.limit:g} {self.unit}"


@dataclass(frozen=True, eq=False)
class PathFeasibility:
    """The quasi-static requirements of a path for one configuration (profiles share the index ``j``).

    Attributes
    ----------
    path, N, v0 : str, int, float
        Path name, number of trailers, tractor speed (m/s, negative in reverse).
    s, kappa : numpy.ndarray
        Stations (m) and the last trailer's curvature (1/m).
    delta_rad, delta_dot_rad_s : numpy.ndarray
        Required steering angle (rad) and rate (rad/s).
    psi_rad : numpy.ndarray
        ``(N, n)`` required hitch angles psi_1..psi_N, rad.
    delta_max_rad, delta_rate_max_rad_s : float
        Limits used, rad and rad/s.
    psi_max_rad : tuple of float
        ``min(psi_i,max, psi_jk)`` per trailer, rad.
    violations : list of Violation
        The first violation of each quantity, ordered by station.
    maxima : dict
        ``quantity -> (max |value| in rad or rad/s, station in m)``.
    kappa_step_max, kappa_step_s_m : float
        Largest ``|kappa[j+1] - kappa[j]|`` (1/m) and its station ``s[j]`` (m).
    kappa_slope_max, kappa_slope_s_m : float
        Largest forward-difference ``|d kappa / d s|`` (1/m^2) and its station (m).

    Every station of a maximum is the first one where it is reached (to 1e-9 relative).
    """

    path: str
    N: int
    v0: float
    s: np.ndarray
    kappa: np.ndarray
    delta_rad: np.ndarray
    delta_dot_rad_s: np.ndarray
    psi_rad: np.ndarray
    delta_max_rad: float
    delta_rate_max_rad_s: float
    psi_max_rad: tuple
    violations: list = field(default_factory=list)
    maxima: dict = field(default_factory=dict)
    kappa_step_max: float = 0.0
    kappa_step_s_m: float = 0.0
    kappa_slope_max: float = 0.0
    kappa_slope_s_m: float = 0.0

    @property
    def feasible(self) -> bool:
        return not self.violations

    @property
    def first_violation(self) -> Violation | None:
        return self.violations[0] if self.violations else None

    def limit_of(self, quantity: str) -> float:
        """The limit of ``quantity`` in rad or rad/s."""
        if quantity == "delta":
            return self.delta_max_rad
        if quantity == "delta_dot":
            return self.delta_rate_max_rad_s
        return self.psi_max_rad[int(quantity.split("_")[1]) - 1]

    def summary(self) -> str:
        """``feasible`` or ``infeasible: first at s = ... m: |q| = ... > ...``."""
        v = self.first_violation
        return "feasible" if v is None else f"infeasible: first at {v.text()}"

    def to_dict(self, profiles: bool = False) -> dict:
        """JSON-ready summary (degrees for angles); ``profiles=True`` adds every station's values."""
        v = self.first_violation
        out = dict(
            path=self.path, trailers=self.N, v0_m_s=self.v0, n_points=int(self.s.size), length_m=float(self.s[-1]),
            method="quasi-static flat map; delta_dot from forward differences along s",
            feasible=self.feasible, summary=self.summary(),
            first_violation=None if v is None else v.to_dict(), violations=[w.to_dict() for w in self.violations],
            limits=dict(delta_max_deg=math.degrees(self.delta_max_rad),
                        delta_rate_max_deg_s=math.degrees(self.delta_rate_max_rad_s),
                        psi_max_deg=[math.degrees(p) for p in self.psi_max_rad]),
            maxima={q: {f"max_abs_{_key(q)}": math.degrees(val), "s_m": st,
                        f"limit_{_key(q)}": math.degrees(self.limit_of(q))}
                    for q, (val, st) in self.maxima.items()},
            curvature=dict(kappa_max_abs_inv_m=float(np.abs(self.kappa).max()),
                           step_max_inv_m=self.kappa_step_max, step_s_m=self.kappa_step_s_m,
                           slope_max_inv_m2=self.kappa_slope_max, slope_s_m=self.kappa_slope_s_m),
        )
        if profiles:
            out["profiles"] = dict(s_m=self.s.tolist(), kappa_inv_m=self.kappa.tolist(),
                                   delta_deg=np.degrees(self.delta_rad).tolist(),
                                   delta_dot_deg_s=np.degrees(self.delta_dot_rad_s).tolist(),
                                   psi_deg=np.degrees(self.psi_rad).tolist())
        return out

    def plot(self):
        """Three panels against s: delta, delta_dot and every psi_i with their limits; returns the Figure."""
        from matplotlib.figure import Figure

        from analysis.plotting import BODY_COLOURS

        fig = Figure(figsize=(9, 7.5))
        axes = fig.subplots(3, 1, sharex=True)
        s = self.s
        rows = [(axes[0], [("delta", np.degrees(self.delta_rad), "k")], "delta [deg]"),
                (axes[1], [("delta_dot", np.degrees(self.delta_dot_rad_s), "k")], "delta_dot [deg/s]"),
                (axes[2], [(f"psi_{i + 1}", np.degrees(self.psi_rad[i]), BODY_COLOURS[(i + 1) % len(BODY_COLOURS)])
                           for i in range(self.N)], "psi_i [deg]")]
        for ax, curves, label in rows:
            for q, y, colour in curves:
                lim = math.degrees(self.limit_of(q))
                ax.plot(s, y, color=colour, lw=1.0, label=q)
                for sign in (1.0, -1.0):
                    ax.axhline(sign * lim, color=colour, ls="--", lw=0.8, alpha=0.7)
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8, loc="upper right", ncol=max(1, len(curves)))
        v = self.first_violation
        if v is not None:
            idx = 0 if v.quantity == "delta" else 1 if v.quantity == "delta_dot" else 2
            for ax in axes:
                ax.axvline(v.s_m, color="tab:red", lw=0.8, alpha=0.6)
            j = int(np.searchsorted(self.s, v.s_m))
            y = [self.delta_rad, self.delta_dot_rad_s][idx] if idx < 2 else self.psi_rad[int(v.quantity[4:]) - 1]
            axes[idx].plot([v.s_m], [math.degrees(float(y[j]))], "o", color="tab:red", ms=6, mfc="none")
        axes[2].set_xlabel("s [m]")
        fig.suptitle(f"{self.path}, N = {self.N}, v0 = {self.v0:g} m/s: {self.summary()}", fontsize=10)
        fig.tight_layout()
        return fig


def _unit(quantity: str) -> str:
    return "deg/s" if quantity == "delta_dot" else "deg"


def _key(quantity: str) -> str:
    """Unit as a key suffix: ``deg`` or ``deg_s``."""
    return _unit(quantity).replace("/", "_")


def _first_above(name: str, values: np.ndarray, limit: float, s: np.ndarray) -> Violation | None:
    """The first station where ``|values| > limit`` (rad or rad/s), reported in degrees."""
    over = np.flatnonzero(np.abs(values) > limit)
    if not over.size:
        return None
    j = int(over[0])
    return Violation(float(s[j]), name, math.degrees(abs(float(values[j]))), math.degrees(limit), _unit(name))


def _first_max(a: np.ndarray) -> int:
    """First index where ``a`` reaches its maximum to 1e-9 relative (a clothoid's slope ties at rounding level)."""
    return int(np.flatnonzero(a >= a.max() * (1.0 - 1e-9))[0])


@lru_cache(maxsize=None)
def _steady_turn(N: int, reverse: bool):
    """The closed-form steady turn of :func:`derivations.equilibria.steady_turn` (``feedforward=True``: the path
    radius is the last axle's, ``R_N``), lambdified per turn direction: ``(R_N, L0..LN) -> (psi_1..psi_N, delta,
    u_N / |v0|)``."""
    import sympy as sp

    from derivations.equilibria import steady_turn
    from derivations.kinematics import chain_symbols

    v0, L = chain_symbols(N)  # the steady turn's symbols, without deriving the law (steady_turn is on disk)
    out = {}
    for sigma in (1, -1):
        st = steady_turn(N, sigma, reverse, feedforward=True)
        out[sigma] = sp.lambdify((st.R_N, *L), [list(st.psi[1:]), st.delta, st.u_N.subs(v0, 1)], modules="numpy")
    return out


def flat_map(kappa: np.ndarray, L0: float, L: tuple, s_v: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quasi-static flat map: ``(delta, psi (N, n), u_N / |v0|)`` for last-axle curvatures ``kappa`` (1/m).

    At every station the steady turn of :func:`derivations.equilibria.steady_turn` with path radius
    ``R_N = 1 / |kappa|`` (the ``bsrvh-ff`` turn, whose geometry is the chain's alone); a straight station
    (``kappa = 0``) is the straight chain.

    Examples
    --------
    >>> d, psi, c = flat_map(np.array([1 / 15.5]), 2.65, (2.5, 2.5), -1.0)
    >>> round(math.degrees(d[0]), 2), [round(math.degrees(p[0]), 2) for p in psi]
    (-9.46, [-9.05, -9.16])
    """
    k = np.asarray(kappa, dtype=float)
    turn = _steady_turn(len(L), s_v < 0)
    psi = np.zeros((len(L), k.size))
    delta = np.zeros(k.size)
    speed = np.ones(k.size)
    for sigma in (1, -1):
        sel = (k > 0) if sigma == 1 else (k < 0)
        if not np.any(sel):
            continue
        p, d, u = turn[sigma](1.0 / np.abs(k[sel]), float(L0), *map(float, L))
        psi[:, sel] = np.array([np.broadcast_to(x, (int(sel.sum()),)) for x in p])
        delta[sel], speed[sel] = d, u
    return delta, psi, speed


def check_path(cfg: Config, path: ReferencePath) -> PathFeasibility:
    """Steering angle, steering rate and hitch angles that ``path`` asks for, against ``cfg.limits``.

    Parameters
    ----------
    cfg : Config
        Geometry ``vehicle.L0_m``, ``vehicle.L_m`` (m), speed ``run.v0_m_s`` (m/s) and ``limits`` (deg, deg/s).
    path : ReferencePath
        The last trailer's path (``s`` m, ``kappa`` 1/m).

    Returns
    -------
    PathFeasibility

    Raises
    ------
    ConfigError
        A non-finite curvature (it admits no steady turn), or fewer than two strictly increasing stations.
    """
    s = np.asarray(path.s, dtype=float)
    kappa = np.asarray(path.kappa, dtype=float)
    if s.size < 2 or not np.all(np.diff(s) > 0):
        raise ConfigError(f"path {path.name}: needs at least two stations with strictly increasing s (m)")
    if not np.all(np.isfinite(kappa)):
        j = int(np.flatnonzero(~np.isfinite(kappa))[0])
        raise ConfigError(f"path {path.name}: curvature at s = {s[j]:.4g} m is not finite (no steady turn)")
    v0 = float(cfg.run.v0_m_s)
    s_v = -1.0 if cfg.run.reverse else 1.0
    delta, psi, speed = flat_map(kappa, float(cfg.vehicle.L0_m), tuple(cfg.vehicle.L_m), s_v)
    u_n = abs(v0) * speed
    ds = np.diff(s)
    rate = np.diff(delta) / ds * 0.5 * (u_n[1:] + u_n[:-1])
    delta_dot = np.concatenate([rate, rate[-1:]])
    lim = cfg.limits
    psi_max = tuple(math.radians(min(p, lim.psi_jackknife_deg)) for p in lim.psi_cmd_max_deg)
    series = [("delta", delta, math.radians(lim.delta_max_deg)),
              ("delta_dot", delta_dot, math.radians(lim.delta_rate_max_deg_s))]
    series += [(f"psi_{i + 1}", psi[i], psi_max[i]) for i in range(cfg.N)]
    found = [_first_above(q, y, limit, s) for q, y, limit in series]
    violations = sorted((v for v in found if v is not None), key=lambda v: v.s_m)
    maxima = {q: (float(np.abs(y).max()), float(s[_first_max(np.abs(y))])) for q, y, _ in series}
    dk = np.abs(np.diff(kappa))
    slope = dk / ds
    js, jd = _first_max(dk), _first_max(slope)
    return PathFeasibility(path=path.name, N=cfg.N, v0=v0, s=s, kappa=kappa, delta_rad=delta,
                           delta_dot_rad_s=delta_dot, psi_rad=psi, delta_max_rad=math.radians(lim.delta_max_deg),
                           delta_rate_max_rad_s=math.radians(lim.delta_rate_max_deg_s), psi_max_rad=psi_max,
                           violations=violations, maxima=maxima, kappa_step_max=float(dk[js]),
                           kappa_step_s_m=float(s[js]), kappa_slope_max=float(slope[jd]),
                           kappa_slope_s_m=float(s[jd]))


#: Cache of :func:`infeasibility_warning`: key (path identity by content, relevant cfg values) -> text.
_WARNINGS: dict[tuple, str | None] = {}
_WARNINGS_MAX = 64


def infeasibility_warning(cfg: Config, path: ReferencePath) -> str | None:
    """A one-line warning if ``path`` is infeasible for ``cfg`` (None if feasible); cached, so repeats are cheap.

    The cache key is the path's name, size, length and a hash of its curvature samples, and the
    geometry, speed and limits of ``cfg`` (no object ids). A non-finite curvature gives its message.

    Examples
    --------
    >>> from analysis.config.params import load_config
    >>> from analysis.config.paths import builtin_path
    >>> cfg = load_config()
    >>> infeasibility_warning(cfg, builtin_path("straight", cfg.run.path_ds_m)) is None
    True
    """
    lim = cfg.limits
    key = (path.name, path.n_points, float(path.s[-1]), hash(np.asarray(path.kappa, dtype=float).tobytes()),
           float(cfg.vehicle.L0_m), tuple(cfg.vehicle.L_m), float(cfg.run.v0_m_s), bool(cfg.run.reverse),
           lim.delta_max_deg, lim.delta_rate_max_deg_s, tuple(lim.psi_cmd_max_deg), lim.psi_jackknife_deg)
    if key not in _WARNINGS:
        try:
            r = check_path(cfg, path)
            msg = None if r.feasible else (f"path {path.name} is infeasible for N = {cfg.N} at v0 = {r.v0:g} m/s "
                                           f"(quasi-static flat map): first at {r.first_violation.text()}; "
                                           "bsrvh path --check reports it in full")
        except ConfigError as exc:
            msg = str(exc)
        if len(_WARNINGS) >= _WARNINGS_MAX:
            _WARNINGS.pop(next(iter(_WARNINGS)))
        _WARNINGS[key] = msg
    return _WARNINGS[key]
