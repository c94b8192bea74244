"""Validated, frozen parameter sets (units in every field name and docstring).

The embedded defaults are the TOML files in ``analysis/data`` (the paper's Table 1 and Section 3.3
gains for N = 2; Section 4.4 for N = 3). This module holds *no* default values of its own: every
field must come from the merged TOML, so a default can never be repeated in two places.

A user TOML overrides any field of the embedded default. Unknown keys, wrong types, NaN/inf,
out-of-range values and per-trailer lists whose length does not match N are rejected with a
one-line :class:`ConfigError` naming the field and the allowed range.

Examples
--------
>>> cfg = load_config()
>>> cfg.N, cfg.vehicle.L_m, cfg.bsrvh.K_psi
(2, (2.5, 2.5), (2.0, 1.0))
>>> cfg.with_overrides({"run": {"dt_s": -1.0}})
Traceback (most recent call last):
...
analysis.errors.ConfigError: run.dt_s = -1.0: must be a finite number in (0, 1] s
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

from analysis.errors import ConfigError

__all__ = [
    "BSRVHGains",
    "CURVGains",
    "Actuator",
    "Config",
    "DSEGains",
    "Limits",
    "LookAhead",
    "RunSettings",
    "Sensing",
    "Slip",
    "Speed",
    "Vehicle",
    "config_reference",
    "default_config_dict",
    "load_config",
]


def _p(unit: str, doc: str, lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
       hi_open: bool = False, kind: type = float, per_body: int | None = None, options: tuple = ()) -> Any:
    """Declare a parameter: unit, meaning and allowed range.

    ``per_body`` is ``None`` for a scalar; otherwise the field is a list whose required length is
    ``N + per_body`` (0: one per trailer, 1: one per body including the tractor). ``kind=str`` fields take one
    of ``options``.
    """
    return field(metadata=dict(unit=unit, doc=doc, lo=lo, hi=hi, lo_open=lo_open, hi_open=hi_open,
                               kind=kind, per_body=per_body, options=tuple(options)))


@dataclass(frozen=True)
class Vehicle:
    """Chain geometry (Table 1)."""

    L0_m: float = _p("m", "tractor wheelbase L_0", 0.0, 100.0, lo_open=True)
    L_m: tuple[float, ...] = _p("m", "hitch-to-axle lengths L_1..L_N, one per trailer", 0.0, 100.0,
                                lo_open=True, per_body=0)
    hitch_offsets_m: tuple[float, ...] = _p("m", "hitch offsets a_1..a_N: hitch i lies a_i behind the rear axle of "
                                            "body i-1 (0: on-axle, the paper; < 0: ahead of it, a fifth wheel); "
                                            "each |a_i| < L_i", -100.0, 100.0, per_body=0)


@dataclass(frozen=True)
class Limits:
    """Steering and articulation limits (Table 1)."""

    delta_max_deg: float = _p("deg", "steering-angle magnitude limit delta_max", 0.0, 90.0, lo_open=True, hi_open=True)
    delta_rate_max_deg_s: float = _p("deg/s", "steering-rate magnitude limit", 0.0, 10000.0, lo_open=True)
    psi_cmd_max_deg: tuple[float, ...] = _p("deg", "desired hitch-angle command limits psi_i,max, one per trailer",
                                            0.0, 90.0, lo_open=True, hi_open=True, per_body=0)
    psi_jackknife_deg: float = _p("deg", "jackknife threshold psi_jk on |psi_i|", 0.0, 180.0, lo_open=True)


@dataclass(frozen=True)
class BSRVHGains:
    """BS-RVH gains (Section 3.3)."""

    K_ct: float = _p("1/s", "lateral-error gain in the corrected heading error, Eq. (15)", 0.0, 1e3, lo_open=True)
    K_soft: float = _p("m/s", "softening speed in Eq. (15)", 0.0, 1e3, lo_open=True)
    K_head: float = _p("1/s", "heading-error gain, Eq. (16)", 0.0, 1e3, lo_open=True)
    K_psi: tuple[float, ...] = _p("1/s", "hitch-error gains K_psi1..K_psiN, Eq. (17)", 0.0, 1e3,
                                  lo_open=True, per_body=0)
    feedforward: bool = _p("-", "false: the paper's Eq. (16); true: the bsrvh-ff variant, theta_N,d' = kappa_ref u_N "
                           "+ K_head e_h (curvature feed-forward; --controller bsrvh-ff sets it)", kind=bool)
    kappa_preview_m: float = _p("m", "bsrvh-ff: kappa_ref is the mean path curvature over this arc length ahead of "
                                "the reference sample (0: the sample's own; equal to kappa on every arc)", 0.0, 100.0)
    offset_aware: bool = _p("-", "false: Eq. (17) as published (on-axle model); true: Eq. (17) inverted for the "
                            "off-axle hitches of vehicle.hitch_offsets_m (derivations/bsrvh.py)", kind=bool)


@dataclass(frozen=True)
class LookAhead:
    """Look-ahead scheduling of DSE and CURV (Section 3.3, Eq. 29; the formula is ours, docs/baselines.md).

    ``lambda_d = sat(1 - kappa_weight_m |kappa_ref| + psi_weight_per_rad max_i |psi_i|, lambda_min, lambda_max)``
    and ``L_d,i = max(L_d,i^min, m_c lambda_d L_d,i^min)`` with the controller multiplier ``m_c``.
    """

    L_min_m: tuple[float, ...] = _p("m", "minimum look-aheads L_d,0^min..L_d,N^min, tractor first (Eq. 29)",
                                    0.0, 100.0, lo_open=True, per_body=1)
    lambda_min: float = _p("-", "lower bound of the curvature-articulation scheduling term", 0.0, 10.0, lo_open=True)
    lambda_max: float = _p("-", "upper bound of the curvature-articulation scheduling term", 0.0, 10.0, lo_open=True)
    kappa_weight_m: float = _p("m", "decrease of lambda_d per unit |kappa_ref| (1/m)", 0.0, 1e3)
    psi_weight_per_rad: float = _p("1/rad", "increase of lambda_d per rad of max_i |psi_i|", 0.0, 1e3)


@dataclass(frozen=True)
class DSEGains:
    """DSE, the direct single-trailer extension of reverse pure pursuit (Section 3.1; docs/baselines.md)."""

    K_DSE: float = _p("rad/rad", "gain on the equivalent virtual hitch-angle error theta_0 - theta_N (Section 3.3)",
                      0.0, 1e3, lo_open=True)
    multiplier: float = _p("-", "controller look-ahead multiplier m_DSE", 0.0, 100.0, lo_open=True)
    per_body_targets: bool = _p("-", "true: a pure-pursuit target per body (L_d,0..L_d,N); false: one target for "
                                "the last trailer and an equivalent trailer of length sum L_i", kind=bool)


@dataclass(frozen=True)
class CURVGains:
    """CURV, curvature-based two-stage control after Zhao et al. [15] (Section 3.1; docs/baselines.md)."""

    K_e_inv_m: float = _p("1/m", "lateral-error weight K_e in the corrected heading error", 0.0, 1e3)
    K_h_inv_m: float = _p("1/m", "corrected-heading-error weight K_h in the desired curvature", 0.0, 1e3)
    kappa_max_inv_m: float = _p("1/m", "bound kappa_max on the desired curvature of the last trailer", 0.0, 100.0,
                                lo_open=True)
    multiplier: float = _p("-", "controller look-ahead multiplier m_CURV", 0.0, 100.0, lo_open=True)
    error_preview: float = _p("-", "where the errors are taken: fraction of L_d,N ahead of the last trailer",
                              0.0, 1.0)
    kappa_preview: float = _p("-", "where kappa_ref is taken: fraction of L_d,N ahead of the reference point",
                              0.0, 1.0)
    lateral_in_heading: bool = _p("-", "true: e_h = e_theta - atan(K_e e_y); false: K_e e_y / L_d,N added "
                                  "to the curvature", kind=bool)
    articulation_pole_inv_m: float = _p("1/m", "spatial closed-loop pole of the articulation stage (all N at "
                                        "-p, Ackermann pole placement)", 0.0, 100.0, lo_open=True)


@dataclass(frozen=True)
class LQRWeights:
    """The LQR baseline (analysis/model/controllers/lqr.py): Bryson weights, the largest acceptable excursion of
    each error state and of the steering, and the curvature grid of its gain schedule."""

    e_y_max_m: float = _p("m", "Bryson scale of the lateral error e_y: Q = 1 / e_y_max^2", 0.0, 100.0, lo_open=True)
    e_theta_max_deg: float = _p("deg", "Bryson scale of the heading error e_theta", 0.0, 180.0, lo_open=True)
    psi_max_deg: float = _p("deg", "Bryson scale of every hitch angle's deviation from its steady value", 0.0, 90.0,
                            lo_open=True)
    delta_scale: float = _p("-", "Bryson scale of the steering deviation as a fraction of delta_max", 0.0, 10.0,
                            lo_open=True)
    kappa_max_inv_m: float = _p("1/m", "the gain schedule covers curvatures in [-kappa_max, kappa_max]", 0.0, 10.0,
                                lo_open=True)
    kappa_points: int = _p("-", "curvature values of the gain schedule (odd: kappa = 0 is one of them)", 3.0,
                           401.0, kind=int)


@dataclass(frozen=True)
class RunSettings:
    """Simulation settings (Table 1, Section 3.3) and our documented reference-point rule."""

    dt_s: float = _p("s", "sampling time and explicit-Euler step", 0.0, 1.0, lo_open=True)
    v0_m_s: float = _p("m/s", "tractor signed longitudinal velocity (negative in reverse, nonzero)", -20.0, 20.0)
    reverse: bool = _p("-", "travel direction: true for reverse driving (requires v0 < 0)", kind=bool)
    t_max_s: float = _p("s", "upper bound on the path-dependent maximum simulation time", 0.0, 1e6, lo_open=True)
    t_max_factor: float = _p("-", "path T_max = min(t_max_s, t_max_factor * length / |v0|)", 1.0, 100.0)
    c_succ_pct: float = _p("%", "completion threshold C_succ (below 50 % a run would \"complete\" early in the path)",
                           50.0, 100.0)
    window_points: int = _p("points", "forward search window of the reference-point rule", 2, 100000, kind=int)
    path_ds_m: float = _p("m", "resampling step of reference paths", 0.001, 10.0)
    interpolate_reference: bool = _p("-", "false: the reference pose is the nearest path sample (the paper's "
                                     "rule); true: a continuous projection onto the path segments next to it, "
                                     "heading interpolated (no steps of kappa ds, no steering chatter)", kind=bool)


@dataclass(frozen=True)
class Actuator:
    """Steering actuator between the controller's command and the applied steering angle.

    ``steering_lag_s = 0`` is the paper's actuator: Eq. (28) only (angle limit, then rate limit), and
    the steering angle is not a state of the continuous-time loop. ``steering_lag_s = tau > 0`` adds a
    first-order lag, ``delta' = sat((delta_lim - delta) / tau, -delta_rate_max, delta_rate_max)``: the
    steering angle becomes a state. The simulator and the closed-loop model's Euler map both iterate
    ``delta(k) = delta(k-1) + sat((dt / tau) (delta_lim(k) - delta(k-1)), +-delta_rate_max dt)``, which is
    Eq. (28) exactly at ``tau = dt``; hence ``tau`` must be 0 or at least ``run.dt_s``
    (derivations/closed_loop.py).
    """

    steering_lag_s: float = _p("s", "first-order steering lag tau_delta (0: none, Eq. (28) only; else >= run.dt_s)",
                               0.0, 10.0)
    steering_delay_s: float = _p("s", "pure delay T_d of the steering command, a whole number of run.dt_s steps "
                                 "(0: none)", 0.0, 10.0)


@dataclass(frozen=True)
class Sensing:
    """What the controller measures: the tractor pose ``(x0, y0, theta_0)`` and the hitch encoders ``psi_i``.

    The law sees ``x0 + n_x + b``, ``y0 + n_y + b``, ``theta_0 + n_theta + b_theta`` and
    ``q(psi_i + n_psi + b_psi)`` with independent Gaussian ``n`` (standard deviations below, redrawn every
    step from ``seed`` and the run's index), constant biases ``b`` and the encoder quantiser
    ``q(x) = r round(x / r)`` of resolution ``r`` (0: none). The trailer headings and the last axle's
    position follow from these through the chain geometry, as on a vehicle whose only sensors are these.
    """

    noise_pos_m: float = _p("m", "standard deviation of the position noise (each axis)", 0.0, 10.0)
    noise_heading_deg: float = _p("deg", "standard deviation of the tractor-heading noise", 0.0, 30.0)
    noise_hitch_deg: float = _p("deg", "standard deviation of each hitch-angle noise", 0.0, 30.0)
    bias_pos_m: float = _p("m", "constant bias of both position coordinates", -10.0, 10.0)
    bias_heading_deg: float = _p("deg", "constant tractor-heading bias", -30.0, 30.0)
    bias_hitch_deg: float = _p("deg", "constant bias of every hitch angle", -30.0, 30.0)
    hitch_resolution_deg: float = _p("deg", "hitch-encoder resolution (0: no quantisation)", 0.0, 10.0)
    seed: int = _p("-", "seed of the noise (run b of a batch uses seed + b)", 0, 2**31 - 1, kind=int)

    @property
    def active(self) -> bool:
        """Whether the controller sees anything but the true state."""
        return any(getattr(self, f.name) != 0 for f in fields(self) if f.name != "seed")


@dataclass(frozen=True)
class Speed:
    """The tractor's speed over time, ``v0(t) = run.v0_m_s p(t)`` (reverse throughout: ``p >= 1 - amplitude > 0``),
    and the speed the law assumes, ``law_speed_ratio v0(t)``.

    ``p(t)``: ``constant`` 1; ``ramp`` ``1 - A + A min(t / P, 1)`` (starting at ``1 - A`` of the nominal speed);
    ``stop-and-go`` ``1 - A w(t)`` with the trapezoid ``w`` of period ``P`` (a quarter each: slowing down, slow,
    speeding up, nominal); ``sine`` ``1 + A sin(2 pi t / P)``; ``A`` = ``amplitude``, ``P`` = ``period_s``. The
    closed-loop model's linearisations are at the nominal speed (a profile is a time-varying plant; the speed
    factor of ``bsrvh robustness`` scans frozen speeds); the speed ratio enters the model exactly.
    """

    profile: str = _p("-", "speed profile p(t): constant, ramp, stop-and-go or sine", kind=str,
                      options=("constant", "ramp", "stop-and-go", "sine"))
    amplitude: float = _p("-", "amplitude A of the profile, a fraction of |v0|", 0.0, 0.95)
    period_s: float = _p("s", "period (ramp: duration) P of the profile", 0.1, 1e5)
    law_speed_ratio: float = _p("-", "speed the law assumes over the true speed (1: exact)", 0.1, 10.0)

    @property
    def varying(self) -> bool:
        """Whether the loop needs the time-varying speed path (a profile or a mismatch)."""
        return (self.profile != "constant" and self.amplitude > 0.0) or self.law_speed_ratio != 1.0


@dataclass(frozen=True)
class Slip:
    """Kinematic lateral slip of the axles (derivations/kinematics.py): the velocity of each axle makes the angle
    ``alpha_i`` with its body's heading, positive to the left. Body 0 is the tractor's rear axle; its steered
    front axle keeps no slip. Each run adds to every angle one uniform draw in ``+-random_deg`` (seeded by
    ``sensing.seed`` and the run's index); the closed-loop model uses ``angle_deg``.
    """

    angle_deg: tuple[float, ...] = _p("deg", "slip angle alpha_0..alpha_N of each body's axle, tractor first",
                                      -20.0, 20.0, per_body=1)
    random_deg: float = _p("deg", "bound of the per-run uniform slip added to every axle (0: none)", 0.0, 20.0)

    @property
    def active(self) -> bool:
        """Whether any axle slips."""
        return self.random_deg > 0.0 or any(a != 0.0 for a in self.angle_deg)


_SECTIONS: dict[str, type] = {"vehicle": Vehicle, "limits": Limits, "bsrvh": BSRVHGains, "lookahead": LookAhead,
                              "dse": DSEGains, "curv": CURVGains, "lqr": LQRWeights, "run": RunSettings,
                              "actuator": Actuator, "sensing": Sensing, "speed": Speed, "slip": Slip}


@dataclass(frozen=True)
class Config:
    """A complete, validated configuration. Build it with :func:`load_config`."""

    vehicle: Vehicle
    limits: Limits
    bsrvh: BSRVHGains
    lookahead: LookAhead
    dse: DSEGains
    curv: CURVGains
    lqr: LQRWeights
    run: RunSettings
    actuator: Actuator
    sensing: Sensing
    speed: Speed
    slip: Slip

    @property
    def N(self) -> int:
        """Number of trailers (the length of ``vehicle.L_m``)."""
        return len(self.vehicle.L_m)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Plain nested dict, TOML/JSON-ready (tuples become lists)."""
        out: dict[str, dict[str, Any]] = {}
        for name in _SECTIONS:
            sec = getattr(self, name)
            out[name] = {f.name: (list(v) if isinstance(v := getattr(sec, f.name), tuple) else v) for f in fields(sec)}
        return out

    def with_overrides(self, overrides: Mapping[str, Any]) -> "Config":
        """A new validated config with ``overrides`` (a nested dict like the TOML) applied."""
        return _build(_merge(self.to_dict(), overrides, ""))

    def to_toml(self) -> str:
        """Serialise as TOML that :func:`load_config` reads back."""
        lines = []
        for sec, table in self.to_dict().items():
            lines.append(f"[{sec}]")
            for k, v in table.items():
                lines.append(f"{k} = {_toml_value(v)}")
            lines.append("")
        return "\n".join(lines)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, str):
        import json

        return json.dumps(v)  # a TOML basic string
    return repr(v)


