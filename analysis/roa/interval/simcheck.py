"""Hold a region-of-attraction certificate against the reference simulator.

:func:`simulate_certificate` draws initial error states from the proved ellipsoid ``{V <= c}`` of a
:class:`~analysis.roa.interval.certify.Certificate` (``V(x) = |W (x - x*)|^2``, ``c = cert.level``):
half uniform inside it, half on its boundary ``V = c``, both uniform in the whitened coordinates
``z = W (x - x*)`` (``x = x* + W^-1 z``). Each state is run by the reference simulator
(:func:`analysis.sim.simulate.simulate_batch` through :class:`analysis.roa.estimate._Runner`: a
straight line or circle of the certificate's curvature, the simulator's angle *and* rate limits,
:class:`~analysis.config.methods.ROASettings`' path and convergence tolerance) and classified
CONVERGED / JACKKNIFED / TIMEOUT as in :mod:`analysis.roa.estimate`. For the ``ct`` model, whose
state has no steering angle, a run starts from the steering command at its state (clipped to
``+-delta_max``), as :class:`~analysis.roa.estimate._Runner` does; for ``ct-actuator`` and ``euler``
it starts from the sampled steering angle.

Zero failures is the expected outcome. It is not implied by the proof, though: the proof is about
the model it names, with the *exact* projection onto the line or arc, while the simulator uses the
nearest sample of a path resampled every ``path_ds_m`` (a reference that moves in steps), and, for
``ct`` and ``ct-actuator``, iterates the Euler discretisation at ``dt`` rather than the flow (for
``ct`` also with the steering-rate limit the model leaves out). Those differences are outside every
proof, so a failure is a finding (the set proved for the model is not a basin of the simulator), not
necessarily a bug of the proof. A run also has to settle within the convergence tolerance of the
simulator's own steady state before the path ends (100 m by default), which a proof in infinite
time does not promise.

Examples
--------
>>> from analysis.config.params import load_config
>>> from analysis.config.methods import ProofSettings
>>> from analysis.roa.interval.certify import certify
>>> cfg = load_config()
>>> cert = certify(cfg, "ct", 0.0, settings=ProofSettings(budget_s=20, workers=1))  # a wall-time budget
>>> chk = simulate_certificate(cfg, cert, n=40)
>>> chk.n, chk.failures, chk.to_dict()["model"]
(40, 0, 'ct')
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from analysis.config.methods import ROASettings
from analysis.config.params import Config
from analysis.errors import ConfigError, check_int

__all__ = ["SimCheck", "sample_ellipsoid", "simulate_certificate"]

#: Class names of the simulator runs, by the codes of :mod:`analysis.roa.estimate`.
CLASS_NAMES = {1: "converged", 2: "jackknifed", 3: "timeout"}


@dataclass
class SimCheck:
    """Simulated runs from a certificate's proved ellipsoid (module docstring).

    Attributes
    ----------
    n, converged, jackknifed, timeout : int
        Runs, and how many of them converged, jackknifed, or timed out / did not settle.
    model : str
        The certificate's model (``ct``, ``ct-actuator`` or ``euler``).
    level : float
        The level ``c`` of the simulated ellipsoid ``{V <= c}`` (the certificate's proved level unless
        another was requested, see ``level_is_proved``).
    level_is_proved : bool
    kappa : float
        Reference curvature, 1/m.
    names : tuple of str
        State order of ``X`` and ``worst``.
    wall_s : float
        Wall time of the sampling and the runs, s.
    worst : numpy.ndarray or None
        The failing initial state with the smallest ``V`` (m, rad); None without failures.
    worst_V : float
        Its ``V`` (NaN without failures).
    worst_class : str
        Its class (``jackknifed`` or ``timeout``; empty without failures).
    X, V, classes, boundary : numpy.ndarray
        Every initial state (n, dim), its ``V``, its class code, and whether it was drawn on the boundary.
    W, x_eq : numpy.ndarray
        The certificate's ``V = |W (x - x_eq)|^2``.
    x_end : numpy.ndarray
        Final error state of the run started at ``x*``: the simulator's steady state the runs are judged against.
    delta_clipped : int
        Initial steering angles (or commands, for ``ct``) clipped to ``+-delta_max`` before a run.
    settings : ROASettings
    """

    n: int
    converged: int
    jackknifed: int
    timeout: int
    model: str
    level: float
    level_is_proved: bool
    kappa: float
    names: tuple
    wall_s: float
    worst: np.ndarray | None
    worst_V: float
    worst_class: str
    X: np.ndarray = field(repr=False)
    V: np.ndarray = field(repr=False)
    classes: np.ndarray = field(repr=False)
    boundary: np.ndarray = field(repr=False)
    W: np.ndarray = field(repr=False)
    x_eq: np.ndarray = field(repr=False)
    x_end: np.ndarray = field(repr=False)
    delta_clipped: int = 0
    settings: ROASettings = field(default_factory=ROASettings, repr=False)

    @property
    def failures(self) -> int:
        """Runs that did not converge: ``n - converged``."""
        return self.n - self.converged

    def to_dict(self) -> dict:
        """JSON-ready counts, the failing state with the smallest ``V`` and the run settings (no NaN)."""
        fail = self.classes != 1
        worst = None
        if self.worst is not None:
            worst = {"x": [float(v) for v in self.worst], "V": float(self.worst_V),
                     "V_over_level": float(self.worst_V / self.level) if self.level > 0 else None,
                     "class": self.worst_class}
        s = self.settings
        return {
            "n": self.n, "converged": self.converged, "jackknifed": self.jackknifed, "timeout": self.timeout,
            "failures": self.failures, "failures_inside": int(np.sum(fail & ~self.boundary)),
            "failures_boundary": int(np.sum(fail & self.boundary)), "model": self.model,
            "kappa_inv_m": self.kappa, "level": self.level, "level_is_proved": self.level_is_proved,
            "state_order": list(self.names), "worst": worst, "delta_clipped": self.delta_clipped,
            "simulator_steady_state": [float(v) for v in self.x_end], "wall_s": round(self.wall_s, 2),
            "settings": {"path_length_m": s.path_length_m, "start_s_m": s.start_s_m, "path_ds_m": s.path_ds_m,
                         "window_points": s.window_points, "converged_tol_m_rad": list(s.converged_tol)},
            "outside_the_proof": "the simulator's nearest-sample projection on the resampled path"
                                 + ("" if self.model == "euler" else
                                    ", its Euler discretisation at dt" + (" and steering-rate limit"
                                                                          if self.model == "ct" else "")),
        }

    def plot(self):
        """Two projections of the initial states (``e_y``-``e_theta`` and the last two hitch angles),
        coloured by class (failures drawn on top), with the outline of the projection of ``{V <= level}``.
        Returns the matplotlib figure (the backend is the caller's)."""
        import matplotlib.pyplot as plt

        N = len(self.names) - 2 - (1 if self.names[-1] == "delta" else 0)
        pairs = [(0, 1), (2 + N - 1, 2 + N - 2) if N >= 2 else (2, 0)]
        fig, axes = plt.subplots(1, 2, figsize=(10.0, 4.2))
        colours = {1: "#4daf4a", 2: "#e41a1c", 3: "#999999"}
        for ax, (i, j) in zip(axes, pairs):
            for code in (1, 3, 2):
                sel = self.classes == code
                if np.any(sel):
                    ax.plot(self.X[sel, i], self.X[sel, j], ".", ms=2 if code == 1 else 5, color=colours[code],
                            label=f"{CLASS_NAMES[code]} ({int(sel.sum())})")
            Winv = np.linalg.inv(self.W)
            S = (Winv @ Winv.T)[np.ix_([i, j], [i, j])]  # P^-1 restricted to the pair: the shadow's matrix
            t = np.linspace(0.0, 2.0 * math.pi, 400)
            e = np.linalg.cholesky(S) @ np.vstack([np.cos(t), np.sin(t)]) * math.sqrt(self.level)
            ax.plot(self.x_eq[i] + e[0], self.x_eq[j] + e[1], "k-", lw=1.0, label="projection of V <= level")
            ax.set_xlabel(f"{self.names[i]} [{'m' if i == 0 else 'rad'}]")
            ax.set_ylabel(f"{self.names[j]} [rad]")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)
        axes[0].set_title(f"{self.model}: {self.failures} of {self.n} runs failed (level {self.level:.3g})",
                          fontsize=9)
        fig.tight_layout()
        return fig


