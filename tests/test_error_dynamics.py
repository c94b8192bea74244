"""Symbolic identities of the error dynamics, Eq. (23), the full-chain polynomial, Routh and the steady turns."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from derivations.equilibria import steady_turn
from derivations.error_dynamics import (LAM, error_dynamics, full_chain_charpoly, hurwitz_conditions,
                                        reduced_terminal_model, routh_array, straight_jacobian)


@pytest.mark.parametrize("N", [1, 2])
def test_path_frame_kinematics(N):
    ed = error_dynamics(N)
    v0 = ed.law.kin.v0
    u_N = -v0 * sp.Mul(*[sp.cos(ed.psi[i]) for i in range(1, N + 1)])
    assert sp.simplify(ed.u_N - u_N) == 0
    assert sp.simplify(ed.f_open[0] - (-ed.u_N * sp.sin(ed.e_theta))) == 0  # e_y' = -u_N sin e_theta
    s_dot = ed.u_N * sp.cos(ed.e_theta) / (1 - ed.kappa * ed.e_y)
    assert sp.simplify(ed.s_dot - s_dot) == 0
    theta_N_dot = v0 * sp.Mul(*[sp.cos(ed.psi[i]) for i in range(1, N)]) * sp.sin(ed.psi[N]) / ed.law.kin.L[N]
    assert sp.simplify(ed.f_open[1] - (ed.kappa * s_dot - theta_N_dot)) == 0


@pytest.mark.parametrize("N", [1, 2])
def test_first_hitch_stage_is_first_order(N):
    """Unsaturated, theta_0' = theta_{0,d}' exactly, so psi_1' = K_psi1 (psi_1d - psi_1) (Eq. 20 with d_0 = 0)."""
    ed = error_dynamics(N)
    assert sp.simplify(ed.f_closed[-1] - ed.law.K_psi[1] * (sp.asin(ed.z[1]) - ed.psi[1])) == 0


@pytest.mark.parametrize("N", [1, 2])
def test_controller_matches_law_in_absolute_coordinates(N):
    """The error-coordinate delta_law equals Eq. (18) evaluated on the absolute state (rotation invariance)."""
    ed = error_dynamics(N)
    law = ed.law
    f_abs = sp.lambdify(law.inputs, law.delta_cmd, modules="numpy")
    f_err = sp.lambdify((*ed.state, *ed.params), ed.delta_law, modules="numpy")
    rng = np.random.default_rng(4)
    for _ in range(5):
        e = rng.normal(0, [1e-4, 1e-4, *[1e-3] * N])  # small: the loop gain is ~10 deg per mm
        thr, xr, yr = rng.uniform(-3, 3), rng.uniform(-50, 50), rng.uniform(-50, 50)
        L = np.array([2.65, *rng.uniform(2.0, 3.0, N)])
        gains = rng.uniform(0.5, 2.0, N + 3)
        th = np.empty(N + 1)
        th[N] = thr - e[1] - math.pi
        psi = e[2:][::-1]  # psi_1..psi_N
        for i in range(N, 0, -1):
            th[i - 1] = th[i] + psi[i - 1]
        pN = np.array([xr, yr]) + e[0] * np.array([-math.sin(thr), math.cos(thr)])
        p0 = pN + sum(L[i] * np.array([math.cos(th[i]), math.sin(th[i])]) for i in range(1, N + 1))
        v0 = -0.4
        a = f_abs(p0[0], p0[1], *th, xr, yr, thr, v0, *L, *gains, *[1.5] * N, 1.5)  # limits inactive
        b = f_err(*e, 0.05, v0, *L, *gains)
        assert a == pytest.approx(b, rel=1e-9, abs=1e-11)  # positions ~50 m times a gain ~600 rad/m


def test_eq23_from_reduced_model():
    red = reduced_terminal_model(2)
    assert sp.simplify(red.charpoly - red.eq23) == 0
    assert sp.simplify(red.A[0, 1] + red.u_N) == 0  # e_y' = -u_N e_theta
    # Routh-Hurwitz: 1, K_head, u_N K_head c -- all positive for positive gains and speed.
    assert [sp.simplify(r - e) for r, e in zip(red.routh, [1, red.K_head, red.u_N * red.K_head * red.c])] == [0, 0, 0]


def test_full_chain_polynomial_n2():
    """det(lambda I - A) = lambda^3 (lambda + K_psi1 - u0/L2) + K_psi1 K_psi2 (Eq. 23 with u_N = u0)."""
    cp = full_chain_charpoly(2)
    ed = error_dynamics(2)
    _, u0 = straight_jacobian(2)
    red = reduced_terminal_model(2)
    K1, K2 = ed.law.K_psi[1], ed.law.K_psi[2]
    L2 = ed.law.kin.L[2]
    full = sp.Add(*[c * LAM ** (4 - j) for j, c in enumerate(cp)])
    eq23 = red.eq23.subs({red.u_N: u0, red.v0: -u0})
    assert sp.simplify(full - (LAM**3 * (LAM + K1 - u0 / L2) + K1 * K2 * eq23)) == 0
    # Its Routh conditions are not implied by Eq. (23)'s: e.g. row 2 needs K_psi1 - u0/L2 > K_head.
    conds = hurwitz_conditions(cp)
    assert sp.simplify(conds[2] - K1 * K2 * (K1 - u0 / L2 - ed.law.K_head) / (K1 - u0 / L2)) == 0


def test_routh_counts_rhp_roots():
    rng = np.random.default_rng(0)
    for _ in range(40):
        roots = rng.normal(0, 1, 5) + 1j * 0
        pairs = rng.normal(0, 1, 2) + 1j * rng.uniform(0.1, 2, 2)
        allr = np.concatenate([roots[:3], pairs, pairs.conj()])
        c = np.real(np.poly(allr))
        col = [float(r[0]) for r in routh_array([sp.Float(x, 30) for x in c])]
        changes = sum(1 for a, b in zip(col, col[1:]) if a * b < 0)
        assert changes == int(np.sum(allr.real > 0))


@pytest.mark.parametrize("N,sigma", [(1, 1), (2, 1), (2, -1)])
def test_steady_turn_is_an_equilibrium(N, sigma):
    st = steady_turn(N, sigma)
    ed = error_dynamics(N)
    f = sp.lambdify((st.R_N, *ed.params), list(ed.f_closed.subs(st.error_state())), modules="numpy")
    rng = np.random.default_rng(1)
    for _ in range(5):
        R_N = rng.uniform(5, 40)
        p = [float(st.kappa.subs(st.R_N, R_N).subs({ed.law.kin.v0: -0.4, **{s: 1.0 for s in ed.law.gains},
                                                   **{l: 2.5 for l in ed.law.kin.L}}))]
        p += [-0.4, *[2.5] * (N + 1), *[1.0] * (N + 3)]
        assert np.max(np.abs(f(R_N, *p))) < 1e-12


def test_steady_turn_geometry():
    st = steady_turn(2, 1)
    L = st.R_N.free_symbols
    assert L == {st.R_N}
    R0, R1, R2 = st.R
    L1, L2 = sp.symbols("L1 L2", positive=True)
    assert sp.simplify(R0**2 - (R1**2 + L1**2)) == 0 and sp.simplify(R1**2 - (R2**2 + L2**2)) == 0
    assert sp.simplify(st.e_h - st.omega / sp.Symbol("K_head", positive=True)) == 0
    assert sp.simplify(sp.diff(st.path_radius, st.R_N) - st.dpath_dRN) == 0