def _range_text(md: Mapping[str, Any]) -> str:
    lo, hi = md["lo"], md["hi"]
    left = "(" if md["lo_open"] else "["
    right = ")" if md["hi_open"] else "]"
    return f"{left}{lo:g}, {hi:g}{right} {md['unit']}".rstrip()


def _check_number(where: str, value: Any, md: Mapping[str, Any]) -> float | int:
    kind = md["kind"]
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where} = {value!r}: must be an integer in {_range_text(md)}")
    elif isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where} = {value!r}: must be a finite number in {_range_text(md)}")
    x = float(value)
    lo, hi = md["lo"], md["hi"]
    bad = (not math.isfinite(x) or (x <= lo if md["lo_open"] else x < lo) or (x >= hi if md["hi_open"] else x > hi))
    if bad:
        what = "an integer" if kind is int else "a finite number"
        raise ConfigError(f"{where} = {value!r}: must be {what} in {_range_text(md)}")
    return int(value) if kind is int else float(value)


def _build_section(name: str, cls: type, table: Any, N: int) -> Any:
    if not isinstance(table, Mapping):
        raise ConfigError(f"[{name}]: must be a table of keys, got {type(table).__name__}")
    known = {f.name for f in fields(cls)}
    for key in table:
        if key not in known:
            raise ConfigError(f"{name}.{key}: unknown key; allowed keys in [{name}] are {', '.join(sorted(known))}")
    values: dict[str, Any] = {}
    for f in fields(cls):
        md = f.metadata
        where = f"{name}.{f.name}"
        if f.name not in table:
            raise ConfigError(f"{where}: missing ({md['doc']}, {md['unit']})")
        value = table[f.name]
        if md["kind"] is bool:
            if not isinstance(value, bool):
                raise ConfigError(f"{where} = {value!r}: must be true or false")
            values[f.name] = value
        elif md["kind"] is str:
            if not isinstance(value, str) or value not in md["options"]:
                raise ConfigError(f"{where} = {value!r}: must be one of {', '.join(map(repr, md['options']))}")
            values[f.name] = value
        elif md["per_body"] is not None:
            want = N + md["per_body"]
            who = "trailer" if md["per_body"] == 0 else "body (tractor first)"
            if not isinstance(value, (list, tuple)):
                raise ConfigError(f"{where} = {value!r}: must be a list of {want} numbers (one per {who}) in "
                                  f"{_range_text(md)}")
            if len(value) != want:
                raise ConfigError(f"{where}: has {len(value)} entries but N = {N} needs {want} (one per {who})")
            values[f.name] = tuple(_check_number(f"{where}[{k}]", x, md) for k, x in enumerate(value))
        else:
            values[f.name] = _check_number(where, value, md)
    return cls(**values)


