"""An extended Kalman filter on the kinematic chain: the NMPC's state estimate under sensing noise (#19).

The NMPC re-plans from whatever state it is given; fed the raw noisy measurement (2 cm on position, 0.5 deg on the
angles in the benchmark's ``noise`` factor) it chatters and jackknifes (docs/benchmark.md). This filter sits in
front of it. Its state is the simulator's, ``s = (x_0, y_0, theta_0 ... theta_N)`` (m, rad). It uses:

- **the process model:** the simulator's own Euler step (:func:`analysis.model.kernel.euler_step`) with the
  steering angle that was applied. The geometry is the *controller's* model: on-axle hitches when the NMPC
  predicts on-axle, never the plant's unknown offsets (the configured slip angles are modelled, as the step
  does). The Jacobian is by central differences (``2 n + 1`` evaluations of the step);
- **the measurement:** what :func:`analysis.sim.loop.measure` returns, ``z = (x_0, y_0, theta_0, psi_1 ...
  psi_N)`` with ``psi_i = theta_{i-1} - theta_i``. That is linear in ``s``; the angle innovations are wrapped to
  [-pi, pi];
- **the noise covariances:** ``R`` from ``[sensing]``, the variances of the position, heading and hitch noise,
  plus ``q^2 / 12`` of the encoder quantiser of resolution ``q`` (treated as white, which it is not when the noise
  is far below ``q``). The biases are not modelled. ``Q`` is white process noise of intensity
  :data:`PROCESS_STD` per square root of a second, so ``Q = diag(PROCESS_STD^2) dt`` per step: 1 mm on each
  position coordinate and 0.05 deg on each heading per step of 0.02 s. It covers the model errors the filter cannot
  know (offsets, speed), and is small against ``R``, so the filter averages the noise over many steps.

The filter starts at the first measurement, with covariance ``H^-1 R H^-T`` (the headings are rebuilt from the
measured hitch angles).

Examples
--------
>>> import numpy as np
>>> from analysis.config.params import load_config
>>> cfg = load_config().with_overrides({"sensing": {"noise_pos_m": 0.02}})
>>> ekf = ChainEKF.from_config(cfg)
>>> ekf.update(np.array([0.0, 0.0, 0.0, 0.0, 0.0]))
>>> ekf.state.round(6).tolist()
[0.0, 0.0, 0.0, 0.0, 0.0]
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from analysis.config.params import Config

__all__ = ["ChainEKF", "PROCESS_STD"]

#: Process-noise intensity: position (m / sqrt(s)) and each heading (rad / sqrt(s)); 1 mm and 0.05 deg per 0.02 s step.
PROCESS_STD = (1e-3 / math.sqrt(0.02), math.radians(0.05) / math.sqrt(0.02))


class ChainEKF:
    """EKF of the chain's pose from the sensed pose (module docstring).

    Parameters
    ----------
    L, a, tan_alpha : numpy.ndarray
        The prediction model's geometry (:class:`analysis.sim.loop.Model` fields; m, m, -).
    v0 : float
        Tractor speed, m/s (negative: reversing).
    dt : float
        Simulator step, s.
    r_std : numpy.ndarray
        Measurement noise standard deviations of ``(x_0, y_0, theta_0, psi_1 .. psi_N)``, m and rad (each > 0).

    Attributes
    ----------
    state : numpy.ndarray or None
        The estimate ``(x_0, y_0, theta_0 .. theta_N)`` (m, rad); None before the first :meth:`update`.
    P : numpy.ndarray or None
        Its covariance.
    H, R, Q : numpy.ndarray
        Measurement matrix, measurement covariance and process covariance per step.
    """

    def __init__(self, L: np.ndarray, a: np.ndarray, tan_alpha: np.ndarray, v0: float, dt: float,
                 r_std: np.ndarray):
        from analysis.model.kernel import scratch

        self.L, self.a, self.tan_alpha = (np.asarray(v, dtype=float) for v in (L, a, tan_alpha))
        self.v0, self.dt = float(v0), float(dt)
        n = self.L.size + 2  # x, y and N + 1 headings
        self.n = n
        self.R = np.diag(np.asarray(r_std, dtype=float) ** 2)
        self.Q = np.diag([PROCESS_STD[0] ** 2] * 2 + [PROCESS_STD[1] ** 2] * (n - 2)) * self.dt
        H = np.zeros((n, n))
        H[0, 0] = H[1, 1] = H[2, 2] = 1.0
        for i in range(1, n - 2):  # psi_i = theta_{i-1} - theta_i
            H[2 + i, 1 + i], H[2 + i, 2 + i] = 1.0, -1.0
        self.H = H
        self.state: np.ndarray | None = None
        self.P: np.ndarray | None = None
        self._work = scratch(np.zeros(n))

    @classmethod
    def from_config(cls, cfg: Config, model: Any = None) -> ChainEKF:
        """The filter of ``cfg``'s sensors, predicting with ``model`` (an :class:`analysis.sim.loop.Model`: its ``L``,
        ``a``, ``tan_alpha``, ``v0`` and ``dt``; default: the simulator model of ``cfg`` with its hitches on-axle)."""
        if model is None:
            from analysis.sim.simulate import make_setup

            on_axle = cfg.with_overrides({"vehicle": {"hitch_offsets_m": [0.0] * cfg.N}})
            model = make_setup(on_axle, "straight", controller="lqr").model
        s = cfg.sensing
        q = math.radians(s.hitch_resolution_deg)
        r = np.array([s.noise_pos_m, s.noise_pos_m, math.radians(s.noise_heading_deg),
                      *([math.hypot(math.radians(s.noise_hitch_deg), q / math.sqrt(12.0))] * cfg.N)])
        return cls(model.L, model.a, model.tan_alpha, model.v0, model.dt, np.maximum(r, 1e-9))

    def _measurement(self, meas_state: np.ndarray) -> np.ndarray:
        """``z`` from a measured simulator state (:func:`analysis.sim.loop.measure` rebuilds the headings from the
        measured hitch angles; this takes the hitch angles back)."""
        return self.H @ meas_state

    def _step(self, s: np.ndarray, delta: float) -> np.ndarray:
        """The simulator's Euler step of state ``s`` under steering angle ``delta`` (a new array)."""
        from analysis.model.kernel import chain_geometry, euler_step

        nxt, pos, vel, trig, _e, _g = self._work
        chain_geometry(s, self.L, self.a, self.v0, pos, vel, trig)
        euler_step(s, self.L, self.a, self.tan_alpha, self.v0, delta, self.dt, vel, trig, nxt)
        return nxt.copy()

    def predict(self, delta: float) -> None:
        """Propagate the estimate over one step with the applied steering angle ``delta`` (rad)."""
        if self.state is None:
            return
        s = self.state
        f = self._step(s, delta)
        F = np.empty((self.n, self.n))
        for j in range(self.n):
            h = 1e-6 * max(1.0, abs(s[j]))
            e = np.zeros(self.n)
            e[j] = h
            F[:, j] = (self._step(s + e, delta) - self._step(s - e, delta)) / (2 * h)
        self.state = f
        self.P = F @ self.P @ F.T + self.Q

    def update(self, meas_state: np.ndarray) -> None:
        """Correct the estimate with one measured state (the simulator layout; the first call initialises)."""
        from analysis.model.kernel import wrap

        z = self._measurement(np.asarray(meas_state, dtype=float))
        if self.state is None:
            self.state = np.array(meas_state, dtype=float)
            Hinv = np.linalg.inv(self.H)
            self.P = Hinv @ self.R @ Hinv.T
            return
        y = z - self.H @ self.state
        for k in range(2, self.n):
            y[k] = wrap(y[k])
        S = self.H @ self.P @ self.H.T + self.R
        K = np.linalg.solve(S, self.H @ self.P).T  # P H' S^-1 (S and P symmetric)
        self.state = self.state + K @ y
        I_KH = np.eye(self.n) - K @ self.H
        self.P = I_KH @ self.P @ I_KH.T + K @ self.R @ K.T  # Joseph form: stays symmetric positive definite
