"""The numba path on two threads (`mps.fast.threaded`, ``NumbaBackend(threads=2)``).

The row kernels compute every row as the serial ones do, only on two ranges of particles
at once, so they are held *bitwise* equal to the serial kernels (no tolerance).  The
pressure solve on two threads orders the unknowns differently (two blocks and their
separator), so its solution differs from the serial one by the solver tolerance only; it
is checked against a dense direct solve (see `tests/fast/test_twolevel.py` for the
tolerance argument).
"""
from __future__ import annotations

import numpy as np
import pytest

from mps.fast import NumbaBackend, neighbors, stages, threaded
from mps.fast.solvers import TwoLevelWork, solve_twolevel
from mps.fast.thread_guard import ThreadGuard
from mps.physics.operators import DIM
from mps.physics.pressure import INNER
from mps.scenes import dam_break
from mps.scenes.weir import weir_surge
from mps.physics.step import Constants, State

from helpers import scaled_system

TOL = 1e-8


def _stepped(scene, steps, params=None):
    P = scene.params if params is None else params
    be = NumbaBackend(scene, P, Constants.of(P))
    st = State(scene.pos.copy(), scene.vel.copy(), np.zeros(scene.n),
               scene.kind.astype(np.int8).copy())
    for _ in range(steps):
        st, _ = be.step(st, P.dt)
    return be, st, P


def test_balanced_bounds_split_the_work_evenly():
    kind = np.array([0] * 6 + [1] * 6, np.int8)            # fluid first, then walls
    rows = np.array([4, 4, 4, 4, 4, 4, 1, 1, 1, 1, 1, 1])   # a fluid row costs 4x
    coff = np.concatenate([[0], np.cumsum(rows)])
    out = np.zeros(3, np.int64)
    threaded.balanced_bounds(coff, kind, True, out)
    assert list(out) == [0, 3, 12]                          # 3 fluid rows each
    threaded.balanced_bounds(coff, kind, False, out)
    assert list(out) == [0, 4, 12]                          # 16 of 30 candidates, 14
    many = np.zeros(17, np.int64)                           # more ranges than rows
    threaded.balanced_bounds(coff, kind, False, many)
    assert many[0] == 0 and many[-1] == 12 and np.all(np.diff(many) >= 0)


