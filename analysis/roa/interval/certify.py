"""A region-of-attraction certificate: the proof of :mod:`~analysis.roa.interval.prove`, run within a budget.

:func:`certify` builds the model (:mod:`~analysis.roa.interval.problem`), scores the Lyapunov
candidates (:mod:`~analysis.roa.interval.lyapunov`), proves the contraction of a small inner ball,
runs the float branch and bound nearest to ``x*`` first, re-proves every accepted box in arb, and
returns a :class:`Certificate`:

- ``level``: the largest ``c`` with ``V`` proved decreasing on ``{rho <= V <= c}`` (0 when nothing is
  proved); grade ``proved-interval`` when it is positive, ``none`` otherwise;
- ``verdict``: without a requested level, ``proved`` when ``level > 0``; on a requested level
  (``level_requested``): ``proved`` (``level >= level_requested``), ``refuted`` (a point with ``V <= level_requested`` and a
  non-negative decrease, re-checked in arb: the counterexample is reported with ``V`` and the
  decrease), or ``undetermined`` (budget spent; ``left_fraction`` of the target ball's volume, beyond the proved
  level, unresolved);
- a bracket ``[level, witness_V]``: the proved level and the smallest ``V`` of a point whose
  decrease is proved non-negative, an upper bound for any proof with this ``V``;
- ``budget``: ``max_boxes``, ``budget_s`` and what stopped the proof (``complete``, ``boxes`` or
  ``time``); only ``time`` makes the level depend on the machine (``reproducible`` false).

Examples
--------
>>> from analysis.config.params import load_config
>>> from analysis.config.methods import ProofSettings
>>> cert = certify(load_config(), "ct", 0.0, settings=ProofSettings(budget_s=30, workers=1))
>>> cert.grade, cert.verdict in ("proved", "undetermined", "refuted")
('proved-interval', True)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from analysis.config.methods import ProofSettings
from analysis.config.params import Config
from analysis.errors import ConfigError

from . import prove

#: Certificates this process cut short on their wall-time safety limit (load-dependent results: the report's
#: section memo does not store a section during which this grew).
TIME_STOPS = 0
from .lyapunov import Quadratic, candidates, sampled_level
from .problem import MODEL_TEXT, Problem, build_problem

__all__ = ["Certificate", "box_level", "certify", "certify_problem", "state_limits"]

GRADE = "proved-interval"


@dataclass
class Certificate:
    """Outcome of :func:`certify` (module docstring); ``to_dict()`` is the ``certified`` JSON object."""

    model: str
    N: int
    kappa: float
    names: tuple
    x_eq: np.ndarray
    quadratic: Quadratic
    level: float
    level_requested: float
    verdict: str
    rho: float
    contraction: prove.Contraction
    witness: np.ndarray | None
    witness_V: float
    witness_decrease: float
    boxes_searched: int
    boxes_proved: int
    boxes_left: int
    left_fraction: float
    wall_s: dict
    candidates: list = field(default_factory=list)
    reason: str = ""
    budget: dict = field(default_factory=dict)

    @property
    def grade(self) -> str:
        """``proved-interval`` when a non-trivial set is proved, else ``none``."""
        return GRADE if self.level > 0.0 else "none"

    @property
    def P(self) -> np.ndarray:
        return self.quadratic.P

    def extents(self, level: float | None = None) -> dict:
        """Half-widths of ``{V <= level}`` along each state axis (default the proved level): for the vehicle,
        ``e_y_m, e_theta_rad, psi_rad`` (psi_1 first) and ``delta_rad``; otherwise keyed by state name."""
        e = self.quadratic.extents(self.level if level is None else level)
        if tuple(self.names[:2]) != ("e_y", "e_theta"):
            return {str(k): float(v) for k, v in zip(self.names, e)}
        n = len(self.names) - (1 if self.names[-1] == "delta" else 0)
        out = {"e_y_m": float(e[0]), "e_theta_rad": float(e[1]), "psi_rad": [float(v) for v in e[2:n][::-1]]}
        if self.names[-1] == "delta":
            out["delta_rad"] = float(e[-1])
        return out

    def to_dict(self) -> dict:
        """JSON-ready: grade, model, level, rho, boxes, wall time, extents, and the data to re-check it."""
        fin = lambda v: None if v is None or not math.isfinite(v) else float(v)  # noqa: E731
        return {
            "grade": self.grade, "model": self.model, "model_text": MODEL_TEXT[self.model], "trailers": self.N,
            "kappa_inv_m": self.kappa, "level": self.level, "level_requested": self.level_requested,
            "verdict": self.verdict, "reason": self.reason, "rho": self.rho,
            "bracket": [self.level, fin(self.witness_V)],
            "counterexample": None if self.witness is None else {
                "x": self.witness.tolist(), "V": self.witness_V, "decrease": self.witness_decrease,
                "decrease_is": "V'(x)" if self.model != "euler" else "V(F(x)) - V(x)",
                "refutes_requested_level": bool(self.witness_V <= self.level_requested),
                "meaning": "a point whose decrease is proved non-negative (arb): no level at or above its V "
                           "can be proved with this V"},
            "boxes_searched": self.boxes_searched, "boxes_proved": self.boxes_proved, "boxes_left": self.boxes_left,
            "left_fraction": self.left_fraction, "wall_s": self.wall_s, "budget": self.budget,
            "extents": self.extents(),
            "contraction": self.contraction.to_dict(), "lyapunov": self.quadratic.label,
            "candidates": [{k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in r.items()} for r in self.candidates], "state_order": list(self.names), "x_eq": self.x_eq.tolist(),
            "W": self.quadratic.W.tolist(), "P": self.P.tolist(),
            "V": "V(x) = |W (x - x_eq)|^2 exactly (binary64 W and x_eq); P = W^T W rounded",
        }


def box_level(pb: Problem, q: Quadratic, limits: dict) -> float:
    """Largest level whose ellipsoid keeps ``|x_k - 0| < limit`` for every ``{state index: limit}`` of ``limits``
    (the jackknife angle for each ``psi_i``, ``delta_max`` for a steering state); ``inf`` without limits."""
    if not limits:
        return math.inf
    Pinv = np.linalg.inv(q.P)
    return min((lim - abs(pb.x_eq[k])) ** 2 / Pinv[k, k] for k, lim in limits.items()) * (1 - 1e-9)


def state_limits(cfg: Config, pb: Problem) -> dict:
    """``{state index: limit}``: the jackknife angle for each hitch angle, ``delta_max`` for a steering state (rad)."""
    out = {k: math.radians(cfg.limits.psi_jackknife_deg) for k in range(2, 2 + cfg.N)}
    if pb.names[-1] == "delta":
        out[pb.n - 1] = math.radians(cfg.limits.delta_max_deg)
    return out


#: A candidate whose slowest decrease rate (the smallest |M_ii| of the whitened quadratic part) is below
#: this fraction of the fastest is not proved in ``auto`` mode: its margin near x* is at the level of the
#: ball arithmetic's rounding (measured: the Euler map's P - A_d^T P A_d = I gives 5e-9, and its arb
#: re-proof fails next to the inner ball; the continuous Q = I gives 6.5e-6 and proves).
MIN_MARGIN_RATIO = 1e-7


def _margin_ratio(pb: Problem, q: Quadratic) -> float:
    W = q.W
    At = W @ pb.A @ np.linalg.inv(W)
    M = At.T @ At - np.eye(pb.n) if pb.discrete else At + At.T
    d = np.abs(np.diag(M))
    return float(d.min() / d.max())


def _score(pb: Problem, cands: list, s: ProofSettings, limits: dict) -> tuple[int, list]:
    """Score each candidate by the volume of its sampled critical level (directions concentrated near
    the slow axes, where the thin regions with cubic terms winning lie; an upper bound of the provable);
    with a steering state, by the volume of the section through ``delta = delta*``."""
    rows = []
    # with a steering state, score the section through delta = delta*: the error-state extents users read
    axes = pb.n - 1 if pb.names[-1] == "delta" else None
    for q in cands:
        box = min(box_level(pb, q, limits), 1.0)
        lev, _ = sampled_level(pb, q, samples=s.select_samples, seed=s.seed, max_level=box)
        lev2, _ = sampled_level(pb, q, samples=s.select_samples, seed=s.seed + 1, max_level=lev)
        lev = min(lev, lev2)
        margin = _margin_ratio(pb, q)
        usable = margin >= MIN_MARGIN_RATIO or len(cands) == 1
        rows.append({"lyapunov": q.label, "sampled_level": lev, "target": lev, "margin_ratio": margin,
                     "log_volume": q.log_volume(lev, axes) if usable else -math.inf, "extents": q.extents(lev).tolist(),
                     **({} if usable else {"skipped": "decrease margin below MIN_MARGIN_RATIO of the fastest"})})
    best = int(np.argmax([r["log_volume"] for r in rows]))
    return best, rows


def certify(cfg: Config, model: str = "ct", kappa: float = 0.0, level: float | None = None,
            settings: ProofSettings | None = None, witnesses: list | None = None, client=None) -> Certificate:
    """Prove a region of attraction of ``model`` about the steady turn at ``kappa`` (module docstring).

    Parameters
    ----------
    cfg : Config
    model : {"ct", "ct-actuator", "euler"}
    kappa : float
        Reference curvature, 1/m (0: the straight line).
    level : float, optional
        The level to decide (proved / refuted / undetermined) for the chosen ``V``. Default: prove the
        largest level up to the scored target (the sampled critical level, capped by the jackknife
        angle) within the budget.
    settings : ProofSettings, optional
    witnesses : list of array, optional
        Further counterexample candidates (states), for example an optimiser's, re-checked in arb.
    client : distributed.Client, optional
        Run the arb re-proof on this Dask cluster (``bsrvh roa --dask ADDRESS``) instead of local processes.

    Raises
    ------
    ConfigError
        An unknown model, no equilibrium at ``kappa``, or a linearisation that is not stable.
    """
    pb = build_problem(cfg, model, kappa)
    return certify_problem(pb, cfg.N, level=level, settings=settings, witnesses=witnesses,
                           limits=state_limits(cfg, pb), client=client)


def certify_problem(pb: Problem, N: int, level: float | None = None, settings: ProofSettings | None = None,
                    witnesses: list | None = None, limits: dict | None = None,
                    quadratic: Quadratic | None = None, client=None) -> Certificate:
    """:func:`certify` for a prepared :class:`~analysis.roa.interval.problem.Problem` (any right-hand side).

    ``limits`` caps the target level (:func:`box_level`); ``quadratic`` fixes ``V`` instead of scoring
    the candidates.
    """
    s = ProofSettings() if settings is None else settings
    if not isinstance(s, ProofSettings):
        raise ConfigError("settings: must be an analysis.config.methods.ProofSettings")
    if level is not None and not (math.isfinite(level) and level > 0):
        raise ConfigError(f"--level {level!r}: must be a positive finite number")
    t0 = time.perf_counter()
    limits = limits or {}
    cands = [quadratic] if quadratic is not None else candidates(pb)
    if s.lyapunov == "identity":
        cands = cands[:1]
    best, rows = _score(pb, cands, s, limits)
    q = cands[best]
    target = float(level) if level is not None else min(rows[best]["target"], box_level(pb, q, limits))
    t_select = time.perf_counter() - t0
    mats = prove._matrices(pb, q)
    ctx = prove._ArbContext(pb, q)
    con = prove.contraction(ctx, target)
    # float search and arb re-proof, alternated until the budget is spent or the search is complete
    t_search = t_arb = 0.0
    bs = None
    done = 0  # accepted boxes already sent to arb
    Zs, Hs, Is, Rs = [], [], [], []  # every accepted box, its |z|^2 lower bound and its arb result
    boxed = s.max_boxes > 0  # a box-count budget: one search of max_boxes, then arb on every accepted box
    while True:
        left = s.budget_s - (time.perf_counter() - t0)
        t1 = time.perf_counter()
        bs = prove.search(pb, q, target, con.rho, budget_s=max(left if boxed else left * s.search_fraction, 0.5),
                          min_rel=s.min_rel, mats=mats, workers=s.workers, resume=bs,
                          **({"max_boxes": s.max_boxes} if boxed else {}))
        t_search += time.perf_counter() - t1
        new_z = np.concatenate(bs.proved_zc[done:]) if len(bs.proved_zc) > done else np.zeros((0, pb.n))
        new_h = np.concatenate(bs.proved_h[done:]) if len(bs.proved_h) > done else np.zeros((0, pb.n))
        done = len(bs.proved_zc)
        Zs.append(new_z)
        Hs.append(new_h)
        Is.append(prove._inner2(new_z, new_h))
        Rs.append(np.full(new_z.shape[0], -1, dtype=np.int8))
        zc, h, inner, res = (np.concatenate(v) for v in (Zs, Hs, Is, Rs))
        todo = np.flatnonzero((inner < bs.level) & (res == -1))
        todo = todo[np.argsort(inner[todo])]
        t2 = time.perf_counter()
        res[todo] = prove.reprove(pb, q, zc[todo], h[todo], workers=s.workers, depth=s.arb_depth,
                                  budget_s=max(s.budget_s - (t2 - t0), 0.5), client=client)
        t_arb += time.perf_counter() - t2
        Zs, Hs, Is, Rs = [zc], [h], [inner], [res]
        if boxed or not bs.exhausted or s.budget_s - (time.perf_counter() - t0) < 1.0:
            break
    relevant = inner < bs.level
    proved_level = bs.level
    failed = relevant & (res != 1)
    if failed.any():
        proved_level = min(proved_level, float(inner[failed].min()))
    reason = ""
    if not con.proved:
        proved_level, reason = 0.0, "the contraction of the inner ball could not be proved"
    elif proved_level <= con.rho:
        proved_level = 0.0
        reason = "no box beyond the inner ball was proved"
    # counterexamples: the filter's and the caller's, re-checked in arb; the smallest V wins
    w_best, wV, wdec = None, math.inf, math.nan
    for x in ([bs.witness] if bs.witness is not None else []) + list(witnesses or []):
        V, dec = prove.arb_point(ctx, np.asarray(x, dtype=float))
        if dec >= 0 and V > 0 and float(V.upper()) < wV:
            w_best, wV, wdec = np.asarray(x, dtype=float), float(V.upper()), float(dec.mid())
    if level is None and proved_level > 0.0:
        verdict = "proved"  # of the reported level; the bracket says how close to the best this V allows
    elif level is not None and proved_level >= target:
        verdict = "proved"
    elif w_best is not None and wV <= target:
        verdict = "refuted"
        reason = reason or f"a point with V = {wV:.6g} <= {target:.6g} has a non-negative decrease"
    else:
        verdict = "undetermined"
        if not reason:
            reason = ("budget spent" if bs.exhausted or (relevant & (res == -1)).any() else
                      "boxes stayed unproved at the smallest size")
    left = int(np.sum(relevant & (res == -1))) + (0 if bs.pending is None else int(bs.pending[0].shape[0]))
    arb_cut = bool((relevant & (res == -1)).any())  # the arb pass ran out of time before every accepted box
    stopped_by = "time" if (bs.stopped_by == "time" or arb_cut) else bs.stopped_by
    budget = {"max_boxes": s.max_boxes, "budget_s": s.budget_s, "stopped_by": stopped_by,
              "reproducible": stopped_by != "time"}
    if stopped_by == "time":
        global TIME_STOPS
        TIME_STOPS += 1
    return Certificate(
        model=pb.model, N=N, kappa=pb.kappa, names=pb.names, x_eq=pb.x_eq, quadratic=q, level=proved_level,
        level_requested=target, verdict=verdict, rho=con.rho, contraction=con, witness=w_best, witness_V=wV,
        witness_decrease=wdec, boxes_searched=bs.boxes, boxes_proved=int(np.sum(relevant & (res == 1))),
        boxes_left=left,
        left_fraction=float(1.0 - (min(proved_level, target) / target) ** (pb.n / 2)),
        wall_s={"select": round(t_select, 2), "search": round(t_search, 2), "arb": round(t_arb, 2),
                "total": round(time.perf_counter() - t0, 2)},
        candidates=rows, reason=reason, budget=budget)
