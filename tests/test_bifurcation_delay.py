"""#18: the Hopf point of the closed loop in the steering delay, a delay differential equation.

Oracles: Wright's equation (Chow and Mallet-Paret's amplitude law), the reduction to the ODE formula at T = 0, the
exact roots of ``lambda + exp(-lambda pi/2) = 0``; then the closed loop's delay Hopf point against its delay margin,
and its normal form against a direct simulation of the delay equation (method of steps, RK4).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from analysis.config.params import load_config
from analysis.linear.linearize import linearize
from analysis.linear.margins import margins
from analysis.model.closed_loop import ClosedLoop
from analysis.nonlinear.hopf import first_lyapunov, hopf_points
from analysis.nonlinear.hopf_delay import (characteristic_roots, closed_loop_delay_field, delay_branch, delay_hopf,
                                           delay_lyapunov, linear_parts)


def _wright():
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    return -y * (1 + x), x, y


def test_wright_equation_follows_chow_and_mallet_paret():
    """``x' = -x(t - T)(1 + x)`` is Wright's equation ``u' = -a u(t - 1)(1 + u)`` in the time ``t / a`` with ``a = T``:
    its Hopf point is at ``T = pi / 2``, ``w = 1``, supercritical, and the cycle ``eps cos`` exists at
    ``T = pi / 2 + eps^2 (3 pi - 2) / 40`` (Chow and Mallet-Paret 1977), so ``amplitude^2 / dT = 40 / (3 pi - 2)``."""
    G, x, y = _wright()
    h = delay_hopf(G, x, y, [0.0], 1.4, 0.9)
    assert h.delay_s == pytest.approx(math.pi / 2, abs=1e-12)
    assert h.omega_rad_s == pytest.approx(1.0, abs=1e-12)
    assert h.criticality == "supercritical"
    # implicit differentiation of lambda + exp(-lambda T) = 0 at lambda = i, T = pi / 2
    assert h.crossing_speed == pytest.approx(1.0 / (1 + 1j * math.pi / 2), abs=1e-12)
    law = 40 / (3 * math.pi - 2)
    for dT in (1e-4, 1e-2):
        assert h.amplitude(dT)[0] ** 2 / dT == pytest.approx(law, rel=1e-10)
    assert h.amplitude(-1e-3) is None  # no cycle on the stable side of a supercritical point


def test_forgetting_the_delayed_argument_breaks_the_amplitude_law(monkeypatch):
    """The check can fail: evaluating the eigenfunction and h20, h11 at theta = 0 instead of -T (the delayed state
    read as the present one) turns Wright's supercritical point subcritical: no cycle where the law has one."""
    import analysis.nonlinear.hopf_delay as hd

    G, x, y = _wright()
    monkeypatch.setattr(hd, "_sampled", lambda v, mu, T: np.concatenate([v, v]))
    h = hd.delay_hopf(G, x, y, [0.0], 1.4, 0.9)
    assert h.delay_s == pytest.approx(math.pi / 2, abs=1e-12)  # the linear part does not use it
    assert h.criticality == "subcritical" and h.amplitude(1e-4) is None


def test_at_zero_delay_the_formula_is_the_ode_one():
    """``T = 0``: ``Delta(lambda) = lambda I - A - B_d`` and the forms act on ``(phi(0), phi(0))``, so ``l1`` is
    Kuznetsov's ODE coefficient of ``x' = G(x, x)``; checked on the closed loop at its Hopf point in K_head (the
    field's present and delayed states both enter nonlinearly)."""
    cfg = load_config()
    hp = hopf_points(cfg, "K_head", np.linspace(1.0, 1.2, 3))[0]
    model = ClosedLoop(cfg.with_overrides({"bsrvh": {"K_head": hp.value}}))
    G, x, y, x0 = closed_loop_delay_field(model)
    ode = first_lyapunov(ca.substitute(G, y, x), x, x0)
    dde = delay_lyapunov(G, x, y, x0, 0.0, ode.omega_rad_s)
    assert dde.omega_rad_s == pytest.approx(hp.omega_rad_s, rel=1e-9)
    assert dde.l1 == pytest.approx(ode.l1, rel=1e-9)
    assert dde.l1 == pytest.approx(hp.l1, rel=1e-6)