@pytest.mark.parametrize("case", ["weir", "dam-break mixed"])
def test_row_kernels_on_two_ranges_equal_the_serial_ones_bitwise(case):
    if case == "weir":
        scene = weir_surge(l0=0.04)
        be, st, P = _stepped(scene, 40)
    else:
        scene = dam_break(l0=0.02)
        P = scene.params.replace(source="mixed", compressibility=1e-8)
        be, st, P = _stepped(scene, 40, P)
    C = Constants.of(P)
    kind = st.kind.astype(np.int8)
    awake = be.awake
    stages.active_mask(kind, st.pos, P.idle_walls, 2 * P.re_lap + P.l0, awake)
    coff, cand = be.candidate_list(st.pos, kind, awake)
    n = scene.n
    bf, ba = np.zeros(3, np.int64), np.zeros(3, np.int64)
    threaded.balanced_bounds(coff, kind, True, bf)
    threaded.balanced_bounds(coff, kind, False, ba)
    assert 0 < bf[1] < n and 0 < ba[1] < n                  # two non-empty ranges
    coef = P.nu * 2 * DIM / (C.lambda0 * C.n0_lap)
    out = [np.empty((n, 2)) for _ in range(4)]
    wide = int(np.max(np.diff(coff)))
    scratch = np.empty(2 * wide, np.int32), np.empty(2 * wide)     # a part per thread
    stages.viscosity_and_gravity(st.pos, st.vel, kind, awake, coff, cand, P.re_lap, coef,
                                 be.gx, be.gy, P.dt, out[0], out[1], *scratch)
    threaded.viscosity_and_gravity(bf, st.pos, st.vel, kind, awake, coff, cand, P.re_lap,
                                   coef, be.gx, be.gy, P.dt, out[2], out[3], *scratch)
    assert np.array_equal(out[0], out[2]) and np.array_equal(out[1], out[3])
    pos1, vel1 = out[0], out[1]
    col = [np.empty((n, 2)) for _ in range(4)]
    stages.collision(pos1, vel1, kind, awake, coff, cand, P.collision_distance,
                     P.restitution, P.dt, col[0], col[1])
    threaded.collision(bf, pos1, vel1, kind, awake, coff, cand, P.collision_distance,
                       P.restitution, P.dt, col[2], col[3])
    assert np.array_equal(col[0], col[2]) and np.array_equal(col[1], col[3])
    pos2, vel2 = col[0], col[1]
    coff, cand = be.candidate_list(pos2, kind, awake)
    threaded.balanced_bounds(coff, kind, False, ba)
    width = int(np.max(np.diff(coff)))
    res = []
    for par in (False, True):
        cap = len(cand)
        arrays = dict(off=np.full(n + 1, -7, np.int64), offn=np.full(n, -7, np.int64),
                      nbr=np.full(cap, -7, np.int32), inv=np.full(cap, np.nan),
                      n_out=np.full(n, np.nan), bc=np.full(n, 9, np.int8),
                      b_all=np.full(n, np.nan))
        # two threads, each part twice the widest row (`mps.fast.stages.fluid_row`)
        tmpj, tmpd = np.empty(4 * width, np.int32), np.empty(4 * width)
        a = arrays
        args = (pos2, vel2, kind, awake, coff, cand, P.re_lap, P.re_n, C.n0_n, P.beta,
                P.source == "mixed", P.gamma, P.mixed_weight, P.dt, a["off"], a["offn"],
                a["nbr"], a["inv"], tmpj, tmpd, a["n_out"], a["bc"], a["b_all"])
        if par:
            counts = threaded.number_density_and_source(ba, *args, np.zeros(2, np.int64))
        else:
            counts = stages.number_density_and_source(*args)
        res.append((counts, arrays))
    (c0, a0), (c1, a1) = res
    assert tuple(c0) == tuple(c1)
    nnz = a0["off"][n]
    assert nnz > 0 and a1["off"][n] == nnz
    for key in ("off", "offn", "n_out", "bc", "b_all"):
        assert np.array_equal(a0[key], a1[key]), key
    assert np.array_equal(a0["nbr"][:nnz], a1["nbr"][:nnz])
    assert np.array_equal(a0["inv"][:nnz], a1["inv"][:nnz])


@pytest.mark.parametrize("threads", [0, -1, 65, 1.5, True, "2"])
def test_threads_out_of_range_is_a_clear_error(threads):
    scene = weir_surge(l0=0.08)
    P = scene.params
    with pytest.raises(ValueError, match=r"threads=.* must be an integer in \[1, 64\]"):
        NumbaBackend(scene, P, Constants.of(P), threads=threads)


def _blocked_system(scene, steps, threads=2):
    """Step ``scene`` with rows in ``threads`` blocks; the last step's system.  (More
    blocks than numba has threads is not allowed through the backend; the kernels take
    any number, run a few blocks per thread, and are tested so.)"""
    P = scene.params
    be = NumbaBackend(scene, P, Constants.of(P), threads=2, guard=False)
    be.cuts = np.zeros(threads - 1)
    be.blocks = np.zeros(threads + 2, np.int64)
    be.block_parts = np.zeros((3, threads), np.int64)
    s = scaled_system(scene, steps, be)
    s.update(blocks=be.blocks.copy(), cuts=be.cuts.copy())
    return s


@pytest.fixture(scope="module")
def blocked():
    return _blocked_system(weir_surge(l0=0.04), 150)


@pytest.mark.parametrize("threads", [2, 3])
def test_block_order_leaves_the_blocks_uncoupled(threads):
    s = _blocked_system(weir_surge(l0=0.04), 150, threads)
    m, ptr, mid, col, bl = s["m"], s["ptr"], s["mid"], s["col"], s["blocks"]
    K = len(bl) - 2
    assert bl[0] == 0 and bl[-1] == m and np.all(np.diff(bl) >= 0)
    sizes = np.diff(bl)
    assert np.all(sizes[:K] > 0.2 * m / K)          # every block has a real share
    assert sizes[K] < 0.1 * m                       # the separator is a thin slab
    group = np.repeat(np.arange(K + 1), sizes)
    rows_of = np.repeat(np.arange(m), np.diff(ptr))
    a, b = group[rows_of], group[col]
    assert not np.any((a != b) & (a < K) & (b < K))     # no coupling between blocks
    lower = np.zeros(len(col), bool)
    for r in range(m):
        lower[ptr[r]:mid[r]] = True
    assert np.all(col[lower] < rows_of[lower]) and np.all(col[~lower] > rows_of[~lower])
    # the groups follow x: block c lies between cuts c-1 and c
    x = s["xy"][:, 0]
    edges = np.concatenate([[-np.inf], s["cuts"], [np.inf]])
    for c in range(K):
        xs = x[bl[c]:bl[c + 1]]
        assert np.all(xs >= edges[c]) and np.all(xs < edges[c + 1])
    assert len(set(s["rows"])) == m


