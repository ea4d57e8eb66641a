"""Eqs. (3) and (6) against analytic fields on a lattice; number density against Eq. (4)."""
import numpy as np

from mps.physics.kernel import reference_density, reference_lambda
from mps.physics.neighbors import neighbor_pairs
from mps.physics import operators as ops
L0 = 0.02


def lattice(n=21):
    g = (np.arange(n) - n // 2) * L0
    x, y = np.meshgrid(g, g, indexing="ij")
    return np.column_stack([x.ravel(), y.ravel()])


def interior(pos, margin):
    return np.all(np.abs(pos) <= (pos.max() - margin), axis=1)


def test_number_density_on_lattice_equals_n0():
    pos = lattice()
    re = 2.1 * L0
    n = ops.number_density(neighbor_pairs(pos, re), re, len(pos))
    inside = interior(pos, 3 * L0)
    np.testing.assert_allclose(n[inside], reference_density(L0, re), rtol=1e-12)
    assert np.all(n[~inside] <= reference_density(L0, re) + 1e-9)   # edges miss neighbours


def test_gradient_exact_for_linear_field_on_lattice():
    # Eq. (3) on a symmetric lattice: sum (a.r_ij) r_ij w / r^2 = (n0/d) a exactly
    pos = lattice()
    re = 2.1 * L0
    a = np.array([3.0, -2.0])
    phi = pos @ a + 7.0
    g = ops.gradient(neighbor_pairs(pos, re), phi, re, reference_density(L0, re), len(pos))
    inside = interior(pos, 3 * L0)
    np.testing.assert_allclose(g[inside], np.broadcast_to(a, g[inside].shape), rtol=1e-10)


def test_laplacian_exact_for_quadratic_field_on_lattice():
    # Eq. (6) with lambda0 from Eq. (7): lap(x^2 + y^2) = 4 (2d) exactly on the lattice
    pos = lattice()
    re = 3.1 * L0
    phi = np.sum(pos ** 2, axis=1)
    lap = ops.laplacian(neighbor_pairs(pos, re), phi, re, reference_density(L0, re),
                        reference_lambda(L0, re), len(pos))
    inside = interior(pos, 4 * L0)
    np.testing.assert_allclose(lap[inside], 4.0, rtol=1e-10)


def test_laplacian_of_vector_field_is_componentwise():
    pos = lattice(11)
    re = 3.1 * L0
    pairs = neighbor_pairs(pos, re)
    u = np.column_stack([pos[:, 0] ** 2, 3 * pos[:, 1] ** 2])
    n0, lam = reference_density(L0, re), reference_lambda(L0, re)
    both = ops.laplacian(pairs, u, re, n0, lam, len(pos))
    np.testing.assert_allclose(both[:, 0], ops.laplacian(pairs, u[:, 0], re, n0, lam, len(pos)))
    np.testing.assert_allclose(both[:, 1], ops.laplacian(pairs, u[:, 1], re, n0, lam, len(pos)))


def test_gradient_on_disordered_particles_is_approximate():
    # the model is not exact off the lattice: a 10% jitter gives an O(10%) error, not O(1)
    rng = np.random.default_rng(1)
    pos = lattice() + rng.normal(0, 0.1 * L0, (441, 2))
    re = 2.1 * L0
    a = np.array([1.0, 0.0])
    g = ops.gradient(neighbor_pairs(pos, re), pos @ a, re, reference_density(L0, re), len(pos))
    err = np.abs(g[interior(pos, 4 * L0)] - a).max()
    assert 1e-3 < err < 0.6
