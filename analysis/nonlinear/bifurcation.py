"""Why the basin is small: the equilibrium branch, its Hopf points, the periodic orbits and the describing function
in one parameter (``bsrvh bifurcation``).

For a configuration and one parameter (a gain, ``v0``, ``kappa`` or the steering ``delay``) over a range:

1. the equilibrium branch and its critical pair, with the Hopf points and their first Lyapunov coefficient
   (:mod:`analysis.nonlinear.hopf`);
2. the periodic orbits of the continuous-time model with the steering-angle limit, by shooting
   (:mod:`analysis.nonlinear.orbits`), continued over the range from the nominal value: the orbit that surrounds
   the stable equilibrium (found from the describing-function guess) and, past a Hopf point, the orbit born there
   (from its normal form); at the nominal value also the orbit of the model with the steering state (lag and
   rate limit) and the orbit of the simulator's Euler map (Eq. (28)) as a fixed point of its Poincare map
   (:mod:`analysis.nonlinear.poincare`), with its own two-sided test;
3. the describing-function prediction of the angle and rate limits (:mod:`analysis.nonlinear.describing`) at each
   value;
4. at the nominal value: whether the orbit bounds the basin (the two sides of its unstable Floquet direction are
   simulated: one converging to the equilibrium and the other escaping means that the orbit's stable manifold is
   the basin boundary there), and the basin extent along the e_y axis in the simulator
   (:func:`analysis.studies.pareto.simulated_basin`) and in the continuous-time model (CVODES).

With the steering delay the loop is a delay differential equation: its characteristic roots, Hopf points and
``l1`` come from :mod:`analysis.nonlinear.hopf_delay`; its orbits are not computed (the describing function
carries the delay).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from analysis.config.methods import BifurcationSettings
from analysis.config.params import Config
from analysis.errors import ConfigError
from analysis.linear.linearize import linearize
from analysis.model.closed_loop import ClosedLoop
from analysis.model.gains import gain_names
from analysis.nonlinear.arclength import round_fold
from analysis.nonlinear.describing import DFPrediction, loop_response, predict_limit_cycle
from analysis.nonlinear.hopf_delay import closed_loop_delay_field, delay_branch, delay_hopf, linear_parts
from analysis.nonlinear.hopf import (PARAMETERS, HopfPoint, branch, configured, critical_pair, hopf_points,
                                    parameter_value, sign_changes)
from analysis.nonlinear.orbits import PeriodicOrbit, shoot
from analysis.nonlinear.poincare import MapOrbit, map_orbit
from analysis.outputs import jsonable

__all__ = ["BifurcationResult", "bifurcation_study", "ct_axis_basin", "parameter_unit"]


def parameter_unit(cfg: Config, name: str) -> str:
    """Unit of a continuation parameter (gains: 1/s, except ``K_soft`` in m/s)."""
    if name in PARAMETERS:
        return PARAMETERS[name][0]
    if name in gain_names(cfg.N):
        return "m/s" if name == "K_soft" else "1/s"
    parameter_value(cfg, name)  # raises with the list of names
    return ""


def _limits(cfg: Config) -> tuple[float, float]:
    return math.radians(cfg.limits.delta_max_deg), math.radians(cfg.limits.delta_rate_max_deg_s)


def _field(model: ClosedLoop, kappa: float) -> ca.Function:
    return ca.Function("F", [model.x], [model.F(model.x, kappa)])


def _df_guess(lin, pred: DFPrediction, x_eq: np.ndarray) -> tuple[np.ndarray, float]:
    """Start state (an e_y extremum) and period of the first-harmonic cycle the describing function predicts."""
    _L, X = loop_response(lin, pred.omega_rad_s)
    V = X * pred.N * pred.amplitude_rad
    return x_eq + np.real(V * np.exp(-1j * np.angle(V[0]))), 2 * math.pi / pred.omega_rad_s


def ct_axis_basin(model: ClosedLoop, kappa: float = 0.0, horizon_s: float = 600.0, hi_m: float = 2.0,
                  rel: float = 1e-3) -> float:
    """Largest e_y offset (m) of the equilibrium from which the continuous-time model (CVODES) converges.

    Converged: after ``horizon_s`` the e_y and e_theta errors are below 5 % of the start offset (the slow pair of
    the paper's gains decays by e^-15 in 600 s). Bisection to ``rel`` relative, over both signs (the smaller).
    """
    n = model.n_states
    x_eq = np.array(model.equilibrium(kappa).x, dtype=float)
    x = ca.SX.sym("x", n)
    flow = ca.integrator("basin", "cvodes", {"x": x, "ode": model.F(x, kappa)}, 0.0, horizon_s,
                         {"abstol": 1e-10, "reltol": 1e-10, "max_num_steps": 10**6,
                          "disable_internal_warnings": True})

    def ok(e: float) -> bool:
        x0 = x_eq.copy()
        x0[0] += e
        try:
            xf = np.array(flow(x0=x0)["xf"]).ravel() - x_eq
        except RuntimeError:  # CVODES gave up: the chain folded (no jackknife stop in the model)
            return False
        return bool(np.all(np.isfinite(xf)) and np.max(np.abs(xf[:2])) < 0.05 * abs(e))

    out = []
    for sign in (1.0, -1.0):
        lo, hi = 0.0, 1e-4
        while ok(sign * hi) and hi < hi_m:
            lo, hi = hi, hi * 2.0
        while hi - lo > rel * hi:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if ok(sign * mid) else (lo, mid)
        out.append(lo)
    return float(min(out))


@dataclass
class BifurcationResult:
    """The branch, Hopf points, orbits and describing function of one configuration in one parameter.

    Attributes
    ----------
    label, param, unit : str
    nominal : float
        The configuration's value of the parameter.
    values : numpy.ndarray
        The parameter grid.
    branch : dict
        ``re``, ``im`` of the critical pair and the spectral abscissa over ``values`` (1/s, rad/s).
    hopf_points : list of HopfPoint
    orbits : list of dict
        ``param_value``, ``family`` (``"basin"``: the orbit around the stable equilibrium; ``"hopf"``: born at a
        Hopf point), ``amplitude_e_y_m``, ``period_s``, ``multipliers``, ``stable``.
    df : list of dict
        Describing-function prediction per value (``amplitude_e_y_m``, ``omega_rad_s``; None where none).
    nominal_orbit : PeriodicOrbit or None
    describing_function : DFPrediction or None
        At the nominal value.
    boundary : dict
        The two-sided test of the nominal orbit, and the basin extents along e_y (simulator and CT model, m).
    names : tuple
        State names (model order).
    cfg : Config
        The configuration analysed.
    basin_map : dict or None
        Simulator classes on an (e_y, e_theta) grid (``e_y_m``, ``e_theta_rad``, ``classes``).
    actuator_orbit : PeriodicOrbit or None
        The nominal orbit of the model with the steering state (first-order lag ``tau = dt`` and the rate limit,
        the continuous counterpart of Eq. (28)).
    euler_orbit : MapOrbit or None
        The nominal orbit of the simulator's Euler map (Eq. (28), step ``cfg.run.dt_s``): the fixed point of its
        Poincare map on the hyperplane through the steering-state orbit's start, normal to the flow there.
    notes : list of str
    """

    label: str
    param: str
    unit: str
    nominal: float
    values: np.ndarray
    branch: dict
    hopf_points: list
    orbits: list
    df: list
    nominal_orbit: PeriodicOrbit | None
    describing_function: DFPrediction | None
    boundary: dict
    names: tuple
    cfg: Config | None = None
    basin_map: dict | None = None
    actuator_orbit: PeriodicOrbit | None = None
    euler_orbit: MapOrbit | None = None
    notes: list = field(default_factory=list)
    wall_time_s: float = 0.0

    def to_dict(self) -> dict:
        """Plain JSON: NaN and infinity become None, complex numbers ``[re, im]``."""
        d = self.describing_function
        return jsonable(dict(
            label=self.label, param=self.param, unit=self.unit, nominal=self.nominal, values=self.values.tolist(),
            branch={k: [None if not math.isfinite(v) else float(v) for v in a] for k, a in self.branch.items()
                    if k != "values"},
            hopf_points=[h.to_dict() for h in self.hopf_points],
            orbits=[{k: v for k, v in o.items() if k != "orbit"} for o in self.orbits],
            describing_function=None if d is None else d.to_dict(),
            describing_function_branch=self.df,
            nominal_orbit=None if self.nominal_orbit is None else self.nominal_orbit.to_dict(self.names),
            nominal_orbit_steering_state=None if self.actuator_orbit is None else self.actuator_orbit.to_dict(
                (*self.names, "delta")),
            nominal_orbit_euler_map=None if self.euler_orbit is None else self.euler_orbit.to_dict(
                (*self.names, "delta")),
            boundary=self.boundary, notes=list(self.notes), wall_time_s=self.wall_time_s))

    def to_text(self) -> str:
        lines = [f"{self.label}: {self.param} over [{self.values[0]:g}, {self.values[-1]:g}] {self.unit}, nominal "
                 f"{self.nominal:g}; {len(self.values)} values, {self.wall_time_s:.1f} s"]
        if not self.hopf_points:
            lines.append("  no Hopf point in the range")
        for h in self.hopf_points:
            l1 = "-" if h.l1 is None else f"{h.l1:+.4g}"
            lines.append(f"  Hopf point at {self.param} = {h.value:.6g} {self.unit}: omega {h.omega_rad_s:.4f} rad/s, "
                         f"dRe/dp {h.crossing_speed:+.4g}, l1 {l1} ({h.criticality})")
        o = self.nominal_orbit
        if o is not None:
            mult = ", ".join(f"{abs(m):.4g}" for m in o.multipliers)
            lines.append(f"  orbit at the nominal value: e_y amplitude {1e3 * o.amplitude(0):.4g} mm, period "
                         f"{o.period_s:.4g} s, |multipliers| {mult} ({'stable' if o.stable else 'unstable'})")
        a = self.actuator_orbit
        if a is not None:
            lines.append(f"  with the steering state (lag and rate limit): e_y amplitude {1e3 * a.amplitude(0):.4g} "
                         "mm, "
                         f"period {a.period_s:.4g} s, largest |multiplier| {max(abs(a.multipliers)):.4g}")
        e = self.euler_orbit
        if e is not None:
            lines.append(f"  Euler map (dt {e.dt_s:g} s, Poincare fixed point): e_y amplitude {1e3 * e.amplitude(0):.4g} "
                         f"mm, return time {e.period_s:.4g} s ({e.steps} steps), largest |multiplier| "
                         f"{max(abs(e.multipliers)):.4g}; its unstable direction: "
                         f"{self.boundary.get('euler_map', {}).get('verdict', '-')}")
        d = self.describing_function
        if d is not None:
            lines.append(f"  describing function: e_y amplitude {1e3 * d.amplitude_e_y_m:.4g} mm at "
                         f"{d.omega_rad_s:.4f} rad/s (delta_cmd amplitude {d.amplitude_rad:.4g} rad, N = "
                         f"{abs(d.N):.4f}{', rate-limited' if d.rate_limited else ''})")
        b = self.boundary
        if b:
            lines.append("  basin along e_y: simulator " + _mm(b.get("simulated_basin_e_y_m")) + ", continuous-time "
                         "model " + _mm(b.get("ct_basin_e_y_m")) + "; the orbit's unstable direction: "
                         + str(b.get("verdict", "-")))
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)

    def plot(self):
        """Bifurcation diagram, the nominal orbit over the basin map, and the describing-function Nyquist plot."""
        from analysis.nonlinear.bifurcation_plot import plot_bifurcation

        return plot_bifurcation(self)


def _mm(x) -> str:
    return "-" if x is None else f"{1e3 * x:.4g} mm"


def _orbit_row(value: float, family: str, orb: PeriodicOrbit, x_eq: np.ndarray) -> dict:
    return dict(param_value=float(value), family=family, amplitude_e_y_m=orb.amplitude(0, x_eq[0]),
                period_s=orb.period_s, multipliers=[[float(m.real), float(m.imag)] for m in orb.multipliers],
                stable=orb.stable, orbit=orb)


def _continue(cfg: Config, name: str, values: np.ndarray, start: int, guess, family: str,
              s: BifurcationSettings, refine: int = 14) -> list[dict]:
    """Orbits over ``values[start:]`` and ``values[:start]`` (outwards from ``start``), each from the previous one.

    Where the family ends inside the range (shooting fails), the end is bisected ``refine`` times between the
    last orbit found and the first failure, and the last orbit found is added (``end=True``): at a fold of cycles
    its nontrivial multiplier approaches 1.
    """
    rows = []

    def attempt(value: float, prev):
        c, kappa = configured(cfg, name, value)
        model = ClosedLoop(c)
        x_eq = np.array(model.equilibrium(kappa).x, dtype=float)
        return shoot(_field(model, kappa), prev[0], prev[1], x_eq=x_eq, tol=s.shoot_tol), x_eq

    for direction in (range(start, len(values)), range(start - 1, -1, -1)):
        prev, last = guess, None
        for k in direction:
            try:
                orb, x_eq = attempt(float(values[k]), prev)
            except ConfigError:
                if last is not None:  # the family ends between values[last] and values[k]
                    lo, hi, end = float(values[last]), float(values[k]), None
                    for _ in range(refine):
                        mid = 0.5 * (lo + hi)
                        try:
                            orb_m, xe_m = attempt(mid, prev)
                        except ConfigError:
                            hi = mid
                            continue
                        lo, prev, end = mid, (orb_m.x0, orb_m.period_s), (orb_m, xe_m)
                    if end is not None:
                        rows.append(dict(_orbit_row(lo, family, *end), end=True))
                break
            rows.append(_orbit_row(values[k], family, orb, x_eq))
            prev, last = (orb.x0, orb.period_s), k
        if family == "hopf":  # the Hopf family is continued away from its Hopf point only
            break
    return sorted(rows, key=lambda r: r["param_value"])


def _hopf_guess(h: HopfPoint, cfg: Config, name: str, value: float):
    """Start of the orbit born at ``h``, at ``value`` (normal form: |w|^2 = -mu / (l1 omega))."""
    c, kappa = configured(cfg, name, value)
    model = ClosedLoop(c)
    lam, _ev, x_eq = critical_pair(model, kappa)
    if lam is None or h.l1 is None or h.l1 == 0 or h.q is None:
        return None
    w2 = -lam.real / (h.l1 * lam.imag)
    if w2 <= 0:
        return None
    v = 2 * math.sqrt(w2) * h.q
    return x_eq + np.real(v * np.exp(-1j * np.angle(v[0]))), 2 * math.pi / lam.imag


def _cycle_fold(rows: list[dict]) -> dict | None:
    """The refined end of an orbit family (:func:`_continue`) whose unstable multiplier has come near 1 there: a
    fold of cycles (None if the family does not end inside the range that way)."""
    ends = [r for r in rows if r.get("end")]
    for r in ends:
        mu = sorted(abs(complex(*m)) for m in r["multipliers"])[-1]
        if mu < 1.5:
            return dict(param_value=r["param_value"], multiplier=mu, amplitude_e_y_m=r["amplitude_e_y_m"])
    return None


def _boundary_test(cfg: Config, orb: PeriodicOrbit, eps: float = 1e-5) -> dict:
    """Simulate the CT model from the nominal orbit displaced both ways along its unstable Floquet direction."""
    model = ClosedLoop(cfg)
    n = model.n_states
    x = ca.SX.sym("x", n)
    F = _field(model, 0.0)
    opts = {"abstol": 1e-12, "reltol": 1e-12, "disable_internal_warnings": True}
    one = ca.integrator("period", "cvodes", {"x": x, "ode": F(x)}, 0.0, orb.period_s, opts)
    try:
        M = np.array(ca.Function("M", [x], [ca.jacobian(one(x0=x)["xf"], x)])(orb.x0))
    except RuntimeError:
        return dict(verdict="not tested (the integrator failed on the monodromy matrix)")
    ev, vec = np.linalg.eig(M)
    k = int(np.argmax(np.abs(ev)))
    if abs(ev[k]) <= 1.0:
        return dict(verdict="no unstable direction (a stable orbit)")
    v = np.real(vec[:, k])
    v /= np.linalg.norm(v)
    flow = ca.integrator("far", "cvodes", {"x": x, "ode": F(x)}, 0.0, 600.0,
                         {"abstol": 1e-10, "reltol": 1e-10, "max_num_steps": 10**6,
                          "disable_internal_warnings": True})
    ends = {}
    for sign in (1, -1):
        try:
            xf = np.array(flow(x0=orb.x0 + sign * eps * np.max(np.abs(orb.x0)) * v)["xf"]).ravel()
            ends[sign] = "converges" if np.max(np.abs(xf[:2])) < 1e-6 else "escapes"
        except RuntimeError:
            ends[sign] = "escapes"
    sides = sorted(ends.values())
    verdict = ("bounds the basin: one side converges to the equilibrium, the other escapes (jackknife)"
               if sides == ["converges", "escapes"] else f"does not separate: both sides {sides[0]}")
    return dict(multiplier=float(abs(ev[k])), sides={"+": ends[1], "-": ends[-1]}, verdict=verdict,
                bounds_basin=sides == ["converges", "escapes"])


def _map_boundary_test(model: ClosedLoop, orb: MapOrbit, dt: float, horizon_s: float, eps: float = 1e-5) -> dict:
    """Iterate the Euler map from the orbit displaced both ways along its unstable section direction.

    Converges: after ``horizon_s`` the e_y and e_theta errors are below 1 % of the orbit's amplitudes in them (the
    Euler map's slow pair, ``|1 + dt lambda|``, decays more slowly than the flow's). Escapes: a hitch angle past
    90 deg (the chain folds; the map has no jackknife stop) or a non-finite state.
    """
    k = int(np.argmax(np.abs(orb.multipliers)))
    if abs(orb.multipliers[k]) <= 1.0:
        return dict(verdict="no unstable direction (a stable orbit)", bounds_basin=False)
    v = np.real(orb.directions[:, k])
    v /= np.linalg.norm(v)
    x = ca.SX.sym("x", model.n_states)
    steps = int(round(horizon_s / dt))
    chunk = 1000
    run = ca.Function("phi", [x], [model.euler_function(0.0, dt)(x)[0]]).mapaccum("run", chunk)
    hitch = slice(2, 2 + model.N)
    ends = {}
    for sign in (1, -1):
        cur, end = orb.x0 + sign * eps * np.max(np.abs(orb.x0)) * v, "converges"
        for _ in range(max(1, steps // chunk)):
            traj = np.array(run(cur))
            if not np.all(np.isfinite(traj)) or np.max(np.abs(traj[hitch])) > 0.5 * math.pi:
                end = "escapes"
                break
            cur = traj[:, -1]
        if end == "converges" and (abs(cur[0]) >= 0.01 * orb.amplitude(0) or abs(cur[1]) >= 0.01 * orb.amplitude(1)):
            end = "neither (still moving at the horizon)"
        ends[sign] = end
    sides = sorted(ends.values())
    bounds = sides == ["converges", "escapes"]
    verdict = ("bounds the basin: one side converges to the equilibrium, the other escapes (jackknife)" if bounds
               else f"does not separate: sides {ends[1]} / {ends[-1]}")
    return dict(multiplier=float(abs(orb.multipliers[k])), sides={"+": ends[1], "-": ends[-1]}, verdict=verdict,
                bounds_basin=bounds)


def bifurcation_study(cfg: Config, name: str, lo: float, hi: float, label: str = "bsrvh",
                      settings: BifurcationSettings | None = None, progress=None, basin_map: bool = True
                      ) -> BifurcationResult:
    """The bifurcation analysis of ``cfg`` in parameter ``name`` over ``[lo, hi]`` (module docstring).

    Parameters
    ----------
    cfg : Config
    name : str
        A gain name (``K_head``, ``K_ct``, ``K_soft``, ``K_psi1`` ...), ``v0``, ``kappa`` or ``delay``.
    lo, hi : float
        The range, in the parameter's unit (:func:`parameter_unit`).
    settings : BifurcationSettings, optional
    progress : callable, optional
        Called with a short stage label.
    basin_map : bool
        Simulate the (e_y, e_theta) basin map behind the orbit figure.

    Raises
    ------
    ConfigError
        An unknown parameter, an empty or non-finite range.
    """
    t0 = time.perf_counter()
    s = settings or BifurcationSettings()
    say = progress or (lambda _m: None)
    unit = parameter_unit(cfg, name)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ConfigError(f"--range {lo!r} {hi!r}: must be two finite numbers, the first below the second")
    if name == "v0" and lo < 0 < hi:
        raise ConfigError(f"--range {lo:g} {hi:g}: v0 must keep one sign (it crosses 0, where the chain stops)")
    nominal = parameter_value(cfg, name)
    values = np.linspace(lo, hi, s.points)
    notes: list[str] = []
    dmax, rate = _limits(cfg)
    if name == "delay":
        return _delay_study(cfg, label, values, nominal, s, dmax, rate, t0)
    say("equilibrium branch")
    data = branch(cfg, name, values)
    say("Hopf points")
    hopf = hopf_points(cfg, name, values, data)
    say("describing function")
    df = []
    for v in values:
        c, kappa = configured(cfg, name, float(v))
        try:
            p = predict_limit_cycle(linearize(ClosedLoop(c), kappa), dmax, rate)
        except ConfigError:
            p = None
        df.append(None if p is None else dict(param_value=float(v), amplitude_e_y_m=p.amplitude_e_y_m,
                                              omega_rad_s=p.omega_rad_s, rate_limited=p.rate_limited))
    say("periodic orbits")
    model = ClosedLoop(cfg)
    lin = linearize(model, 0.0)
    pred = predict_limit_cycle(lin, dmax, rate)
    x_eq = np.zeros(model.n_states)
    nominal_orbit = None
    if pred is not None and lin.hurwitz:
        guess = _df_guess(lin, pred, x_eq)
        for scale in (1.0, 1.2, 0.8, 1.5):  # the first harmonic underestimates a strongly clipped cycle
            try:
                nominal_orbit = shoot(_field(model, 0.0), x_eq + scale * (guess[0] - x_eq), guess[1], x_eq=x_eq,
                                      tol=s.shoot_tol)
                break
            except ConfigError:
                continue
    if nominal_orbit is None:
        notes.append("no periodic orbit found from the describing-function guess at the nominal value")
    actuator_orbit = None
    if nominal_orbit is not None:  # the same orbit with the steering state (lag tau = dt and the rate limit)
        ms = ClosedLoop(cfg, steering_state=True)
        d0 = float(np.clip(model.delta_cmd(nominal_orbit.x0[None, :], 0.0)[0], -dmax, dmax))
        try:
            actuator_orbit = shoot(_field(ms, 0.0), np.r_[nominal_orbit.x0, d0], nominal_orbit.period_s,
                                   x_eq=np.zeros(ms.n_states), tol=max(s.shoot_tol, 1e-9))
        except ConfigError as exc:
            notes.append(f"the orbit of the model with the steering state (rate limit) was not found: {exc}")
    euler_orbit, euler_test = None, None
    if actuator_orbit is not None:  # the simulator's own map: a fixed point of its Poincare map
        try:
            euler_orbit = map_orbit(ms.euler_function(0.0, cfg.run.dt_s), actuator_orbit.x0,
                                    np.array(ms.F(actuator_orbit.x0, 0.0)).ravel(), cfg.run.dt_s,
                                    actuator_orbit.period_s, x_eq=np.zeros(ms.n_states))
            euler_test = _map_boundary_test(ms, euler_orbit, cfg.run.dt_s, s.basin_horizon_s)
        except ConfigError as exc:
            notes.append(f"the orbit of the Euler map was not found: {exc}")
    orbits: list[dict] = []
    if nominal_orbit is not None and name != "kappa":
        start = int(np.searchsorted(values, nominal))
        start = min(max(start, 0), len(values) - 1)
        orbits += _continue(cfg, name, values, start, (nominal_orbit.x0, nominal_orbit.period_s), "basin", s)
    elif nominal_orbit is not None:  # kappa: the equilibrium moves; continue from the straight line (kappa = 0)
        start = int(np.searchsorted(values, 0.0))
        if 0 <= start < len(values):
            orbits += _continue(cfg, name, values, start, (nominal_orbit.x0, nominal_orbit.period_s), "basin", s)
    for h in hopf:
        side = 1.0 if h.crossing_speed > 0 else -1.0  # the side where the equilibrium is unstable
        room = (values[-1] - h.value) if side > 0 else (h.value - values[0])
        if room <= 0:
            continue
        # geometric steps from 1e-4 of the scale: the born orbit grows like the square root of the distance
        d0 = 1e-4 * max(1.0, abs(h.value))
        steps = d0 * 2.0 ** np.arange(0, max(1, int(math.log2(room / d0)) + 1))
        sub = h.value + side * steps[steps <= room]
        guess = _hopf_guess(h, cfg, name, float(sub[0]))
        if guess is None:
            notes.append(f"Hopf point {name} = {h.value:.4g}: no orbit on the unstable side (l1 = {h.l1})")
            continue
        rows = _continue(cfg, name, np.asarray(sub), 0, guess, "hopf", s)
        orbits += rows
        if not rows:
            notes.append(f"Hopf point {name} = {h.value:.4g}: shooting from the normal form did not converge")
    fold = _cycle_fold([o for o in orbits if o["family"] == "basin"])
    if fold is not None and name != "kappa" and s.arclength_steps > 0 and nominal_orbit is not None:
        fold, rows, how = round_fold(cfg, name, values, [o for o in orbits if o["family"] == "basin"], fold,
                                     0.1 * nominal_orbit.amplitude(0), s.arclength_steps, s.shoot_tol)
        orbits += rows
        notes.append(how)
    if fold is not None:
        how = {"pseudo-arclength": "the turning point of the pseudo-arclength curve",
               "pseudo-arclength (corner)": "a corner of the pseudo-arclength curve, where d(param)/ds jumps sign: "
                                            "the saturated field is not smooth there"}.get(fold.get("method"),
                                                                                            "bisected")
        notes.append(f"the orbit around the equilibrium ends at {name} = {fold['param_value']:.6g} with its largest "
                     f"nontrivial multiplier at {fold['multiplier']:.3g} (a fold of cycles, {how}): past it no "
                     "orbit surrounds the equilibrium")
    say("basin")
    boundary: dict = {"cycle_fold": fold}
    if nominal_orbit is not None:
        boundary.update(_boundary_test(cfg, nominal_orbit))
    if euler_test is not None:
        boundary["euler_map"] = dict(euler_test, orbit_e_y_amplitude_m=euler_orbit.amplitude(0))
    from analysis.model.gains import gain_vector
    from analysis.studies.pareto import simulated_basin

    boundary["simulated_basin_e_y_m"] = float(simulated_basin(cfg, gain_vector(cfg)[None, :])[0])
    boundary["ct_basin_e_y_m"] = ct_axis_basin(model, 0.0, s.basin_horizon_s)
    if nominal_orbit is not None:
        boundary["orbit_e_y_amplitude_m"] = nominal_orbit.amplitude(0)
        boundary["orbit_over_simulated_basin"] = nominal_orbit.amplitude(0) / boundary["simulated_basin_e_y_m"]
    if euler_orbit is not None:
        boundary["euler_map"]["orbit_over_simulated_basin"] = (euler_orbit.amplitude(0)
                                                                / boundary["simulated_basin_e_y_m"])
    bmap = _basin_map(cfg, nominal_orbit, boundary["simulated_basin_e_y_m"], s) if basin_map else None
    return BifurcationResult(label=label, param=name, unit=unit, nominal=nominal, values=values, branch=data,
                             hopf_points=hopf, orbits=orbits, df=df, nominal_orbit=nominal_orbit,
                             describing_function=pred, boundary=boundary, names=model.names, cfg=cfg, basin_map=bmap,
                             actuator_orbit=actuator_orbit, euler_orbit=euler_orbit,
                             notes=notes, wall_time_s=round(time.perf_counter() - t0, 2))


def _basin_map(cfg: Config, orb: PeriodicOrbit | None, basin_m: float, s: BifurcationSettings) -> dict:
    """Simulator classes of starts on an (e_y, e_theta) grid, other states 0, sized to the orbit and the basin."""
    from analysis.roa.estimate import simulated_classes

    hy = max(3.0 * (orb.amplitude(0) if orb is not None else 0.005), 1.3 * basin_m)
    ht = 3.0 * (orb.amplitude(1) if orb is not None else 0.005)
    a, b = np.linspace(-hy, hy, s.map_grid), np.linspace(-ht, ht, s.map_grid)
    A, B = np.meshgrid(a, b, indexing="ij")
    X = np.zeros((A.size, cfg.N + 2))
    X[:, 0], X[:, 1] = A.ravel(), B.ravel()
    return dict(e_y_m=a, e_theta_rad=b, classes=simulated_classes(cfg, X).reshape(A.shape))


def _delay_study(cfg: Config, label: str, values: np.ndarray, nominal: float, s: BifurcationSettings,
                 dmax: float, rate: float, t0: float) -> BifurcationResult:
    """Steering delay: the characteristic roots of the delay equation over the range, its Hopf points with ``l1``
    (:mod:`analysis.nonlinear.hopf_delay`), cross-checked against the delay margin; the describing function carries
    ``e^{-j w T}``."""
    from analysis.linear.margins import margins

    model = ClosedLoop(cfg)
    lin = linearize(model, 0.0)
    m = margins(lin)
    G, xs, ys, x0 = closed_loop_delay_field(model)
    A, Bd = linear_parts(G, xs, ys, x0)
    br = delay_branch(A, Bd, values)
    hopf, notes = [], []
    for k in sign_changes(br["re"]):
        a, b = br["re"][k], br["re"][k + 1]
        lo, hi = float(values[k]), float(values[k + 1])
        guess = lo + (hi - lo) * a / (a - b)
        try:
            h = delay_hopf(G, xs, ys, x0, guess, float(br["im"][k + 1] if b > 0 else br["im"][k]))
        except ConfigError as exc:
            notes.append(f"a crossing between delays {lo:.6g} and {hi:.6g} s was not solved: {exc}")
            continue
        if not lo - 1e-9 <= h.delay_s <= hi + 1e-9:
            notes.append(f"a crossing between delays {lo:.6g} and {hi:.6g} s was solved outside it "
                         f"({h.delay_s:.6g} s, another branch of roots): not reported")
            continue
        hopf.append(HopfPoint("delay", h.delay_s, h.omega_rad_s, float(h.crossing_speed.real), h.l1, h.criticality,
                              h.q))
        if m.delay_margin_s is not None and abs(h.delay_s - m.delay_margin_s) <= 1e-6 * max(1.0, h.delay_s):
            notes.append(f"the Hopf point at T = {h.delay_s:.6g} s is the delay margin of the loop broken at the "
                         f"steering input ({m.delay_margin_s:.6g} s)")
    df = []
    for v in values:
        p = predict_limit_cycle(lin, dmax, rate, delay_s=float(v))
        df.append(None if p is None else dict(param_value=float(v), amplitude_e_y_m=p.amplitude_e_y_m,
                                              omega_rad_s=p.omega_rad_s, rate_limited=p.rate_limited))
    pred = predict_limit_cycle(lin, dmax, rate, delay_s=nominal)
    notes.append("the delay makes the loop a delay differential equation: its roots come from a Chebyshev "
                 "discretisation of the generator polished by Newton, l1 from the DDE centre-manifold reduction; "
                 "its periodic orbits are not computed (the describing function includes e^{-j w T})")
    return BifurcationResult(label=label, param="delay", unit="s", nominal=nominal, values=values,
                             branch=br, hopf_points=hopf, orbits=[], df=df, nominal_orbit=None,
                             describing_function=pred, boundary={}, names=model.names, cfg=cfg, notes=notes,
                             wall_time_s=round(time.perf_counter() - t0, 2))