def test_solve_on_blocks_matches_the_dense_solve(blocked):
    s = blocked
    m = s["m"]
    assert m > 500 and len(s["blocks"]) == 4
    A = np.eye(m)
    for k in range(m):
        A[k, s["col"][s["ptr"][k]:s["ptr"][k + 1]]] -= s["vs"][s["ptr"][k]:s["ptr"][k + 1]]
    A = A * s["sq"][:, None] * s["sq"][None, :]
    xref = np.linalg.solve(A, s["b"])
    cond = np.linalg.cond(A)
    its = {}
    for blocks in (None, s["blocks"]):
        x = np.zeros(m)
        it, res, ok = solve_twolevel(m, s["ptr"], s["mid"], s["col"], s["vs"], s["sq"],
                                     s["b"], x, s["xy"], s["l0"], TOL, 2000, TwoLevelWork(),
                                     min_rows=0, blocks=blocks)
        assert ok
        dense_res = np.linalg.norm(s["b"] - A @ x) / np.linalg.norm(s["b"])
        assert dense_res <= 1.01 * TOL                  # what the solver promises
        assert np.linalg.norm(x - xref) <= 1.01 * cond * TOL * np.linalg.norm(xref)
        its[blocks is None] = it
    # the same preconditioner (Gauss-Seidel in the same order, the sweeps only split):
    # the iterates agree but for rounding, so the counts agree within one
    assert abs(its[True] - its[False]) <= 1


def test_a_run_on_two_threads_follows_the_serial_run():
    """With or without the guard (which mixes serial and threaded steps).  Threads change
    only the order of the pressure unknowns (Gauss-Seidel in another order) and of some
    sums; each step's solve meets the same relative residual cg_tol = 1e-8 either way.
    Over 100 steps from rest (before the particle-level chaos of MPS sets in, which
    amplifies any rounding difference later) the runs must stay within 100 cg_tol of the
    serial one, in units of rho g H for P and of l0 for positions.  Measured at
    l0 = 0.02 m: 3.1e-9 rho g H and 2.9e-11 l0.  Dropping the separator (a coupling
    between blocks ignored) fails it (checked)."""
    H = 0.2                               # the weir's height: the pond's depth
    scene = weir_surge(l0=0.02, weir_height=H)   # ~2000 rows: the two-level solver
    P = scene.params
    runs = []
    # serial; every step on 2 threads; 2 threads under a guard that probes every few steps
    # (pairs=1, hold=max_hold=3: whatever the timings, at least one serial and one
    # threaded step in every five), so the run mixes the two kinds of step
    mixing = ThreadGuard(pairs=1, hold=3, max_hold=3)
    for threads, guard in ((1, False), (2, False), (2, mixing)):
        be = NumbaBackend(scene, P, Constants.of(P), threads=threads, guard=guard)
        st = State(scene.pos.copy(), scene.vel.copy(), np.zeros(scene.n),
                   scene.kind.astype(np.int8).copy())
        for _ in range(100):
            st, info = be.step(st, P.dt)
            assert be.tlwork.used == "two-level"
        assert len(be.blocks) == threads + 2
        runs.append(st)
    assert mixing.threaded_steps >= 20 and mixing.serial_steps >= 20
    a = runs[0]
    for b in runs[1:]:
        fluid = a.kind == 0
        assert np.array_equal(a.kind, b.kind)
        bound = 100 * P.cg_tol
        assert np.abs(a.pos[fluid] - b.pos[fluid]).max() < bound * P.l0
        p_scale = P.rho * abs(P.g) * H
        assert np.abs(a.p - b.p).max() < bound * p_scale


