"""Eq. (8): the pressure system is symmetric positive definite, CG matches the dense
direct solve, the Dirichlet check finds regions with no free surface, errors are raised."""
import numpy as np
import pytest

from mps.physics import pressure as ppe
from mps.errors import PressureSolveError
from mps.physics.neighbors import neighbor_pairs
from mps.physics.operators import number_density
from mps.physics.kinds import FLUID, DUMMY
from mps.scenes import hydrostatic_tank, dam_break
from mps.physics.step import Constants

from helpers import evolve_numpy


def system_of(scene, state=None):
    p = scene.params
    c = Constants.of(p)
    pos = scene.pos if state is None else state.pos
    kind = scene.kind if state is None else state.kind
    pairs = neighbor_pairs(pos, p.re_lap)
    n_star = number_density(pairs.within(p.re_n), p.re_n, len(pos))
    bc = ppe.classify(kind, n_star, c.n0_n, p.beta)
    takes = kind != DUMMY
    pairs_p = pairs.where(takes[pairs.i] & takes[pairs.j])
    b = ppe.source_term(bc, n_star, c.n0_n, p.dt, p.gamma)
    conn = ppe.dirichlet_connected(pairs_p, bc)
    return ppe.assemble(pairs_p, bc, b, c.n0_lap, c.lambda0, p.re_lap, p.rho, p.dt,
                        p.compressibility, conn), bc, pairs_p


@pytest.fixture(scope="module")
def settled_dam_break():
    scene = dam_break(l0=0.05)
    st, _ = evolve_numpy(scene, 80)
    return scene, st


def test_matrix_symmetric_positive_definite(settled_dam_break):
    scene, st = settled_dam_break
    system, bc, _ = system_of(scene, st)
    a = system.dense()
    assert a.shape[0] > 30
    np.testing.assert_allclose(a, a.T, rtol=0, atol=1e-12 * np.abs(a).max())
    assert np.linalg.eigvalsh(a).min() > 0
    # diagonally dominant rows: the diagonal is the sum of all coefficients incl. surface ones
    off = np.abs(a - np.diag(np.diag(a))).sum(axis=1)
    assert np.all(np.diag(a) >= off * (1 - 1e-12))


def test_cg_matches_dense_solve(settled_dam_break):
    scene, st = settled_dam_break
    system, _, _ = system_of(scene, st)
    x_dense = ppe.solve_dense(system)
    x_cg, iters, res = ppe.solve_cg(system, None, 1e-12, 5000)
    assert iters > 1 and res <= 1e-12
    err = np.abs(x_cg - x_dense).max() / np.abs(x_dense).max()
    assert err < 1e-8, f"CG differs from the dense solve by {err:.2e} (relative)"


def test_warm_start_saves_iterations(settled_dam_break):
    scene, st = settled_dam_break
    system, _, _ = system_of(scene, st)
    x, cold, _ = ppe.solve_cg(system, None, 1e-8, 5000)
    x2, warm, _ = ppe.solve_cg(system, x * (1 + 1e-6), 1e-8, 5000)
    assert warm < cold


def test_cg_iteration_cap_raises(settled_dam_break):
    scene, st = settled_dam_break
    system, _, _ = system_of(scene, st)
    with pytest.raises(PressureSolveError, match="did not converge.*cg_maxiter=2"):
        ppe.solve_cg(system, None, 1e-10, 2)


def test_compressed_water_gets_positive_pressure():
    # a block of water squeezed to 0.95 l0: n* > n0 inside, so b > 0 and P > 0 (Eq. (8))
    scene = hydrostatic_tank(l0=0.05, height=0.5, width=0.5)
    pos = scene.pos.copy()
    fl = scene.kind == FLUID
    pos[fl] *= 0.95
    system, bc, _ = system_of(scene, type("S", (), {"pos": pos, "kind": scene.kind})())
    x = ppe.solve_dense(system)
    rows_fluid = fl[system.rows]
    assert np.mean(x[rows_fluid] > 0) > 0.9


def test_region_with_no_free_surface_is_detected():
    # two groups of particles far apart: only the first has a surface particle
    pos = np.array([[0, 0], [1, 0], [2, 0], [10, 0], [11, 0], [12, 0]], float)
    pairs = neighbor_pairs(pos, 1.5)
    bc = np.array([ppe.SURFACE, ppe.INNER, ppe.INNER, ppe.INNER, ppe.INNER, ppe.INNER],
                  np.int8)
    conn = ppe.dirichlet_connected(pairs, bc)
    assert conn.tolist() == [True, True, True, False, False, False]


def test_closed_box_system_is_solvable_with_doubled_diagonal():
    # every particle inner (no free surface): without the textbook's remedy the matrix of
    # a pure-Neumann problem is (nearly) singular; with the doubled diagonal it is SPD
    g = np.arange(8) * 1.0
    x, y = np.meshgrid(g, g, indexing="ij")
    pos = np.column_stack([x.ravel(), y.ravel()])
    pairs = neighbor_pairs(pos, 3.1)
    bc = np.full(len(pos), ppe.INNER, np.int8)
    conn = ppe.dirichlet_connected(pairs, bc)
    assert not conn.any()
    b = np.ones(len(pos))
    s = ppe.assemble(pairs, bc, b, 18.98, 2.45, 3.1, 1000.0, 1e-3, 0.0, conn)
    assert s.n_unconnected == len(pos)
    assert np.linalg.eigvalsh(s.dense()).min() > 0
    x_cg, _, _ = ppe.solve_cg(s, None, 1e-12, 5000)
    np.testing.assert_allclose(x_cg, ppe.solve_dense(s), rtol=1e-8)


def test_clip_and_minimum_pressure():
    p = np.array([-3.0, 5.0, 2.0, 9.0])
    np.testing.assert_array_equal(ppe.clip_negative(p), [0, 5, 2, 9])
    pos = np.array([[0, 0], [1, 0], [2, 0], [10, 0]], float)
    pairs = neighbor_pairs(pos, 1.5)
    phat = ppe.minimum_pressure(pairs, np.array([4.0, 5.0, 2.0, 9.0]), np.ones(4, bool))
    np.testing.assert_array_equal(phat, [4.0, 2.0, 2.0, 9.0])
