"""The cell-linked list finds exactly the pairs brute force finds."""
import numpy as np
import pytest

from mps.physics.neighbors import neighbor_pairs, brute_force_pairs


def _as_set(p):
    return set(zip(p.i.tolist(), p.j.tolist()))


@pytest.mark.parametrize("seed", range(4))
def test_random_cloud_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    pos = rng.random((700, 2)) * [2.0, 0.7]
    a, b = neighbor_pairs(pos, 0.06), brute_force_pairs(pos, 0.06)
    assert _as_set(a) == _as_set(b)
    np.testing.assert_allclose(a.r, b.r, rtol=0, atol=1e-15)
    np.testing.assert_allclose(a.dx, pos[a.j, 0] - pos[a.i, 0], atol=1e-15)


def test_particles_on_cell_boundaries_and_pairs_at_exactly_re():
    # a lattice of spacing 0.5 with radius 1.0: cell edges fall on particles, and many pairs
    # are exactly 1.0 apart (dyadic numbers: the distances are exact), which must be
    # excluded (r < re), while pairs at 0.5 and sqrt(0.5) must be found
    g = np.arange(0, 4.0, 0.5)
    x, y = np.meshgrid(g, g, indexing="ij")
    pos = np.column_stack([x.ravel(), y.ravel()])
    a, b = neighbor_pairs(pos, 1.0), brute_force_pairs(pos, 1.0)
    assert _as_set(a) == _as_set(b)
    assert np.all(a.r < 1.0) and len(a.i) > 0
    interior = np.flatnonzero((pos[:, 0] == 1.5) & (pos[:, 1] == 1.5))[0]
    assert np.sum(a.i == interior) == 8      # 4 at 0.5, 4 at 0.707; the 4 at 1.0 are out


def test_active_mask_and_symmetry():
    rng = np.random.default_rng(7)
    pos = rng.random((300, 2))
    active = rng.random(300) > 0.3
    a = neighbor_pairs(pos, 0.1, active)
    assert np.all(active[a.i]) and np.all(active[a.j])
    assert _as_set(a) == {(j, i) for i, j in _as_set(a)}
    assert _as_set(a) == _as_set(brute_force_pairs(pos, 0.1, active))


def test_degenerate_inputs():
    assert len(neighbor_pairs(np.zeros((1, 2)), 1.0).i) == 0
    assert len(neighbor_pairs(np.zeros((0, 2)), 1.0).i) == 0
    two = np.array([[0.0, 0.0], [0.3, 0.4]])
    p = neighbor_pairs(two, 0.6)
    assert _as_set(p) == {(0, 1), (1, 0)} and np.allclose(p.r, 0.5)
