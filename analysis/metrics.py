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

__all__ = ["RunMetrics", "STATUS_NAMES", "metrics_from_series"]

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
    psi = np.abs(np.arctan2(np.sin(dpsi), np.cos(dpsi)))
    n = int(e_y.size)
    return RunMetrics(
        status=status,
        rmse_y_m=float(np.sqrt(np.mean(e_y ** 2))),
        psi_max_deg=tuple(float(v) for v in np.degrees(psi.max(axis=0))),
        completion_pct=float(s_reached / s_total * 100.0),
        duration_s=float(n * dt),
        steps=n,
        saturation_residual_max=tuple(float(v) for v in np.abs(d_sat[:, 1:]).max(axis=0)),
    )
