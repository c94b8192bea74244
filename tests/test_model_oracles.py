"""The model's straight-path linearisation against central differences of the numba kernel (tests/oracles.py).

The model (:class:`analysis.model.closed_loop.ClosedLoop`: sympy -> CasADi, AD Jacobian) and the
oracle (the simulator's compiled kinematics and BS-RVH law, differentiated numerically) share no
code. Tolerance: ``max |oracle - model| <= REL_TOL * max |model|`` for each of ``A`` (closed loop),
``A_ol``, ``B`` and ``K``. Largest measured at ``h = 1e-8`` (over the four): 3.6e-8 (N = 2), 6.4e-8
(N = 3); eigenvalues 5.7e-7 and 1.4e-7 1/s. The carried-over N = 3 gains (steering row ~3e4 rad/rad)
are truncation-limited in ``K`` (1.6e-6, falling as h^2 from 1.6e-4 at h = 1e-7; eigenvalues 3.5e-6 1/s)
and get ``HIGH_GAIN_TOL``. A 0.1 % gain error in the model disagrees by 1e-3 (1000 x ``REL_TOL``).
"""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest

from analysis.config.params import load_config
from analysis.model.closed_loop import ClosedLoop
from oracles import kernel_straight_jacobian

#: Relative agreement of the model's straight-path matrices with central differences at h = 1e-8.
REL_TOL = 1e-6
#: The same for the high-gain carried-over N = 3 loop, whose steering row is truncation-limited at h = 1e-8.
HIGH_GAIN_TOL = 1e-5
#: Absolute agreement of the closed-loop eigenvalues, 1/s.
EIG_TOL = 1e-5


def _carried_over():
    return load_config(str(resources.files("analysis.config.data").joinpath("carried_over_n3.toml")))


#: name -> (configuration, relative tolerance)
CONFIGS = {"paper_n2": (lambda: load_config(trailers=2), REL_TOL),
           "paper_n3": (lambda: load_config(trailers=3), REL_TOL),
           "carried_over_n3": (_carried_over, HIGH_GAIN_TOL)}


def rel_err(oracle: np.ndarray, model: np.ndarray) -> float:
    return float(np.abs(np.asarray(oracle) - np.asarray(model)).max() / np.abs(model).max())


def disagreement(model: ClosedLoop, oracle: dict) -> dict:
    """Relative disagreement of ``model``'s straight-path linearisation with ``oracle`` per matrix."""
    lin = model.linearize(0.0)
    return dict(J=rel_err(oracle["J"], lin.A), A=rel_err(oracle["A"], lin.A_ol), B=rel_err(oracle["B"], lin.B),
                K=rel_err(oracle["K"], lin.K))


@pytest.mark.parametrize("name", list(CONFIGS))
def test_model_straight_jacobian_agrees_with_kernel(name):
    make, tol = CONFIGS[name]
    cfg = make()
    model = ClosedLoop(cfg)
    oracle = kernel_straight_jacobian(cfg, h=1e-8)
    errs = disagreement(model, oracle)
    assert max(errs.values()) <= tol, errs
    lam = np.sort_complex(np.linalg.eigvals(oracle["J"]))
    assert np.abs(lam - np.sort_complex(model.linearize().eigenvalues_ct)).max() <= EIG_TOL


@pytest.mark.parametrize("N, gain", [(2, "K_head"), (3, "K_head"), (3, "K_psi3")])
def test_check_fails_for_a_wrong_gain(N, gain):
    """A model whose gain is 0.1 % off disagrees with the kernel at the original gains far beyond the tolerance."""
    cfg = load_config(trailers=N)
    model = ClosedLoop(cfg)
    wrong = model.with_gains(**{gain: 1.001 * dict(zip(model.gain_names, model.gains))[gain]})
    oracle = kernel_straight_jacobian(cfg, h=1e-8)
    assert disagreement(model, oracle)["J"] <= REL_TOL
    errs = disagreement(wrong, oracle)
    assert errs["J"] > 100 * REL_TOL and errs["K"] > 100 * REL_TOL, errs
    assert errs["A"] <= REL_TOL and errs["B"] <= REL_TOL  # the plant does not depend on the gains


def test_check_fails_for_a_wrong_plant():
    """A model with the trailer lengths swapped disagrees in the open-loop plant too."""
    cfg = load_config(trailers=3)
    L = list(cfg.vehicle.L_m)
    wrong = ClosedLoop(cfg.with_overrides({"vehicle": {"L_m": [L[0], L[2] * 1.1, L[1]]}}))
    errs = disagreement(wrong, kernel_straight_jacobian(cfg, h=1e-8))
    assert errs["A"] > 100 * REL_TOL and errs["J"] > 100 * REL_TOL, errs
