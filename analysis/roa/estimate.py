"""Region of attraction of BS-RVH about the straight and a constant-curvature equilibrium.

Two estimates, held against each other:

1. **Lyapunov inner estimate.** ``V(x) = (x - x*)^T P (x - x*)`` with ``A^T P + P A = -Q``
   (``Q = I`` in the error coordinates' units, ``A`` the AD Jacobian of the closed loop at ``x*``).
   The level ``c`` is the largest with ``V' < 0`` on ``{V <= c} \\ {x*}`` for the *full* nonlinear
   loop of :class:`analysis.model.closed_loop.ClosedLoop` (hitch-command and steering-angle saturations;
   the steering-rate limit is omitted because the steering angle is not a state of that model). It
   is found by a CasADi/IPOPT multi-start NLP (minimise ``V`` s.t. ``V' >= 0``, ``|y| >= eps``, in
   coordinates ``y = C^T (x - x*)`` with ``P = C C^T`` so that ``V = |y|^2``), capped by the
   jackknife box ``|psi_i| < psi_jk`` and then verified by dense sampling of ``{V <= c}``; any
   sampled ``V' >= 0`` lowers ``c``. The reported level is ``0.999`` times the smallest ``V`` at
   which ``V' >= 0`` was found. The saturation-free level (where Eq. (22) applies) is additionally
   capped by the smallest ``V`` on which a saturation ratio reaches 1.
2. **Simulation.** The reference simulator (:func:`analysis.sim.simulate.simulate_batch`: Euler, the
   discrete nearest-point rule, *with* the rate limit) on a 100 m straight line or circle, from
   initial error states placed 0.5 m after the path start, with the initial steering angle equal to
   the command there (path step 2 mm; these numbers are :class:`~analysis.config.methods.ROASettings`'
   defaults). A run *converged* if it completed the path with ``e_y`` within 2 mm and every angle
   within 0.01 rad (``ROASettings.converged_tol``) of where the run started *at* ``x*`` ends (the
   simulator's own steady state, shifted from ``x*`` by O(dt) Euler and O(ds) nearest-point effects);
   *jackknifed* as in the simulator; every other run (time-out, or completed without settling) counts
   as *timeout*.

Axes (from ``x*``): ``e_y`` shifts the whole chain sideways, parallel to the path; ``e_theta``
rotates the chain rigidly about the last axle; ``psi_i`` bends joint ``i`` only. The estimated
extent along axis ``k`` is ``sqrt(c / P_kk)``; the simulated one is the smaller of the two
directions, found by a coarse geometric scan and a bisection on the first failure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np
from scipy.linalg import cholesky, solve_continuous_lyapunov

from analysis.model.closed_loop import ClosedLoop, absolute_from_error, arc_pose, error_from_absolute
from analysis.model.coordinates import hitch_offsets
from analysis.config.methods import ROASettings
from analysis.config.params import Config
from analysis.errors import ConfigError
from analysis import interrupt
from analysis.config.paths import C_RADIUS_M, Segment, from_profile
from analysis.sim.simulate import simulate_batch

__all__ = ["CONVERGED_TOL", "DEFAULT_SETTINGS", "LyapunovEstimate", "ROAResult", "ROASettings", "classify",
           "estimate_roa", "lyapunov_estimate", "simulated_classes", "vdot_violations"]

#: The default settings (sampling sizes, seed, simulated path, convergence tolerance): ``ROASettings()``.
DEFAULT_SETTINGS = ROASettings()
#: A completed run converged if its final |e_y| and |angles| differ from the reference end by less (m, rad).
CONVERGED_TOL = DEFAULT_SETTINGS.converged_tol
#: Default curvature of the "curvature" equilibrium, 1/m (the circular path's arc, analysis/config/paths.py).
DEFAULT_KAPPA = 1.0 / C_RADIUS_M
CONVERGED, JACKKNIFED, TIMEOUT = 1, 2, 3


@dataclass
class LyapunovEstimate:
    """Quadratic Lyapunov inner estimate ``{V <= level}`` about ``x_eq`` at curvature ``kappa``."""

    kappa: float
    x_eq: np.ndarray
    A: np.ndarray
    P: np.ndarray
    level: float
    level_free: float
    level_nlp: float
    level_box: float
    level_free_nlp: float
    nlp_starts: int
    nlp_feasible: int
    samples: int
    sample_violations: int
    witness: np.ndarray = field(repr=False)

    def V(self, x: np.ndarray) -> np.ndarray:
        """``V`` at states (B, N+2) -> (B,)."""
        d = np.atleast_2d(x) - self.x_eq
        return np.einsum("bi,ij,bj->b", d, self.P, d)

    def axis_extent(self, level: float | None = None) -> np.ndarray:
        """Half-width of ``{V <= level}`` along each coordinate axis from ``x_eq`` (m, rad)."""
        c = self.level if level is None else level
        return np.sqrt(c / np.diag(self.P))


def _vdot_fun(model: ClosedLoop, est_P: np.ndarray, x_eq: np.ndarray, kappa: float) -> ca.Function:
    d = model.x - x_eq
    return ca.Function("vdot", [model.x], [2.0 * ca.dot(d, ca.mtimes(est_P, model.F(model.x, kappa)))])


def vdot_violations(model: ClosedLoop, P: np.ndarray, x_eq: np.ndarray, kappa: float, level: float, n: int,
                    seed: int = 0) -> tuple[int, float, np.ndarray]:
    """Dense sampling of ``{V <= level}``: how many samples have ``V' >= 0``, and the smallest such ``V``.

    Half the samples are uniform in the ellipsoid, half on its boundary shell ``V = level``.

    Returns
    -------
    (count, v_min, x_min)
        ``v_min = inf`` and ``x_min`` empty if there is no violation.
    """
    rng = np.random.default_rng(seed)
    dim = x_eq.size
    u = rng.standard_normal((n, dim))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    r = np.ones(n)
    r[: n // 2] = rng.random(n // 2) ** (1.0 / dim)
    C = cholesky(P, lower=True)
    y = u * (r * math.sqrt(level))[:, None]
    x = x_eq + np.linalg.solve(C.T, y.T).T
    vd = np.array(_vdot_fun(model, P, x_eq, kappa).map(n)(x.T)).ravel()
    bad = vd >= 0.0
    if not np.any(bad):
        return 0, math.inf, np.empty(0)
    V = np.sum(y * y, axis=1)
    k = np.argmin(np.where(bad, V, np.inf))
    return int(bad.sum()), float(V[k]), x[k]


def _nlp_min_level(model: ClosedLoop, C: np.ndarray, x_eq: np.ndarray, constraint: ca.SX, starts: np.ndarray,
                   eps: float) -> tuple[float, np.ndarray, int]:
    """min |y|^2 s.t. constraint(x(y)) >= 0, |y|^2 >= eps^2, by IPOPT from every start (rows of ``starts``)."""
    n = x_eq.size
    y = ca.SX.sym("y", n)
    x_of_y = x_eq + ca.solve(ca.DM(C.T), y)
    g = ca.vertcat(ca.substitute(constraint, model.x, x_of_y), ca.dot(y, y))
    solver = ca.nlpsol("S", "ipopt", {"x": y, "f": ca.dot(y, y), "g": g},
                       {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.max_iter": 300,
                        "ipopt.tol": 1e-10, "error_on_fail": False})
    best, arg, feasible = math.inf, np.zeros(n), 0
    gfun = ca.Function("g", [y], [g])
    for y0 in starts:
        with interrupt.deferred():  # CasADi would swallow Ctrl-C and return a failed solve
            sol = solver(x0=y0, lbg=[0.0, eps * eps], ubg=[ca.inf, ca.inf])
        ys = np.array(sol["x"]).ravel()
        gv = np.array(gfun(ys)).ravel()
        if gv[0] >= -1e-9 and gv[1] >= eps * eps * (1 - 1e-6) and np.all(np.isfinite(ys)):
            feasible += 1
            v = float(ys @ ys)
            if v < best:
                best, arg = v, x_eq + np.linalg.solve(C.T, ys)
    return best, arg, feasible


def _settings(settings: ROASettings | None, **overrides: int | None) -> ROASettings:
    """``settings`` (default :data:`DEFAULT_SETTINGS`) with the ``overrides`` that are not None, validated."""
    base = DEFAULT_SETTINGS if settings is None else settings
    if not isinstance(base, ROASettings):
        raise ConfigError(f"settings = {settings!r}: must be an analysis.config.methods.ROASettings")
    given = {k: v for k, v in overrides.items() if v is not None}
    return replace(base, **given) if given else base


def lyapunov_estimate(model: ClosedLoop, kappa: float, x_eq: np.ndarray, starts: int | None = None,
                      samples: int | None = None, seed: int | None = None,
                      Q: np.ndarray | None = None) -> LyapunovEstimate:
    """The Lyapunov inner estimate of the module docstring.

    Parameters
    ----------
    starts : int, optional
        IPOPT starts per NLP (half from the smallest-``V`` points with ``V' >= 0`` of a pre-scan,
        half random on shells); default ``ROASettings.starts``.
    samples : int, optional
        Dense-sampling verification size; default ``ROASettings.verify_samples``.
    seed : int, optional
        Random seed; default ``ROASettings.seed``.
    Q : array, optional
        Lyapunov-equation weight; default identity.

    Raises
    ------
    ConfigError
        A setting out of its range (:class:`~analysis.config.methods.ROASettings`), or a non-Hurwitz loop.
    """
    s = _settings(None, starts=starts, verify_samples=samples, seed=seed)
    starts, samples, seed = s.starts, s.verify_samples, s.seed
    n = x_eq.size
    A = model.jacobian(x_eq, kappa)
    if np.max(np.linalg.eigvals(A).real) >= 0:
        raise ConfigError("the closed-loop linearisation is not Hurwitz: no quadratic Lyapunov estimate")
    Qm = np.eye(n) if Q is None else np.asarray(Q, dtype=float)
    P = solve_continuous_lyapunov(A.T, -Qm)
    P = 0.5 * (P + P.T)
    C = cholesky(P, lower=True)
    rng = np.random.default_rng(seed)
    # jackknife box |psi_i| < psi_jk: the ellipsoid must stay inside it
    psi_jk = math.radians(model.cfg.limits.psi_jackknife_deg) * 0.999
    Pinv = np.linalg.inv(P)
    level_box = min((psi_jk - abs(x_eq[k])) ** 2 / Pinv[k, k] for k in range(2, n))
    # pre-scan on shells to seed the NLP with V' >= 0 points
    vdot = _vdot_fun(model, P, x_eq, kappa)
    u = rng.standard_normal((4000, n))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    radii = np.exp(rng.uniform(math.log(1e-3), math.log(math.sqrt(level_box)), 4000))
    ys = u * radii[:, None]
    xs = x_eq + np.linalg.solve(C.T, ys.T).T
    vd = np.array(vdot.map(len(xs))(xs.T)).ravel()
    order = np.argsort(np.where(vd >= 0, radii, np.inf))
    good = ys[order[: starts // 2]][vd[order[: starts // 2]] >= 0]
    rand = u[: starts - len(good)] * np.exp(rng.uniform(math.log(1e-2), 0.0, starts - len(good)))[:, None]
    y_starts = np.vstack([good, rand])
    eps = 1e-8
    # V' / V is bounded away from 0 near x* (<= -lambda_min of C^-1 Q C^-T), so the trivial
    # solution y -> 0 is excluded without a tiny-eps constraint driving IPOPT there.
    d = model.x - x_eq
    c_nlp, witness, feas = _nlp_min_level(model, C, x_eq, vdot(model.x) / ca.dot(d, ca.mtimes(P, d)), y_starts,
                                          eps)
    c = min(c_nlp, level_box)
    violations = 0
    for it in range(40):  # dense sampling; each violation lowers c below it, then sample again at the new level
        count, v_bad, x_bad = vdot_violations(model, P, x_eq, kappa, c, samples, seed + 1 + it)
        violations += count
        if not count:
            break
        # strictly below the violating V (setting c = V put that point on the new boundary, whose samples
        # then kept failing, so c shrank by one rounding step per pass); halve after 10 passes
        c, witness = (0.99 if it < 10 else 0.5) * v_bad, x_bad
    else:
        c = 0.0  # no level survived 40 reductions: the estimate is empty (reported, not raised)
    level = 0.999 * c
    # saturation-free level: smallest V where some saturation ratio reaches 1
    ratios = model.R(model.x, kappa)
    c_free_nlp = math.inf
    for k in range(ratios.shape[0]):
        ck, _, _ = _nlp_min_level(model, C, x_eq, ratios[k] ** 2 - 1.0, y_starts[: max(4, starts // 3)], eps)
        c_free_nlp = min(c_free_nlp, ck)
    return LyapunovEstimate(kappa=float(kappa), x_eq=x_eq, A=A, P=P, level=level,
                            level_free=min(level, 0.999 * c_free_nlp), level_nlp=c_nlp, level_box=level_box,
                            level_free_nlp=c_free_nlp, nlp_starts=len(y_starts), nlp_feasible=feas, samples=samples,
                            sample_violations=violations, witness=witness)


# --- simulation-based estimate --------------------------------------------------------------------------


class _Runner:
    """Batched simulator runs from error states on a line/circle of curvature ``kappa`` (:class:`ROASettings`)."""

    def __init__(self, cfg: Config, model: ClosedLoop, kappa: float, x_eq: np.ndarray, progress: bool,
                 settings: ROASettings = DEFAULT_SETTINGS):
        cfg = cfg.with_overrides({"run": {"path_ds_m": settings.path_ds_m, "window_points": settings.window_points}})
        self.cfg, self.model, self.kappa, self.x_eq = cfg, model, float(kappa), x_eq
        self.tol = settings.converged_tol
        self.path = from_profile("roa", [Segment(settings.path_length_m, kappa, kappa)], settings.path_ds_m)
        self.L = np.array([cfg.vehicle.L0_m, *cfg.vehicle.L_m], dtype=float)
        self.ref = arc_pose(kappa, settings.start_s_m)
        self.psi_jk = math.radians(cfg.limits.psi_jackknife_deg)
        self.progress = progress
        self.runs = 0
        # The simulator's own steady state (Euler at dt and the discrete nearest-point rule shift it
        # from x* by O(dt) and O(ds); 2.6e-3 rad in psi_1 on the default circle): runs are judged
        # against the end of the run started at x*.
        self.x_end = x_eq
        self.x_end = self._final(x_eq[None, :])[1][0]

    def _final(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = self.cfg.N + 2
        states = absolute_from_error(X[:, :n], self.L, self.ref, self.cfg.run.reverse, hitch_offsets(self.cfg))
        dmax = math.radians(self.cfg.limits.delta_max_deg)
        # with a steering state the run starts from the sampled steering angle, else from the command
        d0 = np.clip(X[:, n] if self.model.steering_state else self.model.delta_cmd(X, self.kappa), -dmax, dmax)
        res = simulate_batch(self.cfg, self.path, states, deltas0=d0)
        final = error_from_absolute(res.final_state, self.L, self.kappa, self.cfg.run.reverse, hitch_offsets(self.cfg))
        if self.model.steering_state:
            final = np.column_stack([final, res.final_delta])
        return res.status, final

    def __call__(self, X: np.ndarray, desc: str = "runs") -> np.ndarray:
        """Class codes (CONVERGED / JACKKNIFED / TIMEOUT) of the runs from error states ``X`` (B, N+2)."""
        X = np.atleast_2d(X)
        out = np.full(X.shape[0], JACKKNIFED, dtype=np.int64)
        ok = np.all(np.abs(X[:, 2:self.cfg.N + 2]) < self.psi_jk * 0.999, axis=1)  # already jackknifed otherwise
        idx = np.flatnonzero(ok)
        chunk = 256
        bar = None
        if self.progress and idx.size > chunk:
            from tqdm import tqdm

            bar = tqdm(total=idx.size, desc=desc, unit="run", leave=False)
        for a in range(0, idx.size, chunk):
            sel = idx[a:a + chunk]
            status, final = self._final(X[sel])
            out[sel] = classify(status, final, self.x_end, self.tol)
            self.runs += sel.size
            if bar is not None:
                bar.update(sel.size)
        if bar is not None:
            bar.close()
        return out


def simulated_classes(cfg: Config, X: np.ndarray, kappa: float = 0.0, settings: ROASettings | None = None,
                      progress: bool = False) -> np.ndarray:
    """CONVERGED (1) / JACKKNIFED (2) / TIMEOUT (3) of simulator runs from the error states ``X`` (B, n) about the
    equilibrium at ``kappa`` (1/m): the runs, path and convergence test of ``bsrvh roa`` (:class:`ROASettings`)."""
    model = ClosedLoop(cfg)
    x_eq = np.array(model.equilibrium(kappa).x, dtype=float)
    return _Runner(cfg, model, kappa, x_eq, progress, _settings(settings))(np.asarray(X, dtype=float))


def classify(status: np.ndarray, final: np.ndarray, x_end: np.ndarray, tol: tuple | None = None) -> np.ndarray:
    """Simulator status + final error states -> CONVERGED / JACKKNIFED / TIMEOUT (module docstring).

    ``tol`` is ``(m, rad)``; default :data:`CONVERGED_TOL`.
    """
    tol = CONVERGED_TOL if tol is None else tol
    d = np.abs(final - x_end)
    settled = (d[:, 0] < tol[0]) & np.all(d[:, 1:] < tol[1], axis=1)
    return np.where(status == 2, JACKKNIFED, np.where((status == 1) & settled, CONVERGED, TIMEOUT))


def _axis_extents(run: _Runner, amax: np.ndarray, scan: int = 20, bisect: int = 12) -> np.ndarray:
    """Recoverable extent (min over +/-) along each axis: geometric scan, then bisection on the first failure."""
    n = amax.size
    dirs = [(k, s) for k in range(n) for s in (1.0, -1.0)]
    grid = np.geomspace(1e-5, 1.0, scan)
    X = np.array([run.x_eq + s * a * amax[k] * np.eye(n)[k] for (k, s) in dirs for a in grid])
    conv = (run(X, "axis scan") == CONVERGED).reshape(len(dirs), scan)
    lo = np.zeros(len(dirs))
    hi = np.empty(len(dirs))
    for d in range(len(dirs)):
        fail = np.flatnonzero(~conv[d])
        if fail.size == 0:
            lo[d] = hi[d] = amax[dirs[d][0]]
            continue
        f = fail[0]
        lo[d] = 0.0 if f == 0 else grid[f - 1] * amax[dirs[d][0]]
        hi[d] = grid[f] * amax[dirs[d][0]]
    for _ in range(bisect):
        mid = 0.5 * (lo + hi)
        X = np.array([run.x_eq + s * mid[d] * np.eye(n)[k] for d, (k, s) in enumerate(dirs)])
        c = run(X) == CONVERGED
        lo = np.where(c, mid, lo)
        hi = np.where(c, hi, mid)
    return lo.reshape(n, 2).min(axis=1)


# --- the combined estimate -----------------------------------------------------------------------------


@dataclass
class ROAResult:
    """Lyapunov and simulated estimates about one equilibrium (module docstring)."""

    equilibrium: str
    N: int
    lyap: LyapunovEstimate
    names: list
    simulated_extent: np.ndarray  # per state axis, m / rad
    slices: list  # dicts: axes (i, j), a (grid values of axis i), b (axis j), classes (len(b), len(a))
    X: np.ndarray  # every sampled initial error state
    classes: np.ndarray
    origin: np.ndarray  # which sampler produced each row: 0 slice grid, 1 box, 2 inside the estimate
    runs: int
    wall_time_s: float
    settings: ROASettings = DEFAULT_SETTINGS

    def _psi(self, v: np.ndarray) -> list:
        n = len(self.names) - (1 if self.names[-1] == "delta" else 0)
        return [float(a) for a in v[2:n][::-1]]  # state order psi_N..psi_1 -> psi_1..psi_N

    def _extent(self, v: np.ndarray) -> dict:
        out = dict(e_y_m=float(v[0]), e_theta_rad=float(v[1]), psi_rad=self._psi(v))
        if self.names[-1] == "delta":  # the steering angle is a state (actuator lag)
            out["delta_rad"] = float(v[-1])
        return out

    @property
    def inside(self) -> np.ndarray:
        return self.lyap.V(self.X) <= self.lyap.level

    @property
    def inside_failures(self) -> int:
        return int(np.sum(self.inside & (self.classes != CONVERGED)))

    def to_dict(self) -> dict:
        """The ``bsrvh roa --json`` contract; context under ``details``."""
        cert = self.lyap.axis_extent()
        ly = self.lyap
        return dict(
            lyapunov_level=float(ly.level),
            estimate_axis_extent=self._extent(cert),
            simulated_axis_extent=self._extent(self.simulated_extent),
            sampled=dict(n=int(self.classes.size), converged=int(np.sum(self.classes == CONVERGED)),
                         jackknifed=int(np.sum(self.classes == JACKKNIFED)),
                         timeout=int(np.sum(self.classes == TIMEOUT))),
            inside_estimate_failures=self.inside_failures,
            details=dict(
                equilibrium=self.equilibrium, trailers=self.N, kappa_inv_m=ly.kappa,
                state_order=self.names, x_eq=ly.x_eq.tolist(),
                eigenvalues=[[float(e.real), float(e.imag)] for e in np.linalg.eigvals(ly.A)],  # [re, im], as everywhere
                P=ly.P.tolist(), lyapunov_level_saturation_free=float(ly.level_free),
                estimate_axis_extent_saturation_free=self._extent(ly.axis_extent(ly.level_free)),
                level_nlp=float(ly.level_nlp), level_jackknife_box=float(ly.level_box),
                level_saturation_boundary_nlp=float(ly.level_free_nlp), nlp_starts=ly.nlp_starts,
                nlp_feasible=ly.nlp_feasible, verification_samples=ly.samples,
                verification_violations=ly.sample_violations, witness=ly.witness.tolist(),
                conservatism=[float(s / c) if c > 0 else None for s, c in
                              zip(self.simulated_extent, self.lyap.axis_extent())],
                inside_estimate_samples=int(np.sum(self.inside)), converged_tol_m_rad=list(self.settings.converged_tol),
                simulator_runs=self.runs, wall_time_s=round(self.wall_time_s, 2)),
        )

    def plot(self, out_dir: str | None = None) -> list:
        """One PNG per slice (``roa_<equilibrium>_<axes>.png``); returns the figures or the paths."""
        from analysis.roa.plot import plot_slice

        out = []
        for sl in self.slices:
            name = f"roa_{self.equilibrium}_{self.names[sl['axes'][0]]}_{self.names[sl['axes'][1]]}.png"
            out.append(plot_slice(self, sl, None if out_dir is None else f"{out_dir}/{name}"))
        return out


def _grid_slice(x_eq: np.ndarray, i: int, j: int, hi: float, hj: float, grid: int) -> tuple:
    a = x_eq[i] + np.linspace(-hi, hi, grid)
    b = x_eq[j] + np.linspace(-hj, hj, grid)
    X = np.tile(x_eq, (grid * grid, 1))
    B, Aa = np.meshgrid(b, a, indexing="ij")
    X[:, i] = Aa.ravel()
    X[:, j] = B.ravel()
    return a, b, X


def estimate_roa(cfg: Config, equilibrium: str = "straight", kappa: float = DEFAULT_KAPPA,
                 settings: ROASettings | None = None, progress: bool = True, *, grid: int | None = None,
                 samples: int | None = None, seed: int | None = None, starts: int | None = None,
                 verify_samples: int | None = None) -> ROAResult:
    """Both estimates and their consistency about the ``straight`` or ``curvature`` equilibrium.

    Parameters
    ----------
    cfg : Config
    equilibrium : {"straight", "curvature"}
    kappa : float
        Curvature of the ``curvature`` equilibrium, 1/m; default the circular path's arc.
    settings : ROASettings, optional
        Sampling sizes, seed, simulated path and convergence tolerance; default :data:`DEFAULT_SETTINGS`.
    progress : bool
        Progress bars on stderr.
    grid, samples, seed, starts, verify_samples : int, optional
        Overrides of the same fields of ``settings`` (``estimate_roa(cfg, grid=5)`` uses
        ``ROASettings(grid=5)``): points per side of each 2-D slice grid; random initial states (half
        uniform in a box of twice the simulated extents, half uniform inside the Lyapunov estimate);
        random seed; IPOPT starts per NLP; dense-sampling verification size.

    Raises
    ------
    ConfigError
        An unknown equilibrium, or a setting out of its range (one line naming the field).
    """
    import time

    if equilibrium not in ("straight", "curvature"):
        raise ConfigError(f"--equilibrium {equilibrium!r}: choose straight or curvature")
    s = _settings(settings, grid=grid, samples=samples, seed=seed, starts=starts, verify_samples=verify_samples)
    grid, samples, seed = s.grid, s.samples, s.seed
    t0 = time.perf_counter()
    model = ClosedLoop(cfg)
    k = 0.0 if equilibrium == "straight" else float(kappa)
    x_eq = np.array(model.equilibrium(k).x, dtype=float)
    lyap = lyapunov_estimate(model, k, x_eq, starts=s.starts, samples=s.verify_samples, seed=seed)
    run = _Runner(cfg, model, k, x_eq, progress, s)
    n = x_eq.size
    psi_room = math.radians(cfg.limits.psi_jackknife_deg) * 0.99 - np.abs(x_eq[2:cfg.N + 2])
    delta_room = [math.radians(cfg.limits.delta_max_deg) - abs(x_eq[-1])] if model.steering_state else []
    amax = np.array([2.0, 1.5, *psi_room, *delta_room])
    sim_ext = _axis_extents(run, amax)
    cert = lyap.axis_extent()
    half = np.maximum(2.0 * sim_ext, 1.5 * cert)
    N = cfg.N
    pairs = [(0, 1), (2 + N - 1, 2 + N - 2) if N >= 2 else (2, 0)]
    slices, Xs, origin = [], [], []
    for (i, j) in pairs:
        a, b, X = _grid_slice(x_eq, i, j, half[i], half[j], grid)
        slices.append(dict(axes=(i, j), a=a, b=b, n=X.shape[0]))
        Xs.append(X)
        origin.append(np.zeros(X.shape[0], dtype=int))
    rng = np.random.default_rng(seed)
    nb = samples // 2
    Xb = x_eq + rng.uniform(-1.0, 1.0, (nb, n)) * half
    u = rng.standard_normal((samples - nb, n))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    y = u * (math.sqrt(lyap.level) * rng.random(samples - nb) ** (1.0 / n))[:, None]
    Xi = x_eq + np.linalg.solve(cholesky(lyap.P, lower=True).T, y.T).T
    Xs += [Xb, Xi]
    origin += [np.ones(nb, dtype=int), np.full(samples - nb, 2)]
    X = np.vstack(Xs)
    classes = run(X, f"roa {equilibrium}")
    start = 0
    for sl in slices:
        sl["classes"] = classes[start:start + sl["n"]].reshape(grid, grid)
        start += sl["n"]
    return ROAResult(equilibrium=equilibrium, N=N, lyap=lyap, names=model.names, simulated_extent=sim_ext,
                     slices=slices, X=X, classes=classes, origin=np.concatenate(origin), runs=run.runs,
                     wall_time_s=time.perf_counter() - t0, settings=s)
