"""Evaluation metrics, Eq. (30): RMSE_y, |psi_i|_max, C_path, the jackknife flag and the status.

Examples
--------
>>> import numpy as np
>>> m = metrics_from_series(np.array([0.0, 0.1]), np.zeros((2, 5)), np.zeros((2, 3)), 99.6, 100.0,
...                         "completed", 0.02)
>>> round(m.rmse_y_m, 6), m.completion_pct, m.jackknife
(0.070711, 99.6, False)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analysis.model.kernel import wrap_angles

__all__ = ["PEAK_CANDIDATE_TOL", "RunMetrics", "STATUS_NAMES", "SteeringChatter", "metrics_from_record",
           "metrics_from_series", "oscillation_decay_rate", "steering_chatter"]

#: Status codes of the compiled loops.
STATUS_NAMES = {0: "running", 1: "completed", 2: "jackknife", 3: "timeout"}


@dataclass(frozen=True)
class RunMetrics:
    """Metrics of one run over its ``steps`` stored samples.

    Attributes
    ----------
    status : str
        ``"completed"`` (C_path >= C_succ without jackknife), ``"jackknife"`` or ``"timeout"``.
    rmse_y_m : float
        Lateral RMSE of the last trailer, m.
    psi_max_deg : tuple of float
        max |psi_i| over the stored samples, deg, i = 1..N.
    completion_pct : float
        C_path, % of arc length.
    duration_s : float
        Simulated time ``steps * dt``, s.
    steps : int
        Number of stored samples N_s.
    saturation_residual_max : tuple of float
        max |d_{i,sat}| per stage (Eq. 26), rad/s, i = 1..N.
    """

    status: str
    rmse_y_m: float
    psi_max_deg: tuple
    completion_pct: float
    duration_s: float
    steps: int
    saturation_residual_max: tuple

    @property
    def jackknife(self) -> bool:
        return self.status == "jackknife"

    def to_dict(self) -> dict:
        """Keys exactly as the CLI contract of ``bsrvh simulate --json``."""
        return dict(status=self.status, rmse_y_m=self.rmse_y_m, psi_max_deg=list(self.psi_max_deg),
                    completion_pct=self.completion_pct, duration_s=self.duration_s, steps=self.steps,
                    saturation_residual_max=list(self.saturation_residual_max))


def metrics_from_series(e_y: np.ndarray, state: np.ndarray, d_sat: np.ndarray, s_reached: float, s_total: float,
                        status: str, dt: float) -> RunMetrics:
    """Eq. (30) from stored samples.

    Parameters
    ----------
    e_y : (n,) m
    state : (n, N+3) ``[x0, y0, theta_0..theta_N]``
    d_sat : (n, N+1) rad/s, column 0 unused
    s_reached, s_total : m, arc length at the last reference point and of the whole path
    status : str
    dt : s
    """
    th = state[:, 2:]
    dpsi = th[:, :-1] - th[:, 1:]
    return _run_metrics(e_y, [_abs_wrapped_max(dpsi[:, i]) for i in range(dpsi.shape[1])],
                        np.abs(d_sat[:, 1:]).max(axis=0), s_reached, s_total, status, dt)


def metrics_from_record(e_y: np.ndarray, state: np.ndarray, peak: np.ndarray, near: np.ndarray, count: np.ndarray,
                        s_reached: float, s_total: float, status: str, dt: float) -> RunMetrics:
    """:func:`metrics_from_series` from the peaks the recorded loop kept as it ran, bit for bit the same.

    ``peak`` (3, N+1): row 0 the largest ``|theta_{i-1} - theta_i|`` (unwrapped), row 1 the largest ``|d_i,sat|``
    (rad/s), row 2 the loop's own bookkeeping; ``near`` (N+1, C) the ``count[i]`` samples of
    ``theta_{i-1} - theta_i`` within :data:`PEAK_CANDIDATE_TOL` of the largest (``count[i] = -1``: more than
    ``C``) (:func:`analysis.sim.loop.track_peak`). Column 0 is unused.
    Only those candidates are wrapped (:func:`_abs_wrapped_max`'s rule); a hitch whose candidates overflowed,
    whose peak is NaN or lies near the +-pi cut is computed from the whole series, as there. ``e_y`` and
    ``state`` hold the run's ``n`` samples. This saves the two passes over the series (about 90 ns per step of
    the figure-eight run).
    """
    psi = []
    for i in range(1, peak.shape[1]):
        top = float(peak[0, i])
        if count[i] < 0 or not top < _NO_WRAP_BELOW:
            psi.append(_abs_wrapped_max(state[:, 1 + i] - state[:, 2 + i]))
            continue
        cand = near[i, :count[i]]
        psi.append(float(np.abs(wrap_angles(cand[np.abs(cand) >= top - PEAK_CANDIDATE_TOL])).max()))
    return _run_metrics(e_y, psi, peak[1, 1:], s_reached, s_total, status, dt)


def _run_metrics(e_y, psi_max_rad, dsat_max, s_reached, s_total, status, dt) -> RunMetrics:
    n = int(e_y.size)
    return RunMetrics(
        status=status,
        rmse_y_m=float(np.sqrt(np.mean(e_y ** 2))),
        psi_max_deg=tuple(float(np.degrees(v)) for v in psi_max_rad),
        completion_pct=float(s_reached / s_total * 100.0),
        duration_s=float(n * dt),
        steps=n,
        saturation_residual_max=tuple(float(v) for v in dsat_max),
    )


#: Below this |d| (rad) the wrap ``atan2(sin d, cos d)`` is ``|d|`` to within 1e-15 rad, far inside
#: :data:`PEAK_CANDIDATE_TOL`; at and above it (a hitch angle near the +-pi cut) every sample is wrapped.
_NO_WRAP_BELOW = np.pi - 1e-6
#: Samples within this (rad) of the largest ``|d|`` are wrapped and compared; the wrap moves ``|d|`` by ~1e-15.
#: The recorded loop keeps the same candidates as it runs (:func:`analysis.sim.loop.track_peak`).
PEAK_CANDIDATE_TOL = 1e-9


def _abs_wrapped_max(d: np.ndarray) -> float:
    """``max |wrap(d)|`` (rad), bit for bit, wrapping only the samples that can hold the maximum.

    Wrapping every sample (three transcendental functions each) cost about 90 ns per step of a recorded run.
    Below :data:`_NO_WRAP_BELOW` the wrap changes ``|d|`` by far less than :data:`PEAK_CANDIDATE_TOL`, so the
    largest wrapped value is among the samples within that tolerance of ``max |d|``; those are wrapped with the
    same numpy function, so the result is the full computation's (``tests/test_simulate.py`` compares both).
    """
    a = np.abs(d)
    top = float(a.max()) if a.size else 0.0
    if not top < _NO_WRAP_BELOW:  # near the cut, or not finite: wrap everything, as before
        return float(np.abs(wrap_angles(d)).max())
    return float(np.abs(wrap_angles(d[a >= top - PEAK_CANDIDATE_TOL])).max())


@dataclass(frozen=True)
class SteeringChatter:
    """How hard a run's steering works against Eq. (28)'s rate limit.

    Attributes
    ----------
    rate_limited_pct : float
        Share of steps on which the applied steering moved by the full rate limit, %.
    max_command_step_deg : float
        Largest change of the command ``delta_cmd`` (before Eq. 28) between two steps, deg.
    increment_std_deg : float
        Standard deviation of the applied steering increments ``delta(k) - delta(k-1)``, deg.
    """

    rate_limited_pct: float
    max_command_step_deg: float
    increment_std_deg: float

    def to_dict(self) -> dict:
        return dict(rate_limited_pct=self.rate_limited_pct, max_command_step_deg=self.max_command_step_deg,
                    increment_std_deg=self.increment_std_deg)


def steering_chatter(delta: np.ndarray, delta_cmd: np.ndarray, rate_step_rad: float) -> SteeringChatter:
    """Chatter measures of applied ``delta`` and commanded ``delta_cmd`` (rad, one per step).

    ``rate_step_rad`` is the rate limit per step, ``delta_rate_max * dt`` (rad). A step counts as
    rate-limited when it reaches the limit to within 1e-9 relative.

    Examples
    --------
    >>> c = steering_chatter(np.array([0.0, 0.01, 0.02, 0.02]), np.array([0.0, 0.3, 0.3, 0.02]), 0.01)
    >>> round(c.rate_limited_pct, 1), round(c.max_command_step_deg, 2)
    (66.7, 17.19)
    """
    dd = np.diff(np.asarray(delta, dtype=float))
    if dd.size == 0:
        return SteeringChatter(0.0, 0.0, 0.0)
    limited = np.abs(dd) >= rate_step_rad * (1.0 - 1e-9)
    return SteeringChatter(float(np.mean(limited) * 100.0),
                           float(np.degrees(np.max(np.abs(np.diff(np.asarray(delta_cmd, dtype=float)))))),
                           float(np.degrees(np.std(dd))))


def oscillation_decay_rate(t: np.ndarray, x: np.ndarray, period_s: float, t_start_s: float,
                           smooth_s: float = 0.5) -> tuple[float, np.ndarray, np.ndarray]:
    """Exponential decay rate (1/s) of an oscillation of known period in a sampled signal.

    The signal is smoothed by a moving average over ``smooth_s`` (to drop chatter far above the
    oscillation), cut into whole periods from ``t_start_s``, and the half peak-to-peak amplitude of
    each period is fitted by ``a0 exp(-rate t)`` (least squares on the logarithm). Positive means
    decaying. Returns ``(rate, period mid-times (s), amplitudes)``.

    Examples
    --------
    >>> t = np.arange(0.0, 200.0, 0.02)
    >>> rate, _, _ = oscillation_decay_rate(t, np.exp(-0.01 * t) * np.sin(t), 2 * np.pi, 10.0)
    >>> round(rate, 3)
    0.01
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    dt = float(t[1] - t[0])
    w = max(1, int(round(smooth_s / dt)))
    xs = np.convolve(x, np.ones(w) / w, mode="same")
    mids, amps = [], []
    for t0 in np.arange(t_start_s, t[-1] - period_s - 0.5 * smooth_s, period_s):
        sel = (t >= t0) & (t < t0 + period_s)
        mids.append(t0 + 0.5 * period_s)
        amps.append(0.5 * (xs[sel].max() - xs[sel].min()))
    mids_a, amps_a = np.array(mids), np.array(amps)
    if mids_a.size < 2 or np.any(amps_a <= 0.0):
        return float("nan"), mids_a, amps_a
    return float(-np.polyfit(mids_a, np.log(amps_a), 1)[0]), mids_a, amps_a
