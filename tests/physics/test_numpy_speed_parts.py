"""The numpy path's faster parts mean exactly what the plain versions mean.

- `neighbor_pairs` (half-stencil cell list, one sort of an int64 key) gives the brute-force
  pairs in the documented order (by i, then j) with dx, dy exact;
- `NeighborCache` (Verlet candidate list + the last answer) gives bit for bit what a fresh
  `neighbor_pairs` gives, over moves, radii and active masks that exercise every branch;
- a `NumpyBackend` run (which uses the cache) is bit for bit the plain `step` run when
  its CG preconditioner is the plain one (Jacobi);
- `solve_cg` with the two-level `CoarseCorrection` (fresh, kept from another system, or
  with cells that match no kept cell) and the fast row operator reaches the dense
  solution to the tolerance, and the backend's step with it is the plain step to 1e-9.
"""
from __future__ import annotations

import numpy as np
import pytest

from mps.physics import pressure as ppe
from mps.physics.neighbors import neighbor_pairs, brute_force_pairs, NeighborCache
from mps.scenes import dam_break
from mps.scenes.weir import weir_surge
from mps.physics.step import State, Constants, NumpyBackend, step


def _same(a, b):
    assert len(a.i) == len(b.i)
    for name, u, v in zip(a._fields, a, b):
        assert np.array_equal(u, v), name


@pytest.mark.parametrize("seed", range(3))
def test_neighbor_pairs_order_and_values(seed):
    rng = np.random.default_rng(seed)
    pos = rng.random((500, 2)) * [1.5, 0.5]
    active = rng.random(500) > 0.2
    a, b = neighbor_pairs(pos, 0.07, active), brute_force_pairs(pos, 0.07, active)
    assert np.array_equal(a.i, b.i) and np.array_equal(a.j, b.j)   # same order, too
    assert np.array_equal(a.dx, pos[a.j, 0] - pos[a.i, 0])
    assert np.array_equal(a.dy, pos[a.j, 1] - pos[a.i, 1])
    np.testing.assert_allclose(a.r, b.r, rtol=1e-15, atol=0)


def test_neighbor_pairs_far_apart_clusters():
    # a sparse, elongated cloud: many empty cells, cells at the grid's edges
    rng = np.random.default_rng(3)
    pos = np.concatenate([rng.random((50, 2)) * 0.1, 5.0 + rng.random((50, 2)) * 0.1,
                          [[0.0, 3.0], [2.5, -1.0]]])
    a, b = neighbor_pairs(pos, 0.03), brute_force_pairs(pos, 0.03)
    assert np.array_equal(a.i, b.i) and np.array_equal(a.j, b.j)


def test_cache_is_a_fresh_search_bit_for_bit():
    rng = np.random.default_rng(11)
    l0 = 0.02
    g = np.arange(0, 40) * l0
    x, y = np.meshgrid(g, g[:20], indexing="ij")
    pos = np.column_stack([x.ravel(), y.ravel()]) + rng.normal(0, 0.05 * l0, (800, 2))
    active = np.ones(len(pos), dtype=bool)
    active[:30] = False
    cache = NeighborCache(0.6 * l0)
    radii = (3.1 * l0, 0.5 * l0, 3.1 * l0, 2.1 * l0)
    forced = 0                      # steps that must rebuild the list
    for k in range(60):
        # small moves mostly, now and then a jump (forces a rebuild) or a still step
        scale = 0.0 if k % 17 == 5 else (0.8 * l0 if k % 13 == 7 else 0.06 * l0)
        pos = pos + rng.normal(0, scale, pos.shape)
        if k % 9 == 4:              # fewer particles active: filter by the mask
            active = active.copy()
            active[rng.integers(0, len(pos), 10)] = False
        if k % 20 == 19:            # more particles active: the list must be rebuilt
            active = np.ones(len(pos), dtype=bool)
        forced += scale > 0.5 * l0 or k % 20 == 19
        for radius in radii:
            _same(cache.pairs(pos, radius, active), neighbor_pairs(pos, radius, active))
    # every forced step rebuilt, and the list was reused in between
    assert forced <= cache.rebuilds < 60