def test_threaded_assembly_is_the_serial_matrix_renumbered():
    """One step from the same mid-surge state on 1 and 2 threads: the row kernels are
    bitwise equal, so the two systems must be the same matrix with the rows renumbered
    (entry by entry, exactly: each entry is computed by the same arithmetic)."""
    scene = weir_surge(l0=0.02)
    _, st, P = _stepped(scene, 300)
    systems = []
    for threads in (1, 2):
        be = NumbaBackend(scene, P, Constants.of(P), threads=threads, guard=False)
        _, info = be.step(st, P.dt)
        m = info.n_inner
        A = np.zeros((m, m))
        ptr, col, vs = be.ptr, be.col, be.vs
        for k in range(m):
            A[k, col[ptr[k]:ptr[k + 1]]] = vs[ptr[k]:ptr[k + 1]]
            assert np.all(col[ptr[k]:be.mid[k]] < k) and np.all(col[be.mid[k]:ptr[k + 1]] > k)
        rows = be.rows[:m].copy()
        systems.append((rows, A, be.b[:m].copy(), be.sq[:m].copy(), be.conn[:m].copy(),
                        info.n_unconnected, int(ptr[m])))
    (r1, A1, b1, s1, c1, u1, z1), (r2, A2, b2, s2, c2, u2, z2) = systems
    assert len(r1) == len(r2) > 1000 and z1 == z2 and u1 == u2
    order = np.argsort(r1)[np.searchsorted(np.sort(r1), r2)]   # serial row of each row
    assert np.array_equal(r1[order], r2)
    assert not np.array_equal(order, np.arange(len(order)))   # really renumbered
    assert np.array_equal(A1[np.ix_(order, order)], A2)
    assert np.array_equal(b1[order], b2) and np.array_equal(s1[order], s2)
    assert np.array_equal(c1[order], c2)


def test_threaded_finish_equals_the_serial_one_bitwise():
    scene = weir_surge(l0=0.04)
    be, st, P = _stepped(scene, 60)
    C = Constants.of(P)
    be.step(st, P.dt)                      # leaves the step's arrays in the backend
    n = scene.n
    m = int(np.sum(be.bc == INNER))
    ba = np.zeros(3, np.int64)
    threaded.balanced_bounds(be.coff, st.kind, False, ba)
    outs = []
    for f, extra in ((stages.correct, ()), (threaded.correct, (ba,))):
        kind = st.kind.astype(np.int8).copy()
        arrays = [np.full(n, np.nan) for _ in range(4)] + [np.full((n, 2), np.nan)
                                                           for _ in range(2)]
        p, xh, pm, phat, pos3, vel3 = arrays
        xmin, xmax, ymin, ymax = be.domain
        res = f(*extra, m, be.rows, be.x, be.pos2, be.vel2, kind, be.awake, be.off, be.offn,
                be.nbr, be.inv, P.re_n, DIM / (C.n0_n * P.rho), P.dt, xmin, xmax, ymin,
                ymax, p, xh, pm, phat, pos3, vel3)
        outs.append((res, kind, arrays))
    (r0, k0, a0), (r1, k1, a1) = outs
    assert r0 == r1 and np.array_equal(k0, k1) and m > 100
    for u, v in zip(a0, a1):
        assert np.array_equal(u, v, equal_nan=True)
    assert np.all(np.isfinite(a0[4]))


@pytest.mark.parametrize("nparts", [2, 3])
def test_threaded_candidate_list_is_the_serial_one(nparts):
    scene = weir_surge(l0=0.02)
    be, st, P = _stepped(scene, 200)
    kind = st.kind.astype(np.int8)
    R = P.re_lap + be.skin
    soff, scol = neighbors.static_list(st.pos, kind, R)
    off1, cand1, w1 = neighbors.candidates(st.pos, kind, R, soff, scol)
    off2, cand2, w2 = threaded.candidates(st.pos, kind, R, soff, scol, nparts)
    assert len(cand1) > 10000 and w1 == w2
    assert np.array_equal(off1, off2) and np.array_equal(cand1, cand2)


