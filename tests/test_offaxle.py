"""Off-axle hitches: derivation identities, the closed-form steady turn, the plant's turn geometry, the numba
kernel against the derivation, and the simulator with offsets.

Hitch ``i`` lies ``a_i`` behind the rear axle of body ``i-1`` (``vehicle.hitch_offsets_m``); the law's recursion
is the published one (``bsrvh.offset_aware = false``) or the offset-aware inversion (``true``).
"""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest
import sympy as sp

from analysis.config.params import load_config
from analysis.model.agreement import law_agreement, step_agreement
from analysis.model.closed_loop import ClosedLoop
from analysis.model.controllers.bsrvh import bsrvh_law as numba_bsrvh_law
from analysis.model.controllers.bsrvh import gains_end
from analysis.model.kernel import chain_geometry, euler_step, heading_rates
from analysis.sim.simulate import simulate
from derivations.closed_loop import closed_loop
from derivations.equilibria import steady_turn
from derivations.kinematics import derive_chain, derive_hitch_step

#: The paper's circle, 1/m.
KAPPA_C = 1.0 / 15.5
#: Off-axle geometry of the plant-geometry checks: a tow hitch behind axle 0, a fifth wheel ahead of axle 1 (m).
OFFSETS = [0.4, -0.3]


def _no_slip(fn, N: int) -> tuple:
    """The ``tan_alpha`` argument (zeros: no slip) of a kernel function whose signature has one, else nothing."""
    return (np.zeros(N + 1),) if "tan_alpha" in inspect.signature(fn.py_func).parameters else ()


def offset_cfg(offsets=OFFSETS, feedforward: bool = False, offset_aware: bool = False):
    return load_config().with_overrides({"vehicle": {"hitch_offsets_m": list(offsets)},
                                         "bsrvh": {"feedforward": feedforward, "offset_aware": offset_aware}})


def _zero(e) -> bool:
    return sp.simplify(sp.expand_trig(sp.expand(e))) == 0


# --- (a) symbolic identities ------------------------------------------------------------------------------------


def test_chain_is_the_recursive_hitch_step():
    """derive_chain(2, offsets=True): every heading rate and speed equals the recursive application of
    derive_hitch_step() from the tractor back (v_0 = v0, theta_0' = v0 tan(delta) / L0), identically."""
    kin = derive_chain(2, True)
    step = derive_hitch_step()
    assert kin.offsets and [str(a) for a in kin.a[1:]] == ["a1", "a2"]
    v, w = [kin.v0], [kin.heading_rates[0]]
    assert _zero(w[0] - kin.v0 * sp.tan(kin.delta) / kin.L[0])
    for i in range(1, kin.N + 1):
        vi, wi = step.at(v[-1], w[-1], kin.psi[i - 1], kin.L[i], kin.a[i])
        v.append(vi)
        w.append(wi)
    for i in range(kin.N + 1):
        assert _zero(kin.heading_rates[i] - w[i]), i
        assert _zero(kin.velocities[i] - v[i]), i
    # the heading rates are also what the state's right-hand side carries
    for i in range(kin.N + 1):
        assert _zero(kin.rhs[2 + i] - w[i]), i


def test_hitch_step_reduces_to_the_paper_on_axle():
    """At a = 0 the hitch step is the paper's v_i = v_{i-1} cos psi, theta_i' = v_{i-1} sin psi / L."""
    st = derive_hitch_step()
    v, w = st.at(st.v_prev, st.w_prev, st.psi, st.L, 0)
    assert _zero(v - st.v_prev * sp.cos(st.psi))
    assert _zero(w - st.v_prev * sp.sin(st.psi) / st.L)


@pytest.mark.parametrize("N", [1, 2])
def test_offsets_false_is_the_on_axle_chain(N):
    """derive_chain(N, offsets=False) is the on-axle chain derive_chain(N): same state, rhs, speeds, positions."""
    a, b = derive_chain(N, False), derive_chain(N)
    assert a.state == b.state and not a.offsets
    assert all(x == 0 for x in a.a)
    for x, y in zip(list(a.rhs) + list(a.velocities), list(b.rhs) + list(b.velocities)):
        assert _zero(x - y)
    for pa, pb in zip(a.positions, b.positions):
        assert all(_zero(x - y) for x, y in zip(pa, pb))


# --- (b) closed-form steady turn is a zero of the symbolic closed loop ----------------------------------------

