"""Branch and bound that proves ``V`` decreasing on ``{rho <= V <= c}``, and a contraction argument inside ``rho``.

Work in whitened coordinates ``z = W (x - x*)``, where ``V = |z|^2`` and the set is a ball. With the
exact split ``f(x) = A (x - x*) + r(x)`` (``A`` any float matrix, so the split holds by definition):

- continuous models: ``V' = z^T M z + 2 z^T s``, ``M = W A W^-1 + (W A W^-1)^T``, ``s = W r(x)``;
- the Euler map: ``V(F(x)) - V(x) = z^T M z + 2 (Ã z)^T s + |s|^2``, ``Ã = W A W^-1``,
  ``M = Ã^T Ã - I``, ``s = W (F(x) - x* - A (x - x*))``.

``W`` is rotated so that ``M`` is diagonal (:func:`~analysis.roa.interval.lyapunov.quadratic`). On a
box ``z_c + [-h, h]`` the quadratic part is then bounded coordinate by coordinate, ``sum_i M_ii
min_box z_i^2`` (exact for the diagonal, plus the enclosure's tiny off-diagonal part times the
box's largest ``|z_i z_j|``), and ``s`` in mean-value form, ``s in W r(x_c) + W (J(X) - A) W^-1 [-h,
h]`` with ``J(X)`` the interval Jacobian over the box (Clarke-gradient enclosures across saturation
kinks, :mod:`~analysis.roa.interval.floatbox`; a box across at most three kinks that fails is
bounded again branch by branch). The remainder is second order in the box size.

The search keeps boxes that meet ``{rho <= |z|^2 <= c}``: a box is *proved* when the upper bound is
negative, dropped when it lies outside the ball or inside ``{|z|^2 < rho}``, and otherwise split along
its widest side. A box that stays unproved at relative size ``min_rel`` caps the level at its smallest
``|z|^2``: the proved level is the largest ``c`` whose annulus meets only proved boxes. Each box's
centre is also a counterexample candidate; candidates are re-checked in arb.

Inside ``{V <= rho}`` the proof is a contraction argument, in arb: every Jacobian ``W J(x) W^-1`` over a
box holding the ball has a negative definite symmetric part (continuous time: the flow contracts
distances in ``|.|_P``, and the ball is invariant since ``V' < 0`` on ``V = rho``), or spectral norm
``q`` with ``|W (F(x*) - x*)| + q sqrt(rho) <= sqrt(rho)`` (Euler: ``F`` maps the ball into itself and
contracts). Either way the ball holds exactly one equilibrium, which attracts it, so every
trajectory from ``{V <= c}`` converges to it. Every box the float filter accepts is proved again in
arb (:mod:`~analysis.roa.interval.arbbox`), spread over worker processes; only that counts.
"""

from __future__ import annotations

import itertools
import math
import multiprocessing as mp
import time
from dataclasses import dataclass, field

import numpy as np
from flint import arb, arb_mat

from . import arbbox
from .floatbox import evaluate
from .lyapunov import Quadratic
from .problem import Problem

__all__ = ["BoxSearch", "Contraction", "arb_decrease", "contraction", "search", "reprove"]

_SLACK = 1e-13  # relative slack of the float filter's mid-radius products (the arb pass is exact)


# --------------------------------------------------------------------------------------------- float filter
@dataclass(frozen=True, eq=False)
class _FloatData:
    W: np.ndarray
    absW: np.ndarray
    Wi: np.ndarray  # float inverse (midpoint)
    Wi_rad: np.ndarray  # radius of the rigorous inverse enclosure
    absWi: np.ndarray  # upper bound of |W^-1|
    M: np.ndarray
    M_rad: np.ndarray
    At: np.ndarray  # W A W^-1 (discrete)
    At_rad: np.ndarray


def _arb_matrix(a: np.ndarray) -> arb_mat:
    return arb_mat([[float(v) for v in row] for row in a])


def _mid_rad(m: arb_mat) -> tuple[np.ndarray, np.ndarray]:
    n, k = m.nrows(), m.ncols()
    mid = np.array([[float(m[i, j].mid()) for j in range(k)] for i in range(n)])
    rad = np.array([[float(m[i, j].rad()) for j in range(k)] for i in range(n)])
    return mid, rad * (1 + 1e-12) + np.abs(mid) * 2.3e-16


