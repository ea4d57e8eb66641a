"""The two-level pressure solver (`mps.fast.solvers.solve_twolevel`) solves the same system
as `mps.fast.solvers.pcg_sgs`.

The reference is independent of both iterative solvers: the dense matrix A = D^1/2 (I - V)
D^1/2 is rebuilt from the CSR and solved by `numpy.linalg.solve` (LU), on systems taken
from real scenes (the weir at l0 = 0.08 m and the hydrostatic tank, stepped a few dozen
steps with `NumbaBackend`).

Tolerances.  The solver promises |b - A x| <= tol |b|.  The test recomputes that residual
with the dense A (a different summation order: the two differ by ~1e-16 |A| |x| / |b|,
far below tol), so it is checked against tol itself, with 1% slack for that round-off.
A relative residual tol bounds the relative error by cond(A) tol (x - x* = A^-1 r), so the
distance to the dense solution is checked against cond(A) tol, cond computed from the
dense matrix (2-norm), again with 1% slack.
"""
from __future__ import annotations

import numpy as np
import pytest

from mps.fast import coarse
from mps.fast.solvers import TwoLevelWork, solve_twolevel, pcg_sgs
from mps.scenes.tank import hydrostatic_tank
from mps.scenes.weir import weir_surge

from helpers import scaled_system

TOL = 1e-8


def _system(scene, steps):
    """Step ``scene`` with NumbaBackend and return the last step's scaled system."""
    return scaled_system(scene, steps)


def _dense(s):
    m, ptr = s["m"], s["ptr"]
    A = np.eye(m)
    for k in range(m):
        A[k, s["col"][ptr[k]:ptr[k + 1]]] -= s["vs"][ptr[k]:ptr[k + 1]]
    return A * s["sq"][:, None] * s["sq"][None, :]


def _solve(s, x0=None, tol=TOL, work=None, **kw):
    x = np.zeros(s["m"]) if x0 is None else x0.copy()
    work = TwoLevelWork() if work is None else work
    kw.setdefault("min_rows", 0)
    it, res, ok = solve_twolevel(s["m"], s["ptr"], s["mid"], s["col"], s["vs"], s["sq"],
                                 s["b"], x, s["xy"], s["l0"], tol, 2000, work, **kw)
    return it, res, ok, x, work


def _sgs(s, tol=TOL):
    m = s["m"]
    x = np.zeros(m)
    it, res, ok = pcg_sgs(m, s["ptr"], s["mid"], s["col"], s["vs"], s["sq"], np.ones(m),
                          s["b"], x, tol, 2000, *[np.empty(m) for _ in range(6)])
    return it, res, ok, x


@pytest.fixture(scope="module")
def weir():
    return _system(weir_surge(l0=0.08), 40)


@pytest.fixture(scope="module")
def tank():
    return _system(hydrostatic_tank(l0=0.05), 30)


@pytest.mark.parametrize("name", ["weir", "tank"])
@pytest.mark.parametrize("cells", [2.0, 3.0, 4.0])
def test_matches_dense_solve(name, cells, request):
    s = request.getfixturevalue(name)
    assert s["m"] > 50
    A = _dense(s)
    xref = np.linalg.solve(A, s["b"])
    cond = np.linalg.cond(A)
    for x0 in (None, xref * (1 + 1e-3 * np.cos(np.arange(s["m"])))):
        it, res, ok, x, work = _solve(s, x0, cells=cells)
        assert ok and work.used == "two-level" and not work.fallback
        dense_res = np.linalg.norm(s["b"] - A @ x) / np.linalg.norm(s["b"])
        assert dense_res <= 1.01 * TOL
        assert abs(dense_res - res) <= 1e-3 * TOL + 1e-14   # it reports what it reached
        err = np.linalg.norm(x - xref) / np.linalg.norm(xref)
        assert err <= 1.01 * cond * TOL, (err, cond)


def test_tight_tolerance_reaches_the_direct_solution(weir):
    A = _dense(weir)
    xref = np.linalg.solve(A, weir["b"])
    it, res, ok, x, _ = _solve(weir, tol=1e-13)
    assert ok and res <= 1e-13
    assert np.linalg.norm(x - xref) <= 1.01 * np.linalg.cond(A) * 1e-13 * np.linalg.norm(xref)


def test_agrees_with_sgs_pcg_and_is_deterministic(tank):
    _, _, ok1, x1 = _sgs(tank)
    _, _, ok2, x2, _ = _solve(tank)
    _, _, _, x3, _ = _solve(tank)
    assert ok1 and ok2
    A = _dense(tank)
    bound = 2.02 * np.linalg.cond(A) * TOL      # both within cond*tol of the exact solution
    assert np.linalg.norm(x1 - x2) <= bound * np.linalg.norm(x1)
    assert np.array_equal(x2, x3)


