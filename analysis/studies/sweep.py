"""Gain sweeps: batched BS-RVH simulations on every built-in path, in parallel on a Dask cluster.

A *gain set* is one row of controller parameters (for BS-RVH ``[K_ct (1/s), K_soft (m/s),
K_head (1/s), K_psi1..K_psiN (1/s)]``, :func:`analysis.model.gains.gain_vector`; the law is the
configuration's). A sweep runs every gain set on every path with :func:`analysis.sim.simulate.simulate_batch`
and returns the per-path metrics as arrays. The rows are split into chunks; each chunk is one Dask task, so the
same call runs on a local cluster (the default of ``bsrvh tune``), on an existing multi-machine
cluster (``--dask tcp://host:8786``) or in-process (``client=None``). Results are placed by row
index, so they never depend on which worker finished first.

Dask (``dask[distributed]``) rather than our own process pool: large gain grids outgrow one
machine, and a maintained scheduler gives remote workers, retries and a dashboard for free.

Examples
--------
>>> from analysis.config.params import load_config
>>> cfg = load_config()
>>> grid = gain_grid(cfg, K_head=[0.5, 1.0])
>>> grid.shape
(2, 5)
>>> ev = sweep(cfg, grid, paths=("straight",))  # in-process (client=None)
>>> ev.status.tolist()
[[1], [1]]
"""

from __future__ import annotations

import contextlib
import functools
import itertools
import logging
import math
from dataclasses import dataclass
from typing import Callable, Iterator, Mapping, Sequence

import numpy as np

from analysis.config.params import Config

from analysis.errors import ConfigError
from analysis.config.paths import BUILTIN_PATHS, ReferencePath, builtin_path
from analysis.model.gains import gain_names, gain_vector, gains_to_overrides  # re-exported: the one gain-name map

__all__ = ["GainEvaluation", "dask_client", "evaluate_gains", "gain_grid", "gain_names", "gains_to_overrides", "sweep",
           "sweep_grid"]

#: Seconds to wait for an existing scheduler (``--dask ADDRESS``) before giving up.
CONNECT_TIMEOUT_S = 10.0

#: Worker-side numba threads when a task runs on a Dask worker (the worker processes are the parallelism).
WORKER_NUMBA_THREADS = 1


def gain_grid(cfg: Config, **axes: Sequence[float]) -> np.ndarray:
    """Cartesian grid of gain rows; every gain not named keeps the value of ``cfg``.

    Parameters
    ----------
    cfg : Config
        Supplies N and the gains that are not swept.
    **axes : sequence of float
        Values per gain, named as in :func:`gain_names` (``K_ct=[0.5, 1.0]``, ``K_psi3=[...]``).

    Returns
    -------
    numpy.ndarray, shape (B, N + 3)
        The last named axis varies fastest.
    """
    names = gain_names(cfg.N)
    base = gain_vector(cfg)  # gain rows only: the law (bsrvh.feedforward) is the configuration's
    for k, vals in axes.items():
        if k not in names:
            raise ConfigError(f"gain axis {k!r}: unknown; choose from {', '.join(names)}")
        v = np.asarray(vals, dtype=np.float64)
        if v.ndim != 1 or v.size == 0 or not np.all(np.isfinite(v)) or np.any(v <= 0):
            raise ConfigError(f"gain axis {k}: must be a non-empty list of finite positive numbers")
    keys = list(axes)
    rows = []
    for combo in itertools.product(*[axes[k] for k in keys]):
        r = base.copy()
        for k, v in zip(keys, combo):
            r[names.index(k)] = float(v)
        rows.append(r)
    return np.array(rows, dtype=np.float64).reshape(-1, base.size)