def test_run_takes_threads_for_numba_only():
    from mps.driver.simulate import run
    scene = weir_surge(l0=0.08)
    res = run(scene, 0.02, backend="numba", threads=2)
    assert res.meta["status"] == "ok" and res.meta["threads"] == 2
    g = res.meta["threads_guard"]                 # the guard's report reaches the result
    assert g["summary"].startswith("threads: ")
    assert g["threaded_steps"] + g["serial_steps"] == res.meta["steps"]
    assert g["threaded_steps"] >= 1 and g["threading_layer"] in ("omp", "tbb", "workqueue")
    from mps.cli.write import base_summary            # and the CLI's summary.json
    assert base_summary(res)["threads_guard"] == g
    assert base_summary(run(scene, 0.02, backend="numba"))["threads_guard"] is None
    with pytest.raises(ValueError, match=r"threads=2 needs the numba backend.*'numpy'"):
        run(scene, 0.02, backend="numpy", threads=2)
    with pytest.raises(ValueError, match=r"threads=0 is out of range"):
        run(scene, 0.02, backend="numba", threads=0)


def test_more_threads_than_numba_has_is_a_clear_error(tmp_path):
    import subprocess
    import sys
    code = ("from mps.scenes.weir import weir_surge; from mps.driver.simulate import run; "
            "run(weir_surge(l0=0.08), 0.01, backend='numba', threads=2)")
    env = dict(__import__("os").environ, NUMBA_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       timeout=300)
    assert p.returncode != 0
    assert "threads=2 is more than numba's 1 (NUMBA_NUM_THREADS)" in p.stderr


def test_a_threaded_run_is_bitwise_reproducible():
    """Fixed block cuts (from the positions) and a fixed summation order per thread
    count: two runs with every step on 2 threads (no guard) give the same bits (float64
    states, 300 steps of the weir surge with ~1,000-row systems), whatever the threads'
    timing."""
    scene = weir_surge(l0=0.02)
    P = scene.params
    states = []
    for _ in range(2):
        be = NumbaBackend(scene, P, Constants.of(P), threads=2, guard=False)
        st = State(scene.pos.copy(), scene.vel.copy(), np.zeros(scene.n),
                   scene.kind.astype(np.int8).copy())
        for _ in range(300):
            st, _ = be.step(st, P.dt)
        states.append(st)
    a, b = states
    for key in ("pos", "vel", "p", "kind"):
        assert np.array_equal(getattr(a, key), getattr(b, key)), key


# the guard (mps.fast.thread_guard): its rule driven with made-up step times --------------

def _drive(guard, steps, serial, threaded):
    """Step ``guard`` ``steps`` times; a serial step takes ``serial(k)``, a threaded one
    ``threaded(k)`` (model seconds).  Returns (total model time, modes taken)."""
    total, modes = 0.0, []
    for k in range(steps):
        par = guard.threaded_next()
        dt = threaded(k) if par else serial(k)
        guard.record(par, dt)
        total += dt
        modes.append(par)
    return total, modes


def test_guard_keeps_threads_that_win_and_probes_less_and_less():
    g = ThreadGuard(pairs=3, hold=100)
    _, modes = _drive(g, 8, lambda k: 10.0, lambda k: 6.0)
    # two warm-up steps (serial, threaded), then three pairs S, T, S, T, S, T
    assert modes == [False, True, False, True, False, True, False, True]
    assert g.mode == "threads" and g.events[-1]["ratio"] == pytest.approx(0.6)
    _, modes = _drive(g, 100, lambda k: 10.0, lambda k: 6.0)
    assert all(modes[:99]) and g.mode == "probe"        # the hold, then a new probe
    _drive(g, 6, lambda k: 10.0, lambda k: 6.0)
    assert g.events[-1]["threads"] and g.events[-1]["hold"] == 200   # doubled
    assert "stayed on threads at step 8 (threaded steps 1.7x faster" in g.summary()


def test_guard_falls_back_at_once_on_a_collapse_and_pays_it_back():
    g = ThreadGuard(pairs=3, hold=100, budget=0.05)
    _, modes = _drive(g, 4, lambda k: 10.0, lambda k: 300.0)
    assert modes == [False, True, False, True]          # one counted step 30x: enough
    e = g.events[-1]
    assert e["threads"] is False and e["ratio"] == pytest.approx(30.0)
    # the probe's threaded step cost 290 more than a serial one: hold until that is at
    # most 5% of the serial time, 290 / (0.05 x 10) = 580 steps (+1)
    assert e["hold"] == 581
    _, modes = _drive(g, 581, lambda k: 10.0, lambda k: 300.0)
    assert not any(modes) and g.mode == "probe"
    assert g.summary().startswith("threads: fell back to serial at step 4 (threaded "
                                  "steps 30.0x slower than serial)")