def _build(merged: Mapping[str, Any]) -> Config:
    for sec in merged:
        if sec not in _SECTIONS:
            raise ConfigError(f"[{sec}]: unknown section; allowed sections are {', '.join(_SECTIONS)}")
    vehicle_table = merged.get("vehicle", {})
    lengths = vehicle_table.get("L_m") if isinstance(vehicle_table, Mapping) else None
    if not isinstance(lengths, (list, tuple)) or len(lengths) < 1:
        raise ConfigError(f"vehicle.L_m = {lengths!r}: must be a non-empty list of trailer lengths in (0, 100] m")
    N = len(lengths)
    if N > MAX_TRAILERS:
        raise ConfigError(f"vehicle.L_m: has {N} entries; a configuration has 1 to {MAX_TRAILERS} trailers")
    built = {name: _build_section(name, cls, merged.get(name, {}), N) for name, cls in _SECTIONS.items()}
    run: RunSettings = built["run"]
    if run.v0_m_s == 0.0:
        rng = "[-20, 0) m/s when run.reverse = true" if run.reverse else "(0, 20] m/s when run.reverse = false"
        raise ConfigError(f"run.v0_m_s = 0.0: must be nonzero, in {rng}")
    if run.reverse and run.v0_m_s > 0:
        raise ConfigError(f"run.v0_m_s = {run.v0_m_s!r}: must be in [-20, 0) m/s when run.reverse = true")
    if not run.reverse and run.v0_m_s < 0:
        raise ConfigError(f"run.v0_m_s = {run.v0_m_s!r}: must be in (0, 20] m/s when run.reverse = false")
    lim: Limits = built["limits"]
    if max(lim.psi_cmd_max_deg) >= lim.psi_jackknife_deg:
        raise ConfigError(f"limits.psi_cmd_max_deg = {list(lim.psi_cmd_max_deg)}: each must be below "
                          f"limits.psi_jackknife_deg = {lim.psi_jackknife_deg:g} deg")
    if run.t_max_s / run.dt_s > MAX_STEPS:
        raise ConfigError(f"run.dt_s = {run.dt_s!r}: run.t_max_s / run.dt_s = {run.t_max_s / run.dt_s:.3g} steps; "
                          f"at most {MAX_STEPS:.0e} (dt_s >= {run.t_max_s / MAX_STEPS:g} s at t_max_s = {run.t_max_s:g} s)")
    act: Actuator = built["actuator"]
    if 0.0 < act.steering_lag_s < run.dt_s:
        raise ConfigError(f"actuator.steering_lag_s = {act.steering_lag_s!r}: must be 0 (no lag) or in "
                          f"[run.dt_s = {run.dt_s:g}, 10] s")
    steps = act.steering_delay_s / run.dt_s
    if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
        raise ConfigError(f"actuator.steering_delay_s = {act.steering_delay_s!r}: must be a whole number of "
                          f"run.dt_s = {run.dt_s:g} s steps, in [0, 10] s")
    veh: Vehicle = built["vehicle"]
    for k, (a, L) in enumerate(zip(veh.hitch_offsets_m, veh.L_m)):
        if not abs(a) < L:
            raise ConfigError(f"vehicle.hitch_offsets_m[{k}] = {a!r}: must be in (-L, L) = ({-L:g}, {L:g}) m, "
                              f"L = vehicle.L_m[{k}]")
    la: LookAhead = built["lookahead"]
    if la.lambda_min > la.lambda_max:
        raise ConfigError(f"lookahead.lambda_min = {la.lambda_min:g}: must not exceed lookahead.lambda_max = "
                          f"{la.lambda_max:g}")
    return Config(**built)