def sample_ellipsoid(W: np.ndarray, x_eq: np.ndarray, level: float, n: int,
                     rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``n`` states of ``{|W (x - x_eq)|^2 <= level}``: the first ``n // 2`` uniform inside, the rest on
    the boundary, uniform in ``z = W (x - x_eq)``.

    Returns
    -------
    (X, boundary)
        States (n, dim) in the units of ``x_eq`` (m, rad) and a boolean mask of the boundary ones.

    Examples
    --------
    >>> X, b = sample_ellipsoid(np.diag([2.0, 4.0]), np.zeros(2), 1.0, 4, np.random.default_rng(0))
    >>> bool(np.allclose(np.sum((X[b] * [2.0, 4.0]) ** 2, axis=1), 1.0)), int(b.sum())
    (True, 2)
    """
    dim = x_eq.size
    u = rng.standard_normal((n, dim))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    r = np.ones(n)
    inside = n // 2
    r[:inside] = rng.random(inside) ** (1.0 / dim)
    z = u * (r * math.sqrt(level))[:, None]
    X = x_eq + np.linalg.solve(W, z.T).T
    boundary = np.zeros(n, dtype=bool)
    boundary[inside:] = True
    return X, boundary



def simulate_certificate(cfg: Config, cert, n: int = 10000, seed: int = 0, settings: ROASettings | None = None,
                         *, level: float | None = None, progress: bool = False) -> SimCheck:
    """Run the reference simulator from ``n`` states of a certificate's proved ellipsoid (module docstring).

    Parameters
    ----------
    cfg : Config
        The configuration the certificate was proved for (same N and gains).
    cert : Certificate
        From :func:`analysis.roa.interval.certify.certify`.
    n : int
        Initial states, in [2, 1000000]; ``n // 2`` inside the ellipsoid, the rest on its boundary.
    seed : int
        Seed of the sampling, in [0, 2**32 - 1].
    settings : ROASettings, optional
        Simulated path, resampling, search window and convergence tolerance; default ``ROASettings()``.
    level : float, optional
        Simulate ``{V <= level}`` instead of the proved level (for example the certificate's unproved
        target ``cert.level_requested``); the result says ``level_is_proved = False`` unless it is
        at most the proved level.
    progress : bool
        A progress bar on stderr.

    Returns
    -------
    SimCheck

    Raises
    ------
    ConfigError
        A bad ``n``, ``seed`` or ``settings``; a certificate of another N; or a level that is not
        positive (a certificate that proved nothing has no set to simulate).
    """
    from analysis.model.closed_loop import ClosedLoop
    from analysis.roa.estimate import CONVERGED, JACKKNIFED, TIMEOUT, _Runner, _settings

    n = check_int("n", n, 2, 10**6, "states")
    seed = check_int("seed", seed, 0, 2**32 - 1, "")
    s = _settings(settings)
    if getattr(cert, "N", None) != cfg.N:
        raise ConfigError(f"cert.N = {getattr(cert, 'N', None)!r}: the certificate is not for this configuration's "
                          f"N = {cfg.N} trailers")
    c = float(cert.level if level is None else level)
    if not (math.isfinite(c) and c > 0.0):
        what = "level" if level is not None else "cert.level"
        raise ConfigError(f"{what} = {c!r}: must be a positive finite number (grade {cert.grade!r}: "
                          f"{cert.reason or 'nothing proved'}; no set to simulate)")
    t0 = time.perf_counter()
    model = ClosedLoop(cfg, steering_state=(cert.model != "ct"))
    if tuple(model.names) != tuple(cert.names):
        raise ConfigError(f"cert.names = {tuple(cert.names)!r}: not the state of this configuration's "
                          f"{cert.model} model {tuple(model.names)!r}")
    x_eq = np.asarray(cert.x_eq, dtype=float)
    W = np.asarray(cert.quadratic.W, dtype=float)
    X, boundary = sample_ellipsoid(W, x_eq, c, n, np.random.default_rng(seed))
    dmax = math.radians(cfg.limits.delta_max_deg)
    d0 = X[:, -1] if model.steering_state else model.delta_cmd(X, cert.kappa)
    clipped = int(np.sum(np.abs(d0) > dmax))  # _Runner clips these; a proved set keeps |delta| < delta_max
    run = _Runner(cfg, model, cert.kappa, x_eq, progress, s)
    classes = run(X, f"simcheck {cert.model}")
    z = (X - x_eq) @ W.T
    V = np.sum(z * z, axis=1)
    fail = np.flatnonzero(classes != CONVERGED)
    worst, worst_V, worst_class = None, math.nan, ""
    if fail.size:
        k = int(fail[np.argmin(V[fail])])
        worst, worst_V, worst_class = X[k].copy(), float(V[k]), CLASS_NAMES[int(classes[k])]
    return SimCheck(
        n=n, converged=int(np.sum(classes == CONVERGED)), jackknifed=int(np.sum(classes == JACKKNIFED)),
        timeout=int(np.sum(classes == TIMEOUT)), model=cert.model, level=c,
        level_is_proved=bool(c <= cert.level), kappa=float(cert.kappa), names=tuple(cert.names),
        wall_s=time.perf_counter() - t0, worst=worst, worst_V=worst_V, worst_class=worst_class, X=X, V=V,
        classes=classes, boundary=boundary, W=W, x_eq=x_eq, x_end=np.asarray(run.x_end, dtype=float),
        delta_clipped=clipped, settings=s)
