"""Agreement between the sympy derivation (lambdified) and the numba kernel at seeded random states.

This is the check behind the rule that wherever ``analysis/`` re-writes an equation for speed, a
test shows the two agree. :func:`law_agreement` returns the maximum absolute difference of every
quantity of Eqs. (13)-(18) and (26); :func:`step_agreement` does the same for one Euler step.

Examples
--------
>>> rep = law_agreement(1, n_states=50, seed=0)
>>> bool(rep.max_abs_diff < 1e-12)
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Callable

import numpy as np

__all__ = ["AgreementReport", "compiled_law", "law_agreement", "random_law_inputs", "step_agreement"]


@dataclass(frozen=True)
class AgreementReport:
    """Maximum difference per quantity over ``n_states`` states.

    Differences are absolute where the reference value is at most 1 in magnitude and relative
    above (``|a - b| / max(1, |a|)``); angles are compared modulo 2 pi.
    """

    N: int
    n_states: int
    seed: int
    per_quantity: dict

    @property
    def max_abs_diff(self) -> float:
        return max(self.per_quantity.values())

    def to_dict(self) -> dict:
        return dict(N=self.N, n_states=self.n_states, seed=self.seed, max_abs_diff=self.max_abs_diff,
                    per_quantity=self.per_quantity)


@lru_cache(maxsize=None)
def compiled_law(N: int, feedforward: bool = False, offsets: bool = False, offset_aware: bool = False) -> Callable:
    """Lambdify every output of :func:`derivations.bsrvh.bsrvh_law` into one function of ``law.inputs``."""
    import sympy as sp

    from derivations.bsrvh import bsrvh_law

    law = bsrvh_law(N, True, feedforward, offsets, offset_aware)
    outs = [law.e_y, law.e_theta, law.e_h, law.delta_cmd]
    for i in range(N + 1):
        outs.append(law.theta_dot_d[i])
    for i in range(1, N + 1):
        outs += [law.psi_d[i], law.z[i], law.d_sat[i], law.e_psi[i]]
    # The law is a deep DAG of shared stages. lambdify's search for implemented functions (use_imps) and cse's
    # canonical ordering of Add and Mul arguments both count nodes as a tree, which is exponential in the number
    # of stages: at N = 8 neither finished in 10 minutes. No implemented function is used, and the order of the
    # eliminated subexpressions does not matter to a reference compared within a tolerance.
    return sp.lambdify(law.inputs, outs, modules="math", cse=_cse_unordered, use_imps=False)


def _cse_unordered(exprs):
    import sympy as sp

    return sp.cse(exprs, order="none")


def random_law_inputs(N: int, n: int, seed: int) -> dict:
    """Seeded random states, reference points, speeds, lengths, gains and limits (SI units, rad).

    Hitch angles within +-75 deg, reference points within 2 m of the last trailer (so Eq. (17)
    saturates in a good share of the samples), v0 in [-1.5, -0.05] m/s.
    """
    rng = np.random.default_rng(seed)
    L = np.column_stack([rng.uniform(1.0, 4.0, n) for _ in range(N + 1)])
    th = np.empty((n, N + 1))
    th[:, 0] = rng.uniform(-math.pi, math.pi, n)
    for i in range(1, N + 1):
        th[:, i] = th[:, i - 1] - rng.uniform(-1.3, 1.3, n)
    x0 = rng.uniform(-20, 20, n)
    y0 = rng.uniform(-20, 20, n)
    pxN = x0 - np.sum(L[:, 1:] * np.cos(th[:, 1:]), axis=1)
    pyN = y0 - np.sum(L[:, 1:] * np.sin(th[:, 1:]), axis=1)
    return dict(
        state=np.column_stack([x0, y0, th]), L=L,
        xr=pxN + rng.uniform(-2, 2, n), yr=pyN + rng.uniform(-2, 2, n), thr=rng.uniform(-math.pi, math.pi, n),
        v0=rng.uniform(-1.5, -0.05, n),
        gains=np.column_stack([rng.uniform(0.1, 3.0, n) for _ in range(3 + N)]),
        psi_max=rng.uniform(math.radians(20), math.radians(85), (n, N)),
        delta_max=rng.uniform(math.radians(10), math.radians(60), n),
        kr=rng.uniform(-0.3, 0.3, n),  # reference curvature of the bsrvh-ff variant, 1/m
        # hitch offsets a_1..a_N within +-0.6 L_i, m (drawn last; column 0 is the tractor's, 0). The states above
        # place the last axle on-axle; with offsets it moves, and the reference stays within ~2 m + sum |a_i|.
        a=np.column_stack([np.zeros(n), *[rng.uniform(-0.6, 0.6, n) * L[:, i] for i in range(1, N + 1)]]),
    )


def _angle_diff(a: float, b: float) -> float:
    return abs(math.atan2(math.sin(a - b), math.cos(a - b)))


def law_agreement(N: int, n_states: int = 1000, seed: int = 0, kernel_law: Callable | None = None,
                  feedforward: bool = False, offsets: bool = False, offset_aware: bool = False) -> AgreementReport:
    """Compare the numba law (``kernel_law``, default the real one) with the lambdified derivation.

    ``feedforward`` compares the ``bsrvh-ff`` variant, with a random reference curvature per state;
    ``offsets`` an off-axle plant with random hitch offsets, under the published recursion or (``offset_aware``)
    the offset-aware one.

    Angles (e_theta, e_h, e_psi) are compared modulo 2 pi; everything else directly.
    """
    from analysis.model.controllers.bsrvh import bsrvh_law as numba_law
    from analysis.model.kernel import chain_geometry

    law = numba_law if kernel_law is None else kernel_law
    ref = compiled_law(N, feedforward, offsets, offset_aware)
    inp = random_law_inputs(N, n_states, seed)
    names = ["e_y", "e_theta", "e_h", "delta_cmd", *[f"theta_dot_d{i}" for i in range(N + 1)]]
    for i in range(1, N + 1):
        names += [f"psi_d{i}", f"z{i}", f"d_sat{i}", f"e_psi{i}"]
    angular = {"e_theta", "e_h", *[f"e_psi{i}" for i in range(1, N + 1)]}
    worst = dict.fromkeys(names, 0.0)
    pos = np.empty((N + 1, 2))
    vel = np.empty(N + 1)
    trig = np.empty((N + 1, 2))
    errs = np.empty(3)
    stage = np.empty((5, N + 1))
    for k in range(n_states):
        st, L, v0 = inp["state"][k], inp["L"][k], float(inp["v0"][k])
        g, pm, dm = inp["gains"][k], inp["psi_max"][k], float(inp["delta_max"][k])
        kr = float(inp["kr"][k]) if feedforward else 0.0
        a = inp["a"][k] if offsets else np.zeros(N + 1)
        sym = ref(*st, inp["xr"][k], inp["yr"][k], inp["thr"][k], *((kr,) if feedforward else ()), v0, *L,
                  *(a[1:] if offsets else ()), *g, *pm, dm)
        chain_geometry(st, L, a, v0, pos, vel, trig)
        cp = np.concatenate([g, [float(feedforward), float(offset_aware)], a[1:]])
        cmd = law(cp, st, pos, vel, float(inp["xr"][k]), float(inp["yr"][k]),
                  float(inp["thr"][k]), kr, v0, L, True, np.concatenate([[0.0], np.sin(pm)]), math.tan(dm), errs, stage)
        num = [errs[0], errs[1], errs[2], cmd, *stage[0]]
        for i in range(1, N + 1):
            num += [stage[1, i], stage[2, i], stage[3, i], stage[4, i]]
        for name, a, b in zip(names, sym, num):
            # mixed tolerance: absolute for |a| <= 1, relative above (z_i grows as v_{i-1} -> 0)
            d = _angle_diff(a, b) if name in angular else abs(a - b) / max(1.0, abs(a))
            if not math.isfinite(d):
                d = math.inf
            worst[name] = max(worst[name], d)
    return AgreementReport(N=N, n_states=n_states, seed=seed, per_quantity=worst)


def step_agreement(N: int, n_states: int = 1000, seed: int = 0, dt: float = 0.02,
                   offsets: bool = False, slip: bool = False) -> AgreementReport:
    """Compare the numba Euler step with ``state + dt * rhs`` of :func:`derivations.kinematics.derive_chain`
    (on-axle, or ``offsets`` with random hitch offsets, ``slip`` with random slip angles within +-0.2 rad)."""
    import sympy as sp

    from derivations.kinematics import derive_chain

    from analysis.model.kernel import chain_geometry, euler_step

    kin = derive_chain(N, offsets, slip)
    offs = kin.a[1:] if offsets else ()
    alphas = kin.alpha if slip else ()
    f = sp.lambdify((*kin.state, kin.v0, kin.delta, *kin.L, *offs, *alphas), list(kin.rhs), modules="math", cse=True,
                    use_imps=False)
    inp = random_law_inputs(N, n_states, seed)
    rng = np.random.default_rng(seed + 1)
    slips = np.random.default_rng(seed + 2).uniform(-0.2, 0.2, (n_states, N + 1)) if slip else np.zeros((n_states, N + 1))
    worst = 0.0
    pos = np.empty((N + 1, 2))
    vel = np.empty(N + 1)
    trig = np.empty((N + 1, 2))
    out = np.empty(N + 3)
    for k in range(n_states):
        st, L, v0 = inp["state"][k], inp["L"][k], float(inp["v0"][k])
        delta = float(rng.uniform(-1.0, 1.0))
        a = inp["a"][k] if offsets else np.zeros(N + 1)
        chain_geometry(st, L, a, v0, pos, vel, trig)
        euler_step(st, L, a, np.tan(slips[k]), v0, delta, dt, vel, trig, out)
        ref = st + dt * np.array(f(*st, v0, delta, *L, *(a[1:] if offsets else ()), *(slips[k] if slip else ())))
        worst = max(worst, float(np.max(np.abs(ref - out) / np.maximum(1.0, np.abs(ref)))))
    return AgreementReport(N=N, n_states=n_states, seed=seed, per_quantity={"euler_step": worst})
