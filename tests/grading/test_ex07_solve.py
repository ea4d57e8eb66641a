"""Exercise 7: the pressure from the assembled system of Eq. (8): solve A x = b, then
P[inner[k]] = x[k] and P = 0 on every other (free-surface) particle.

The systems are the oracle's assembly (`mps.course.solutions.assemble`) of the particle
clouds of exercise 6, and two small ones worked out by hand, so a mistake in exercise 6 does
not cost points here.  Tolerance: RTOL_PRESSURE = 1e-8 of the largest |P| (a linear solve:
condition number x rounding; see grading_support).
"""
import numpy as np
import pytest

import grading_support as gs
from grading_support import Mistake, expect_close, expect_unchanged

EXERCISE = "ex07_solve"
#: edge cases and properties (symmetry, scaling, one particle, an empty system): they gate
#: nothing on their own (gradebook.grade_exercise: 10% of the points, scaled by the
#: share of the main tests, which check values on the main cases, passed)
EDGE = frozenset({
        "test_surface_particles_have_zero_pressure",
        "test_no_unknowns",
        "test_inputs_are_not_changed",
})
L0 = 0.02
DT, RHO, BETA = 1e-3, 1000.0, 0.97
RE_N, RE_LAP = 2.1 * L0, 3.1 * L0
CALL = "solve(A, b, inner, n)"
RT = gs.RTOL_PRESSURE


def solve(sub):
    return sub.function("ex07_solve", "solve")


def system(seed, gamma=1.0):
    """The oracle's system on a disordered 8 x 8 block (the inputs of exercise 6)."""
    R = gs.reference()
    c = gs.jittered(8, 8, L0, seed, amp=0.1)
    a = (DT, RHO, BETA, RE_N, R.reference_density(L0, RE_N), RE_LAP,
         R.reference_density(L0, RE_LAP), R.reference_lambda(L0, RE_LAP), gamma)
    A, b, inner = R.assemble(c.pos, *a)
    words = (f"the system of exercise 6 (the engine's assembly) on {c.label}, dt = {DT} s, "
             f"rho = {RHO:g}, gamma = {gamma:g}: {len(inner)} unknowns among {c.n} particles")
    return A, b, inner, c.n, words


def mistakes(A, b, inner, n):
    x = np.linalg.solve(A, b) if len(b) else np.zeros(0)
    first = np.zeros(n)
    first[:len(x)] = x
    surface = np.setdiff1d(np.arange(n), inner)
    out = [Mistake("your P values are right but in the wrong places: unknown k is the pressure "
                   "of particle inner[k], so P[inner] = x (not P[:M] = x)", first),
           Mistake("the opposite sign: solve A x = b as it is (A is positive definite, and a "
                   "compressed particle, b > 0, gets P > 0)", factor=-1.0)]
    if len(surface):
        out.append(Mistake("P is not 0 at the surface particles (those not in inner): they "
                           "are the Dirichlet boundary of Eq. (8), start from P = zeros(n)",
                           test=lambda g: bool(np.any(np.asarray(g)[surface] != 0))))
    return out


def check(sub, A, b, inner, n, words, expected=None, against=None):
    if expected is None:
        expected = gs.reference().solve(A, b, inner, n)
    got = solve(sub)(A.copy(), b.copy(), inner.copy(), n)
    expect_close(got, expected, call=CALL, what="P_i", rtol=RT, inputs=words,
                 mistakes=mistakes(A, b, inner, n),
                 compared_with=against or "the dense solve of the reference solution "
                                          "(numpy.linalg.solve)",
                 hint="x = numpy.linalg.solve(A, b); P = zeros(n); P[inner] = x")
    return gs.as_array(got, what="P", call=CALL, shape=(n,), inputs=words)


@pytest.mark.parametrize("seed", [1, 2])
def test_matches_the_dense_solve(sub, seed):
    check(sub, *system(seed, gamma=0.2))


def test_surface_particles_have_zero_pressure(sub):
    A, b, inner, n, words = system(3)
    got = gs.as_array(solve(sub)(A, b, inner, n), what="P", call=CALL, shape=(n,),
                      inputs=words)
    surface = np.setdiff1d(np.arange(n), inner)
    expect_close(got, np.zeros(n), only=surface, call=CALL, what="P_i", rtol=1e-12,
                 scale=float(np.max(np.abs(gs.reference().solve(A, b, inner, n)))),
                 inputs=f"{words}; checked on the {len(surface)} particles not in inner",
                 compared_with="0: the free surface is a Dirichlet boundary, P = 0",
                 hint="start from P = zeros(n) and fill in only P[inner]")


def test_your_pressure_satisfies_the_system(sub):
    """Put your P back into the rows: A P[inner] must give b (to rounding)."""
    A, b, inner, n, words = system(4)
    got = gs.as_array(solve(sub)(A, b, inner, n), what="P", call=CALL, shape=(n,),
                      inputs=words)
    x = gs.reference().solve(A, b, inner, n)[inner]
    expect_close(A @ got[inner], b, call=f"A @ P[inner] with the P of your {CALL}",
                 what="the left side of the system", rtol=RT, index_name="k",
                 scale=float(np.max(np.abs(A)) * np.max(np.abs(x)) * len(b)),
                 inputs=words, compared_with="its right side b",
                 hint="P[inner[k]] must be the unknown x[k] of row k")


def test_one_unknown_by_hand(sub):
    """4 particles, only particle 2 inner: 4 P_2 = 2, so P = (0, 0, 0.5, 0)."""
    check(sub, np.array([[4.0]]), np.array([2.0]), np.array([2]), 4,
          "A = [[4]], b = [2], inner = [2], n = 4", expected=np.array([0.0, 0.0, 0.5, 0.0]),
          against="P worked out by hand: P_2 = 2/4, the others 0")


def test_two_unknowns_by_hand(sub):
    """Particles 3 and 0 inner (in that order): 2 x - y = 3, -x + 2 y = 0 -> x = 2, y = 1."""
    check(sub, np.array([[2.0, -1.0], [-1.0, 2.0]]), np.array([3.0, 0.0]), np.array([3, 0]), 5,
          "A = [[2, -1], [-1, 2]], b = [3, 0], inner = [3, 0], n = 5",
          expected=np.array([1.0, 0.0, 0.0, 2.0, 0.0]),
          against="P worked out by hand: P_3 = 2, P_0 = 1, the others 0")


def test_no_unknowns(sub):
    got = solve(sub)(np.zeros((0, 0)), np.zeros(0), np.zeros(0, dtype=int), 3)
    expect_close(got, np.zeros(3), call=CALL, what="P_i", scale=1.0,
                 inputs="A of shape (0, 0), b and inner empty, n = 3 (every particle on the "
                        "surface)", compared_with="0 everywhere",
                 hint="with no unknowns there is nothing to solve: return zeros(n)")


def test_inputs_are_not_changed(sub):
    A, b, inner, n, words = system(5)
    A0, b0 = A.copy(), b.copy()
    f = solve(sub)
    f(A, b, inner, n)
    expect_unchanged(A0, A, call=CALL, name="A", inputs=words, fn=f, arg=0)
    expect_unchanged(b0, b, call=CALL, name="b", inputs=words, fn=f, arg=1)