@dataclass(frozen=True, eq=False)
class GainEvaluation:
    """Metrics of ``B`` gain sets on ``P`` paths (row ``b`` of every array is ``cparams[b]``).

    Attributes
    ----------
    cparams : (B, N+3) gain rows.
    paths : names of the P paths (column order).
    status : (B, P) int, 1 completed, 2 jackknife, 3 timeout.
    rmse_y_m : (B, P) lateral RMSE of the last trailer, m.
    psi_max_deg : (B, P, N) max |psi_i|, deg.
    completion_pct : (B, P) path completion C_path, %.
    saturation_residual_max : (B, P, N) max |d_i,sat| of Eq. (26), rad/s.
    """

    cparams: np.ndarray
    paths: tuple
    status: np.ndarray
    rmse_y_m: np.ndarray
    psi_max_deg: np.ndarray
    completion_pct: np.ndarray
    saturation_residual_max: np.ndarray

    @property
    def completed_all(self) -> np.ndarray:
        """(B,) bool: completed every path without jackknifing or timing out."""
        return np.all(self.status == 1, axis=1)

    @property
    def n_failed(self) -> np.ndarray:
        """(B,) number of paths not completed."""
        return np.sum(self.status != 1, axis=1)

    def row(self, b: int) -> dict:
        """Per-path metrics of gain set ``b`` as a JSON-ready dict keyed by path name."""
        from analysis.sim.metrics import STATUS_NAMES

        return {p: dict(status=STATUS_NAMES[int(self.status[b, k])], rmse_y_m=float(self.rmse_y_m[b, k]),
                        psi_max_deg=[float(x) for x in self.psi_max_deg[b, k]],
                        completion_pct=float(self.completion_pct[b, k]),
                        saturation_residual_max=[float(x) for x in self.saturation_residual_max[b, k]])
                for k, p in enumerate(self.paths)}

    def to_dict(self) -> dict:
        return dict(paths=list(self.paths), cparams=self.cparams.tolist(), status=self.status.tolist(),
                    rmse_y_m=self.rmse_y_m.tolist(), psi_max_deg=self.psi_max_deg.tolist(),
                    completion_pct=self.completion_pct.tolist())

    @staticmethod
    def concat(parts: Sequence["GainEvaluation"]) -> "GainEvaluation":
        """Stack evaluations of the same paths row-wise."""
        if not parts:
            raise ValueError("nothing to concatenate")
        cat = lambda name: np.concatenate([getattr(p, name) for p in parts], axis=0)  # noqa: E731
        return GainEvaluation(cparams=cat("cparams"), paths=parts[0].paths, status=cat("status"),
                              rmse_y_m=cat("rmse_y_m"), psi_max_deg=cat("psi_max_deg"),
                              completion_pct=cat("completion_pct"),
                              saturation_residual_max=cat("saturation_residual_max"))


@functools.lru_cache(maxsize=32)
def _path(name: str, ds: float) -> ReferencePath:
    return builtin_path(name, ds)


def evaluate_gains(cfg: Config, cparams: np.ndarray, paths: Sequence[str] = BUILTIN_PATHS) -> GainEvaluation:
    """Run every gain row on every path in this process (numba's threads parallelise over rows).

    Parameters
    ----------
    cfg : Config
        Vehicle, limits and run settings; its own gains are ignored.
    cparams : array (B, N+3)
        BS-RVH gain rows.
    paths : sequence of str
        Built-in path names.
    """
    from analysis.sim.simulate import simulate_batch

    cp = np.atleast_2d(np.asarray(cparams, dtype=np.float64))
    B, N, P = cp.shape[0], cfg.N, len(paths)
    status = np.empty((B, P), dtype=np.int64)
    rmse = np.empty((B, P))
    psi = np.empty((B, P, N))
    comp = np.empty((B, P))
    dsat = np.empty((B, P, N))
    for k, name in enumerate(paths):
        res = simulate_batch(cfg, _path(name, cfg.run.path_ds_m), cparams=cp, controller="bsrvh")
        status[:, k] = res.status
        rmse[:, k] = res.rmse_y_m
        psi[:, k, :] = res.psi_max_deg
        comp[:, k] = res.completion_pct
        dsat[:, k, :] = res.saturation_residual_max
    return GainEvaluation(cparams=cp, paths=tuple(paths), status=status, rmse_y_m=rmse, psi_max_deg=psi,
                          completion_pct=comp, saturation_residual_max=dsat)


