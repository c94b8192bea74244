"""The nonlinear MPC baseline of the benchmark (#19): CasADi with IPOPT on the one model's kinematic chain.

Prediction model: the plant of the one closed-loop model (:meth:`analysis.model.closed_loop.ClosedLoop.open_loop`),
in the error coordinates ``x = (e_y, e_theta, psi_N..psi_1)`` about the reference path, with the path curvature
along the horizon taken at the arc length the last trailer will have covered at ``|v0|``. Multiple shooting with
one RK4 step per interval of :data:`STEP_S` over :data:`HORIZON` intervals (5 s).

Problem: minimise ``sum_k x_k~' Q x_k~ + r (u_k - delta*_k)^2 + 10 r (u_k - u_{k-1})^2`` with
``x~ = x - x*(kappa_k)`` (the plant's steady turn, as for the LQR), Bryson weights from ``[lqr]``, and the LQR's
cost-to-go ``x_H~' S(kappa_H) x_H~ / STEP_S`` as the terminal cost (the infinite-horizon tail), subject to the
dynamics, ``|u| <= delta_max``, ``|u_k - u_{k-1}| <= delta_rate_max STEP_S`` (the rate limit) and
``|psi_i| <= psi_cmd_max_i`` (hard hitch-angle bounds, well inside the jackknife angle). IPOPT is warm-started from
the previous solution shifted by one interval and stopped after :data:`BUDGET_S` s of CPU time; a failed solve
applies the previous plan shifted, and is counted.

Closed loop (:func:`run_nmpc`): the simulator's own kernel (:mod:`analysis.model.kernel`: chain geometry, the
nearest reference point, Eq. (28) and the Euler step at ``run.dt_s``), stepped from Python; the NMPC is solved
every :data:`SOLVE_EVERY` simulator steps (0.1 s) and its first input held in between. The plant options of the
configuration reach it as they reach the compiled laws: with ``[sensing]`` the NMPC sees the measured state
(:func:`analysis.sim.loop.measure`, numba's generator seeded with ``sensing.seed``; RMSE_y and |psi|max are the
true ones) through an extended Kalman filter on the chain (:mod:`analysis.studies.estimator`; the compiled laws
read the raw measurement, as the paper's law is published), ``actuator.steering_delay_s`` delays its input by
whole steps on the simulator's command line, and hitch offsets act on the plant while the prediction model stays
on-axle (as the laws do).
"""

from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np
from numba import njit

from analysis.config.params import Config

__all__ = ["BUDGET_S", "HORIZON", "NMPC", "SOLVE_EVERY", "STEP_S", "run_nmpc"]

#: Prediction intervals, interval length (s), simulator steps between solves, CPU budget of one solve (s).
HORIZON, STEP_S, SOLVE_EVERY, BUDGET_S = 25, 0.2, 5, 0.5


@njit(cache=True, error_model="numpy")
def _seed_numba(seed: int) -> None:
    """Seed numba's generator (the one :func:`analysis.sim.loop.measure` draws from)."""
    np.random.seed(seed)