def test_cache_copes_with_in_place_changes_and_empty_lists():
    cache = NeighborCache(0.1)
    pos = np.array([[0.0, 0.0], [0.5, 0.0], [3.0, 0.0]])
    _same(cache.pairs(pos, 0.6), neighbor_pairs(pos, 0.6))
    pos[2] = [0.2, 0.1]             # the caller moves a particle in place
    _same(cache.pairs(pos, 0.6), neighbor_pairs(pos, 0.6))
    far = np.array([[0.0, 0.0], [5.0, 0.0]])
    _same(cache.pairs(far, 1.0), neighbor_pairs(far, 1.0))
    _same(cache.pairs(far, 0.5), neighbor_pairs(far, 0.5))


@pytest.mark.parametrize("case", ["dam-break", "weir"])
def test_backend_run_is_the_plain_step_run(case):
    scene = (dam_break(l0=0.02) if case == "dam-break"
             else weir_surge(l0=0.05, x_end=7.0, idle_walls=True))
    params = scene.params
    c = Constants.of(params)
    g = np.asarray(scene.gravity_dir) * params.g
    a = State(scene.pos.copy(), scene.vel.copy(), np.zeros(scene.n), scene.kind.copy())
    b = a.copy()
    backend = NumpyBackend(scene, params, c)
    backend.coarse = None
    for _ in range(120):
        a, ia = backend.step(a, params.dt)
        b, ib = step(b, params, c, g, scene.domain, params.dt)
        assert ia == ib
    for name in ("pos", "vel", "p", "kind"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert backend.neighbors.rebuilds < 120


def _system(scene, steps):
    from helpers import evolve_numpy
    from mps.physics.step import active_mask
    from mps.physics.kinds import DUMMY
    params = scene.params
    st, c = evolve_numpy(scene, steps)
    active = active_mask(st.kind, st.pos, params)
    pairs = neighbor_pairs(st.pos, params.re_lap, active)
    from mps.physics import operators as ops
    n_star = ops.number_density(pairs.within(params.re_n), params.re_n, len(st.kind))
    takes = active & (st.kind != DUMMY)
    pp = pairs.where(takes[pairs.i] & takes[pairs.j])
    bc = ppe.classify(st.kind, n_star, c.n0_n, params.beta)
    b = ppe.source_term(bc, n_star, c.n0_n, params.dt, params.gamma)
    conn = ppe.dirichlet_connected(pp, bc)
    system = ppe.assemble(pp, bc, b, c.n0_lap, c.lambda0, params.re_lap, params.rho,
                          params.dt, params.compressibility, conn)
    return system, st.pos[system.rows], st.p[system.rows]


def _rel(x, y):
    return float(np.max(np.abs(x - y)) / np.max(np.abs(y)))


def test_coarse_correction_solves_to_tolerance():
    scene = dam_break(l0=0.02)
    system, xy, p_prev = _system(scene, 150)
    dense = ppe.solve_dense(system)
    l0 = scene.l0
    x_j, it_j, res_j = ppe.solve_cg(system, None, 1e-12, 5000)
    pc = ppe.CoarseCorrection(3.0 * l0, refresh=2)
    x_c, it_c, res_c = ppe.solve_cg(system, None, 1e-12, 5000, pc.operator(system, xy))
    assert res_j <= 1e-12 and res_c <= 1e-12 and it_c < it_j
    assert _rel(x_j, dense) < 1e-9 and _rel(x_c, dense) < 1e-9
    # the true residual of the answer, not the recurrence's
    for x in (x_j, x_c):
        r = system.b - system.matvec(x)
        assert np.linalg.norm(r) <= 2e-12 * np.linalg.norm(system.b)
    # a kept inverse from a different state (another time, cells shifted by half a cell):
    # a weaker preconditioner, the same solution
    other, xy2, _ = _system(scene, 100)
    pc2 = ppe.CoarseCorrection(3.0 * l0, refresh=100)
    pc2.operator(other, xy2 + 1.5 * l0)
    x_sgs, _, resid_sgs = ppe.solve_cg(system, p_prev, 1e-12, 5000, pc2.operator(system, xy))
    assert resid_sgs <= 1e-12 and _rel(x_sgs, dense) < 1e-9 and pc2.inversions == 1
    # no kept cell matches at all: Jacobi alone
    x_n, it_n, _ = ppe.solve_cg(system, None, 1e-12, 5000, pc2.operator(system, xy + 100.0))
    assert _rel(x_n, dense) < 1e-9 and it_n == it_j


def test_row_operator_is_matvec():
    scene = dam_break(l0=0.04)
    system, _, _ = _system(scene, 50)
    x = np.random.default_rng(0).standard_normal(len(system.rows))
    out = np.empty_like(x)
    np.testing.assert_allclose(ppe._row_operator(system)(x, out), system.matvec(x),
                               rtol=1e-13, atol=1e-13 * np.abs(system.matvec(x)).max())
    # entries out of row order, and a row with no off-diagonal entry
    o = np.random.default_rng(1).permutation(len(system.k))
    keep = o[system.k[o] != 3]
    shuffled = system._replace(k=system.k[keep], l=system.l[keep], coef=system.coef[keep])
    np.testing.assert_allclose(ppe._row_operator(shuffled)(x, out), shuffled.matvec(x),
                               rtol=1e-13, atol=1e-13 * np.abs(shuffled.matvec(x)).max())


@pytest.mark.parametrize("case, warm", [("dam-break", 150), ("weir", 60)])
def test_backend_step_with_coarse_correction_is_the_plain_step(case, warm):
    from helpers import evolve_numpy
    scene = dam_break() if case == "dam-break" else weir_surge(l0=0.05, x_end=7.0)
    params = scene.params.replace(cg_tol=1e-14, cg_maxiter=20000)
    st, c = evolve_numpy(scene, warm, params)
    g = np.asarray(scene.gravity_dir) * params.g
    a, ia = NumpyBackend(scene, params, c).step(st.copy(), params.dt)
    b, ib = step(st.copy(), params, c, g, scene.domain, params.dt)
    assert ia.cg_iterations < ib.cg_iterations
    assert np.array_equal(a.kind, b.kind)
    assert _rel(a.pos - st.pos, b.pos - st.pos) < 1e-9
    assert _rel(a.vel, b.vel) < 1e-9 and _rel(a.p, b.p) < 1e-9


def _connected_by_whole_passes(pairs, bc):
    """The plain algorithm: repeat a pass over every link until nothing new is reached."""
    connected = bc == ppe.SURFACE
    inner = bc == ppe.INNER
    while True:
        reached = np.zeros(len(bc), dtype=bool)
        reached[pairs.i[connected[pairs.j]]] = True
        new = reached & inner & ~connected
        if not new.any():
            return connected
        connected |= new


@pytest.mark.parametrize("seed", range(4))
def test_dirichlet_connected_is_the_plain_search(seed):
    rng = np.random.default_rng(seed)
    pos = rng.random((600, 2)) * [3.0, 1.0]
    pairs = neighbor_pairs(pos, 0.07)
    if seed % 2:                    # one-way links too: not only symmetric pair lists
        pairs = pairs.where(rng.random(len(pairs.i)) < 0.7)
    bc = rng.choice([ppe.NO_EQUATION, ppe.SURFACE, ppe.INNER], 600,
                    p=[0.1, 0.02, 0.88]).astype(np.int8)
    got = ppe.dirichlet_connected(pairs, bc)
    assert np.array_equal(got, _connected_by_whole_passes(pairs, bc))
    assert got.any() and not got.all()
