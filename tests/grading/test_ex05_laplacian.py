"""Exercise 5: the Laplacian model, Eq. (6):
<lap phi>_i = (2d/(lambda0 n0)) sum_{j != i} (phi_j - phi_i) w(r_ij), re = 3.1 l0."""
import numpy as np
import pytest

import grading_support as gs
import mistakes as M
from grading_support import Mistake, expect_close

EXERCISE = "ex05_laplacian"
#: edge cases and properties (symmetry, scaling, one particle, an empty system): they gate
#: nothing on their own (gradebook.grade_exercise: 10% of the points, scaled by the
#: share of the main tests, which check values on the main cases, passed)
EDGE = frozenset({
        "test_constant_and_linear_fields_give_zero_on_a_lattice",
        "test_what_one_particle_gains_the_other_loses",
        "test_one_particle_and_a_lone_particle",
    "test_exact_for_a_quadratic_field_on_a_lattice[x y-0.0]",   # its Laplacian is 0
})
L0 = 0.02
RE = 3.1 * L0
CALL = "laplacian(pos, phi, re, n0, lam)"


def lap(sub):
    return sub.function("ex05_laplacian", "laplacian")


def consts():
    R = gs.reference()
    return R.reference_density(L0, RE), R.reference_lambda(L0, RE)


def mistakes(pos=None, phi=None):
    n0, lam = consts()
    out = [Mistake("your Laplacian is half the expected one: the factor is 2d/(lambda0 n0) = "
                   "4/(lambda0 n0), not d/(lambda0 n0)", factor=0.5),
           Mistake("the opposite sign: (phi_i - phi_j) instead of (phi_j - phi_i)", factor=-1.0)]
    if pos is not None:
        out.append(Mistake("you divided by each particle's own number density n_i instead of "
                           "the constant n0 of Eq. (4) (inside a perfect lattice n_i = n0, "
                           "which is why the lattice tests can pass)",
                           M.laplacian_with_local_n(pos, phi, RE, n0, lam)))
    return out


@pytest.mark.parametrize("seed", [1, 2])
def test_matches_reference_on_a_disordered_cloud(sub, seed):
    c = gs.jittered(8, 7, L0, seed)
    phi = gs.rng_field(seed, c.n)
    n0, lam = consts()
    got = lap(sub)(c.pos, phi, RE, n0, lam)
    expect_close(got, gs.reference().laplacian(c.pos, phi, RE, n0, lam), call=CALL,
                 mistakes=mistakes(c.pos, phi),
                 what="<lap phi>_i", inputs=f"{c.label}; phi random in [-1, 1]; re = 3.1 l0; "
                                           f"n0, lambda0 of Eqs. (4), (7) for 3.1 l0",
                 hint="the factor is 2d/(lambda0 n0) = 4/(lambda0 n0); (phi_j - phi_i); "
                      "leave out j = i")


def test_vector_field(sub):
    """phi of shape (N, 2) (a velocity): each component is done as a scalar field."""
    c = gs.jittered(7, 7, L0, 3)
    u = gs.rng_field(3, c.n, (2,))
    n0, lam = consts()
    got = lap(sub)(c.pos, u, RE, n0, lam)
    R = gs.reference()
    exp = np.column_stack([R.laplacian(c.pos, u[:, k], RE, n0, lam) for k in range(2)])
    expect_close(got, exp, call=CALL, what="<lap u>_i (a vector field)",
                 inputs=f"{c.label}; u of shape ({c.n}, 2), random",
                 compared_with="the reference Laplacian of u_x and of u_y, side by side",
                 hint="phi[j] - phi[i] has shape (pairs, 2) for a vector field: multiply by "
                      "w[:, None] and sum each column")


@pytest.mark.parametrize("field,exact", [("x^2 + y^2", 4.0), ("3x^2 - xy + 2y^2 + x", 10.0),
                                         ("x y", 0.0)])