def _merge(base: dict[str, Any], over: Mapping[str, Any], where: str) -> dict[str, Any]:
    out = dict(base)
    for key, value in over.items():
        here = f"{where}.{key}" if where else key
        if isinstance(value, Mapping):
            if key not in base:
                raise ConfigError(f"[{here}]: unknown section; allowed sections are {', '.join(_SECTIONS)}")
            if not isinstance(base[key], Mapping):
                raise ConfigError(f"{here}: is a value, not a table")
            out[key] = _merge(base[key], value, here)
        else:
            if not where:
                raise ConfigError(f"{here}: top-level keys are not allowed; use sections {', '.join(_SECTIONS)}")
            if key not in base:
                raise ConfigError(f"{here}: unknown key; allowed keys in [{where}] are {', '.join(sorted(base))}")
            out[key] = value
    return out


def default_config_dict(N: int = 2) -> dict[str, Any]:
    """The embedded default for ``N`` trailers as a nested dict (N = 2: Table 1; N = 3: Section 4.4).

    Raises
    ------
    ConfigError
        If there is no embedded default for ``N``.
    """
    presets = {2: "paper_n2.toml", 3: "paper_n3.toml"}
    if N not in presets:
        raise ConfigError(f"--trailers {N}: the embedded defaults cover N = 2 and N = 3; for N = {N} give "
                          f"--config FILE.toml with {N} entries in vehicle.L_m, limits.psi_cmd_max_deg and bsrvh.K_psi")
    text = resources.files("analysis.config.data").joinpath(presets[N]).read_text(encoding="utf-8")
    return tomllib.loads(text)


