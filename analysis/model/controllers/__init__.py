"""Controllers behind one interface.

Every controller is a numba function with the common signature of :func:`control` and a
``pack(cfg) -> cparams`` function. A controller is registered by a code in :data:`CONTROLLERS`
and a branch in :func:`control`; see docs/user_guide.md ("Adding a controller").

Common signature (units: m, rad, m/s)::

    control(code, cparams, state, pos, vel, j, xr, yr, thr, px, py, pth, ps, pk, v0, L, reverse,
            sin_psi_max, tan_delta_max, errs, stage) -> delta_cmd

``j`` is the reference-point index of the last trailer and ``(xr, yr, thr)`` its reference pose
(the sample ``j`` itself, or the interpolated foot point with ``run.interpolate_reference``; see
:func:`analysis.model.kernel.reference_point`); the tracking errors of Eqs. (13)-(14) are taken against
that pose. ``px, py, pth, ps, pk`` are the path arrays (x, y, theta, s, kappa). ``errs`` (3) and
``stage`` (5, N+1) receive diagnostics.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable

import numpy as np
from numba import njit

from analysis.errors import ConfigError
from analysis.model.controllers.bsrvh import bsrvh_law, pack_bsrvh, pack_bsrvh_ff
from analysis.model.controllers.curv import curv_law, pack_curv
from analysis.model.controllers.dse import dse_law, pack_dse
from analysis.model.controllers.lqr import lqr_law, pack_lqr

__all__ = ["CONTROLLERS", "ControllerSpec", "control", "control_for", "controller_spec", "law_of"]


@dataclass(frozen=True)
class ControllerSpec:
    """A registered controller: its name, dispatch code and parameter packer."""

    name: str
    code: int
    pack: Callable[..., np.ndarray]
    description: str


CONTROLLERS: dict[str, ControllerSpec] = {
    "bsrvh": ControllerSpec("bsrvh", 0, pack_bsrvh, "BS-RVH, Eqs. (13)-(18)"),
    "bsrvh-ff": ControllerSpec("bsrvh-ff", 0, pack_bsrvh_ff,
                               "BS-RVH with curvature feed-forward in Eq. (16) (robust variant, docs/robust.md)"),
    "dse": ControllerSpec("dse", 1, pack_dse, "DSE, direct single-trailer extension of reverse pure pursuit"),
    "curv": ControllerSpec("curv", 2, pack_curv, "CURV, curvature-based two-stage control after Zhao et al."),
    "lqr": ControllerSpec("lqr", 3, pack_lqr, "LQR on the linearised error model, gain-scheduled on the path "
                          "curvature (baseline, #19)"),
}


def law_of(cfg) -> str:
    """The BS-RVH law a configuration selects: ``"bsrvh-ff"`` with ``bsrvh.feedforward``, else ``"bsrvh"``.

    Examples
    --------
    >>> from analysis.config.params import load_config
    >>> law_of(load_config()), law_of(load_config().with_overrides({"bsrvh": {"feedforward": True}}))
    ('bsrvh', 'bsrvh-ff')
    """
    return "bsrvh-ff" if cfg.bsrvh.feedforward else "bsrvh"


def controller_spec(name: str) -> ControllerSpec:
    """Look up a controller by name (case-insensitive; ``bs-rvh`` is accepted for ``bsrvh``, ``bsrvhff`` for
    ``bsrvh-ff``)."""
    key = {"bsrvhff": "bsrvh-ff"}.get(name.lower().replace("-", ""), name.lower().replace("bs-rvh", "bsrvh"))
    if key not in CONTROLLERS:
        raise ConfigError(f"--controller {name!r}: unknown controller; choose one of {', '.join(CONTROLLERS)}")
    return CONTROLLERS[key]


@functools.lru_cache(maxsize=None)
def control_for(law: int = -1):
    """:func:`control` specialised to the controller with code ``law`` (the other laws are not compiled), or the
    dispatch over every controller on the run-time ``code`` (``law = -1``).

    The simulation loops take ``law`` from ``Model.code`` (:func:`analysis.sim.loop.step_loop`), so a process
    compiles only the laws it runs: ``roa`` and ``tune`` pay for BS-RVH alone. ``law`` is a closure constant,
    which numba's branch pruning removes with the laws it excludes before typing (the same mechanism as the
    loop's options).
    """
    only = int(law)
    if only < -1 or only >= len({s.code for s in CONTROLLERS.values()}):
        raise ValueError(f"control_for: law {law!r} is not a controller code")

    @njit(cache=True, error_model="numpy", inline="always")
    def dispatch(code: int, cparams: np.ndarray, state: np.ndarray, pos: np.ndarray, vel: np.ndarray, j: int,
                 xr: float, yr: float, thr: float, px: np.ndarray, py: np.ndarray, pth: np.ndarray, ps: np.ndarray,
                 pk: np.ndarray, v0: float, L: np.ndarray, reverse: bool, sin_psi_max: np.ndarray,
                 tan_delta_max: float, errs: np.ndarray, stage: np.ndarray) -> float:
        if only == 0 or (only == -1 and code == 0):
            return bsrvh_law(cparams, state, pos, vel, xr, yr, thr, pk[j], v0, L, reverse, sin_psi_max,
                             tan_delta_max, errs, stage)
        if only == 1 or (only == -1 and code == 1):
            return dse_law(cparams, state, pos, vel, j, xr, yr, thr, px, py, pth, ps, pk, v0, L, reverse,
                           tan_delta_max, errs, stage)
        if only == 2 or (only == -1 and code == 2):
            return curv_law(cparams, state, pos, vel, j, xr, yr, thr, px, py, pth, ps, pk, v0, L, reverse,
                            tan_delta_max, errs, stage)
        if only == 3 or (only == -1 and code == 3):
            return lqr_law(cparams, state, pos, pk[j], xr, yr, thr, reverse, tan_delta_max, errs)
        return np.nan

    dispatch.__doc__ = control.__doc__
    return dispatch


def control(code: int, cparams: np.ndarray, state: np.ndarray, pos: np.ndarray, vel: np.ndarray, j: int,
            xr: float, yr: float, thr: float, px: np.ndarray, py: np.ndarray, pth: np.ndarray, ps: np.ndarray,
            pk: np.ndarray, v0: float, L: np.ndarray, reverse: bool, sin_psi_max: np.ndarray, tan_delta_max: float,
            errs: np.ndarray, stage: np.ndarray) -> float:
    """Dispatch to the controller with ``code``; returns delta_cmd (rad) before Eq. (28).

    The compiled form is :func:`control_for` (``control_for()`` dispatches on ``code``; ``control_for(code)``
    compiles that law alone). It is inlined (``inline="always"``, numba IR level) into the one simulation loop
    (analysis/sim/loop.py), as is :func:`bsrvh_law`: a call between separately compiled numba functions marshals
    every array argument and updates its reference count, which cost ~70 % of a BS-RVH step in the parallel batch
    (540 -> 170 ns per state-step, benchmarks/bench.py; docs/performance.md).
    """
    return control_for(-1)(code, cparams, state, pos, vel, j, xr, yr, thr, px, py, pth, ps, pk, v0, L, reverse,
                           sin_psi_max, tan_delta_max, errs, stage)