@pytest.mark.parametrize("T", [0.3, math.pi / 2, 2.5])
def test_characteristic_roots_are_the_lambert_w_roots(T):
    """``lambda + exp(-lambda T) = 0`` has the roots ``W_k(-T) / T`` (Lambert W, branches k = 0, -1, 1, -2, 2, ...);
    the eight rightmost from collocation (M = 24, i.e. 25 nodes) are the eight rightmost of these, none missed or
    repeated. At ``T = pi / 2`` the rightmost pair is ``+-i``; at ``T = 0`` the root is ``-1``."""
    from scipy.special import lambertw

    A, B = np.zeros((1, 1)), -np.ones((1, 1))
    r = characteristic_roots(A, B, T, count=8)
    w = np.array([lambertw(-T, k) / T for k in range(-8, 9)])
    w = w[np.argsort(-w.real, kind="stable")]
    np.testing.assert_allclose(np.sort_complex(r), np.sort_complex(w[:8]), atol=1e-10)
    if T == math.pi / 2:
        assert r[0].real == pytest.approx(0.0, abs=1e-13) and abs(r[0].imag) == pytest.approx(1.0, abs=1e-13)
    assert characteristic_roots(A, B, 0.0)[0] == pytest.approx(-1.0)


@pytest.fixture(scope="module")
def paper_delay():
    model = ClosedLoop(load_config())
    G, x, y, x0 = closed_loop_delay_field(model)
    m = margins(linearize(model, 0.0))
    return G, x, y, x0, m, delay_hopf(G, x, y, x0, m.delay_margin_s, m.gain_crossovers_rad_s[0])


def test_closed_loop_delay_hopf_is_the_delay_margin_and_subcritical(paper_delay):
    """Paper gains, N = 2, straight: the roots cross at the delay margin of the loop broken at the steering input
    (0.468975 s, 1.79092 rad/s), transversally, and the smooth delay equation's Hopf point is subcritical
    (l1 = +0.1167, where every Hopf point in a gain is supercritical)."""
    G, x, y, x0, m, h = paper_delay
    assert h.delay_s == pytest.approx(m.delay_margin_s, rel=1e-9)
    assert h.delay_s == pytest.approx(0.468975, abs=1e-6)
    assert h.omega_rad_s == pytest.approx(1.790918, abs=1e-5)
    assert h.crossing_speed.real == pytest.approx(5.5131, rel=1e-4)
    assert h.criticality == "subcritical"
    assert h.l1 == pytest.approx(0.11667, rel=1e-3)
    A, B = linear_parts(G, x, y, x0)
    br = delay_branch(A, B, np.array([h.delay_s - 0.01, h.delay_s + 0.01]))
    assert br["re"][0] < 0 < br["re"][1]
    assert br["im"][0] == pytest.approx(h.omega_rad_s, abs=0.02)


def test_robust_gains_delay_hopf_point():
    """Regression, the shipped robust N = 2 point: subcritical too, at a shorter delay and a lower frequency."""
    from analysis.data import robust_config_path

    model = ClosedLoop(load_config(robust_config_path(2)))
    G, x, y, x0 = closed_loop_delay_field(model)
    m = margins(linearize(model, 0.0))
    h = delay_hopf(G, x, y, x0, m.delay_margin_s, 0.58)
    assert h.delay_s == pytest.approx(m.delay_margin_s, rel=1e-9) and h.delay_s == pytest.approx(0.42913, abs=1e-5)
    assert h.omega_rad_s == pytest.approx(0.58067, abs=1e-4)
    assert h.l1 == pytest.approx(0.08863, rel=1e-3) and h.criticality == "subcritical"
    assert h.crossing_speed.real == pytest.approx(0.18108, rel=1e-3)