def test_one_particle_aggregates_make_it_a_direct_solve(weir):
    # cells far smaller than l0: every row is its own aggregate, E = A~, and one two-grid
    # cycle is an exact solve
    it, res, ok, x, work = _solve(weir, cells=1e-3)
    assert ok and work.mc == weir["m"] and it <= 2


def test_one_aggregate(weir):
    it, res, ok, x, work = _solve(weir, cells=1e3)
    assert ok and work.mc == 1 and res <= TOL


def test_empty_zero_and_tiny_systems():
    work = TwoLevelWork()
    e = np.empty(0)
    ei = np.zeros(1, np.int64)
    assert solve_twolevel(0, ei, e.astype(np.int64), e.astype(np.int64), e, e, e, e,
                          np.empty((0, 2)), 0.1, TOL, 100, work, min_rows=0) == (0, 0.0, True)
    # b = 0: x = 0 whatever the warm start
    s = dict(m=2, ptr=np.array([0, 1, 2]), mid=np.array([0, 2]), col=np.array([1, 0]),
             vs=np.array([0.3, 0.3]), sq=np.array([2.0, 3.0]), b=np.zeros(2),
             xy=np.array([[0.0, 0.0], [0.1, 0.0]]), l0=0.1)
    it, res, ok, x, _ = _solve(s, np.array([5.0, -1.0]))
    assert (it, res, ok) == (0, 0.0, True) and np.all(x == 0.0)
    # two rows, one or two aggregates
    s["b"] = np.array([1.0, 2.0])
    xref = np.linalg.solve(_dense(s), s["b"])
    for cells in (0.5, 10.0):
        it, res, ok, x, _ = _solve(s, cells=cells)
        assert ok and np.allclose(x, xref, rtol=1e-7)
    # one row
    s1 = dict(m=1, ptr=np.array([0, 0]), mid=np.array([0]), col=np.zeros(0, np.int64),
              vs=np.zeros(0), sq=np.array([2.0]), b=np.array([3.0]),
              xy=np.array([[1.0, 1.0]]), l0=0.1)
    it, res, ok, x, _ = _solve(s1)
    assert ok and abs(x[0] - 0.75) < 1e-12


def test_small_systems_go_to_sgs_and_an_indefinite_coarse_matrix_falls_back(weir):
    it, res, ok, x, work = _solve(weir, min_rows=weir["m"] + 1)
    assert ok and work.used == "sgs"
    # not a pressure matrix: A~ = [[1, -1.5], [-1.5, 1]] is indefinite, so is E (= -1)
    s = dict(m=2, ptr=np.array([0, 1, 2]), mid=np.array([0, 2]), col=np.array([1, 0]),
             vs=np.array([1.5, 1.5]), sq=np.ones(2), b=np.array([1.0, 0.0]),
             xy=np.zeros((2, 2)), l0=0.1)
    it, res, ok, x, work = _solve(s)
    assert work.fallback and work.used == "sgs"


def test_fewer_iterations_than_sgs_at_l0_002():
    """The property the preconditioner is for: at l0 = 0.02 m (about 2000 unknowns) CG
    with the coarse grid needs well under half the iterations of SGS-PCG (measured: 12
    against 41 from a cold start; the gap widens as l0 shrinks)."""
    s = _system(weir_surge(l0=0.02), 30)
    assert s["m"] > 1500
    it_sgs, _, ok1, _ = _sgs(s)
    it, res, ok, _, work = _solve(s)
    assert ok1 and ok and work.used == "two-level"
    assert 2 * it < it_sgs, (it, it_sgs)


