"""The on-disk derivation cache returns exactly what a fresh derivation returns (derivations/cache.py)."""

from __future__ import annotations

import pickle

import pytest
import sympy as sp

from derivations import cache
from derivations.error_dynamics import error_dynamics


@pytest.fixture
def tmp_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.delenv("BSRVH_SYMPY_CACHE", raising=False)
    cache.cache_dir.cache_clear()
    yield tmp_path
    cache.cache_dir.cache_clear()


def _fields(ed):
    return [ed.f_open, ed.f_closed, ed.delta_law, ed.u_N, ed.s_dot, *ed.theta_dot_d[1:], *ed.z[1:], ed.state,
            ed.law.delta_cmd, ed.law.kin.rhs, ed.jacobian(), ed.feedback_row()]


@pytest.mark.parametrize("N", [1, 2])
def test_cached_error_dynamics_equal_a_fresh_derivation(tmp_cache, N):
    derive = error_dynamics.uncached
    fresh = derive(N)
    path = cache.cache_dir() / f"error_dynamics-N={N}-reverse=True.pkl"
    assert not path.exists()
    cached = cache.disk_cached(derive)
    first = cached(N)  # derives and writes
    assert path.exists()
    loaded = cached(N, reverse=True)  # same entry, read back unevaluated
    for a, b, c in zip(_fields(fresh), _fields(first), _fields(loaded)):
        assert a == b == c  # structural equality of the expression trees
    # and numerically, after ordinary (evaluating) use
    x = {s: 0.01 * (k + 1) for k, s in enumerate(fresh.state)}
    vals = dict(zip(fresh.params, [0.02, -0.4, 2.65, *[2.5] * N, 1.0, 0.5, 1.0, *[2.0] * N]))
    diff = (fresh.f_closed - loaded.f_closed).xreplace({**x, **vals})
    assert all(abs(float(d)) == 0.0 for d in diff)


def test_corrupt_entry_is_derived_again(tmp_cache):
    calls = []

    def f(n: int) -> sp.Expr:
        calls.append(n)
        return sp.Symbol("x") ** n

    g = cache.disk_cached(f)
    assert g(3) == sp.Symbol("x") ** 3
    path = cache.cache_dir() / "f-n=3.pkl"
    path.write_bytes(b"not a pickle")
    assert g(3) == sp.Symbol("x") ** 3 and calls == [3, 3]
    assert pickle.loads(path.read_bytes()) == sp.Symbol("x") ** 3  # overwritten with a good entry
    assert g(3) == sp.Symbol("x") ** 3 and calls == [3, 3]  # now read from disk


def test_unpicklable_result_is_returned_and_leaves_no_file(tmp_cache):
    g = cache.disk_cached(lambda n: (lambda: n))  # a lambda cannot be pickled
    assert g(4)() == 4
    assert list(cache.cache_dir().glob("*")) == []


def test_cache_can_be_switched_off(tmp_cache, monkeypatch):
    monkeypatch.setenv("BSRVH_SYMPY_CACHE", "0")
    g = cache.disk_cached(lambda n: n + 1)
    assert g(1) == 2
    assert not cache.cache_dir().exists()


def test_cache_directory_depends_on_the_sources(tmp_cache, monkeypatch):
    """A change to any derivations/*.py text gives another directory, so stale entries are never read."""
    before = cache.cache_dir()
    real = cache.Path.read_bytes

    def edited(self):
        data = real(self)
        return data + b"\n# edited" if self.name == "kinematics.py" else data

    monkeypatch.setattr(cache.Path, "read_bytes", edited)
    cache.cache_dir.cache_clear()
    assert cache.cache_dir() != before


@pytest.mark.parametrize("N, sigma", [(2, 1), (3, -1)])
def test_cached_steady_turn_equals_a_fresh_derivation(tmp_cache, N, sigma):
    """steady_turn is on disk (the feasibility checker's flat map loaded it by deriving the law, 4-7 s per
    process); the entry read back is the fresh derivation, field by field, including its symbols."""
    from derivations.equilibria import steady_turn
    from derivations.kinematics import chain_symbols, derive_chain

    fresh = steady_turn.uncached(N, sigma, feedforward=True)
    cached = cache.disk_cached(steady_turn.uncached)
    cached(N, sigma, feedforward=True)
    path = cache.cache_dir() / f"steady_turn-N={N}-sigma={sigma}-reverse=True-feedforward=True-offsets=False.pkl"
    assert path.exists()
    loaded = cached(N, sigma, True, True)
    for f in ("R", "psi", "delta", "omega", "u_N", "e_y", "e_h", "path_radius", "kappa", "dpath_dRN"):
        assert getattr(loaded, f) == getattr(fresh, f), f
    v0, L = chain_symbols(N)
    kin = derive_chain(N)
    assert (v0, L) == (kin.v0, kin.L) and loaded.u_N.free_symbols >= {v0, L[1]} and L[0] in loaded.delta.free_symbols


@pytest.mark.parametrize("N, options", [(1, {}), (2, {"feedforward": True, "actuator": "lag"}),
                                        (2, {"offsets": True, "offset_aware": True, "slip": True})])
def test_cached_closed_loop_equals_a_fresh_derivation(tmp_cache, N, options):
    """closed_loop is on disk (ClosedLoop rebuilt it in every process: 1.1-1.4 s at N = 2, most of a warm
    `linearize --trailers 6`); the entry read back equals the fresh derivation field by field, and its Euler map."""
    import dataclasses

    from derivations.closed_loop import closed_loop

    fresh = closed_loop.uncached(N, **options)
    cached = cache.disk_cached(closed_loop.uncached)
    cached(N, **options)
    assert len(list(cache.cache_dir().glob(f"closed_loop-N={N}-*.pkl"))) == 1
    loaded = cached(N, **options)
    for f in dataclasses.fields(fresh):
        assert getattr(loaded, f.name) == getattr(fresh, f.name), f.name
    dt = sp.Symbol("dt", positive=True)
    assert loaded.euler_map(dt) == fresh.euler_map(dt)


def test_min_max_are_rebuilt_in_stored_order():
    """The cache's unpickler builds Min/Max from their stored (already sorted) arguments without sorting again: the
    same tree, usable as a fresh one (substitution re-evaluates it); a plain pickle load gives the same."""
    import io

    x, y, z = sp.symbols("x y z", real=True)
    fresh = sp.Min(x + y, sp.Max(y, z, 1), 2 * x) + sp.Max(x, -y)
    data = pickle.dumps(fresh, protocol=pickle.HIGHEST_PROTOCOL)
    with sp.evaluate(False):
        loaded = cache._Unpickler(io.BytesIO(data)).load()
        plain = pickle.loads(data)
    assert loaded == fresh == plain and sp.srepr(loaded) == sp.srepr(fresh)
    mins = [e for e in sp.preorder_traversal(loaded) if isinstance(e, (sp.Min, sp.Max))]
    assert len(mins) == 3 and all(e._argset == frozenset(e.args) for e in mins)
    assert loaded.subs({x: 1, y: 2, z: 0}) == fresh.subs({x: 1, y: 2, z: 0}) == 3  # min(2, 3, 2) + max(1, -2)
