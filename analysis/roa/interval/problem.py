"""What a region-of-attraction proof is about: the model, its equilibrium, and the quadratic ``V``.

Three models of the one closed loop (:mod:`derivations.closed_loop`), each named in every output:

- ``ct``: continuous time, ideal steering (``delta = delta_cmd``, Eq. 18 with the angle limit); the
  state is ``(e_y, e_theta, psi_N, ..., psi_1)``.
- ``ct-actuator``: continuous time with the steering angle as a state: ``delta' = sat((delta_cmd -
  delta) / tau, +-delta_rate_max)``, a saturated first-order servo. With the configuration's
  ``[actuator] steering_lag_s = 0`` its time constant is ``tau = dt``, the continuous-time limit of
  the simulator's update (Eq. 28 is its Euler step); a configured lag is used as it is.
- ``euler``: the map ``x+ = F(x)`` the simulator iterates at the configured ``dt``, with the same
  steering state and both steering limits exactly as Eq. (28) applies them
  (:meth:`derivations.closed_loop.SymbolicClosedLoop.euler_map`).

The reference point is the exact projection onto the straight line or the arc (error coordinates);
the simulator's nearest-sample projection on a sampled path is outside every proof.

``V(x) = |W (x - x*)|^2``: the *exact* function proved is given by the float matrix ``W`` (``P = W^T W``
is reported rounded), and ``x*`` is the float equilibrium; nothing in the proof assumes that ``x*``
is exactly the equilibrium or that ``P`` solves a Lyapunov equation exactly.

Examples
--------
>>> from analysis.config.params import load_config
>>> pb = build_problem(load_config(), "euler", 0.0)
>>> pb.names[-1], pb.discrete, pb.x_eq.shape
('delta', True, (5,))
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from analysis.config.params import Config
from analysis.errors import ConfigError
from analysis.model.closed_loop import ClosedLoop

from .floatbox import evaluate
from .tape import Tape, build_tape

__all__ = ["MODELS", "MODEL_TEXT", "Problem", "build_problem"]

#: The models a proof can be about (module docstring).
MODELS = ("ct", "ct-actuator", "euler")
#: One line describing each model, for outputs.
MODEL_TEXT = {
    "ct": "continuous time, ideal steering (delta = delta_cmd with the angle limit)",
    "ct-actuator": "continuous time, steering angle as a state: delta' = sat((delta_cmd - delta)/tau, "
                   "+-delta_rate_max), tau = dt unless a steering lag is configured",
    "euler": "the simulator's Euler map at dt with the steering state and Eq. (28)'s angle and rate limits",
}
_DT = sp.Symbol("dt", positive=True)


@dataclass(frozen=True, eq=False)
class Problem:
    """A model of the loop about one equilibrium (module docstring).

    Attributes
    ----------
    model : str
        One of :data:`MODELS`.
    names : tuple of str
        State names (m, rad).
    tape : Tape
        ``f(x)`` (continuous models) or ``F(x)`` (``euler``), inputs ``(x, kappa, p[, dt])``.
    params : numpy.ndarray
        Values of the tape's parameter inputs.
    x_eq : numpy.ndarray
        Equilibrium (float).
    A : numpy.ndarray
        Jacobian of the tape's output at ``x_eq`` (float; only the split ``f = A (x - x*) + r`` uses it).
    discrete : bool
    kappa : float
        Reference curvature, 1/m.
    dt : float
        Time step of the Euler map (s).
    tau : float
        Servo time constant of the steering-state models (s), NaN for ``ct``.
    """

    model: str
    names: tuple
    tape: Tape
    params: np.ndarray
    x_eq: np.ndarray
    A: np.ndarray
    discrete: bool
    kappa: float
    dt: float
    tau: float

    @property
    def n(self) -> int:
        return self.x_eq.size

    def residual(self) -> float:
        """``max |f(x*)|`` (continuous) or ``max |F(x*) - x*|`` (Euler), from the float filter."""
        lo, hi = self.point(self.x_eq[None, :])
        mid = 0.5 * (lo + hi)[0]
        return float(np.max(np.abs(mid - (self.x_eq if self.discrete else 0.0))))

    def point(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Float enclosures (lo, hi) of the tape's outputs at points (B, n)."""
        out = evaluate(self.tape, X, X, self.params, grad=False)
        return np.stack([o[0] for o in out], axis=1), np.stack([o[1] for o in out], axis=1)


def build_problem(cfg: Config, model: str, kappa: float) -> Problem:
    """The :class:`Problem` of ``model`` (:data:`MODELS`) at curvature ``kappa`` (1/m) for ``cfg``.

    Raises
    ------
    ConfigError
        For an unknown model or when the loop has no unsaturated equilibrium at ``kappa``.
    """
    if model not in MODELS:
        raise ConfigError(f"--model {model!r}: choose one of {', '.join(MODELS)}")
    m = ClosedLoop(cfg, steering_state=(model != "ct"))
    sym = m.sym
    eq = m.equilibrium(kappa)
    x_eq = np.asarray(eq.x, dtype=float)
    params = [sym.kappa, *sym.params]
    values = [float(kappa), *m.p]
    if model == "euler":
        exprs = list(sym.euler_map(_DT))
        params.append(_DT)
        values.append(float(cfg.run.dt_s))
    else:
        exprs = list(sym.f_sat)
    tape = build_tape(exprs, list(sym.state), params)
    vals = np.array(values, dtype=float)
    out = evaluate(tape, x_eq[None, :], x_eq[None, :], vals, grad=True)
    A = np.array([0.5 * (o[2][0] + o[3][0]) for o in out])
    if not np.all(np.isfinite(A)):
        raise ConfigError(f"kappa = {kappa:g} 1/m: the loop is not differentiable at its equilibrium")
    tau = float(m.p[sym.param_names.index("tau_delta")]) if model != "ct" else float("nan")
    return Problem(model=model, names=tuple(m.names), tape=tape, params=vals, x_eq=x_eq, A=A,
                   discrete=(model == "euler"), kappa=float(kappa), dt=float(cfg.run.dt_s), tau=tau)