def _rk4_block(G, x, y, m: int, h: float) -> ca.Function:
    """``m`` RK4 steps of ``x' = G(x, x(t - m h))`` as one call: the delayed samples are inputs (method of steps)."""
    n = x.shape[0]
    Gf = ca.Function("G", [x, y], [G])
    xc, d0, dm, d1 = (ca.SX.sym(s, n) for s in ("xc", "d0", "dm", "d1"))
    k1 = Gf(xc, d0)
    k2 = Gf(xc + h / 2 * k1, dm)
    k3 = Gf(xc + h / 2 * k2, dm)
    k4 = Gf(xc + h * k3, d1)
    step = ca.Function("rk4", [xc, ca.vertcat(d0, dm, d1)], [xc + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    return step.mapaccum("block", m)


def _simulate(block: ca.Function, hist: np.ndarray, blocks: int, x0: np.ndarray, bound: float) -> np.ndarray | None:
    """Samples of the delay equation from ``hist`` (``m + 1`` samples on ``[-T, 0]``); None once ``|x - x0| > bound``.

    The half-step delayed values are cubic interpolants of four samples (quadratic for the last one, whose right
    neighbour is not yet known), so the scheme is of order 3 or better.
    """
    P, before = hist, hist[0]
    out = [P[-1:]]
    for _ in range(blocks):
        dm = np.empty((P.shape[0] - 1, P.shape[1]))
        dm[:-1] = (-np.vstack([before[None], P[:-3]]) + 9 * P[:-2] + 9 * P[1:-1] - P[2:]) / 16.0
        dm[-1] = -0.125 * P[-3] + 0.75 * P[-2] + 0.375 * P[-1]
        new = np.array(block(P[-1], np.hstack([P[:-1], dm, P[1:]]).T)).T
        if not np.all(np.abs(new - x0) < bound):
            return None
        before, P = P[-2], np.vstack([P[-1:], new])
        out.append(new)
    return np.vstack(out)


def _threshold(paper_delay, dT: float) -> tuple[float, float]:
    """``(normal-form e_y amplitude, simulated threshold)`` at ``T = T* + dT`` (``dT < 0``: the stable side).

    Starts are the critical eigenfunction ``s 2 Re(exp(i w theta) q)`` as history; the smallest ``s`` whose
    solution grows (over 800 s) is bisected 12 times, and its e_y amplitude ``2 s |q_e_y|`` is the threshold, the
    unstable cycle's size to leading order.
    """
    G, x, y, x0, _m, h = paper_delay
    M = 40
    T = h.delay_s + dT
    block = _rk4_block(G, x, y, M, T / M)
    theta = np.linspace(-T, 0.0, M + 1)
    shape = 2 * np.real(np.exp(1j * h.omega_rad_s * theta)[:, None] * h.q[None, :])

    def grows(s: float) -> bool:
        X = _simulate(block, x0 + s * shape, int(800 / T), x0, 0.5)
        return X is None or np.abs(X[-2000:, 0] - x0[0]).max() > np.abs(X[:2000, 0] - x0[0]).max()

    pred = h.amplitude(dT)[0]
    lo, hi = 0.0, 3 * pred / (2 * abs(h.q[0]))
    assert grows(hi)
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if grows(mid) else (mid, hi)
    return pred, 2 * abs(h.q[0]) * 0.5 * (lo + hi)


@pytest.mark.slow
def test_normal_form_predicts_the_unstable_cycle_of_the_delay_equation(paper_delay):
    """Just below the delay margin the smooth delay equation has an unstable cycle (subcritical): the threshold
    between decay and growth, simulated, tends to the normal form's amplitude. Measured: 0.754, 0.835, 0.898,
    0.942, 0.969, 0.986 of it at dT = -4, -2, -1, -0.5, -0.25, -0.125 ms; the error halves with dT."""
    p1, s1 = _threshold(paper_delay, -5e-4)
    p2, s2 = _threshold(paper_delay, -2.5e-4)
    e1, e2 = abs(s1 / p1 - 1), abs(s2 / p2 - 1)
    assert e2 < 0.05
    assert 0.35 < e2 / e1 < 0.7  # first-order convergence to the prediction
