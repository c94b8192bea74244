"""The parallel batch of the step loop (:mod:`analysis.sim.loop`): many runs, metrics only, over both cores.

:func:`run_batch` runs :func:`analysis.sim.loop.step_loop`'s :class:`~analysis.sim.loop.Metrics` loop for every
initial state, inlined into a ``prange`` body (a call per run instead costs ~8 % per step there, measured), in
the interleaved order of :func:`interleaved_order`. The outputs (:class:`BatchOut`) are separate arguments of the
kernel: inside a ``prange`` body numba's dead-code elimination drops a write into an array reached through a
tuple (numba issues #5872, #7135). ``tests/test_simulate.py`` checks that the batch equals the single runs.

Examples
--------
>>> from analysis.config.params import load_config
>>> from analysis.sim.simulate import default_initial_state, make_setup, _stop
>>> cfg = load_config().with_overrides({"run": {"t_max_s": 2.0}})
>>> setup = make_setup(cfg, "straight")
>>> states = np.repeat(default_initial_state(setup)[None, :], 3, axis=0)
>>> out = BatchOut.empty(3, setup.N)
>>> run_batch(setup.model, setup.reference, _stop(setup), setup.cparams[None, :], states, np.zeros(3), out)
>>> out.steps.tolist()
[101, 101, 101]
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numba
import numpy as np
from numba import njit, prange

from analysis.sim.loop import PLAIN, Command, Metrics, Model, Reference, Stop, njit_with_globals, step_loop

__all__ = ["BatchOut", "batch_kernel", "interleaved_order", "metrics_record", "run_batch"]


class BatchOut(NamedTuple):
    """Per run ``b`` of :func:`run_batch`: status code, samples, sum of ``e_y^2`` (m^2), largest ``|psi_i|``
    (B, N) rad, largest ``|d_i,sat|`` (B, N) rad/s, last reference index, final state (B, N+3) and last
    applied steering (rad)."""

    status: np.ndarray
    steps: np.ndarray
    sum_ey2: np.ndarray
    psi_max: np.ndarray
    dsat_max: np.ndarray
    j: np.ndarray
    state: np.ndarray
    delta: np.ndarray

    @classmethod
    def empty(cls, B: int, n: int) -> BatchOut:
        """Outputs of ``B`` runs of a chain with ``n`` trailers."""
        return cls(np.empty(B, dtype=np.int64), np.empty(B, dtype=np.int64), np.empty(B), np.empty((B, n)),
                   np.empty((B, n)), np.empty(B, dtype=np.int64), np.empty((B, n + 3)), np.empty(B))


@njit(cache=True, error_model="numpy")
def metrics_record(n: int) -> Metrics:
    """Fresh :class:`Metrics` for a chain with ``n`` trailers (callable from compiled code)."""
    return Metrics(np.zeros(1), np.full(n + 1, 2.0), np.zeros(n + 1), np.zeros(n + 1))


@functools.lru_cache(maxsize=None)
def batch_kernel(scaled: bool = False, sensed: bool = False, varying: bool = False, slipping: bool = False,
                 law: int = -1):
    """The parallel batch over runs for a command line (``Command.active``), sensing (``Model.sensed``), speed
    (``Model.varying``) and slip (``Model.slipping``) option and one controller (``law = Model.code``; -1: any).

    Path reference, Eq. (28) and completion / timeout / jackknife termination; the loop is inlined into the
    ``prange`` body (module docstring). Memoised: each combination compiles once.
    """
    flags = (bool(scaled), bool(sensed), bool(varying), bool(slipping), int(law))

    def batch(model, ref, stop, command, cparams, states0, deltas0, order, o_status, o_steps, o_sum, o_psi, o_dsat,
              o_j, o_state, o_delta):
        # outputs as separate arguments: writes into a tuple's arrays would be dropped here (module docstring)
        n = model.L.shape[0] - 1 + 0 * len(flags)  # `flags` is the closure cell that keys numba's cache
        for r in prange(states0.shape[0]):
            b = order[r]  # the static split of prange hands each thread every T-th run (run_batch)
            cp = cparams[b] if cparams.shape[0] > 1 else cparams[0]
            rec = metrics_record(n)
            last, k, status, j, d_last = metrics_loop(model, ref, stop, command, cp, states0[b], deltas0[b], rec, b)
            o_status[b] = status
            o_steps[b] = k
            o_sum[b] = rec.sum_ey2[0]
            for i in range(1, n + 1):
                o_psi[b, i - 1] = math.atan2(abs(rec.s_at[i]), rec.c_min[i])
            o_dsat[b, :] = rec.dsat_max[1:]
            o_j[b] = j
            o_state[b, :] = last
            o_delta[b] = d_last

    # the inlined loop as a global, the flags as the closure (analysis.sim.loop.njit_with_globals)
    return njit_with_globals(batch, {"metrics_loop": step_loop(Metrics, False, True, flags[0], False, *flags[1:])},
                             parallel=True)


def run_batch(model: Model, ref: Reference, stop: Stop, cparams: np.ndarray, states0: np.ndarray,
              deltas0: np.ndarray, out: BatchOut, command: Command = PLAIN) -> None:
    """:func:`run` with :class:`Metrics` for every row ``b`` of ``states0`` (B, N+3) and ``deltas0`` (B,), in
    parallel, into ``out`` (:class:`BatchOut`).

    ``cparams`` (B, P) or (1, P): one parameter row per run or one for all. Path reference, Eq. (28) and
    completion / timeout / jackknife termination only; ``command`` may delay the steering.
    """
    if ref.exact or not model.rate_limited or stop.fixed:
        raise ValueError("run_batch: path reference, rate-limited actuator and completion / timeout termination only")
    batch_kernel(command.active, model.sensed, model.varying, model.slipping, model.code)(
        model, ref, stop, command, cparams, states0, deltas0, interleaved_order(states0.shape[0]), *out)


def interleaved_order(B: int, threads: int | None = None) -> np.ndarray:
    """The order in which :func:`run_batch`'s ``prange`` takes the ``B`` runs: thread ``t`` of ``T`` gets runs
    ``t, t + T, t + 2T, ...``.

    ``prange`` splits its range into one contiguous block per thread, so a batch ordered by cost (a region-of-attraction
    grid swept from the centre outwards, where the outer runs jackknife within a few hundred steps) left one
    thread idle: 2000 runs, the first half 50 mm off the line (691 steps each), the second inside the basin (5001):
    1507 ms on 2 threads against 830 ms interleaved; a shuffled batch is unchanged (866 / 870 ms). numba's
    ``parallel_chunksize`` did not change the split under the OpenMP layer (1441-1550 ms for chunks of 1-32).
    The runs' results and seeds do not depend on the order.

    Examples
    --------
    >>> interleaved_order(7, 2).tolist()
    [0, 2, 4, 6, 1, 3, 5]
    """
    T = numba.get_num_threads() if threads is None else int(threads)
    return np.argsort(np.arange(B) % max(T, 1), kind="stable")
