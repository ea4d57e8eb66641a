"""Exercise 4: the gradient model, Eq. (3):
<grad phi>_i = (d/n0) sum_{j != i} (phi_j - phi_i) / r_ij^2 (r_j - r_i) w(r_ij)."""
import numpy as np
import pytest

import grading_support as gs
import mistakes as M
from grading_support import Mistake, expect_close

EXERCISE = "ex04_gradient"
#: edge cases and properties (symmetry, scaling, one particle, an empty system): they gate
#: nothing on their own (gradebook.grade_exercise: 10% of the points, scaled by the
#: share of the main tests, which check values on the main cases, passed)
EDGE = frozenset({
        "test_constant_field_has_no_gradient",
        "test_pair_exactly_re_apart_and_a_lone_particle",
        "test_one_particle",
        "test_mirror_image",
})
L0 = 0.02
RE = 2.1 * L0


def grad(sub):
    return sub.function("ex04_gradient", "gradient")


def n0():
    return gs.reference().reference_density(L0, RE)


CALL = "gradient(pos, phi, re, n0)"


def mistakes(pos, phi):
    """The common mistakes, as what they give for this input (or as a constant factor)."""
    k = n0() / 2
    return [Mistake(f"your values are n0/d = {k:.4g} times the expected ones: the factor d/n0 "
                    f"in front of the sum is missing", factor=k),
            Mistake("your gradient is half the expected one: the d = 2 of d/n0 is missing "
                    "(1/n0 instead of d/n0)", factor=0.5),
            Mistake("the opposite sign: (phi_i - phi_j) or (r_i - r_j) instead of "
                    "(phi_j - phi_i) (r_j - r_i)", factor=-1.0),
            Mistake("you divided by each particle's own number density n_i instead of the "
                    "constant n0 of Eq. (4) (inside a perfect lattice n_i = n0, which is why "
                    "the lattice tests can pass)", M.gradient_with_local_n(pos, phi, RE, n0())),
            Mistake("you divided by r_ij instead of r_ij^2", M.gradient_over_r(pos, phi, RE, n0())),
            Mistake("w(r²) instead of w(r): the weight is given the squared distance r_ij^2 "
                    "(weight(r2, re)); Eq. (3) takes w(|r_j - r_i|)",
                    M.gradient_weight_of_r2(pos, phi, RE, n0()))]


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_matches_reference_on_a_disordered_cloud(sub, seed):
    c = gs.jittered(7, 6, L0, seed)
    phi = gs.rng_field(seed, c.n)
    got = grad(sub)(c.pos, phi, RE, n0())
    expect_close(got, gs.reference().gradient(c.pos, phi, RE, n0()), call=CALL,
                 mistakes=mistakes(c.pos, phi),
                 what="<grad phi>_i", inputs=f"{c.label}; phi random in [-1, 1]; re = 2.1 l0; "
                                            f"n0 of Eq. (4)",
                 hint="(phi_j - phi_i) (not phi_i - phi_j), d = 2 in front, divide by r_ij^2 "
                      "(not r_ij), the vector r_j - r_i")


@pytest.mark.parametrize("a,b", [(1.0, 0.0), (0.0, 1.0), (2.5, -1.5)])
def test_exact_for_a_linear_field_on_a_lattice(sub, a, b):
    """On a perfect lattice Eq. (3) returns (a, b) for phi = a x + b y + c, because
    sum_j r_hat r_hat^T w = (n0/2) I there: that is why the factor is d/n0."""
    c = gs.lattice(9, 9, L0, margin=RE)
    x, y = c.pos[:, 0], c.pos[:, 1]
    phi = a * x + b * y + 0.7
    got = grad(sub)(c.pos, phi, RE, n0())
    expect_close(got, np.tile([a, b], (c.n, 1)), only=c.interior, call=CALL,
                 what="<grad phi>_i", scale=abs(a) + abs(b),
                 inputs=f"{c.label}; phi = {a} x + {b} y + 0.7; checked on the "
                        f"{len(c.interior)} particles at least re from the edge",
                 compared_with=f"the exact gradient ({a}, {b})", mistakes=mistakes(c.pos, phi),
                 hint="a result twice too small means a missing d = 2; the opposite sign, "
                      "phi_i - phi_j; a result proportional to 1/l0, division by r instead "
                      "of r^2")


def test_constant_field_has_no_gradient(sub):
    c = gs.jittered(6, 6, L0, 8)
    phi = np.full(c.n, 3.0)
    got = grad(sub)(c.pos, phi, RE, n0())
    expect_close(got, np.zeros((c.n, 2)), call=CALL, what="<grad phi>_i", scale=1.0,
                 rtol=1e-12, inputs=f"{c.label}; phi = 3 everywhere",
                 compared_with="0: phi_j - phi_i = 0 for every pair")


def test_two_particles(sub):
    """For two particles both get the same vector (phi_1 - phi_0) (r_1 - r_0)/r^2 w d/n0."""
    r = 0.8 * RE
    e = np.array([0.6, -0.8])
    pos = np.array([[0.0, 0.0], r * e])
    phi = np.array([1.0, 3.0])
    got = grad(sub)(pos, phi, RE, n0())
    v = (2 / n0()) * (3.0 - 1.0) / r * (RE / r - 1.0) * e
    expect_close(got, np.array([v, v]), call=CALL, what="<grad phi>_i",
                 inputs=f"two particles 0.8 re apart along (0.6, -0.8); phi = (1, 3)",
                 compared_with="(d/n0) (phi_1 - phi_0) (r_1 - r_0)/r^2 w(r) for both particles, "
                               "worked out by hand", mistakes=mistakes(pos, phi))


def test_pair_exactly_re_apart_and_a_lone_particle(sub):
    pos = np.array([[0.0, 0.0], [RE, 0.0], [5.0, 5.0]])
    phi = np.array([1.0, 2.0, 4.0])
    got = grad(sub)(pos, phi, RE, n0())
    expect_close(got, np.zeros((3, 2)), call=CALL, what="<grad phi>_i", scale=1.0 / RE,
                 rtol=1e-12,
                 inputs="particles 0 and 1 exactly re apart, particle 2 far away; "
                        "phi = (1, 2, 4)",
                 compared_with="0 for all: w(re) = 0 and the far particle has no neighbour")


def test_one_particle(sub):
    got = grad(sub)(np.array([[0.1, 0.1]]), np.array([2.0]), RE, n0())
    expect_close(got, np.zeros((1, 2)), call=CALL, what="<grad phi>_i", scale=1.0,
                 inputs="a single particle", compared_with="(0, 0): no neighbour, no gradient")


def test_mirror_image(sub):
    """Reflecting the cloud and the field in the y axis flips the x component."""
    c = gs.jittered(6, 6, L0, 9)
    phi = gs.rng_field(9, c.n)
    f = grad(sub)
    a = gs.as_array(f(c.pos, phi, RE, n0()), what="<grad phi>_i", call=CALL,
                    shape=(c.n, 2), inputs=c.label)
    mirrored = c.pos * np.array([-1.0, 1.0])
    expect_close(f(mirrored, phi, RE, n0()), a * np.array([-1.0, 1.0]), call=CALL,
                 what="<grad phi>_i", inputs=f"{c.label}, mirrored (x -> -x), same phi",
                 compared_with="your own gradient of the unmirrored cloud with its x "
                               "component negated")