#: Largest configuration file read, bytes (a complete configuration is about 3 kB).
MAX_CONFIG_BYTES = 1 << 20
#: Most trailers a configuration may have (the CLI's --trailers range).
MAX_TRAILERS = 20
#: Most explicit-Euler steps of one run, ``t_max_s / dt_s`` (the recorded run keeps ~30 doubles per step
#: and trailer; 1e7 steps of N = 20 stay within a few GiB).
MAX_STEPS = 10_000_000


def _read_toml(path: str | Path) -> dict[str, Any]:
    p = Path(path)
    try:
        with open(p, "rb") as fh:  # bounded read: /dev/zero or a huge file must not fill the memory
            raw = fh.read(MAX_CONFIG_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"--config {path}: cannot read file ({exc.strerror or exc})") from None
    if len(raw) > MAX_CONFIG_BYTES:
        raise ConfigError(f"--config {path}: larger than {MAX_CONFIG_BYTES // 1024} KiB; a configuration is a few kB")
    try:
        return tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise ConfigError(f"--config {path}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"--config {path}: malformed TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"--config {path}: malformed TOML: arrays or tables nested too deeply") from None


def load_config(path: str | Path | None = None, trailers: int | None = None) -> Config:
    """Load the embedded default, optionally overridden by a TOML file.

    Parameters
    ----------
    path : str or Path, optional
        User TOML file; any subset of the default's keys.
    trailers : int, optional
        Number of trailers N. Chooses the embedded default for N (2 or 3). With ``path`` it must
        agree with the number of lengths in the merged ``vehicle.L_m``.

    Returns
    -------
    Config

    Examples
    --------
    >>> load_config(trailers=3).run.v0_m_s
    -0.25
    """
    if trailers is not None and (isinstance(trailers, bool) or not isinstance(trailers, int) or not 1 <= trailers <= 20):
        raise ConfigError(f"--trailers {trailers!r}: must be an integer in [1, 20]")
    user = _read_toml(path) if path is not None else {}
    user_lengths = user.get("vehicle", {}).get("L_m") if isinstance(user.get("vehicle"), Mapping) else None
    if trailers is not None and isinstance(user_lengths, list) and len(user_lengths) != trailers:
        raise ConfigError(f"--trailers {trailers}: the configuration has {len(user_lengths)} trailer lengths in "
                          f"vehicle.L_m; they must match")
    if trailers is not None:
        base_n = trailers if trailers in (2, 3) else 2
        if trailers not in (2, 3) and path is None:
            default_config_dict(trailers)  # raises the explanatory error
    elif isinstance(user_lengths, list) and len(user_lengths) in (2, 3):
        base_n = len(user_lengths)
    else:
        base_n = 2
    cfg = _build(_merge(default_config_dict(base_n), user, ""))
    if trailers is not None and cfg.N != trailers:
        raise ConfigError(f"--trailers {trailers}: the configuration has {cfg.N} trailer lengths in vehicle.L_m; "
                          f"they must match")
    return cfg


def config_reference() -> list[dict[str, str]]:
    """Every configuration key with its unit, allowed range and meaning (for the docs).

    Examples
    --------
    >>> ref = config_reference()
    >>> ref[0]["key"], ref[0]["unit"]
    ('vehicle.L0_m', 'm')
    """
    rows = []
    for sec, cls in _SECTIONS.items():
        for f in fields(cls):
            md = f.metadata
            allowed = ("true / false" if md["kind"] is bool else " / ".join(md["options"]) if md["kind"] is str
                       else _range_text(md).rsplit(" ", 1)[0] if md["unit"] != "-" else _range_text(md).replace(" -", ""))
            if md["per_body"] is not None:
                allowed = f"list of N{'+1' if md['per_body'] else ''}, each in {allowed}"
            rows.append(dict(key=f"{sec}.{f.name}", unit=md["unit"], allowed=allowed, meaning=md["doc"]))
    return rows
