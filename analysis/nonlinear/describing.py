"""Describing-function analysis of the steering saturations: the angle limit and the rate limit as an
amplitude-dependent gain and phase at the steering input.

The loop is broken at the steering input, ``L(s) = -K (sI - A_ol)^-1 B`` (negative feedback,
:meth:`analysis.linear.linearize.Linearization.loop`). The command ``delta_cmd = A sin(w t)`` passes the angle
limit ``delta_max`` and then the rate limit ``R`` (the order of Eq. (28)). Its describing function ``N(A, w)`` is
the first harmonic of the output over ``A``:

- the angle limit alone is static, ``N(A) = (2/pi) (asin(r) + r sqrt(1 - r^2))`` with ``r = delta_max / A`` for
  ``A > delta_max`` (python-control's ``saturation_nonlinearity``, used here);
- with the rate limit it depends on ``A w / R`` too and has a phase lag; it is computed by integrating the rate
  limiter over periods until the output repeats (:func:`steering_df`).

A limit cycle is predicted where ``L(j w) N(A, w) = -1`` (harmonic balance). The reversing loop is open-loop
unstable and only conditionally stable: it is stable for loop-gain factors down to its lower gain margin
``GM < 1``. The saturation lowers the effective gain as the amplitude grows, so the prediction is the amplitude at
which ``N`` falls to the gain margin: an *unstable* cycle (larger amplitudes lose the loop), the describing-function
estimate of the basin boundary.

Examples
--------
>>> import numpy as np
>>> round(float(steering_df(2.0, 1.0, delta_max=1.0, rate_max=1e9).real), 4)  # angle limit only, r = 0.5
0.609
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, fsolve

from analysis.errors import ConfigError

__all__ = ["DFPrediction", "angle_df", "loop_response", "predict_limit_cycle", "steering_df"]

#: Samples per period of the rate-limiter integration, and the periods integrated before the one analysed.
_SAMPLES, _PERIODS = 4096, 6


def angle_df(A: float, delta_max: float) -> float:
    """Describing function of the angle limit (python-control's ``saturation_nonlinearity``), real."""
    import control

    return float(np.real(control.describing_function(control.saturation_nonlinearity(delta_max), A)))


def steering_df(A: float, omega: float, delta_max: float, rate_max: float) -> complex:
    """``N(A, w)`` of the angle limit followed by the rate limit (rad, rad/s; ``rate_max`` in rad/s)."""
    if not (A > 0 and omega > 0):
        raise ConfigError(f"describing function: amplitude {A!r} and frequency {omega!r} must be positive")
    if A * omega <= rate_max:  # the clipped sine never moves faster than A w: no rate limiting
        return complex(angle_df(A, delta_max))
    T = 2 * math.pi / omega
    t = np.arange(_SAMPLES) * (T / _SAMPLES)
    u = np.clip(A * np.sin(omega * t), -delta_max, delta_max)
    h = T / _SAMPLES
    step = rate_max * h
    y = 0.0
    out = np.empty(_SAMPLES)
    for _ in range(_PERIODS):
        for k in range(_SAMPLES):
            y += min(max(u[k] - y, -step), step)
            out[k] = y
    c = 2.0 / _SAMPLES * np.sum(out * np.exp(-1j * omega * t))  # first harmonic, as b1 + i a1 of out
    return complex(1j * c / A)  # relative to A sin(w t) = A Im(e^{i w t})


@dataclass(frozen=True)
class DFPrediction:
    """A predicted limit cycle (harmonic balance ``L(j w) N(A, w) = -1``).

    Attributes
    ----------
    amplitude_rad : float
        Amplitude of the steering command ``delta_cmd`` at the nonlinearity's input.
    omega_rad_s : float
        Frequency.
    N : complex
        The describing function there.
    amplitude_e_y_m : float
        First-harmonic amplitude of ``e_y`` on the cycle (the plant's response to the limited steering).
    amplitudes : numpy.ndarray
        First-harmonic amplitudes of every state (model order).
    rate_limited : bool
        Whether the rate limit is active on the cycle (``A w > R``).
    residual : float
        ``|1 + L(j w) N|`` at the solution.
    """

    amplitude_rad: float
    omega_rad_s: float
    N: complex
    amplitude_e_y_m: float
    amplitudes: np.ndarray
    rate_limited: bool
    residual: float

    def to_dict(self) -> dict:
        return dict(amplitude_delta_cmd_rad=self.amplitude_rad, omega_rad_s=self.omega_rad_s,
                    N=[self.N.real, self.N.imag], amplitude_e_y_m=self.amplitude_e_y_m,
                    state_amplitudes=self.amplitudes.tolist(), rate_limited=self.rate_limited,
                    residual=self.residual)


def loop_response(lin, omega: float, delay_s: float = 0.0) -> tuple[complex, np.ndarray]:
    """``L(j w) e^{-j w T}`` (a steering delay ``T``, s) and the state response per unit steering at the plant
    input, ``(j w I - A_ol)^-1 B`` (model order)."""
    n = lin.A_ol.shape[0]
    X = np.linalg.solve(1j * omega * np.eye(n) - lin.A_ol, lin.B.ravel().astype(complex))
    return complex(-(lin.K @ X).item() * np.exp(-1j * omega * delay_s)), X


def predict_limit_cycle(lin, delta_max: float, rate_max: float | None = None,
                        delay_s: float = 0.0) -> DFPrediction | None:
    """The limit cycle harmonic balance predicts for the linearisation ``lin`` (None if there is none).

    Starts from the angle limit alone: the phase crossover ``w_pc`` of the loop (``L(j w_pc)`` real, negative, of
    magnitude ``1/N``) with ``N(A) = 1 / |L(j w_pc)|``; then, with ``rate_max``, solves the two real equations of
    ``L(j w) N(A, w) = -1`` for ``(A, w)`` from there. ``delay_s``: a steering delay in the loop (s).
    """
    from scipy.optimize import minimize_scalar

    def _response(lin_, w):
        return loop_response(lin_, w, delay_s)

    # phase crossovers: Im L(j w) = 0 with Re L < 0 and |L| > 1 (N <= 1 can reach -1/|L| only if |L| >= 1)
    grid = np.logspace(-2, 2, 4000)
    Lg = np.array([_response(lin, w)[0] for w in grid])
    starts = []
    for k in range(grid.size - 1):
        if Lg[k].imag * Lg[k + 1].imag < 0:
            w = brentq(lambda v: _response(lin, v)[0].imag, grid[k], grid[k + 1], xtol=1e-14)
            Lw = _response(lin, w)[0]
            if Lw.real < -1.0:
                starts.append((w, Lw))
    if not starts:
        return None
    omega, Lw = min(starts, key=lambda s: abs(s[1].real))  # the crossing nearest -1: the one the gain reaches first
    target = 1.0 / abs(Lw.real)
    res = minimize_scalar(lambda a: (angle_df(math.exp(a), delta_max) - target) ** 2,
                          bounds=(math.log(delta_max), math.log(delta_max * 1e4)), method="bounded",
                          options=dict(xatol=1e-12))
    A = math.exp(res.x)
    if rate_max is not None and A * omega > rate_max:
        def eqs(z):
            a, w = math.exp(z[0]), z[1]
            r = 1.0 + _response(lin, w)[0] * steering_df(a, w, delta_max, rate_max)
            return [r.real, r.imag]

        z, info, ier, _msg = fsolve(eqs, [math.log(A), omega], full_output=True, xtol=1e-12)
        if ier == 1 and z[1] > 0:
            A, omega = math.exp(z[0]), float(z[1])
    N = steering_df(A, omega, delta_max, rate_max) if rate_max is not None else complex(angle_df(A, delta_max))
    Lw, X = _response(lin, omega)
    amps = np.abs(X * N * A)
    return DFPrediction(amplitude_rad=A, omega_rad_s=omega, N=N, amplitude_e_y_m=float(amps[0]), amplitudes=amps,
                        rate_limited=bool(rate_max is not None and A * omega > rate_max),
                        residual=float(abs(1 + Lw * N)))
