"""The numpy path's faster parts mean exactly what the plain versions mean.

- `neighbor_pairs` (half-stencil cell list, one sort of an int64 key) gives the brute-force
  pairs in the documented order (by i, then j) with dx, dy exact;
- `NeighborCache` (Verlet candidate list + the last answer) gives bit for bit what a fresh
  `neighbor_pairs` gives, over moves, radii and active masks that exercise every branch;
- a `NumpyBackend` run (which uses the cache) is bit for bit the plain `step` run.
"""
from __future__ import annotations

import numpy as np
import pytest

from mps.neighbors import neighbor_pairs, brute_force_pairs, NeighborCache
from mps.scenes import dam_break
from mps.scenes.weir import weir_surge
from mps.step import State, Constants, NumpyBackend, step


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
    for k in range(60):
        # small moves mostly, now and then a jump (forces a rebuild) or a still step
        scale = 0.0 if k % 17 == 5 else (0.8 * l0 if k % 13 == 7 else 0.06 * l0)
        pos = pos + rng.normal(0, scale, pos.shape)
        if k % 9 == 4:              # fewer particles active: filter by the mask
            active = active.copy()
            active[rng.integers(0, len(pos), 10)] = False
        if k % 20 == 19:            # more particles active: the list must be rebuilt
            active = np.ones(len(pos), dtype=bool)
        for radius in radii:
            _same(cache.pairs(pos, radius, active), neighbor_pairs(pos, radius, active))
    assert 2 <= cache.rebuilds < 60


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
    for _ in range(120):
        a, ia = backend.step(a, params.dt)
        b, ib = step(b, params, c, g, scene.domain, params.dt)
        assert ia == ib
    for name in ("pos", "vel", "p", "kind"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert backend.neighbors.rebuilds < 120
