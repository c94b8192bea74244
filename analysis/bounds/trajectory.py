"""Ultimate bounds and saturation residuals (Eqs. 19-26) measured on simulated trajectories.

For every stage ``i`` of a run this module computes ``e_psi_i``, ``psi_{i,d}'`` (forward difference
of the recorded command), ``d_{i-1} = theta_{i-1,d}' - theta_{i-1}'`` (the actual preceding-body
heading rate: ``v0 tan(delta)/L0`` with the *applied* steering for ``i = 1``, so steering limits
enter here) and ``w_i = |psi_{i,d}'| + |d_{i-1}|``.

In the simulator's explicit-Euler time, Eq. (20) reads exactly
``e_{k+1} = (1 - K dt) e_k + dt (psi_d'_k + d_k)``; hence over a trailing window of ``W`` steps

    |e_k| <= (1 - K dt)^W |e_{k-W}| + (1 - (1 - K dt)^W) wbar_k / K,   wbar_k = max_{[k-W, k)} w,

(the discrete comparison lemma), whose limit is Eq. (22), ``limsup |e| <= wbar / K``. The check
reports: the Eq. (20) residual on the trajectory; whether the windowed bound holds at every step;
its tightness ``max_k |e_k| / bound_k`` (<= 1 iff it holds; near 1 means tight); and the limsup
ratio at the end of the run, ``max |e| / (wbar / K)`` (<= 1: Eq. (22) holds as stated at the end). For
that finite-time limsup, ``wbar`` is taken over a final window of ``max(window, 2 M)`` with ``M = 5 / K``
(five time constants of the stage) and ``|e|`` only over its last part, after ``M``: ``|e|`` at the start
of the window still carries ``(1 - K dt)^j |e|`` from before it. (Measuring ``|e|`` over the whole 5 s
window made the N = 3 check fail, 1.052 and 1.002 on the S-curve, although the windowed bound held at
every step: the window was 2.3 time constants of K_psi3 = 0.458 1/s, and stage 1's window began right
after a burst of ``w``.)

Note what the bound does and does not say: ``wbar`` contains ``psi_{i,d}'`` and ``d_{i-1}``, which
depend on the state, so the bound holds on *every* trajectory, including ones that jackknife
(``wbar`` then grows). It certifies boundedness only together with an a-priori bound on ``wbar``.

Examples
--------
>>> from analysis.config.params import load_config
>>> from analysis.config.paths import builtin_path
>>> from analysis.sim.simulate import simulate
>>> cfg = load_config()
>>> rep = trajectory_bounds(simulate(cfg, builtin_path("circular", cfg.run.path_ds_m)))
>>> all(s.bound_holds for s in rep.stages)
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from analysis.model.kernel import wrap_angles

__all__ = ["BoundsReport", "StageBounds", "trajectory_bounds", "DEFAULT_WINDOW_S"]

#: Eq. (20) must hold on the Euler trajectory to this (rad), i.e. to round-off.
EQ20_TOL = 1e-9
#: Allowed violation of the windowed bound (rad), round-off.
BOUND_TOL = 1e-9
#: Errors and bounds below this (rad) are round-off; tightness ratios ignore them.
NOISE_RAD = 1e-9
#: Trailing window for wbar, s: five time constants of a K_psi = 1 1/s stage (e^-5 = 0.7 % memory).
DEFAULT_WINDOW_S = 5.0
#: Time constants (1 / K_psi) after which a stage has forgotten its state: e^-5 = 0.7 %.
MEMORY_TIME_CONSTANTS = 5.0


@dataclass(frozen=True)
class StageBounds:
    """Bound evidence for one stage ``i`` (units: rad, rad/s)."""

    i: int
    K_psi: float
    window_s: float
    eq20_residual_max: float
    e_psi_max: float
    e_psi_final_window_max: float
    w_bar_max: float
    w_bar_final: float
    psi_d_dot_max: float
    d_prev_max: float
    d_prev_sat_max: float
    bound_holds: bool
    bound_margin_min: float
    tightness_ratio: float
    tightness_ratio_final: float
    saturation_residual_max: float
    saturated_fraction: float

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True, eq=False)
class BoundsReport:
    """Per-stage bound evidence of one run, plus the series needed to plot it."""

    controller: str
    path: str
    trailers: int
    status: str
    stages: list
    t: np.ndarray
    e_abs: np.ndarray  # (n, N+1)
    w_bar_over_K: np.ndarray  # (n, N+1), nan before one window has elapsed

    @property
    def holds(self) -> bool:
        return all(s.bound_holds for s in self.stages)

    def to_dict(self) -> dict:
        return dict(controller=self.controller, path=self.path, trailers=self.trailers, status=self.status,
                    holds=self.holds, stages=[s.to_dict() for s in self.stages])

    def plot(self, out_png: str | None = None):
        """|e_psi_i| against the windowed ultimate bound wbar_i / K_psi_i, per stage."""
        from analysis.plotting import BODY_COLOURS, _plt, savefig

        plt = _plt()
        n = len(self.stages)
        fig, axes = plt.subplots(n, 1, figsize=(9, 2.4 * n), sharex=True, squeeze=False)
        for ax, st in zip(axes[:, 0], self.stages):
            i = st.i
            ax.semilogy(self.t, np.maximum(self.e_abs[:, i], 1e-12), color=BODY_COLOURS[i % 6], lw=0.8,
                        label=f"|e_psi{i}|")
            ax.semilogy(self.t, self.w_bar_over_K[:, i], "k--", lw=0.8, label=f"wbar_{i}/K_psi{i} ({st.window_s:g} s window)")
            ax.set_ylabel("rad")
            ax.legend(fontsize=7, loc="upper right")
            ax.grid(True, alpha=0.3, which="both")
            ax.set_title(f"stage {i}: tightness {st.tightness_ratio:.3f}, bound holds: {st.bound_holds}", fontsize=9)
        axes[-1, 0].set_xlabel("t [s]")
        fig.suptitle(f"Eq. (22) on {self.controller} / {self.path}, N = {self.trailers} ({self.status})", fontsize=10)
        fig.tight_layout()
        if out_png:
            savefig(fig, out_png)
        return fig


def _trailing_max(w: np.ndarray, W: int) -> np.ndarray:
    """``out[k] = max(w[k-W:k])`` for k >= W, nan before (O(n) with a sliding window via strides)."""
    out = np.full(w.size + 1, np.nan)
    if w.size >= W:
        win = np.lib.stride_tricks.sliding_window_view(w, W).max(axis=1)  # win[m] = max w[m:m+W]
        out[W:] = win
    return out


def trajectory_bounds(res, window_s: float = DEFAULT_WINDOW_S) -> BoundsReport:
    """Evaluate Eqs. (19)-(26) on a recorded run (:class:`analysis.sim.simulate.SimResult`)."""
    setup = res.setup
    N, dt, L = setup.N, setup.dt, setup.L
    W = max(1, int(round(window_s / dt)))
    n = res.t.size
    stages = []
    e_abs = np.zeros((n, N + 1))
    wbk = np.full((n, N + 1), np.nan)
    psi = res.psi
    for i in range(1, N + 1):
        K = float(setup.cparams[2 + i]) if setup.code == 0 else float("nan")  # the BS-RVH family
        e = res.e_psi[:, i]
        psi_d_dot = wrap_angles(np.diff(res.psi_d[:, i])) / dt  # forward difference, k = 0..n-2
        if i == 1:
            actual_prev = setup.v0 / L[0] * np.tan(res.delta)
        else:
            actual_prev = res.vel[:, i - 2] / L[i - 1] * np.sin(psi[:, i - 1])
        d_prev = res.theta_dot_d[:, i - 1] - actual_prev
        d_prev_sat = res.d_sat[:, i - 1] if i > 1 else np.zeros(n)
        w = np.abs(psi_d_dot) + np.abs(d_prev[:-1])
        resid = wrap_angles(e[1:] - ((1 - K * dt) * e[:-1] + dt * (psi_d_dot + d_prev[:-1])))
        eq20_residual = float(np.max(np.abs(resid))) if resid.size else 0.0
        wbar = _trailing_max(w, W)[:n]  # wbar[k] = max w[k-W:k]
        a = (1.0 - K * dt) ** W
        have = np.isfinite(wbar)
        idx = np.flatnonzero(have)
        bound = np.full(n, np.nan)
        bound[idx] = a * np.abs(e[idx - W]) + (1 - a) * wbar[idx] / K
        margin = bound[idx] - np.abs(e[idx])
        ult = wbar / K
        # ratios of round-off-level numbers mean nothing: below NOISE_RAD both are treated as zero
        ee = np.where(np.abs(e[idx]) > NOISE_RAD, np.abs(e[idx]), 0.0)
        ratio = ee / np.maximum(bound[idx], NOISE_RAD)  # <= 1 exactly when the windowed bound holds
        # limsup form at the end of the run: |e| over the final window, once the memory of what came before the
        # window has decayed (MEMORY_TIME_CONSTANTS / K), against wbar over the whole window
        mem = int(math.ceil(MEMORY_TIME_CONSTANTS / (K * dt))) if K > 0 else n
        Wf = max(W, 2 * mem)
        if n > Wf + 1:
            ee_f = float(np.max(np.abs(e[n - (Wf - mem):])))
            w_f = float(np.max(w[n - 1 - Wf:n - 1]))
            ratio_final = (ee_f if ee_f > NOISE_RAD else 0.0) / max(w_f / K, NOISE_RAD)
        else:
            ratio_final = math.nan
        z = res.z[:, i]
        smax = setup.sin_psi_max[i]
        e_abs[:, i] = np.abs(e)
        wbk[:, i] = ult
        stages.append(StageBounds(
            i=i, K_psi=K, window_s=W * dt, eq20_residual_max=eq20_residual, e_psi_max=float(np.max(np.abs(e))),
            e_psi_final_window_max=float(np.max(np.abs(e[-W:]))), w_bar_max=float(np.nanmax(w)) if w.size else 0.0,
            w_bar_final=float(np.max(w[-W:])) if w.size else 0.0, psi_d_dot_max=float(np.max(np.abs(psi_d_dot))),
            d_prev_max=float(np.max(np.abs(d_prev))), d_prev_sat_max=float(np.max(np.abs(d_prev_sat))),
            bound_holds=bool(eq20_residual <= EQ20_TOL and (margin.size == 0 or np.min(margin) >= -BOUND_TOL)),
            bound_margin_min=float(np.min(margin)) if margin.size else math.nan,
            tightness_ratio=float(np.max(ratio)) if ratio.size else math.nan,
            tightness_ratio_final=ratio_final if math.isfinite(ratio_final) else math.nan,
            saturation_residual_max=float(np.max(np.abs(res.d_sat[:, i]))),
            saturated_fraction=float(np.mean(np.abs(z) > smax)),
        ))
    return BoundsReport(controller=setup.controller, path=setup.path.name, trailers=N, status=res.metrics.status,
                        stages=stages, t=res.t, e_abs=e_abs, w_bar_over_K=wbk)