def _evaluate_task(cfg: Config, cparams: np.ndarray, paths: tuple, numba_threads: int | None) -> GainEvaluation:
    """The Dask task: limit numba's threads on the worker (the workers are the parallelism), evaluate."""
    if numba_threads is not None:
        import numba

        numba.set_num_threads(max(1, min(int(numba_threads), numba.config.NUMBA_NUM_THREADS)))
    return evaluate_gains(cfg, cparams, paths)


def _threadsafe_numba() -> bool:
    """True if numba's parallel runtime is initialised with a layer that tolerates concurrent callers."""
    import numba

    try:
        return numba.threading_layer() in ("omp", "tbb")
    except ValueError:  # not initialised yet
        return False


def _connect(Client, address: str, timeout_s: float):
    """``Client(address)`` with the *whole* handshake bounded by ``timeout_s``, and every failure one line.

    distributed's own ``timeout`` covers the TCP connect only: a service that accepts the connection but
    never answers hung the CLI past 150 s, and one that sends a banner made the comm layer try to
    allocate 2.82 EiB. The client is built in a daemon thread; if it is not ready in time, or raises
    anything, the user gets a ConfigError that says what answered.
    """
    import threading

    box: dict = {}

    def build() -> None:
        try:
            box["client"] = Client(address, timeout=f"{timeout_s}s")
        except BaseException as exc:  # noqa: BLE001 - reported to the user below, as one line
            box["error"] = exc

    th = threading.Thread(target=build, name="bsrvh-dask-connect", daemon=True)
    th.start()
    th.join(timeout_s + 2.0)
    if th.is_alive():
        raise ConfigError(f"--dask {address}: something accepted the connection but no Dask scheduler answered "
                          f"within {timeout_s:g} s")
    if "error" in box:
        exc = box["error"]
        if isinstance(exc, (MemoryError, ValueError, TypeError)) and not isinstance(exc, OSError):
            raise ConfigError(f"--dask {address}: the service there is not a Dask scheduler "
                              f"({type(exc).__name__} while reading its reply)") from None
        msg = " ".join(str(exc).split()) or type(exc).__name__
        raise ConfigError(f"--dask {address}: cannot connect to a Dask scheduler ({msg[:160]})") from None
    return box["client"]


def _quiet_distributed() -> None:
    """Keep distributed's INFO chatter off stderr unless the CLI runs with ``-v``.

    Importing distributed sets its loggers' levels from its own configuration (INFO), after the CLI set them;
    this applies the CLI's choice again to every ``distributed.*`` logger.
    """
    verbose = logging.getLogger("analysis").getEffectiveLevel() <= logging.DEBUG
    level = logging.INFO if verbose else logging.WARNING
    for name in [n for n in logging.root.manager.loggerDict if n == "distributed" or n.startswith("distributed.")]:
        logging.getLogger(name).setLevel(level)