class NMPC:
    """The NLP of one configuration, built once (CasADi ``Opti``), solved per call of :meth:`solve`."""

    def __init__(self, cfg: Config):
        from analysis.model.closed_loop import ClosedLoop

        self.cfg = cfg
        model = ClosedLoop(cfg, steering_state=False)
        self.n = n = model.n_states
        N = cfg.N
        w = cfg.lqr
        dmax = math.radians(cfg.limits.delta_max_deg)
        q = np.array([1.0 / w.e_y_max_m ** 2, 1.0 / math.radians(w.e_theta_max_deg) ** 2,
                      *([1.0 / math.radians(w.psi_max_deg) ** 2] * N)])
        r = 1.0 / (w.delta_scale * dmax) ** 2
        xs, us, ks = ca.MX.sym("x", n), ca.MX.sym("u"), ca.MX.sym("k")
        f = ca.Function("f", [xs, us, ks], [model._c.open_loop(xs, us, ks, ca.DM(model.p))])
        h = STEP_S

        def rk4(x, u, k):
            k1 = f(x, u, k)
            k2 = f(x + h / 2 * k1, u, k)
            k3 = f(x + h / 2 * k2, u, k)
            k4 = f(x + h * k3, u, k)
            return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

        opti = ca.Opti()
        X = opti.variable(n, HORIZON + 1)
        U = opti.variable(1, HORIZON)
        self.p_x0 = opti.parameter(n)
        self.p_u0 = opti.parameter()
        self.p_k = opti.parameter(1, HORIZON + 1)
        self.p_xs = opti.parameter(n, HORIZON + 1)
        self.p_us = opti.parameter(1, HORIZON)
        self.p_S = opti.parameter(n, n)  # terminal cost: the LQR cost-to-go at the horizon's curvature
        Q = ca.DM(np.diag(q))
        cost = 0
        opti.subject_to(X[:, 0] == self.p_x0)
        psi_max = np.radians(np.array(cfg.limits.psi_cmd_max_deg))  # psi_1..psi_N
        bound = ca.DM([psi_max[N - 1 - m] for m in range(N)])  # state order psi_N..psi_1
        rate = math.radians(cfg.limits.delta_rate_max_deg_s) * h
        prev = self.p_u0
        for k in range(HORIZON):
            e = X[:, k] - self.p_xs[:, k]
            cost += ca.bilin(Q, e, e) + r * (U[k] - self.p_us[k]) ** 2 + 10 * r * (U[k] - prev) ** 2
            opti.subject_to(X[:, k + 1] == rk4(X[:, k], U[k], self.p_k[k]))
            opti.subject_to(opti.bounded(-dmax, U[k], dmax))
            opti.subject_to(opti.bounded(-rate, U[k] - prev, rate))
            opti.subject_to(opti.bounded(-bound, X[2:, k + 1], bound))
            prev = U[k]
        e = X[:, HORIZON] - self.p_xs[:, HORIZON]
        # the sum of stage costs approximates the integral over dt = h, so the integral's cost-to-go S counts 1 / h
        opti.minimize(cost + ca.bilin(self.p_S, e, e) / h)
        opti.solver("ipopt", {"expand": True, "print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                              "ipopt.max_cpu_time": BUDGET_S, "ipopt.max_iter": 200, "ipopt.tol": 1e-6,
                              "ipopt.warm_start_init_point": "yes"})
        self.opti, self.X, self.U = opti, X, U
        self.plan_x = None
        self.plan_u = None

    def solve(self, x0: np.ndarray, u0: float, kappa: np.ndarray, x_star: np.ndarray, u_star: np.ndarray,
              S: np.ndarray):
        """``(first input (rad), ok, seconds)``; ``kappa`` (H+1), ``x_star`` (n, H+1), ``u_star`` (H), ``S`` the
        terminal cost matrix (n, n)."""
        from analysis import interrupt

        o = self.opti
        o.set_value(self.p_x0, x0)
        o.set_value(self.p_u0, u0)
        o.set_value(self.p_k, kappa[None, :])
        o.set_value(self.p_xs, x_star)
        o.set_value(self.p_us, u_star[None, :])
        o.set_value(self.p_S, S)
        if self.plan_x is not None:  # warm start: the previous plan shifted by one interval
            o.set_initial(self.X, np.column_stack([self.plan_x[:, 1:], self.plan_x[:, -1:]]))
            o.set_initial(self.U, np.r_[self.plan_u[1:], self.plan_u[-1:]][None, :])
        else:
            o.set_initial(self.X, x_star)
            o.set_initial(self.U, u_star[None, :])
        t0 = time.perf_counter()
        try:
            with interrupt.deferred():
                sol = o.solve()
            self.plan_x, self.plan_u = np.array(sol.value(self.X)), np.atleast_1d(np.array(sol.value(self.U)))
            ok = True
        except RuntimeError:
            ok = False
            if self.plan_u is not None:  # the previous plan, shifted
                self.plan_x = np.column_stack([self.plan_x[:, 1:], self.plan_x[:, -1:]])
                self.plan_u = np.r_[self.plan_u[1:], self.plan_u[-1:]]
            else:
                self.plan_u = np.asarray(u_star, dtype=float).copy()
                self.plan_x = np.asarray(x_star, dtype=float).copy()
        return float(self.plan_u[0]), ok, time.perf_counter() - t0


def _schedule(cfg: Config):
    from analysis.model.controllers.lqr import lqr_schedule

    s = lqr_schedule(cfg)
    return s.kappa, s.x_eq, s.delta_eq, s.S