def test_exact_for_a_quadratic_field_on_a_lattice(sub, field, exact):
    """On a perfect lattice sum_j (phi_j - phi_i) w = lambda0 n0 lap(phi)/(2d) for any
    quadratic phi: that is what lambda0 (Eq. (7)) and the factor 2d are for."""
    c = gs.lattice(11, 11, L0, margin=RE)
    x, y = c.pos[:, 0] / L0, c.pos[:, 1] / L0       # fields in units of l0
    phi = {"x^2 + y^2": x * x + y * y, "3x^2 - xy + 2y^2 + x": 3 * x * x - x * y + 2 * y * y + x,
           "x y": x * y}[field] * L0 * L0
    n0, lam = consts()
    got = lap(sub)(c.pos, phi, RE, n0, lam)
    expect_close(got, np.full(c.n, exact), only=c.interior, call=CALL, what="<lap phi>_i",
                 scale=10.0, inputs=f"{c.label} centred on (0, 0); phi = {field}; checked on "
                                   f"the {len(c.interior)} particles at least re from the edge",
                 compared_with=f"the exact Laplacian {exact:g}", mistakes=mistakes(),
                 hint="a result half the exact one means the 2 of 2d is missing; the "
                      "opposite sign, phi_i - phi_j")


def test_constant_and_linear_fields_give_zero_on_a_lattice(sub):
    c = gs.lattice(11, 11, L0, margin=RE)
    phi = 2.0 + 5.0 * c.pos[:, 0] - 3.0 * c.pos[:, 1]
    n0, lam = consts()
    got = lap(sub)(c.pos, phi, RE, n0, lam)
    expect_close(got, np.zeros(c.n), only=c.interior, call=CALL, what="<lap phi>_i",
                 scale=8.0 / L0, inputs=f"{c.label}; phi = 2 + 5 x - 3 y",
                 compared_with="0, the Laplacian of a linear field")


def test_what_one_particle_gains_the_other_loses(sub):
    """Eq. (6) is a sum of pair terms (phi_j - phi_i) w_ij, antisymmetric in i and j:
    summed over all particles it is exactly 0 on any cloud (diffusion conserves phi)."""
    c = gs.jittered(7, 7, L0, 11)
    phi = gs.rng_field(11, c.n)
    n0, lam = consts()
    got = gs.as_array(lap(sub)(c.pos, phi, RE, n0, lam), what="<lap phi>_i", call=CALL,
                      shape=(c.n,), inputs=c.label)
    R = gs.reference()
    scale = float(np.sum(np.abs(R.laplacian(c.pos, phi, RE, n0, lam))))
    expect_close(np.sum(got), 0.0, call=f"sum over i of {CALL}", what="sum_i <lap phi>_i",
                 inputs=f"{c.label}; phi random", scale=scale,
                 compared_with="0 (every pair adds (phi_j - phi_i) w to i and the opposite to j)",
                 hint="use the same w(r_ij) for i and for j; count every pair both ways")


def test_two_particles(sub):
    r = 0.5 * RE
    pos = np.array([[0.0, 0.0], [0.0, r]])
    phi = np.array([1.0, -2.0])
    n0, lam = consts()
    got = lap(sub)(pos, phi, RE, n0, lam)
    v = 4.0 / (lam * n0) * (-2.0 - 1.0) * (RE / r - 1.0)
    expect_close(got, [v, -v], call=CALL, what="<lap phi>_i",
                 inputs="two particles 0.5 re apart, phi = (1, -2)",
                 compared_with="(2d/(lambda0 n0)) (phi_j - phi_i) w(re/2), by hand",
                 mistakes=mistakes())


def test_one_particle_and_a_lone_particle(sub):
    n0, lam = consts()
    f = lap(sub)
    expect_close(f(np.array([[0.0, 0.0]]), np.array([1.0]), RE, n0, lam), [0.0], call=CALL,
                 what="<lap phi>_i", scale=1.0, inputs="a single particle",
                 compared_with="0: no neighbour")
    pos = np.array([[0.0, 0.0], [RE, 0.0], [9.0, 9.0]])
    expect_close(f(pos, np.array([1.0, 2.0, 3.0]), RE, n0, lam), np.zeros(3), call=CALL,
                 what="<lap phi>_i", scale=1.0 / (lam * n0),
                 inputs="particles 0 and 1 exactly re apart, particle 2 far away",
                 compared_with="0 for all: w(re) = 0, and the far particle has no neighbour")
