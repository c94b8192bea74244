"""Interval region-of-attraction proofs over random BS-RVH gain sets (N = 2), against the simulated basin.

:func:`random_gain_certificates` draws gain sets about the configuration's gains (for the embedded
default the paper's Section 3.3 gains ``K_ct = 1``, ``K_head = 1``, ``K_psi = [2, 1]`` 1/s):
``K_ct``, ``K_head``, ``K_psi1`` and ``K_psi2`` each log-uniform within a factor 3 (``K_soft`` kept),
redrawn until ``n`` of them have a Hurwitz linearisation on the straight line
(``ClosedLoop(cfg2).linearize(0.0).hurwitz``). The set ``K_ct = 0.166``, ``K_head = 0.285``,
``K_psi = [0.831, 0.197]`` 1/s (:data:`EXTRA_SET`) comes first, so a study has ``n + 1`` rows.

For every set it runs

- the proof (:func:`analysis.roa.interval.certify.certify` on the straight line, ``kappa = 0``, with
  ``ProofSettings(budget_s=budget_s)``): verdict, grade, proved level ``c`` and the half-widths of
  ``{V <= c}`` along each state axis;
- the simulation estimate (:func:`analysis.roa.estimate.estimate_roa` with ``grid=5, samples=50``):
  the simulated extent along each axis (``simulated_axis_extent``: the smaller of the two
  directions that still converge in the reference simulator, bisected);

and reports ``proved / simulated`` per axis (at most about 1 when both are right: a proved set of
the ``ct`` model need not lie inside the simulator's basin, see
:mod:`analysis.roa.interval.simcheck`, but along an axis it rarely exceeds it). Nothing is caught:
a gain set on which either step raises stops the study with that traceback.

Run as ``python -m analysis.studies.roa_gains`` (25 random sets, 20 s per proof; about 10-15 min
on two cores): the markdown table on stdout.

Examples
--------
>>> from analysis.config.params import load_config
>>> sets, rejected = draw_gain_sets(load_config(), n=3, seed=0)
>>> len(sets), sets[0]["K_ct"], sets[0]["K_psi"]
(4, 0.166, [0.831, 0.197])
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from analysis.config.params import Config
from analysis.errors import ConfigError, check_int

__all__ = ["EXTRA_SET", "GainRow", "GainStudy", "draw_gain_sets", "random_gain_certificates"]

#: The gain set every study starts with (1/s; ``K_soft`` is the configuration's).
EXTRA_SET = {"K_ct": 0.166, "K_head": 0.285, "K_psi": [0.831, 0.197]}
#: Gains are drawn log-uniform in ``[g / FACTOR, g * FACTOR]`` about the configuration's ``g``.
FACTOR = 3.0
#: Draws per requested Hurwitz set before :func:`draw_gain_sets` gives up.
MAX_DRAWS_PER_SET = 200
#: Axis keys of the extents, in table order (``delta_rad`` only for the steering-state models).
AXES = ("e_y_m", "e_theta_rad", "psi1_rad", "psi2_rad")


def _flat(ext: dict) -> dict:
    """``{e_y_m, e_theta_rad, psi_rad: [psi_1, psi_2][, delta_rad]}`` -> one key per axis."""
    out = {"e_y_m": float(ext["e_y_m"]), "e_theta_rad": float(ext["e_theta_rad"])}
    out.update({f"psi{i}_rad": float(v) for i, v in enumerate(ext["psi_rad"], start=1)})
    if "delta_rad" in ext:
        out["delta_rad"] = float(ext["delta_rad"])
    return out


@dataclass
class GainRow:
    """One gain set: its proof and its simulated extents (module docstring).

    Attributes
    ----------
    gains : dict
        ``K_ct`` (1/s), ``K_soft`` (m/s), ``K_head`` (1/s), ``K_psi`` (list, 1/s).
    max_re_lambda : float
        Largest real part of the straight-line linearisation's eigenvalues, 1/s.
    verdict, grade : str
        Of the :class:`~analysis.roa.interval.certify.Certificate`.
    level : float
        Proved level ``c`` of ``V`` (0: nothing proved).
    proved, simulated : dict
        Half-widths of ``{V <= c}`` and simulated extents along each axis (``e_y_m``, ``e_theta_rad``,
        ``psi1_rad``, ``psi2_rad``; the proved ones also ``delta_rad`` for a steering-state model), m / rad.
    ratio : dict
        ``proved / simulated`` on the common axes (None where the simulated extent is 0).
    wall_s : float
        Wall time of the proof and the simulation estimate, s.
    proof_wall_s : float
        Of the proof alone, s.
    reason, lyapunov : str
        The certificate's reason (empty when proved) and the label of its ``V``.
    """

    gains: dict
    max_re_lambda: float
    verdict: str
    grade: str
    level: float
    proved: dict
    simulated: dict
    ratio: dict
    wall_s: float
    proof_wall_s: float
    reason: str = ""
    lyapunov: str = ""

    def to_dict(self) -> dict:
        fin = lambda v: v if v is None or math.isfinite(v) else None  # noqa: E731
        return {"gains": self.gains, "max_re_lambda_inv_s": self.max_re_lambda, "verdict": self.verdict,
                "grade": self.grade, "level": self.level, "proved_extent": self.proved,
                "simulated_extent": self.simulated, "ratio_proved_over_simulated": {
                    k: fin(v) for k, v in self.ratio.items()}, "wall_s": round(self.wall_s, 2),
                "proof_wall_s": round(self.proof_wall_s, 2), "reason": self.reason, "lyapunov": self.lyapunov}


@dataclass
class GainStudy:
    """Rows of :func:`random_gain_certificates` (module docstring); ``to_dict()`` and ``to_markdown()``."""

    rows: list
    model: str
    N: int
    budget_s: float
    seed: int
    rejected: int
    wall_s: float
    center: dict = field(default_factory=dict)

    @property
    def proved(self) -> int:
        """Rows whose verdict is ``proved``."""
        return sum(r.verdict == "proved" for r in self.rows)

    def to_dict(self) -> dict:
        """JSON-ready (no NaN): the study's settings and every row."""
        return {"model": self.model, "trailers": self.N, "kappa_inv_m": 0.0, "budget_s": self.budget_s,
                "seed": self.seed, "factor": FACTOR, "center": self.center, "extra_set": EXTRA_SET,
                "non_hurwitz_draws_rejected": self.rejected, "proved": self.proved, "rows": [r.to_dict() for r in
                                                                                            self.rows],
                "wall_s": round(self.wall_s, 2)}

    def to_markdown(self) -> str:
        """A markdown table, one row per gain set; each axis cell is ``proved / simulated (ratio)``."""
        g = lambda v: "-" if v is None else f"{v:.3g}"  # noqa: E731
        head = ("| # | K_ct | K_head | K_psi1 | K_psi2 | max Re λ [1/s] | verdict | grade | level | "
                "e_y [m] | e_θ [rad] | ψ1 [rad] | ψ2 [rad] | wall [s] |")
        lines = [head, "|" + "---|" * (head.count("|") - 1)]
        for i, r in enumerate(self.rows):
            cells = [f"{g(r.proved[a])} / {g(r.simulated[a])} ({g(r.ratio[a])})" for a in AXES]
            lines.append(f"| {i} | {r.gains['K_ct']:.3g} | {r.gains['K_head']:.3g} | {r.gains['K_psi'][0]:.3g} | "
                         f"{r.gains['K_psi'][1]:.3g} | {r.max_re_lambda:.3g} | {r.verdict} | {r.grade} | "
                         f"{r.level:.3g} | " + " | ".join(cells) + f" | {r.wall_s:.1f} |")
        lines.append("")
        lines.append(f"Model `{self.model}`, N = {self.N}, straight line; proof budget {self.budget_s:g} s; "
                     f"{self.proved} of {len(self.rows)} proved; {self.rejected} non-Hurwitz draws rejected; "
                     f"total wall {self.wall_s:.0f} s. Axis cells: proved half-width / simulated extent "
                     f"(proved / simulated). Row 0 is the fixed set, the rest random (seed {self.seed}).")
        return "\n".join(lines)

    def plot(self):
        """``proved / simulated`` per axis for every row (log scale). Returns the matplotlib figure."""
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(8.0, 4.0))
        idx = np.arange(len(self.rows))
        for k, a in enumerate(AXES):
            v = np.array([np.nan if r.ratio[a] is None or r.ratio[a] <= 0 else r.ratio[a] for r in self.rows])
            ax.semilogy(idx + 0.1 * (k - 1.5), v, "o", ms=4, label=a)
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set_xlabel("gain set (0: the fixed set)")
        ax.set_ylabel("proved / simulated extent [-]")
        ax.set_title(f"{self.model}: {self.proved} of {len(self.rows)} proved, budget {self.budget_s:g} s",
                     fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        return fig



def _with_gains(cfg: Config, gains: dict) -> Config:
    return cfg.with_overrides({"bsrvh": {"K_ct": gains["K_ct"], "K_soft": gains["K_soft"],
                                         "K_head": gains["K_head"], "K_psi": list(gains["K_psi"])}})


def _max_re(cfg2: Config) -> tuple[bool, float]:
    from analysis.model.closed_loop import ClosedLoop

    lin = ClosedLoop(cfg2).linearize(0.0)
    return lin.hurwitz, float(np.max(lin.eigenvalues_ct.real))


def draw_gain_sets(cfg: Config, n: int = 25, seed: int = 0) -> tuple[list, int]:
    """:data:`EXTRA_SET` and ``n`` random Hurwitz gain sets about ``cfg``'s gains (module docstring).

    Parameters
    ----------
    cfg : Config
        N = 2; its ``K_ct``, ``K_head``, ``K_psi`` are the centres of the draws and ``K_soft`` is kept.
    n : int
        Random sets, in [0, 10000].
    seed : int
        In [0, 2**32 - 1].

    Returns
    -------
    (sets, rejected)
        ``n + 1`` dicts ``{K_ct, K_soft, K_head, K_psi}`` (1/s, m/s), and how many draws were not Hurwitz.

    Raises
    ------
    ConfigError
        ``cfg.N != 2``, or ``n`` / ``seed`` out of range.
    RuntimeError
        If fewer than ``n`` Hurwitz sets turned up in ``MAX_DRAWS_PER_SET * n`` draws.
    """
    if cfg.N != 2:
        raise ConfigError(f"trailers = {cfg.N}: the gain study is for N = 2 (K_psi1, K_psi2)")
    n = check_int("n", n, 0, 10000, "gain sets")
    seed = check_int("seed", seed, 0, 2**32 - 1, "")
    b = cfg.bsrvh
    soft = float(b.K_soft)
    centre = np.array([b.K_ct, b.K_head, *b.K_psi], dtype=float)
    sets = [{"K_ct": EXTRA_SET["K_ct"], "K_soft": soft, "K_head": EXTRA_SET["K_head"],
             "K_psi": list(EXTRA_SET["K_psi"])}]
    rng = np.random.default_rng(seed)
    rejected = 0
    while len(sets) < n + 1:
        if rejected > MAX_DRAWS_PER_SET * max(n, 1):
            raise RuntimeError(f"only {len(sets) - 1} of {n} Hurwitz gain sets in {rejected} rejected draws")
        v = centre * np.exp(rng.uniform(-math.log(FACTOR), math.log(FACTOR), 4))
        g = {"K_ct": float(v[0]), "K_soft": soft, "K_head": float(v[1]), "K_psi": [float(v[2]), float(v[3])]}
        if _max_re(_with_gains(cfg, g))[0]:
            sets.append(g)
        else:
            rejected += 1
    return sets, rejected


def random_gain_certificates(cfg: Config, n: int = 25, seed: int = 0, model: str = "ct",
                             budget_s: float = 20.0, progress: bool = False) -> GainStudy:
    """Prove and simulate :data:`EXTRA_SET` and ``n`` random Hurwitz gain sets (module docstring).

    Parameters
    ----------
    cfg : Config
        N = 2; vehicle, limits, run settings, and the centre of the gain draws.
    n : int
        Random gain sets, in [0, 10000] (the study has ``n + 1`` rows).
    seed : int
        Seed of the gain draws, in [0, 2**32 - 1].
    model : {"ct", "ct-actuator", "euler"}
        The model proved (:data:`analysis.roa.interval.problem.MODELS`); the simulation is always the
        reference simulator.
    budget_s : float
        Wall-time budget of each proof, s (``ProofSettings.budget_s``: [1, 86400]).
    progress : bool
        One line per gain set on stderr.

    Returns
    -------
    GainStudy

    Raises
    ------
    ConfigError
        A setting out of its range, ``cfg.N != 2``, or an unknown model. Anything the proof or the
        estimate raises for a gain set propagates unchanged (nothing is caught).
    """
    import sys

    from analysis.config.methods import ProofSettings
    from analysis.roa.estimate import estimate_roa
    from analysis.roa.interval.certify import certify
    from analysis.roa.interval.problem import MODELS

    if model not in MODELS:
        raise ConfigError(f"model {model!r}: choose one of {', '.join(MODELS)}")
    settings = ProofSettings(budget_s=budget_s)  # validates budget_s
    t0 = time.perf_counter()
    sets, rejected = draw_gain_sets(cfg, n, seed)
    rows = []
    for i, g in enumerate(sets):
        t1 = time.perf_counter()
        cfg2 = _with_gains(cfg, g)
        _, max_re = _max_re(cfg2)
        cert = certify(cfg2, model, 0.0, settings=settings)
        t_proof = time.perf_counter() - t1
        sim = _flat(estimate_roa(cfg2, "straight", grid=5, samples=50, progress=False)
                    .to_dict()["simulated_axis_extent"])
        proved = _flat(cert.extents())
        ratio = {k: (proved[k] / sim[k] if sim[k] > 0 else None) for k in sim if k in proved}
        rows.append(GainRow(gains=g, max_re_lambda=max_re, verdict=cert.verdict, grade=cert.grade,
                            level=float(cert.level), proved=proved, simulated=sim, ratio=ratio,
                            wall_s=time.perf_counter() - t1, proof_wall_s=t_proof, reason=cert.reason,
                            lyapunov=cert.quadratic.label))
        if progress:
            print(f"[{i}/{len(sets) - 1}] {cert.verdict} level {cert.level:.3g} ({time.perf_counter() - t1:.1f} s)",
                  file=sys.stderr, flush=True)
    b = cfg.bsrvh
    return GainStudy(rows=rows, model=model, N=cfg.N, budget_s=float(settings.budget_s), seed=seed,
                     rejected=rejected, wall_s=time.perf_counter() - t0,
                     center={"K_ct": b.K_ct, "K_soft": b.K_soft, "K_head": b.K_head, "K_psi": list(b.K_psi)})


if __name__ == "__main__":
    from analysis.config.params import load_config

    study = random_gain_certificates(load_config(), n=25, budget_s=20.0, progress=True)
    print(study.to_markdown())
