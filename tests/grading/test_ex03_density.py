"""Exercise 3: the particle number density n_i = sum_{j != i} w(|r_j - r_i|)."""
import numpy as np
import pytest

import grading_support as gs
import mistakes as M
from grading_support import Mistake, expect_close

EXERCISE = "ex03_density"
#: edge cases and properties (symmetry, scaling, one particle, an empty system): they gate
#: nothing on their own (gradebook.grade_exercise: 10% of the points, scaled by the
#: share of the main tests, which check values on the main cases, passed)
EDGE = frozenset({
        "test_one_particle",
        "test_two_particles_exactly_re_apart",
        "test_isolated_particle",
        "test_order_of_particles_does_not_matter",
})
L0 = 0.02


def nd(sub):
    return sub.function("ex03_density", "number_density")


def mistakes(pos, re):
    return [Mistake("you counted the neighbours (each adds 1) instead of summing their "
                    "weights w(r_ij)", M.density_counting_neighbours(pos, re)),
            Mistake("each pair is counted for one of its particles only (j > i): every pair "
                    "adds w(r_ij) to BOTH particles", M.density_half_pairs(pos, re)),
            *[Mistake("particles beyond re were summed too, with a negative re/r - 1: apply "
                      "the cutoff (w = 0 for r >= re)", M.density_without_cutoff(pos, re) - k)
              for k in (0.0, 1.0)]]    # k = 1: r_ii = inf left in gives re/inf - 1 = -1 too


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_matches_reference_on_a_disordered_cloud(sub, seed):
    c = gs.jittered(7, 6, L0, seed)
    re = 2.1 * L0
    got = nd(sub)(c.pos, re)
    expect_close(got, gs.reference().number_density(c.pos, re), mistakes=mistakes(c.pos, re),
                 call="number_density(pos, re)", what="n_i",
                 inputs=f"{c.label}; re = 2.1 l0",
                 hint="sum w(r_ij) over every j != i with r_ij < re (not a count of "
                      "neighbours, every pair both ways, the particle itself left out)")


def test_matches_reference_with_the_laplacian_radius(sub):
    c = gs.jittered(8, 8, L0, 7)
    re = 3.1 * L0
    got = nd(sub)(c.pos, re)
    expect_close(got, gs.reference().number_density(c.pos, re), mistakes=mistakes(c.pos, re),
                 call="number_density(pos, re)", what="n_i", inputs=f"{c.label}; re = 3.1 l0")


@pytest.mark.parametrize("ratio", [2.1, 3.1])
def test_perfect_lattice_interior_gives_eq4(sub, ratio):
    """Inside a perfect lattice every particle has the full neighbourhood of Eq. (4)."""
    re = ratio * L0
    c = gs.lattice(11, 11, L0, margin=re)
    got = nd(sub)(c.pos, re)
    n0 = gs.reference().reference_density(L0, re)
    expect_close(got, np.full(c.n, n0), only=c.interior, call="number_density(pos, re)",
                 what="n_i", inputs=f"{c.label}; re = {ratio} l0; checked for the "
                                    f"{len(c.interior)} particles at least re from the edge",
                 compared_with=f"n0 of Eq. (4) = {n0:.10g}", rtol=1e-12)


def test_one_particle(sub):
    got = nd(sub)(np.array([[0.3, 0.4]]), 2.1 * L0)
    expect_close(got, [0.0], call="number_density(pos, re)", what="n_i",
                 inputs="a single particle (it has no neighbour)", scale=1.0,
                 compared_with="0: the particle itself is not counted")


def test_two_particles(sub):
    re = 2.1 * L0
    r = 0.7 * re
    pos = np.array([[0.1, 0.2], [0.1 + r * 0.6, 0.2 + r * 0.8]])
    got = nd(sub)(pos, re)
    w = re / r - 1.0
    expect_close(got, [w, w], call="number_density(pos, re)", what="n_i",
                 inputs=f"two particles 0.7 re apart, re = {re:g} m",
                 compared_with=f"w(0.7 re) = 1/0.7 - 1 = {w:.6g} for both")


def test_two_particles_exactly_re_apart(sub):
    re = 0.5
    pos = np.array([[0.0, 0.0], [0.5, 0.0]])
    got = nd(sub)(pos, re)
    expect_close(got, [0.0, 0.0], call="number_density(pos, re)", what="n_i",
                 inputs="two particles exactly re = 0.5 m apart", scale=1.0, rtol=1e-12,
                 compared_with="0: w(re) = 0, a particle at exactly re is not a neighbour")


def test_isolated_particle(sub):
    """A particle far from a cloud has n = 0 and changes nothing for the others."""
    c = gs.jittered(5, 5, L0, 4)
    re = 2.1 * L0
    pos = np.vstack([c.pos, [[10.0, 10.0]]])
    got = nd(sub)(pos, re)
    exp = np.append(gs.reference().number_density(c.pos, re), 0.0)
    expect_close(got, exp, call="number_density(pos, re)", what="n_i",
                 inputs=f"{c.label}, plus one particle (the last) far away at (10, 10) m")


def test_order_of_particles_does_not_matter(sub):
    c = gs.jittered(6, 5, L0, 5)
    re = 2.1 * L0
    perm = np.random.default_rng(0).permutation(c.n)
    f = nd(sub)
    a = gs.as_array(f(c.pos, re), what="n_i", call="number_density(pos, re)",
                    shape=(c.n,), inputs=c.label)
    b = f(c.pos[perm], re)
    expect_close(b, a[perm], call="number_density(pos[perm], re)", what="n_i",
                 inputs=f"{c.label}, the particles listed in a shuffled order",
                 compared_with="your own result for the unshuffled list, shuffled the same way",
                 hint="every pair must be counted for both particles (i sees j and j sees i)")