def test_preconditioner_is_the_symmetric_two_grid_cycle(tank):
    """The coarse matrix is Z^T A~ Z, and the preconditioner the solver applies,
    K^-T (I + Y E^-1 Y^T) K^-1 with Y = L Z, is the textbook two-grid cycle (forward
    Gauss-Seidel, exact coarse correction, backward Gauss-Seidel), built here densely."""
    s, m = tank, tank["m"]
    w = TwoLevelWork()
    w.ensure(m, s["ptr"][m])
    mc = coarse.aggregate(m, s["xy"], 2.0 * s["l0"], w.agg, w.key)
    nlz = coarse.restrict_lower(m, s["ptr"], s["mid"], s["col"], s["vs"], w.agg, mc, w.lzptr,
                                w.lzcol, w.lzval, w.slot)
    ne = coarse.coarse_profile(m, mc, w.agg, w.lzptr, w.lzcol, w.first, w.eoff)
    w.ensure_env(ne)
    assert coarse.coarse_factor(m, mc, w.agg, w.lzptr, w.lzcol, w.lzval, w.first, w.eoff, w.ev)
    # dense pieces
    At = _dense(s) / s["sq"][:, None] / s["sq"][None, :]          # A~ = I - V
    L = -np.tril(At, -1)
    U = L.T
    Z = np.zeros((m, mc))
    Z[np.arange(m), w.agg[:m]] = 1.0
    E = Z.T @ At @ Z
    G = np.zeros((mc, mc))
    for i in range(mc):
        f = w.first[i]
        G[i, f:i + 1] = w.ev[w.eoff[i]:w.eoff[i + 1]]
    assert np.allclose(G @ G.T, E, rtol=0, atol=1e-12 * np.abs(E).max())
    Y = np.zeros((m, mc))
    for k in range(m):
        for q in range(w.lzptr[k], w.lzptr[k + 1]):
            Y[k, w.lzcol[q]] += w.lzval[q]
    assert nlz == w.lzptr[m] and np.allclose(Y, L @ Z, atol=1e-15)
    r = np.cos(np.arange(m) * 0.7)
    y1 = np.linalg.solve(np.eye(m) - L, r)
    y2 = y1 + Z @ np.linalg.solve(E, Z.T @ (r - At @ y1))
    y3 = y2 + np.linalg.solve(np.eye(m) - U, r - At @ y2)
    K = np.eye(m) - L
    B = np.linalg.solve(K.T, (np.eye(m) + Y @ np.linalg.solve(E, Y.T)) @ np.linalg.inv(K))
    assert np.allclose(B @ r, y3, rtol=0, atol=1e-10 * np.abs(y3).max())
    assert np.allclose(B, B.T, atol=1e-10 * np.abs(B).max())
    z, az = np.zeros(m), np.zeros(m)
    rz = coarse.two_grid(m, mc, s["ptr"], s["mid"], s["col"], s["vs"], w.lzptr, w.lzcol,
                         w.lzval, w.first, w.eoff, w.ev, r, z, az, np.zeros(m), np.zeros(m),
                         np.zeros(mc))
    assert np.allclose(z, y3, rtol=0, atol=1e-10 * np.abs(y3).max())
    assert np.allclose(az, At @ y3, rtol=0, atol=1e-10 * np.abs(az).max())
    assert abs(rz - r @ y3) <= 1e-10 * abs(rz)


def _lz_reference(m, ptr, mid, col, vs, agg):
    """Y = L Z one entry at a time, in plain Python: for each row, the aggregates in the
    order they are first met, each sum taken in column order (what `restrict_lower`
    promises, bit for bit)."""
    lzptr, lzcol, lzval = [0], [], []
    for k in range(m):
        where = {}
        for q in range(ptr[k], mid[k]):
            a = int(agg[col[q]])
            if a not in where:
                where[a] = len(lzcol)
                lzcol.append(a)
                lzval.append(0.0)
            lzval[where[a]] += float(vs[q])
        lzptr.append(len(lzcol))
    return np.array(lzptr), np.array(lzcol), np.array(lzval)


@pytest.mark.parametrize("name", ["weir", "tank"])
@pytest.mark.parametrize("cells", [2.0, 4.0])
def test_restrict_lower_is_the_plain_sum_bitwise(name, cells, request):
    """`restrict_lower` keeps a run of one aggregate's entries in a register (issue 26):
    its Y = L Z must be the entry-by-entry sum exactly (same entries, same order, same
    bits), including rows that come back to an aggregate met earlier in the row."""
    s = request.getfixturevalue(name)
    m = s["m"]
    w = TwoLevelWork()
    w.ensure(m, s["ptr"][m])
    mc = coarse.aggregate(m, s["xy"], cells * s["l0"], w.agg, w.key)
    nlz = coarse.restrict_lower(m, s["ptr"], s["mid"], s["col"], s["vs"], w.agg, mc,
                                w.lzptr, w.lzcol, w.lzval, w.slot)
    lzptr, lzcol, lzval = _lz_reference(m, s["ptr"], s["mid"], s["col"], s["vs"], w.agg)
    assert nlz == len(lzcol)
    assert np.array_equal(w.lzptr[:m + 1], lzptr)
    assert np.array_equal(w.lzcol[:nlz], lzcol)
    assert np.array_equal(w.lzval[:nlz], lzval)          # bitwise, not allclose
    # the case the register must get right: a row that meets an aggregate again after
    # another one (its sum resumed from the stored value)
    back = 0
    for k in range(m):
        seen, last = set(), -1
        for q in range(s["ptr"][k], s["mid"][k]):
            a = w.agg[s["col"][q]]
            back += a != last and a in seen
            seen.add(a)
            last = a
    assert back > 0
