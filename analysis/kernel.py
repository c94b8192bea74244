"""Compiled (numba) building blocks of the reference simulator: chain geometry, Euler step, wrap.

These are hand-written re-statements of :mod:`derivations.kinematics` for speed; the test
``tests/test_kernel.py`` shows they agree with the lambdified sympy derivation to 1e-12.

State vector convention (used everywhere): ``state = [x0, y0, theta_0, ..., theta_N]`` with the
tractor rear-axle centre in m and headings in rad. Trailer axle positions are not states: they are
rebuilt along the hitch chain from the tractor position and the headings, so every L_i is exact.
``L = [L_0, L_1, ..., L_N]`` in m.

numba is used (rather than vectorised numpy) because the simulation is a sequential loop with
data-dependent termination and a windowed nearest-point search: compiled, one step costs well under
a microsecond, and the batch runs parallelise over initial states with ``prange``. Compiled code is
cached on disk (``cache=True``) so only the first call ever pays the JIT.

Examples
--------
>>> import numpy as np
>>> pos = np.zeros((3, 2)); vel = np.zeros(3)
>>> chain_geometry(np.array([0.0, 0.0, 0.0, 0.0, 0.0]), np.array([2.65, 2.5, 2.5]), -0.4, pos, vel)
>>> pos[2].tolist(), vel.tolist()
([-5.0, 0.0], [-0.4, -0.4, -0.4])
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["chain_geometry", "euler_step", "nearest_in_window", "wrap", "hitch_angles", "heading_rates"]


@njit(cache=True, fastmath=False)
def wrap(a: float) -> float:
    """Eq. (1): ``atan2(sin a, cos a)``, rad."""
    return math.atan2(math.sin(a), math.cos(a))


@njit(cache=True)
def chain_geometry(state: np.ndarray, L: np.ndarray, v0: float, pos: np.ndarray, vel: np.ndarray) -> None:
    """Axle positions ``pos[i] = (x_i, y_i)`` (m) and signed velocities ``vel[i] = v_i`` (m/s), in place.

    ``p_i = p_{i-1} - L_i (cos theta_i, sin theta_i)``; ``v_i = v_{i-1} cos(theta_{i-1} - theta_i)``.
    """
    n = L.shape[0] - 1
    pos[0, 0] = state[0]
    pos[0, 1] = state[1]
    vel[0] = v0
    for i in range(1, n + 1):
        th = state[2 + i]
        pos[i, 0] = pos[i - 1, 0] - L[i] * math.cos(th)
        pos[i, 1] = pos[i - 1, 1] - L[i] * math.sin(th)
        vel[i] = vel[i - 1] * math.cos(state[1 + i] - th)


@njit(cache=True)
def heading_rates(state: np.ndarray, L: np.ndarray, v0: float, delta: float, vel: np.ndarray,
                  out: np.ndarray) -> None:
    """theta_i' (rad/s) of every body for steering ``delta`` (rad), in place; ``vel`` from geometry."""
    n = L.shape[0] - 1
    out[0] = v0 / L[0] * math.tan(delta)
    for i in range(1, n + 1):
        out[i] = vel[i - 1] / L[i] * math.sin(state[1 + i] - state[2 + i])


@njit(cache=True)
def hitch_angles(state: np.ndarray, out: np.ndarray) -> None:
    """Wrapped hitch angles ``out[i] = psi_i`` (rad) for i = 1..N; ``out[0] = 0``."""
    n = state.shape[0] - 3
    out[0] = 0.0
    for i in range(1, n + 1):
        out[i] = wrap(state[1 + i] - state[2 + i])


@njit(cache=True)
def euler_step(state: np.ndarray, L: np.ndarray, v0: float, delta: float, dt: float, vel: np.ndarray,
               out: np.ndarray) -> None:
    """One explicit-Euler step of Section 3.2: tractor position and all headings, in place into ``out``.

    ``vel`` must hold the chain velocities of ``state`` (from :func:`chain_geometry`).
    """
    n = L.shape[0] - 1
    th0 = state[2]
    out[0] = state[0] + dt * v0 * math.cos(th0)
    out[1] = state[1] + dt * v0 * math.sin(th0)
    out[2] = th0 + dt * v0 / L[0] * math.tan(delta)
    for i in range(1, n + 1):
        out[2 + i] = state[2 + i] + dt * vel[i - 1] / L[i] * math.sin(state[1 + i] - state[2 + i])


@njit(cache=True)
def nearest_in_window(px: float, py: float, xs: np.ndarray, ys: np.ndarray, j_prev: int, window: int) -> int:
    """Reference-point rule: the nearest path point among ``j_prev .. j_prev + window`` (monotone).

    Because the search never looks backwards and only ``window`` points ahead, the index cannot jump
    to another part of a self-crossing path (the figure-eight) as long as ``window * ds`` is shorter
    than the path length between the two passes of the crossing.
    """
    n = xs.shape[0]
    hi = min(n - 1, j_prev + window)
    best = j_prev
    dx = xs[j_prev] - px
    dy = ys[j_prev] - py
    bestd = dx * dx + dy * dy
    for j in range(j_prev + 1, hi + 1):
        dx = xs[j] - px
        dy = ys[j] - py
        d = dx * dx + dy * dy
        if d < bestd:
            bestd = d
            best = j
    return best