#: Numeric parameters for every name in closed_loop(...).param_names (SI, rad); unequal lengths and gains.
PARAMS = dict(v0=-0.4, L0=2.65, L1=2.5, L2=2.3, a1=0.4, a2=-0.3, K_ct=0.8, K_soft=0.5, K_head=1.1, K_psi1=2.0,
              K_psi2=1.7, psi_max1=1.2, psi_max2=1.2, delta_max=1.0)
R_N = 12.0


@pytest.mark.parametrize("N", [1, 2])
@pytest.mark.parametrize("feedforward", [False, True])
def test_closed_form_offaxle_turn_is_an_equilibrium(N, feedforward):
    """The closed-form steady turn of the offset-aware law (steady_turn(..., offsets=True)) at R_N = 12 m is a
    zero of closed_loop(N, offsets=True, offset_aware=True).f_free, for sigma = +-1: |residual| < 1e-12."""
    cl = closed_loop(N, True, "ideal", feedforward, True, True)
    num = {p: sp.Float(PARAMS[name]) for p, name in zip(cl.params, cl.param_names)}
    assert {str(s) for s in cl.f_free.free_symbols} <= set(PARAMS) | {str(s) for s in cl.state} | {"kappa"}
    for sigma in (1, -1):
        st = steady_turn(N, sigma, True, feedforward, True)
        at = lambda e: sp.sympify(e).xreplace(num).xreplace({st.R_N: sp.Float(R_N)})  # noqa: E731
        vals = {cl.state[0]: at(st.e_y), cl.state[1]: at(st.e_theta), cl.kappa: at(st.kappa)}
        for k in range(N):  # state order e_y, e_theta, psi_N, ..., psi_1
            vals[cl.state[2 + k]] = at(st.psi[N - k])
        res = [float(sp.N(e, 30)) for e in cl.f_free.xreplace(num).xreplace(vals)]
        assert max(abs(r) for r in res) < 1e-12, (sigma, res)
        # a nontrivial turn: the offsets move the hitch angles off their on-axle values atan(L_i / R_i)
        R = [float(at(r)) for r in st.R]
        for i in range(1, N + 1):
            assert R[i - 1] ** 2 == pytest.approx(R[i] ** 2 + PARAMS[f"L{i}"] ** 2 - PARAMS[f"a{i}"] ** 2, rel=1e-14)
            assert abs(float(at(st.psi[i])) - sigma * math.atan(PARAMS[f"L{i}"] / R[i])) > 1e-3
        if feedforward:
            assert float(at(st.e_y)) == 0.0 and float(at(st.kappa)) == pytest.approx(sigma / R_N, rel=1e-15)


# --- (c) the plant's steady turn geometry --------------------------------------------------------------------