def _matrices(pb: Problem, q: Quadratic) -> dict:
    """Rigorous arb enclosures of ``W``, ``W^-1``, ``W A W^-1`` and ``M``."""
    W = _arb_matrix(q.W)
    Wi = W.inv()
    A = _arb_matrix(pb.A)
    At = W * A * Wi
    n = pb.n
    if pb.discrete:
        M = At.transpose() * At - arb_mat(n, n, [1 if i == j else 0 for i in range(n) for j in range(n)])
    else:
        M = At + At.transpose()
    return {"W": W, "Wi": Wi, "A": A, "At": At, "M": M}


def _float_data(pb: Problem, q: Quadratic, mats: dict) -> _FloatData:
    Wi, Wi_rad = _mid_rad(mats["Wi"])
    M, M_rad = _mid_rad(mats["M"])
    At, At_rad = _mid_rad(mats["At"])
    return _FloatData(W=q.W, absW=np.abs(q.W), Wi=Wi, Wi_rad=Wi_rad, absWi=np.abs(Wi) + Wi_rad, M=M, M_rad=M_rad,
                      At=At, At_rad=At_rad)


def _quad_upper(fd: _FloatData, Zc: np.ndarray, H: np.ndarray) -> np.ndarray:
    """Upper bound of ``z^T M z`` over each box, ``M`` (nearly) diagonal: exact in the diagonal part."""
    inner2 = np.maximum(np.abs(Zc) - H, 0.0) ** 2
    outer = np.abs(Zc) + H
    d_hi = np.diag(fd.M) + np.diag(fd.M_rad)
    diag = np.where(d_hi < 0, d_hi * inner2, d_hi * outer * outer)
    off = np.abs(fd.M) + fd.M_rad
    np.fill_diagonal(off, 0.0)
    return np.sum(diag, axis=1) + np.einsum("bi,ij,bj->b", outer, off, outer)


def _up(a):
    return a + np.abs(a) * _SLACK + 1e-300


def _sup_products(alo, ahi, blo, bhi):
    return np.maximum(np.maximum(alo * blo, alo * bhi), np.maximum(ahi * blo, ahi * bhi))