@contextlib.contextmanager
def dask_client(address: str | None = None, n_workers: int = 2, processes: bool | None = None,
                timeout_s: float | None = None) -> Iterator:
    """A Dask client: a new local cluster (``address=None``), an existing scheduler, or none.

    Parameters
    ----------
    address : str, optional
        ``None`` or ``"local"``: start a :class:`distributed.LocalCluster` with ``n_workers``
        single-threaded workers, closed on exit. ``"off"``: no Dask, yields ``None`` (in-process,
        numba threads). Anything else: the address of a running scheduler (``tcp://host:8786``).
    n_workers : int
        Workers of the local cluster.
    processes : bool, optional
        Local workers as processes (True) or threads of this process (False). ``None``: threads
        if numba's threading layer is already running and thread-safe (``omp``, ``tbb``; measured
        the faster choice here, docs/three_trailers.md), else processes.
    timeout_s : float, optional
        Connection timeout for an existing scheduler, s; default :data:`CONNECT_TIMEOUT_S`.

    Raises
    ------
    ConfigError
        If ``address`` cannot be reached (one line).
    """
    if address == "off":
        yield None
        return
    from distributed import Client, LocalCluster

    _quiet_distributed()

    if address in (None, "local"):
        if n_workers < 1:
            raise ConfigError(f"n_workers = {n_workers}: must be at least 1")
        if processes is None:
            processes = not _threadsafe_numba()
        cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=processes,
                               dashboard_address=None, silence_logs=logging.CRITICAL)
        try:
            with Client(cluster) as client:
                yield client
        finally:
            cluster.close()
        return
    client = _connect(Client, address, float(timeout_s or CONNECT_TIMEOUT_S))
    try:
        yield client
    finally:
        client.close()


def sweep(cfg: Config, cparams: np.ndarray, paths: Sequence[str] = BUILTIN_PATHS, client=None,
          chunk_rows: int | None = None, progress: Callable[[int], None] | None = None) -> GainEvaluation:
    """Evaluate gain rows on paths, in parallel on ``client`` (a :class:`distributed.Client`) or in-process.

    Parameters
    ----------
    cfg : Config
    cparams : array (B, N+3)
        Gain rows.
    paths : sequence of str
        Built-in path names.
    client : distributed.Client, optional
        ``None`` runs in this process.
    chunk_rows : int, optional
        Rows per task; default: about four tasks per worker thread.
    progress : callable, optional
        Called with the number of rows finished after each chunk.

    Returns
    -------
    GainEvaluation
        Rows in the order of ``cparams``.
    """
    cp = np.atleast_2d(np.asarray(cparams, dtype=np.float64))
    B = cp.shape[0]
    if B == 0:
        raise ConfigError("sweep: no gain rows")
    for name in paths:
        if name not in BUILTIN_PATHS:
            raise ConfigError(f"path {name!r}: unknown path; choose one of {', '.join(BUILTIN_PATHS)}")
    if client is None:
        size = chunk_rows or B
        parts = []
        for lo in range(0, B, size):
            parts.append(evaluate_gains(cfg, cp[lo:lo + size], tuple(paths)))
            if progress is not None:
                progress(parts[-1].cparams.shape[0])
        return GainEvaluation.concat(parts)
    from distributed import as_completed

    threads = max(1, sum(client.nthreads().values()))
    size = chunk_rows or max(1, math.ceil(B / (4 * threads)))
    starts = list(range(0, B, size))
    futures = {client.submit(_evaluate_task, cfg, cp[lo:lo + size], tuple(paths), WORKER_NUMBA_THREADS,
                             pure=False): lo for lo in starts}
    done: dict[int, GainEvaluation] = {}
    for fut in as_completed(futures):
        ev = fut.result()
        done[futures[fut]] = ev
        if progress is not None:
            progress(ev.cparams.shape[0])
    return GainEvaluation.concat([done[lo] for lo in starts])


def sweep_grid(cfg: Config, axes: Mapping[str, Sequence[float]], paths: Sequence[str] = BUILTIN_PATHS,
               address: str | None = None, n_workers: int = 2) -> GainEvaluation:
    """Notebook convenience: :func:`gain_grid` then :func:`sweep` on a cluster from :func:`dask_client`.

    Examples
    --------
    >>> from analysis.config.params import load_config
    >>> ev = sweep_grid(load_config(trailers=3), {"K_psi3": [0.3, 1.0]}, paths=("s-curve",), address="off")
    >>> ev.status.shape
    (2, 1)
    """
    grid = gain_grid(cfg, **axes)
    with dask_client(address, n_workers=n_workers) as client:
        return sweep(cfg, grid, paths, client=client)