def absolute_chain(x: np.ndarray, L: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Headings and axle positions (N+1, 2) of error state ``x`` on the circle of centre (0, 1/kappa), reference
    point at the origin with tangent 0: the last axle at (0, e_y); p_{i-1} = p_i + L_i h(theta_i) + a_i
    h(theta_{i-1}) (the plant's rigid geometry, derivations/kinematics.py)."""
    N = L.shape[0] - 1
    th = np.empty(N + 1)
    th[N] = -x[1] - math.pi  # reverse: travel heading theta_N + pi, e_theta = 0 - beta
    for i in range(N, 0, -1):
        th[i - 1] = th[i] + x[2 + N - i]
    h = np.column_stack([np.cos(th), np.sin(th)])
    p = np.zeros((N + 1, 2))
    p[N] = (0.0, x[0])
    for i in range(N, 0, -1):
        p[i - 1] = p[i] + L[i] * h[i] + a[i] * h[i - 1]
    return th, p


@pytest.fixture(scope="module")
def unaware_turn():
    """Newton's steady turn of the published law on the off-axle plant a = [0.4, -0.3] at kappa = 1/15.5."""
    cfg = offset_cfg()
    model = ClosedLoop(cfg)
    assert model.offsets and not model.offset_aware
    eq = model.equilibrium(KAPPA_C)
    L = np.array([cfg.vehicle.L0_m, *cfg.vehicle.L_m])
    a = np.array([0.0, *cfg.vehicle.hitch_offsets_m])
    return cfg, model, eq, L, a


def test_unaware_equilibrium_is_a_zero_of_the_model(unaware_turn):
    """The equilibrium of the published law on the off-axle plant is a zero of the saturated and the free field
    (|f| < 1e-10) and agrees with a second Newton solve started from the on-axle turn."""
    cfg, model, eq, L, a = unaware_turn
    x = np.array(eq.x)
    assert np.max(np.abs(model.f(x, KAPPA_C))) < 1e-10
    assert np.max(np.abs(model.f(x, KAPPA_C, saturated=False))) < 1e-10
    on_axle = ClosedLoop(load_config()).equilibrium(KAPPA_C)
    x2 = model.newton_equilibrium(KAPPA_C, np.array(on_axle.x))
    assert np.max(np.abs(x2 - x)) < 1e-9
    assert abs(eq.e_theta_rad) < 1e-12


def test_plant_turn_geometry_offaxle(unaware_turn):
    """Plant geometry at the Newton equilibrium (not the closed form): every axle circles the path's centre
    (0, 1/kappa) - the centre lies on every axle line (no slip), every body turns at one rate in the numba
    kernel's heading_rates, the tractor's centre is L0 / tan(delta) from its rear axle - and the radii satisfy
    R_{i-1}^2 = R_i^2 + L_i^2 - a_i^2 within 1e-9 m^2."""
    cfg, model, eq, L, a = unaware_turn
    N = cfg.N
    x = np.array(eq.x)
    th, p = absolute_chain(x, L, a)
    c = np.array([0.0, 1.0 / KAPPA_C])
    R = np.linalg.norm(p - c, axis=1)
    h = np.column_stack([np.cos(th), np.sin(th)])
    # no slip: the centre of rotation lies on each axle's line (radius perpendicular to the heading)
    assert np.max(np.abs(np.einsum("ij,ij->i", p - c, h))) < 1e-9
    for i in range(1, N + 1):
        assert abs(R[i - 1] ** 2 - (R[i] ** 2 + L[i] ** 2 - a[i] ** 2)) < 1e-9, (i, R)
    # the relation is not the on-axle one: the offsets matter at this precision
    assert abs(R[0] ** 2 - (R[N] ** 2 + np.sum(L[1:] ** 2))) > 1e-2
    # the numba plant at this state and the equilibrium steering: one common rate, |v0| / R_0
    state = np.array([p[0, 0], p[0, 1], *th])
    pos, vel, trig, rates = np.empty((N + 1, 2)), np.empty(N + 1), np.empty((N + 1, 2)), np.empty(N + 1)
    v0 = cfg.run.v0_m_s
    chain_geometry(state, L, a, v0, pos, vel, trig)
    assert np.max(np.abs(pos - p)) < 1e-12
    heading_rates(L, a, *_no_slip(heading_rates, N), v0, eq.delta_rad, vel, trig, rates)
    assert np.max(np.abs(rates - rates[0])) < 1e-12
    assert abs(abs(rates[0]) - abs(v0) / R[0]) < 1e-12
    assert abs(R[0] - L[0] / abs(math.tan(eq.delta_rad))) < 1e-9
    # the tractor turns with the path (kappa > 0, left) although it drives backwards
    assert rates[0] > 0


def test_plant_turn_is_rigid_rotation_in_euler_steps(unaware_turn):
    """From the equilibrium, 500 numba Euler steps (dt = 0.02 s) at the equilibrium steering are one rigid rotation
    repeated: the hitch angles stay put (< 1e-12 rad) and every axle keeps its distance (< 1e-9 m) from one fixed
    centre, the fixed point of the first step's rigid motion, which lies within one step |v0 dt| of the
    continuous-time centre (0, 1/kappa)."""
    cfg, model, eq, L, a = unaware_turn
    N = cfg.N
    v0, dt = cfg.run.v0_m_s, cfg.run.dt_s
    th, p = absolute_chain(np.array(eq.x), L, a)
    state = np.array([p[0, 0], p[0, 1], *th])
    pos, vel, trig, nxt = np.empty((N + 1, 2)), np.empty(N + 1), np.empty((N + 1, 2)), np.empty(N + 3)
    track = []
    for _ in range(501):
        chain_geometry(state, L, a, v0, pos, vel, trig)
        track.append((state.copy(), pos.copy()))
        euler_step(state, L, a, *_no_slip(euler_step, N), v0, eq.delta_rad, dt, vel, trig, nxt)
        state = nxt.copy()
    (s0, q0), (s1, q1) = track[0], track[1]
    phi = s1[2] - s0[2]
    rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
    centre = np.linalg.solve(np.eye(2) - rot, q1[0] - rot @ q0[0])  # q1 = c + rot (q0 - c)
    assert np.linalg.norm(centre - [0.0, 1.0 / KAPPA_C]) < abs(v0 * dt)
    radii0 = np.linalg.norm(q0 - centre, axis=1)
    for st, q in track[1:]:
        assert np.max(np.abs((st[2:-1] - st[3:]) - (th[:-1] - th[1:]))) < 1e-12
        assert np.max(np.abs(np.linalg.norm(q - centre, axis=1) - radii0)) < 1e-9
    assert abs(track[-1][0][2] - th[0]) > 0.2  # it did turn (~14 deg)


def test_offset_aware_ff_removes_the_steady_offset():
    """On the off-axle plant a = [0.4, -0.3] at kappa = 1/15.5, bsrvh-ff with the offset-aware recursion has
    |e_y*| < 1e-12 (closed form and Newton), while the published recursion leaves |e_y*| > 1e-4 m."""
    aware = ClosedLoop(offset_cfg(feedforward=True, offset_aware=True))
    eq = aware.equilibrium(KAPPA_C)
    assert abs(eq.e_y_m) < 1e-12
    assert abs(aware.newton_equilibrium(KAPPA_C, np.array(eq.x))[0]) < 1e-12
    assert len(eq.radii_m) == 3
    unaware = ClosedLoop(offset_cfg(feedforward=True, offset_aware=False))
    eq_u = unaware.equilibrium(KAPPA_C)
    assert abs(eq_u.e_y_m) > 1e-4
    # on-axle plant: bsrvh-ff has e_y* = 0 whatever the recursion (the offsets are the cause)
    assert abs(ClosedLoop(offset_cfg([0.0, 0.0], feedforward=True)).equilibrium(KAPPA_C).e_y_m) < 1e-12


def test_unaware_equilibrium_reports_its_own_turn_rate(unaware_turn):
    """The Equilibrium's omega and u_N are those of its own steady turn: |v0| / R_0 and |v0| R_N / R_0 (they were
    the offset-aware closed form's, off by 5.9e-6 rad/s, before the Newton branch computed its own)."""
    cfg, model, eq, L, a = unaware_turn
    _, p = absolute_chain(np.array(eq.x), L, a)
    R = np.linalg.norm(p - np.array([0.0, 1.0 / KAPPA_C]), axis=1)
    assert abs(eq.omega_rad_s - abs(cfg.run.v0_m_s) / R[0]) < 1e-9
    assert abs(eq.u_N_m_s - abs(cfg.run.v0_m_s) * R[-1] / R[0]) < 1e-9


# --- (d) numba kernel against the derivation -------------------------------------------------------------------


@pytest.mark.parametrize("N", [1, 2, pytest.param(3, marks=pytest.mark.slow)])  # N = 3: lambdify takes ~3-10 s
@pytest.mark.parametrize("feedforward", [False, True])
@pytest.mark.parametrize("offset_aware", [False, True])
def test_law_agreement_offsets(N, feedforward, offset_aware):
    """The numba BS-RVH law on an off-axle plant equals the lambdified derivation at 300 seeded random states
    (every quantity of Eqs. 13-18 and 26): max difference < 1e-11."""
    rep = law_agreement(N, 300, 100 + N, feedforward=feedforward, offsets=True, offset_aware=offset_aware)
    assert rep.max_abs_diff < 1e-11, rep.per_quantity


@pytest.mark.parametrize("N", [1, 2, 3])
def test_step_agreement_offsets(N):
    """The numba Euler step of the off-axle chain equals state + dt * rhs of derive_chain(N, True): < 1e-13."""
    rep = step_agreement(N, 500, 200 + N, offsets=True)
    assert rep.max_abs_diff < 1e-13, rep.per_quantity


# --- (e) a law that ignores the offsets does not pass the agreement check -------------------------------------


def _offset_blind_law(cparams, state, pos, vel, xr, yr, thr, kr, v0, L, reverse, sin_psi_max, tan_delta_max, errs,
                      stage):
    """The real numba law with the offset-aware flag cleared: the published recursion."""
    cp = cparams.copy()
    cp[gains_end(L.shape[0] - 1) + 1] = 0.0
    return numba_bsrvh_law(cp, state, pos, vel, xr, yr, thr, kr, v0, L, reverse, sin_psi_max, tan_delta_max, errs,
                           stage)


@pytest.mark.parametrize("N", [1, 2])
@pytest.mark.parametrize("feedforward", [False, True])
def test_offset_blind_law_disagrees_with_offset_aware_derivation(N, feedforward):
    """Against the offset-aware derivation, a kernel law that ignores the offsets fails the agreement check: the
    steering command and the desired hitch angles differ by more than 1e-3, the pose errors still agree."""
    rep = law_agreement(N, 300, 7, kernel_law=_offset_blind_law, feedforward=feedforward, offsets=True,
                        offset_aware=True)
    q = rep.per_quantity
    assert rep.max_abs_diff > 1e-3
    assert q["delta_cmd"] > 1e-3 and q[f"psi_d{N}"] > 1e-3
    assert max(q["e_y"], q["e_theta"], q["e_h"]) < 1e-11  # the same measured errors: only the recursion differs
    # and the same wrapper with the flag untouched agrees (the check is sensitive to the flag, nothing else)
    good = law_agreement(N, 300, 7, kernel_law=numba_bsrvh_law, feedforward=feedforward, offsets=True,
                         offset_aware=True)
    assert good.max_abs_diff < 1e-11


# --- (f) the simulator with offsets -----------------------------------------------------------------------------


def test_simulate_with_offsets_runs():
    """simulate() on the circular path with off-axle hitches runs to a terminal status; the recorded axle positions
    follow the off-axle geometry (p_i = p_{i-1} - a_i h(theta_{i-1}) - L_i h(theta_i)) and the default start puts
    the true last axle on the path's first point."""
    res = simulate(offset_cfg([0.3, 0.3]), "circular")
    assert res.metrics.status in ("completed", "jackknife", "timeout")
    assert res.setup.controller == "bsrvh" and np.array_equal(res.setup.model.a, [0.0, 0.3, 0.3])
    st = res.state[0]
    th = st[2:]
    pN = st[:2] - sum(res.setup.L[i] * np.array([math.cos(th[i]), math.sin(th[i])])
                      + res.setup.model.a[i] * np.array([math.cos(th[i - 1]), math.sin(th[i - 1])]) for i in (1, 2))
    assert np.max(np.abs(res.pos[0, 2] - pN)) < 1e-12
    assert np.max(np.abs(pN - [res.setup.path.x[0], res.setup.path.y[0]])) < 1e-9  # the last axle starts on the path


#: RMSE_y (m) of bsrvh-ff on the circular path with a = [0.3, 0.3], measured when this test was written:
#: on-axle recursion 2.63e-3 m, offset-aware 1.74e-4 m (both complete).
def test_offset_aware_ff_tracks_circle_better():
    """With a = [0.3, 0.3] both bsrvh-ff recursions complete the circular path, and the offset-aware one tracks it
    with a smaller RMSE_y than the published (on-axle) recursion."""
    runs = {aw: simulate(offset_cfg([0.3, 0.3], offset_aware=aw), "circular", "bsrvh-ff") for aw in (False, True)}
    for aw, r in runs.items():
        assert r.setup.controller == "bsrvh-ff"
        assert r.setup.cparams[gains_end(2) + 1] == float(aw)
        assert r.metrics.status == "completed", (aw, r.metrics)
    assert runs[True].metrics.rmse_y_m < runs[False].metrics.rmse_y_m, {k: r.metrics.rmse_y_m for k, r in runs.items()}


def test_error_coordinates_round_trip_with_offsets():
    """absolute_from_error and error_from_absolute invert each other with hitch offsets, and put the last axle
    (numba chain_geometry) at e_y along the reference normal: < 1e-12."""
    from analysis.model.coordinates import absolute_from_error, error_from_absolute, hitch_offsets
    from analysis.model.kernel import chain_geometry

    cfg = load_config().with_overrides({"vehicle": {"hitch_offsets_m": [0.4, -0.3]}})
    L, a = np.array([cfg.vehicle.L0_m, *cfg.vehicle.L_m]), hitch_offsets(cfg)
    x = np.random.default_rng(3).uniform(-0.3, 0.3, (50, 4))
    s = absolute_from_error(x, L, (0.0, 0.0, 0.0), True, a)
    assert np.max(np.abs(error_from_absolute(s, L, 0.0, True, a) - x)) < 1e-12
    pos, vel, trig = np.empty((3, 2)), np.empty(3), np.empty((3, 2))
    for k in range(5):
        chain_geometry(s[k], L, a, -0.4, pos, vel, trig)
        assert abs(pos[2, 1] - x[k, 0]) < 1e-12 and abs(pos[2, 0]) < 1e-12
    # the on-axle conversion misplaces the off-axle chain: the check can fail
    wrong = absolute_from_error(x[:1], L, (0.0, 0.0, 0.0), True)
    chain_geometry(wrong[0], L, a, -0.4, pos, vel, trig)
    assert abs(pos[2, 1] - x[0, 0]) > 1e-3