def _bound_core(pb: Problem, fd: _FloatData, Zc: np.ndarray, H: np.ndarray, force: dict | None = None,
                kinks: dict | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(upper bound, centre value, ``|W| |J(X) - A| |W^-1|``) of the decrease on each box, with the
    saturation nodes of ``force`` held on one branch."""
    absZ = np.abs(Zc) + H
    dx_mid = Zc @ fd.Wi.T
    dx_rad = _up(H @ fd.absWi.T + absZ @ fd.Wi_rad.T + np.abs(dx_mid) * _SLACK)
    X_lo, X_hi = pb.x_eq + dx_mid - dx_rad, pb.x_eq + dx_mid + dx_rad
    c_rad = _up(np.abs(Zc) @ fd.Wi_rad.T + np.abs(dx_mid) * _SLACK)
    Xc_lo, Xc_hi = pb.x_eq + dx_mid - c_rad, pb.x_eq + dx_mid + c_rad
    with np.errstate(all="ignore"):
        box = evaluate(pb.tape, X_lo, X_hi, pb.params, grad=True, force=force, kinks=kinks)
        cen = evaluate(pb.tape, Xc_lo, Xc_hi, pb.params, grad=False, force=force)
        f_lo = np.stack([o[0] for o in cen], axis=1)
        f_hi = np.stack([o[1] for o in cen], axis=1)
        J_lo = np.stack([o[2] for o in box], axis=1)
        J_hi = np.stack([o[3] for o in box], axis=1)
        # r(x_c) = f(x_c) [- x*] - A (x_c - x*)
        base = pb.x_eq if pb.discrete else 0.0
        r_mid = 0.5 * (f_lo + f_hi) - base - dx_mid @ pb.A.T
        r_rad = _up(0.5 * (f_hi - f_lo) + c_rad @ np.abs(pb.A).T + np.abs(r_mid) * _SLACK
                    + np.abs(dx_mid) @ np.abs(pb.A).T * _SLACK)
        s_mid = r_mid @ fd.W.T
        s_base = r_rad @ fd.absW.T + np.abs(s_mid) * _SLACK
        # mean-value form: W (J(X) - A) W^-1 [-h, h]
        D = np.maximum(np.abs(J_lo - pb.A), np.abs(J_hi - pb.A))  # |J(X) - A| (B, n, n)
        E1 = fd.absW @ D @ fd.absWi  # |W| |J(X) - A| |W^-1| (B, n, n)
        s_rad1 = s_base + np.einsum("bik,bk->bi", E1, H)
        s_rad = _up(s_rad1)
        Mz = Zc @ fd.M.T
        quad = _up(_quad_upper(fd, Zc, H))
        if pb.discrete:
            y_mid = Zc @ fd.At.T
            y_rad = H @ np.abs(fd.At).T + absZ @ fd.At_rad.T + np.abs(y_mid) * _SLACK
            t2 = 2.0 * np.sum(_sup_products(y_mid - y_rad, y_mid + y_rad, s_mid - s_rad, s_mid + s_rad), axis=1)
            t3 = np.sum(np.maximum((s_mid - s_rad) ** 2, (s_mid + s_rad) ** 2), axis=1)
            U = quad + _up(t2) + _up(t3)
            centre = np.einsum("bi,bi->b", Zc, Mz) + 2.0 * np.sum(y_mid * s_mid, axis=1) + np.sum(s_mid ** 2, axis=1)
        else:
            t2 = 2.0 * np.sum(_sup_products(Zc - H, Zc + H, s_mid - s_rad, s_mid + s_rad), axis=1)
            U = quad + _up(t2)
            centre = np.einsum("bi,bi->b", Zc, Mz) + 2.0 * np.sum(Zc * s_mid, axis=1)
    return np.where(np.isfinite(U), U, np.inf), centre, E1


#: Most saturation kinks a box may straddle for its branches to be bounded one by one (2^k evaluations).
MAX_BRANCH_KINKS = 3


def _branches(tape, nodes: tuple) -> list[dict]:
    """Every assignment of the ``min``/``max`` nodes to one of their arguments."""
    return [dict(zip(nodes, c)) for c in itertools.product(*[range(len(tape.nodes[k].args)) for k in nodes])]


def _float_bound(pb: Problem, fd: _FloatData, Zc: np.ndarray, H: np.ndarray,
                 loss: bool = False) -> tuple[np.ndarray, ...]:
    """Float upper bound of the decrease on each box, its float value at the box centre and (``loss``)
    each side's share of the gap between the two, (B, n): the side to split.

    A box that straddles saturation kinks (at most :data:`MAX_BRANCH_KINKS`) and is not proved with the
    Clarke enclosure is bounded branch by branch: at each point the loop *is* one of its smooth
    branches, so the decrease is at most the largest of the branches' bounds over the box.
    """
    kinks: dict = {}
    U, centre, E1 = _bound_core(pb, fd, Zc, H, kinks=kinks)
    if kinks:
        nodes = np.array(sorted(kinks))
        amb = np.stack([kinks[k] for k in nodes], axis=1)
        retry = (U >= 0) & (amb.sum(axis=1) >= 1) & (amb.sum(axis=1) <= MAX_BRANCH_KINKS)
        if np.any(retry):
            keys = np.packbits(amb, axis=1, bitorder="little")
            rows = np.flatnonzero(retry)
            for key in np.unique(keys[rows], axis=0):
                grp = rows[np.all(keys[rows] == key, axis=1)]
                sel = tuple(int(k) for k in nodes[amb[grp[0]]])
                Ub = np.full(grp.size, -np.inf)
                for br in _branches(pb.tape, sel):
                    Ui, _, _ = _bound_core(pb, fd, Zc[grp], H[grp], force=br)
                    Ub = np.maximum(Ub, Ui)
                U[grp] = np.minimum(U[grp], Ub)
    if not loss:
        return U, centre
    absZ = np.abs(Zc) + H
    with np.errstate(all="ignore"):
        # each side's share of the bound's excess over the centre value: d(bound)/dh_k * h_k
        share = 2.0 * np.einsum("bi,bik->bk", absZ, E1) * H + 2.0 * np.abs(np.diag(fd.M)) * np.abs(Zc) * H
        share = np.where(np.isfinite(share), share, H)
    return U, centre, share




# --------------------------------------------------------------------------------------------- arb proof
class _ArbContext:
    """Per-process arb data of one proof (built once per worker)."""

    def __init__(self, pb: Problem, q: Quadratic):
        self.pb = pb
        self.m = _matrices(pb, q)
        self.x_eq = [arb(float(v)) for v in pb.x_eq]
        self.params = [arb(float(v)) for v in pb.params]


def arb_decrease(ctx: _ArbContext, zc: np.ndarray, h: np.ndarray, force: dict | None = None,
                 kinks: list | None = None) -> arb:
    """Rigorous ball containing an upper bound of the decrease over the box ``zc + [-h, h]`` (module docstring)."""
    pb, m = ctx.pb, ctx.m
    n = pb.n
    zcm = arb_mat([[float(v)] for v in zc])
    dm = arb_mat([[arb(0, float(v))] for v in h])
    Zm = zcm + dm
    dX = m["Wi"] * Zm
    dXc = m["Wi"] * zcm
    X = [ctx.x_eq[i] + dX[i, 0] for i in range(n)]
    Xc = [ctx.x_eq[i] + dXc[i, 0] for i in range(n)]
    box = arbbox.evaluate(pb.tape, X, ctx.params, grad=True, force=force, kinks=kinks)
    cen = arbbox.evaluate(pb.tape, Xc, ctx.params, grad=False, force=force)
    Ax = m["A"] * dXc
    r = arb_mat([[cen[i][0] - (ctx.x_eq[i] if pb.discrete else 0) - Ax[i, 0]] for i in range(n)])
    D = arb_mat([[box[i][1][j] for j in range(n)] for i in range(n)]) - m["A"]
    s = m["W"] * r + m["W"] * (D * (m["Wi"] * dm))
    quad = arb(0)
    M = m["M"]
    for i in range(n):
        inner_lo = (abs(arb(float(zc[i]))) - arb(float(h[i]))).lower()
        inner_b = arb(0) if not inner_lo > 0 else arb(inner_lo)
        outer_b = abs(arb(float(zc[i]))) + arb(float(h[i]))
        mii = M[i, i]
        quad += (mii * inner_b * inner_b).upper() if mii < 0 else (mii * outer_b * outer_b).upper().max(arb(0))
        for j in range(n):
            if j != i:
                quad += abs(M[i, j]).upper() * outer_b * (abs(arb(float(zc[j]))) + arb(float(h[j])))
    # sup of each product over the product of the two intervals, at their endpoints (ball products
    # overestimate badly when both factors have radii comparable to their midpoints)
    if pb.discrete:
        y = m["At"] * Zm
        t = sum((2 * _sup_product(y[i, 0], s[i, 0]) + _sup_product(s[i, 0], s[i, 0]) for i in range(n)), arb(0))
    else:
        t = sum((2 * _sup_product(Zm[i, 0], s[i, 0]) for i in range(n)), arb(0))
    return quad + t


def _sup_product(a: arb, b: arb) -> arb:
    """An exact upper bound (a point ball) of ``x y`` over ``x in a``, ``y in b``: the largest of the four
    endpoint products, each rounded up (the bilinear product attains its maximum at a corner)."""
    al, ah, bl, bh = a.lower(), a.upper(), b.lower(), b.upper()
    out = (al * bl).upper()
    for p in ((al * bh).upper(), (ah * bl).upper(), (ah * bh).upper()):
        out = out.max(p)
    return out


def arb_point(ctx: _ArbContext, x: np.ndarray) -> tuple[arb, arb]:
    """``(V(x), decrease(x))`` at a float point, rigorous balls (a counterexample check)."""
    pb, m = ctx.pb, ctx.m
    n = pb.n
    xs = [arb(float(v)) for v in x]
    d = arb_mat([[xs[i] - ctx.x_eq[i]] for i in range(n)])
    z = m["W"] * d
    V = sum((z[i, 0] * z[i, 0] for i in range(n)), arb(0))
    f = arbbox.evaluate(pb.tape, xs, ctx.params, grad=False)
    if pb.discrete:
        zn = m["W"] * arb_mat([[f[i][0] - ctx.x_eq[i]] for i in range(n)])
        dec = sum((zn[i, 0] * zn[i, 0] for i in range(n)), arb(0)) - V
    else:
        w = m["W"] * arb_mat([[f[i][0]] for i in range(n)])
        dec = 2 * sum((z[i, 0] * w[i, 0] for i in range(n)), arb(0))
    return V, dec


def _certainly_pd(S: list) -> bool:
    """Whether every symmetric matrix in the ball matrix ``S`` is positive definite (arb Cholesky)."""
    n = len(S)
    L = [[arb(0)] * n for _ in range(n)]
    for j in range(n):
        d = S[j][j] - sum((L[j][k] * L[j][k] for k in range(j)), arb(0))
        if not d > 0:
            return False
        L[j][j] = d.sqrt()
        for i in range(j + 1, n):
            L[i][j] = (S[i][j] - sum((L[i][k] * L[j][k] for k in range(j)), arb(0))) / L[j][j]
    return True


@dataclass(frozen=True)
class Contraction:
    """The inner ball ``{V <= rho}`` and what proves it (module docstring)."""

    rho: float
    proved: bool
    rule: str
    q: float = float("nan")  # Euler: the proved bound of the spectral norm
    residual: float = float("nan")  # Euler: upper bound of |W (F(x*) - x*)|

    def to_dict(self) -> dict:
        return {"rho": self.rho, "proved": self.proved, "rule": self.rule,
                **({"q": self.q, "residual": self.residual} if self.rule.startswith("map") else {})}


def _jacobians_z(ctx: _ArbContext, rho: float, split: int) -> list:
    """Enclosures of ``W J(x) W^-1`` over sub-boxes covering the ball ``|z|^2 <= rho`` (``split^n`` cubes
    of the cube around it, those that meet the ball)."""
    pb, m = ctx.pb, ctx.m
    n = pb.n
    r = math.sqrt(rho)
    hw = r / split
    centres = [-r + (2 * k + 1) * hw for k in range(split)]
    out = []
    for c in itertools.product(centres, repeat=n):
        if sum(max(abs(v) - hw, 0.0) ** 2 for v in c) > rho:
            continue
        Zm = arb_mat([[arb(v, hw)] for v in c])
        dX = m["Wi"] * Zm
        X = [ctx.x_eq[i] + dX[i, 0] for i in range(n)]
        f = arbbox.evaluate(pb.tape, X, ctx.params, grad=True)
        out.append(m["W"] * arb_mat([[f[i][1][j] for j in range(n)] for i in range(n)]) * m["Wi"])
    return out


def _contraction_at(ctx: _ArbContext, rho: float, split: int = 1) -> Contraction:
    pb, m = ctx.pb, ctx.m
    n = pb.n
    r = math.sqrt(rho)
    if not pb.discrete:
        ok = all(_certainly_pd([[-(Jz[i, j] + Jz[j, i]) for j in range(n)] for i in range(n)])
                 for Jz in _jacobians_z(ctx, rho, split))
        return Contraction(rho=rho, proved=ok, rule="flow: sym(W J W^-1) < 0 on the ball")
    f = arbbox.evaluate(pb.tape, ctx.x_eq, ctx.params, grad=False)
    e = m["W"] * arb_mat([[f[i][0] - ctx.x_eq[i]] for i in range(n)])
    # upper bound of |W (F(x*) - x*)| from |e_i|'s upper ends (e_i * e_i of a ball around 0 dips below 0)
    eps = sum((abs(e[i, 0]).upper() * abs(e[i, 0]).upper() for i in range(n)), arb(0)).sqrt().upper()
    qv = 1.0 - float(eps) / r * 1.0001 - 1e-15  # |W (F(x*) - x*)| + q sqrt(rho) <= sqrt(rho)
    rule = "map: |W J W^-1| <= q, |W (F(x*) - x*)| + q sqrt(rho) <= sqrt(rho)"
    if qv <= 0:
        return Contraction(rho=rho, proved=False, rule=rule, q=qv, residual=float(eps))
    q2 = arb(qv) * arb(qv)
    ok = True
    for Jz in _jacobians_z(ctx, rho, split):
        G = Jz.transpose() * Jz
        if not _certainly_pd([[(q2 if i == j else arb(0)) - G[i, j] for j in range(n)] for i in range(n)]):
            ok = False
            break
    return Contraction(rho=rho, proved=ok, rule=rule, q=qv, residual=float(eps))


def contraction(ctx: _ArbContext, level: float, max_halfdecades: int = 30) -> Contraction:
    """The largest ``rho = level * 10^(-k/2)`` (k = 2, 3, ...) for which the contraction argument is proved,
    on the whole ball's box or, failing that, on its ``2^n`` sub-boxes."""
    last = None
    for k in range(2, max_halfdecades + 1):
        rho = level * 10.0 ** (-k / 2)
        for split in (1, 2):
            c = _contraction_at(ctx, rho, split)
            if c.proved:
                return c
            last = c
    return last


# --------------------------------------------------------------------------------------------- search
@dataclass
class BoxSearch:
    """State and outcome of the float branch and bound (module docstring).

    Attributes
    ----------
    level : float
        Largest ``c`` such that every box meeting ``{rho <= |z|^2 <= c}`` was accepted by the filter.
    proved : list of (zc, h)
        Accepted boxes (z coordinates).
    left_fraction : float
        Volume of the boxes left unresolved (budget spent) over the volume of the target ball.
    witness : numpy.ndarray or None
        The float filter's best counterexample candidate (x), smallest ``V`` with a non-negative
        centre value.
    witness_V : float
    boxes : int
        Boxes evaluated.
    """

    target: float
    rho: float
    level: float = 0.0
    proved_zc: list = field(default_factory=list)
    proved_h: list = field(default_factory=list)
    left_fraction: float = 0.0
    witness: np.ndarray | None = None
    witness_V: float = math.inf
    boxes: int = 0
    wall_s: float = 0.0
    exhausted: bool = False
    stopped_by: str = "complete"  # "complete", "boxes" (max_boxes evaluated) or "time" (budget_s spent)
    cap: float = math.inf  # the level bound from stuck boxes and witnesses (without the boxes left)
    pending: tuple | None = None  # (zc, h) of the boxes left when the budget ran out, to resume


def _inner2(Zc, H):
    return np.sum(np.maximum(np.abs(Zc) - H, 0.0) ** 2, axis=1)


def _outer2(Zc, H):
    return np.sum((np.abs(Zc) + H) ** 2, axis=1)


def dyadic_cover(n: int, R: float, s_min: float) -> tuple[np.ndarray, np.ndarray]:
    """Cubes covering ``[-R, R]^n`` minus ``[-s, s]^n`` for some ``s <= s_min``, in dyadic shells.

    The shell ``[-a, a]^n \\ [-a/2, a/2]^n`` is cut into the ``4^n - 2^n`` cubes of half-width ``a/4``, for
    ``a = R, R/2, ...``: every cube starts at a size comparable to its distance from the origin.

    Examples
    --------
    >>> Z, H = dyadic_cover(2, 1.0, 0.2)
    >>> Z.shape, float(H.max()), float(H.min())
    ((36, 2), 0.25, 0.0625)
    """
    grid = np.array(np.meshgrid(*[[-3, -1, 1, 3]] * n, indexing="ij")).reshape(n, -1).T / 4.0
    grid = grid[np.any(np.abs(grid) > 0.5, axis=1)]
    Zs, Hs = [], []
    a = R
    while True:
        Zs.append(grid * a)
        Hs.append(np.full(grid.shape, a / 4.0))
        a *= 0.5
        if a <= s_min or len(Zs) > 200:
            break
    return np.concatenate(Zs), np.concatenate(Hs)


def _filter_init(pb: Problem, fd: _FloatData) -> None:
    _WORKER["filter"] = (pb, fd)


def _filter_chunk(args):
    zc, h = args
    pb, fd = _WORKER["filter"]
    return _float_bound(pb, fd, zc, h, loss=True)


def search(pb: Problem, q: Quadratic, target: float, rho: float, budget_s: float, min_rel: float = 1e-3,
           chunk: int = 4096, mats: dict | None = None, max_boxes: int = 4_000_000,
           workers: int = 1, resume: BoxSearch | None = None) -> BoxSearch:
    """Float branch and bound for ``{rho <= V <= target}`` within ``budget_s`` seconds (module docstring).

    Boxes are processed nearest to ``x*`` first, so the proved level grows monotonically and, when the
    budget runs out, is the smallest ``|z|^2`` of the boxes left; ``resume`` continues such a search
    (its accepted boxes are extended in place). The search stops after ``max_boxes`` boxes (counted
    over resumed calls too) or ``budget_s`` seconds, whichever comes first (``stopped_by``). The boxes
    taken per round and their evaluation in pieces of ``chunk`` do not depend on ``workers``: a search
    stopped by ``max_boxes`` gives the same boxes on one worker as on several.
    """
    t0 = time.perf_counter()
    n = pb.n
    fd = _float_data(pb, q, mats if mats is not None else _matrices(pb, q))
    R = math.sqrt(target)
    if resume is None:
        out = BoxSearch(target=target, rho=rho)
        cap = target
        Zc, H = dyadic_cover(n, R, math.sqrt(rho / n))
    else:
        out = resume
        cap = resume.cap
        Zc, H = resume.pending if resume.pending is not None else (np.zeros((0, n)), np.zeros((0, n)))
        out.exhausted, out.pending, out.stopped_by = False, None, "complete"
    ball_vol = math.pi ** (n / 2) / math.gamma(n / 2 + 1) * R ** n
    pool = mp.get_context("fork").Pool(workers, initializer=_filter_init, initargs=(pb, fd)) if workers > 1 else None
    take = 2 * chunk  # boxes per round: fixed, so that the order of the search is the same for any ``workers``
    try:
        _search_loop(pb, q, fd, out, Zc, H, cap, rho, budget_s, min_rel, chunk, take, max_boxes, ball_vol, t0, pool)
    finally:
        if pool is not None:
            pool.terminate()
    out.wall_s += time.perf_counter() - t0
    return out


def _search_loop(pb, q, fd, out, Zc, H, cap, rho, budget_s, min_rel, chunk, take, max_boxes, ball_vol, t0, pool):
    n = pb.n
    while True:
        inner = _inner2(Zc, H)
        keep = (inner < cap) & (_outer2(Zc, H) > rho)
        Zc, H, inner = Zc[keep], H[keep], inner[keep]
        if not Zc.shape[0]:
            break
        timed_out = time.perf_counter() - t0 > budget_s
        if timed_out or out.boxes >= max_boxes:
            out.exhausted = True
            out.stopped_by = "time" if timed_out else "boxes"
            out.cap, out.pending = cap, (Zc, H)
            out.left_fraction = float(np.sum(np.prod(2 * H, axis=1)) / ball_vol)
            out.level = min(cap, float(np.min(inner)))
            return
        # one dyadic shell at a time (|z|^2 within a factor 4 of the nearest box), at least a chunk and
        # at most ``take`` boxes: the proved level then grows steadily until the budget runs out
        near = int(np.sum(inner <= 4.0 * max(float(np.min(inner)), rho)))
        size = min(max(near, chunk), take, max_boxes - out.boxes)
        if Zc.shape[0] > size:
            sel = np.argpartition(inner, size)[:size]
            mask = np.zeros(Zc.shape[0], dtype=bool)
            mask[sel] = True
            zc, h, Zc, H = Zc[mask], H[mask], Zc[~mask], H[~mask]
        else:
            zc, h, Zc, H = Zc, H, np.zeros((0, n)), np.zeros((0, n))
        pieces = [(zc[a:a + chunk], h[a:a + chunk]) for a in range(0, zc.shape[0], chunk)]
        if pool is not None and len(pieces) > 1:
            parts = pool.map(_filter_chunk, pieces)
        else:  # the same pieces as the workers get, so that the arithmetic is the same
            parts = [_float_bound(pb, fd, z, hh, loss=True) for z, hh in pieces]
        U, centre, share = (np.concatenate([p[k] for p in parts]) for k in range(3))
        out.boxes += zc.shape[0]
        ok = U < 0.0
        out.proved_zc.append(zc[ok])
        out.proved_h.append(h[ok])
        cV = np.sum(zc * zc, axis=1)
        bad_c = (centre >= 0.0) & (cV >= rho) & (cV < out.witness_V)
        if np.any(bad_c):
            k = int(np.argmin(np.where(bad_c, cV, np.inf)))
            out.witness_V = float(cV[k])
            out.witness = pb.x_eq + np.linalg.solve(q.W, zc[k])
            cap = min(cap, out.witness_V)
        zc, h, share = zc[~ok], h[~ok], share[~ok]
        scale = np.sqrt(np.maximum(_inner2(zc, h), rho))
        stuck = np.max(h, axis=1) < min_rel * scale
        if np.any(stuck):
            cap = min(cap, float(np.min(_inner2(zc[stuck], h[stuck]))))
        zc, h, share = zc[~stuck], h[~stuck], share[~stuck]
        if zc.shape[0]:
            j = np.argmax(share, axis=1)
            rows = np.arange(zc.shape[0])
            h2 = h.copy()
            h2[rows, j] *= 0.5
            off = np.zeros_like(zc)
            off[rows, j] = h2[rows, j]
            Zc = np.concatenate([Zc, zc - off, zc + off])
            H = np.concatenate([H, h2, h2])
    out.level = out.cap = cap


# --------------------------------------------------------------------------------------------- arb pass
_WORKER: dict = {}


def _worker_init(pb: Problem, q: Quadratic) -> None:
    _WORKER["ctx"] = _ArbContext(pb, q)


def _prove_box(ctx: _ArbContext, zc: np.ndarray, h: np.ndarray, depth: int) -> bool:
    """arb proof of one box, branch by branch across at most :data:`MAX_BRANCH_KINKS` saturation kinks,
    bisecting it (widest side) up to ``depth`` times where the ball bound is too wide."""
    kinks: list = []
    if bool(arb_decrease(ctx, zc, h, kinks=kinks) < 0):
        return True
    sel = tuple(sorted(set(kinks)))
    if 1 <= len(sel) <= MAX_BRANCH_KINKS and all(
            bool(arb_decrease(ctx, zc, h, force=br) < 0) for br in _branches(ctx.pb.tape, sel)):
        return True
    if depth == 0:
        return False
    j = int(np.argmax(h))
    h2 = h.copy()
    h2[j] *= 0.5
    off = np.zeros_like(zc)
    off[j] = h2[j]
    return _prove_box(ctx, zc - off, h2, depth - 1) and _prove_box(ctx, zc + off, h2, depth - 1)


def _reprove_chunk(args) -> list:
    zc, h, depth = args
    ctx = _WORKER["ctx"]
    return [_prove_box(ctx, zc[i], h[i], depth) for i in range(zc.shape[0])]


def _reprove_remote(piece, pb: Problem, q: Quadratic) -> list:
    """A Dask task: the arb proof of one chunk of boxes (the context is built in the worker)."""
    if _WORKER.get("key") != (id(pb), id(q)):
        _worker_init(pb, q)
        _WORKER["key"] = (id(pb), id(q))
    return _reprove_chunk(piece)


def reprove(pb: Problem, q: Quadratic, zc: np.ndarray, h: np.ndarray, workers: int = 2, chunk: int = 256,
            depth: int = 3, budget_s: float = math.inf, client=None) -> np.ndarray:
    """arb proof of every box (rows of ``zc``, ``h``), in order, in worker processes or on a Dask ``client``.

    Returns one value per box: 1 proved, 0 not proved (even after ``depth`` bisections), -1 not
    reached within ``budget_s`` seconds.
    """
    t0 = time.perf_counter()
    res = np.full(zc.shape[0], -1, dtype=np.int8)
    if zc.shape[0] == 0:
        return res
    starts = list(range(0, zc.shape[0], chunk))
    pieces = [(zc[a:a + chunk], h[a:a + chunk], depth) for a in starts]
    if client is not None:
        pb_f, q_f = client.scatter(pb, broadcast=True), client.scatter(q, broadcast=True)
        futures = client.map(_reprove_remote, pieces, pb=pb_f, q=q_f, pure=False)
        try:
            for a, fut in zip(starts, futures):
                left = budget_s - (time.perf_counter() - t0)
                if left <= 0:
                    break
                try:
                    part = fut.result(timeout=left)
                except Exception as exc:  # noqa: BLE001 - a timeout (or a lost worker) ends the pass
                    if "timeout" in type(exc).__name__.lower() or isinstance(exc, TimeoutError):
                        break
                    raise
                res[a:a + len(part)] = part
        finally:
            client.cancel(futures)
        return res
    if workers <= 1 or len(pieces) == 1:
        _worker_init(pb, q)
        for a, p in zip(starts, pieces):
            if time.perf_counter() - t0 > budget_s:
                break
            res[a:a + p[0].shape[0]] = _reprove_chunk(p)
        return res
    with mp.get_context("fork").Pool(workers, initializer=_worker_init, initargs=(pb, q)) as pool:
        for a, part in zip(starts, pool.imap(_reprove_chunk, pieces)):
            res[a:a + len(part)] = part
            if time.perf_counter() - t0 > budget_s:
                pool.terminate()
                break
    return res