def run_nmpc(cfg: Config, path) -> dict:
    """One closed-loop NMPC run on ``path`` (module docstring): the benchmark's row plus the solve statistics."""
    from analysis.model.kernel import (chain_geometry, euler_step, jackknifed, nearest_in_window, pose_errors,
                                       reference_point, scratch, steer, wrap)
    from analysis.sim.simulate import default_initial_state, make_setup

    from analysis.sim.loop import measure

    setup = make_setup(cfg, path, controller="lqr")
    m, ref, cmd_line = setup.model, setup.reference, setup.command
    N = cfg.N
    state = default_initial_state(setup).astype(float)
    nxt, pos, vel, trig, _errs, _stage = scratch(state)
    meas = scratch(state)[0]
    if m.sensed:
        _seed_numba(m.seed)
    buf = np.full(cmd_line.delay + 1, cmd_line.delta_ref)
    # the prediction model stays on-axle, as the laws do (the plant's offsets act through the kernel's m.a)
    ctrl = NMPC(cfg.with_overrides({"vehicle": {"hitch_offsets_m": [0.0] * N}}) if any(cfg.vehicle.hitch_offsets_m)
                else cfg)
    ekf = None
    if m.sensed:  # the NMPC plans from a filtered state (analysis.studies.estimator), predicting like the NMPC
        from analysis.studies.estimator import ChainEKF

        ekf = ChainEKF.from_config(cfg, make_setup(ctrl.cfg, path, controller="lqr").model)
        est, pos_e, vel_e, trig_e, _e2, _s2 = scratch(state)
    ks, xs_tab, ds_tab, S_tab = _schedule(cfg)
    ds_path = float(ref.s[1] - ref.s[0])
    ahead = np.round(abs(cfg.run.v0_m_s) * STEP_S * np.arange(HORIZON + 1) / ds_path).astype(int)
    cos_jk = math.cos(setup.psi_jk)
    kmax = int(setup.t_max / setup.dt) + 2
    j, delta, u = 0, 0.0, 0.0
    sum_e2, n_e, effort, limited = 0.0, 0, 0.0, 0
    solves, failures, psi_max = [], 0, np.zeros(N)
    status = "timeout"
    t0 = time.perf_counter()
    for k in range(kmax):
        chain_geometry(state, m.L, m.a, m.v0, pos, vel, trig)
        if k > 0 and jackknifed(trig, cos_jk):
            status = "jackknife"
            break
        seen, p_seen = state, pos
        if m.sensed:  # the controller sees the filtered measurement; RMSE_y and |psi|max are the true ones
            measure(state, m.sense, meas)
            ekf.update(meas)
            est[:] = ekf.state
            chain_geometry(est, m.L, m.a, m.v0, pos_e, vel_e, trig_e)
            seen, p_seen = est, pos_e
        j = nearest_in_window(p_seen[N, 0], p_seen[N, 1], ref.x, ref.y, j, ref.window, ref.step_max)
        xr, yr, thr = reference_point(p_seen[N, 0], p_seen[N, 1], ref.x, ref.y, ref.theta, j, ref.interpolate)
        e_y = pose_errors(pos[N, 0], pos[N, 1], 0.0, xr, yr, thr)[0]  # the true lateral error
        sum_e2 += e_y * e_y
        n_e += 1
        psi = np.array([wrap(state[2 + i - 1] - state[2 + i]) for i in range(1, N + 1)])
        psi_max = np.maximum(psi_max, np.degrees(np.abs(psi)))
        if 100.0 * ref.s[j] / ref.s[-1] >= setup.c_succ:
            status = "completed"
            break
        if k % SOLVE_EVERY == 0:
            beta = seen[2 + N] + (math.pi if cfg.run.reverse else 0.0)
            ey_seen, e_th = pose_errors(p_seen[N, 0], p_seen[N, 1], beta, xr, yr, thr)
            psi_seen = np.array([wrap(seen[2 + i - 1] - seen[2 + i]) for i in range(1, N + 1)])
            x = np.r_[ey_seen, e_th, psi_seen[::-1]]
            kap = ref.kappa[np.minimum(j + ahead, ref.kappa.size - 1)]
            x_star = np.array([np.interp(kap, ks, xs_tab[:, c]) for c in range(N + 2)])
            u_star = np.interp(kap[:-1], ks, ds_tab)
            S = S_tab[int(np.argmin(np.abs(ks - kap[-1])))]
            u, ok, took = ctrl.solve(x, delta, kap, x_star, u_star, S)
            solves.append(took)
            failures += not ok
        applied = u
        if cmd_line.active:  # the simulator's command line: scaled and delayed by whole steps
            buf[k % (cmd_line.delay + 1)] = cmd_line.delta_ref + cmd_line.gain * (u - cmd_line.delta_ref)
            applied = buf[(k + 1) % (cmd_line.delay + 1)]
        new = steer(applied, delta, m.delta_max, m.rate_dt, m.alpha)
        effort += abs(new - delta)
        limited += abs(new - delta) >= m.rate_dt * (1 - 1e-9)
        delta = new
        if ekf is not None:
            ekf.predict(delta)
        euler_step(state, m.L, m.a, m.tan_alpha, m.v0, delta, m.dt, vel, trig, nxt)
        state, nxt = nxt, state
    wall = time.perf_counter() - t0
    steps = max(k, 1)
    st = np.array(solves) if solves else np.zeros(1)
    return dict(status=status, rmse_y_m=math.sqrt(sum_e2 / max(n_e, 1)), psi_max_deg=float(psi_max.max()),
                completion_pct=float(100.0 * ref.s[j] / ref.s[-1]), effort_rad=effort,
                rate_limited_share=limited / steps, us_per_step=1e6 * wall / steps,
                solves=len(solves), failures=failures, solve_ms_median=1e3 * float(np.median(st)),
                solve_ms_p95=1e3 * float(np.percentile(st, 95)), solve_ms_max=1e3 * float(st.max()))