@pytest.mark.parametrize("factor, bound", [(30.0, 1.10), (2.0, 1.05), (1.05, 1.02),
                                           (0.7, 0.72)])
def test_guard_bounds_a_long_run_against_the_serial_one(factor, bound):
    """Threaded steps ``factor`` times a serial one for a whole run of 20,000 steps (step
    times drifting by 30% over the run): the guarded run takes at most ``bound`` times the
    serial run; with threads that win (0.7), nearly all their gain is kept."""
    serial = lambda k: 10.0 * (1.0 + 0.3 * k / 20000)
    total, _ = _drive(ThreadGuard(), 20000, serial, lambda k: factor * serial(k))
    ref = sum(serial(k) for k in range(20000))
    assert total <= bound * ref


def test_guard_is_not_swayed_by_one_held_up_step():
    """A threaded step held up 5x (the machine's other work) among ones that win: the
    probe goes on and keeps threads; two plainly slow ones (4x) decide before the third."""
    g = ThreadGuard(pairs=3, plain=3.0, extreme=10.0)
    times = iter([0.0, 50.0, 6.0, 6.0])                 # warm-up, then 5x, then 0.6x
    _, modes = _drive(g, 8, lambda k: 10.0, lambda k: next(times))
    assert g.mode == "threads" and g.events[-1]["ratio"] == pytest.approx(0.6)
    g = ThreadGuard(pairs=3, plain=3.0, extreme=10.0)
    _, modes = _drive(g, 6, lambda k: 10.0, lambda k: 40.0)
    assert g.mode == "serial" and g.events[-1]["step"] == 6 and modes.count(True) == 3


def test_guard_reprobes_when_threads_slow_down_during_a_hold():
    g = ThreadGuard(pairs=3, hold=100, watch=1.5)
    _drive(g, 8, lambda k: 10.0, lambda k: 6.0)
    assert g.mode == "threads"
    _, modes = _drive(g, 3, lambda k: 10.0, lambda k: 50.0)   # a hog arrives
    assert all(modes) and g.mode == "probe"             # three slow steps: a new probe
    _drive(g, 4, lambda k: 10.0, lambda k: 50.0)        # S, T, S, T: two at 5x decide
    assert g.mode == "serial"
    assert "fell back to serial at step 15 (threaded steps 5.0x slower" in g.summary()


@pytest.mark.parametrize("kw", [dict(pairs=0), dict(hold=0), dict(hold=10, max_hold=5),
                                dict(budget=0.0), dict(budget=1.0), dict(plain=1.0),
                                dict(plain=4.0, extreme=3.0), dict(watch=0.5)])
def test_guard_refuses_bad_settings(kw):
    with pytest.raises(ValueError, match="|".join(kw)):
        ThreadGuard(**kw)


def test_backend_refuses_a_bad_guard():
    scene = weir_surge(l0=0.08)
    P = scene.params
    with pytest.raises(ValueError, match="guard='yes': must be True, False or a ThreadGuard"):
        NumbaBackend(scene, P, Constants.of(P), threads=2, guard="yes")


def test_short_wait_is_asked_for_only_where_nobody_chose():
    import os
    import subprocess
    import sys
    for given in ({"OMP_WAIT_POLICY": "ACTIVE"}, {"GOMP_SPINCOUNT": "1000"}):
        env = dict(given)
        assert threaded.prefer_short_wait(env) is False and env == given
    # in a fresh process (numba's threads not started yet) it is set, and only then
    code = ("import os; from mps.fast import threaded; e = {}; "
            "print(threaded.prefer_short_wait(e), e.get('GOMP_SPINCOUNT'), "
            "e.get('OMP_WAIT_POLICY'))")
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_WAIT_POLICY",
                                                              "GOMP_SPINCOUNT")}
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env=env, timeout=300)                 # hang guard
    assert p.returncode == 0 and p.stdout.split() == ["True", str(threaded.SPIN_COUNT),
                                                      "None"], p.stderr
