"""Exercise 6: the system of the pressure Poisson equation, Eq. (8), at given positions r*.

Surface particles (n_i < beta n0_n) get no unknown; for every inner particle i = inner[k]
    sum_{j, r_ij < re_lap} a_ij (P_i - P_j) = b_i,   a_ij = (2d/(lam n0_lap)) w(r_ij)/rho,
    b_i = gamma/dt^2 (n_i - n0_n)/n0_n
(the diagonal sums over every neighbour, surface ones included).  The student's A and b are
compared with a dense matrix built here, independently of the engine, by a plain double
loop over the particles (`dense_by_hand`), and with the oracle (the engine's
`mps.physics.pressure.assemble`); the self-check grades the oracle against the loop.
Tolerance: RTOL = 1e-9 of the largest entry (sums of at most ~30 terms; see grading_support).
"""
import math

import numpy as np
import pytest

import grading_support as gs
from grading_support import Mistake, expect_close

EXERCISE = "ex06_assemble"
#: edge cases and properties (symmetry, scaling, one particle, an empty system): they gate
#: nothing on their own (gradebook.grade_exercise: 10% of the points, scaled by the
#: share of the main tests, which check values on the main cases, passed)
EDGE = frozenset({
        "test_the_matrix_is_symmetric_and_diagonally_dominant",
        "test_source_scales_with_gamma_over_dt2_and_matrix_with_one_over_rho",
        "test_no_inner_particles",
        "test_a_lone_particle_beside_a_block",
})
L0 = 0.02
DT, RHO, BETA = 1e-3, 1000.0, 0.97
RE_N, RE_LAP = 2.1 * L0, 3.1 * L0
CALL = "assemble(pos, dt, rho, beta, re_n, n0_n, re_lap, n0_lap, lam, gamma)"


def asm(sub):
    return sub.function("ex06_assemble", "assemble")


def consts():
    R = gs.reference()
    return (R.reference_density(L0, RE_N), R.reference_density(L0, RE_LAP),
            R.reference_lambda(L0, RE_LAP))


def args(gamma=1.0, dt=DT, rho=RHO):
    n0_n, n0_lap, lam = consts()
    return (dt, rho, BETA, RE_N, n0_n, RE_LAP, n0_lap, lam, gamma)


WORDS = (f"dt = {DT} s, rho = {RHO:g} kg/m^3, beta = {BETA}, re_n = 2.1 l0, re_lap = 3.1 l0, "
         f"n0_n, n0_lap, lambda0 of Eqs. (4), (7)")


def dense_by_hand(pos, dt, rho, beta, re_n, n0_n, re_lap, n0_lap, lam, gamma=1.0):
    """The system written out with plain Python loops over every pair (no engine code):
    the independent reference of this exercise."""
    pts = [(float(x), float(y)) for x, y in pos]
    N = len(pts)

    def w(r, re):
        return re / r - 1.0 if 0.0 < r < re else 0.0

    dist = [[math.hypot(pts[j][0] - pts[i][0], pts[j][1] - pts[i][1]) for j in range(N)]
            for i in range(N)]
    n = [sum(w(dist[i][j], re_n) for j in range(N) if j != i) for i in range(N)]
    inner = [i for i in range(N) if not n[i] < beta * n0_n]
    col = {i: k for k, i in enumerate(inner)}
    A = np.zeros((len(inner), len(inner)))
    b = np.zeros(len(inner))
    for k, i in enumerate(inner):
        for j in range(N):
            if j != i:
                a = 2 * 2 / (lam * n0_lap) * w(dist[i][j], re_lap) / rho
                A[k, k] += a
                if j in col:
                    A[k, col[j]] -= a
        b[k] = gamma / dt ** 2 * (n[i] - n0_n) / n0_n
    return A, b, np.array(inner, dtype=int), np.array(n)


def unpack(got, inputs):
    if not isinstance(got, (tuple, list)) or len(got) != 3:
        raise gs.GradingFailure(f"{CALL} should return three things, (A, b, inner); it "
                                f"returned {type(got).__name__}.\n  input: {inputs}")
    return got


def mistakes_inner(n, beta_n0, expected_inner):
    """What a wrong free-surface test gives for ``inner``."""
    surface = np.flatnonzero(n < beta_n0)
    le = np.flatnonzero(~(n <= beta_n0))
    out = [Mistake("your inner particles are the ones with n_i < beta n0_n: the free-surface "
                   "test is inverted (surface: n_i < beta n0_n, no unknown there)",
                   test=lambda g: np.array_equal(g, surface) and len(surface) > 0)]
    if not np.array_equal(le, expected_inner):
        out.append(Mistake("a particle with n_i exactly beta n0_n is inner: the surface test "
                           "is n_i < beta n0_n (strictly), not n_i <= beta n0_n",
                           test=lambda g: np.array_equal(g, le)))
    return out


def check_system(sub, pos, a, inputs, *, hint_b=None, hint_A=None, expected=None,
                 compared_with="a dense matrix built by a plain loop over every pair "
                               "(tests/grading/test_ex06_assemble.py, dense_by_hand)"):
    """The student's (A, b, inner) against ``expected`` (default: `dense_by_hand`)."""
    R = gs.reference()
    eA, eb, einner, n = dense_by_hand(pos, *a) if expected is None else expected
    A, b, inner = unpack(asm(sub)(pos, *a), inputs)
    dt, rho, beta, re_n, n0_n, re_lap, n0_lap, lam, *rest = a
    gamma = rest[0] if rest else 1.0
    inner = gs.as_array(inner, what="inner (third returned array)", call=CALL,
                        inputs=inputs)
    if inner.shape != einner.shape or not np.array_equal(inner, einner):
        found = gs.diagnose(inner, einner, mistakes_inner(n, beta * n0_n, einner))
        raise gs.GradingFailure(
            f"{CALL} gave the wrong inner particles (third returned array).\n  input: {inputs}"
            f"\n  expected {len(einner)} inner particles, indices "
            f"{gs._fmt(einner[:12])}{' ...' if len(einner) > 12 else ''}"
            f"\n  got      {inner.size} values {gs._fmt(inner.ravel()[:12])}"
            f"{' ...' if inner.size > 12 else ''}"
            + (f"\n  diagnosis: {found}" if found else "") +
            "\n  possible causes: inner = the particles with n_i >= beta n0_n (n_i with re_n), "
            "in increasing index")

    def oracle_with(**change):
        kw = dict(dt=dt, rho=rho, beta=beta, re_n=re_n, n0_n=n0_n, re_lap=re_lap,
                  n0_lap=n0_lap, lam=lam, gamma=gamma)
        kw.update(change)
        return R.assemble(pos, **kw)
    laplacian_form = ("your values are -rho times the expected ones: that is Eq. (8) as "
                      "<lap P>_i = -gamma (rho/dt^2)(n_i - n0_n)/n0_n; the exercise asks for "
                      "it divided by -rho (the textbook's form, whose matrix is positive "
                      "definite): a_ij = (2d/(lam n0_lap)) w_ij / rho, b_i = +gamma/dt^2 ...")
    mb = [Mistake("the opposite sign: b_i = +gamma/dt^2 (n_i - n0_n)/n0_n, so compressed water "
                  "(n_i > n0_n) has b_i > 0", factor=-1.0),
          Mistake(laplacian_form, factor=-rho)]
    if gamma != 1.0:
        mb.append(Mistake("your b is what gamma = 1 gives: the relaxation coefficient gamma is "
                          "missing from the source term", oracle_with(gamma=1.0)[1]))
    expect_close(b, eb, call=CALL, what="the source b (second returned array)",
                 inputs=inputs, compared_with=compared_with, index_name="k", mistakes=mb,
                 hint=hint_b or "b_i = gamma/dt^2 (n_i - n0_n)/n0_n with n_i at re_n and n0_n "
                                "(the 2.1 l0 one), for the inner particles in inner's order")
    surface = n < beta * n0_n
    left_out = eA.copy()
    for k, i in enumerate(einner):      # the diagonal without the surface neighbours' a_ij
        d = pos[surface] - pos[i]
        r = np.hypot(d[:, 0], d[:, 1])
        left_out[k, k] -= np.sum(np.where(r < re_lap, re_lap / r - 1.0, 0.0)) * \
            4.0 / (lam * n0_lap) / rho
    mA = [Mistake("the diagonal of row i sums w over ALL its neighbours within re_lap, surface "
                  "ones too (they have P_j = 0 but still pull P_i down): yours leaves the "
                  "surface neighbours out", left_out),
          Mistake("the Laplacian's neighbours and weights were taken with re_n (the 2.1 l0 "
                  "radius): the Laplacian of Eq. (8) uses re_lap (3.1 l0), the radius its "
                  "n0_lap and lambda0 belong to", oracle_with(re_lap=re_n)[0]),
          Mistake("the factor 2d/(lambda0 n0) used n0_n (2.1 l0): use n0_lap, the 3.1 l0 one; "
                  "n0_n belongs in the source and the surface test", oracle_with(n0_lap=n0_n)[0]),
          Mistake(laplacian_form, factor=-rho),
          Mistake("your matrix is the negative of the expected one: A[k, k] = +sum_j a_ij, "
                  "A[k, l] = -a_ij (the textbook's form, positive definite)", factor=-1.0)]
    expect_close(A, eA, call=CALL, what="the matrix A (first returned array)", inputs=inputs,
                 compared_with=compared_with, index_name="row k", mistakes=mA,
                 hint=hint_A or "A[k, k] = sum over EVERY neighbour j within re_lap of a_ij, "
                                "A[k, l] = -a_ij for an inner neighbour j = inner[l], with "
                                "a_ij = (2d/(lam n0_lap)) w(r_ij)/rho")
    return np.asarray(A, float), np.asarray(b, float), inner


def block(seed):
    c = gs.jittered(8, 8, L0, seed, amp=0.1)
    # a guard on the test input, not on the student: no particle may sit so close to the
    # surface threshold that rounding (1e-15) could decide on which side it falls
    n = gs.reference().number_density(c.pos, RE_N)
    margin = np.min(np.abs(n / (BETA * consts()[0]) - 1.0))
    assert margin > 1e-6, f"test input {c.label} has n within {margin:.1e} of beta n0"
    return c


def squeezed():
    """A lattice squeezed to 0.98 l0: the inside is compressed (n > n0), so b > 0 there."""
    c = gs.lattice(9, 9, 0.98 * L0)
    c.label = "a perfect 9 x 9 square lattice squeezed to spacing 0.98 l0 (l0 = 0.02 m)"
    return c


@pytest.mark.parametrize("seed", [1, 2])
def test_matches_a_dense_loop_on_a_disordered_block(sub, seed):
    c = block(seed)
    check_system(sub, c.pos, args(gamma=0.2), f"{c.label}; {WORDS}; gamma = 0.2")


def test_matches_the_engine_on_a_squeezed_lattice(sub):
    c = squeezed()
    R = gs.reference()
    A, b, inner = R.assemble(c.pos, *args())
    check_system(sub, c.pos, args(), f"{c.label}; {WORDS}; gamma = 1",
                 expected=(A, b, inner, R.number_density(c.pos, RE_N)),
                 compared_with="the engine's assembly (mps.physics.pressure.assemble, through "
                               "mps.course.solutions)",
                 hint_b="compressed water (n > n0) must get a POSITIVE b: check the sign")


def test_the_matrix_is_symmetric_and_diagonally_dominant(sub):
    """A_kl = A_lk (a_ij = a_ji), A_kk > 0, A_kl <= 0, and every row sum is >= 0 (it is the
    part of the diagonal the surface neighbours bring): checked on your A alone."""
    c = block(3)
    A = unpack(asm(sub)(c.pos, *args()), c.label)[0]
    A = gs.as_array(A, what="the matrix A (first returned array)", call=CALL, inputs=c.label)
    scale = float(np.max(np.abs(A))) if A.size else 1.0
    wrong = []
    if A.ndim != 2 or A.shape[0] != A.shape[1] or not A.size:
        wrong.append(f"A should be a square (M, M) array with M > 0 here; its shape is {A.shape}")
    else:
        off = A - np.diag(np.diag(A))
        if not np.allclose(A, A.T, rtol=0, atol=1e-12 * scale):
            wrong.append("A is not symmetric: A[k, l] and A[l, k] both hold a_ij = a_ji")
        if not np.all(np.diag(A) > 0):
            wrong.append("a diagonal entry is <= 0: A[k, k] = +sum_j a_ij")
        if not np.all(off <= 0):
            wrong.append("an off-diagonal entry is > 0: A[k, l] = -a_ij")
        if not np.all(A.sum(axis=1) >= -1e-12 * scale):
            wrong.append("a row sum is < 0: the diagonal must hold a_ij of every neighbour")
    if wrong:
        raise gs.GradingFailure(f"{CALL}: " + "; ".join(wrong) + f".\n  input: {c.label}; "
                                f"{WORDS}")


def test_the_surface_test_is_strict(sub):
    """n_i < beta n0_n is strict: a particle with n_i exactly beta n0_n is inner.

    Particles on a line 0.5 m apart with re_n = 1 m: the end ones have n = w(0.5) = 1, the
    others n = 2 (w(1) = 0), exactly in floating point in any order of summation.  With
    beta = 0.5 and n0_n = 4 the threshold beta n0_n is exactly 2.
    """
    pos = np.column_stack([np.arange(8) * 0.5, np.zeros(8)])
    a = (1e-3, 1000.0, 0.5, 1.0, 4.0, 1.5, 5.0, 0.5)
    check_system(sub, pos, a, "8 particles on a line 0.5 m apart; dt = 1e-3, rho = 1000, "
                              "beta = 0.5, re_n = 1, n0_n = 4, re_lap = 1.5, n0_lap = 5, "
                              "lam = 0.5 (so that n_i = 2 = beta n0_n exactly for particles "
                              "1 to 6)")


def test_source_scales_with_gamma_over_dt2_and_matrix_with_one_over_rho(sub):
    c = block(5)
    f = asm(sub)
    A1, b1, _ = unpack(f(c.pos, *args()), c.label)
    A1 = gs.as_array(A1, what="A", call=CALL, inputs=c.label)
    b1 = gs.as_array(b1, what="b", call=CALL, inputs=c.label)
    A2, b2, _ = unpack(f(c.pos, *args(gamma=0.2, dt=2 * DT, rho=0.5 * RHO)), c.label)
    words = f"{c.label}; gamma = 0.2, rho = 500, dt = 2e-3 (instead of 1, 1000, 1e-3)"
    expect_close(b2, 0.2 / 4.0 * b1, call=CALL, what="b", inputs=words,
                 compared_with="your own b for gamma = 1, dt = 1e-3 times 0.2 / 2^2",
                 hint="b is proportional to gamma / dt^2 (and does not depend on rho)")
    expect_close(A2, 2.0 * A1, call=CALL, what="A", inputs=words,
                 compared_with="your own A for rho = 1000 times 2",
                 hint="A is proportional to 1/rho (and does not depend on dt or gamma)")


def test_no_inner_particles(sub):
    f = asm(sub)
    cases = [(np.array([[0.0, 0.0]]), "a single particle"),
             (np.array([[0.0, 0.0], [0.5 * L0, 0.0]]), "two particles 0.5 l0 apart"),
             (gs.lattice(4, 4, 2.5 * L0).pos, "a 4 x 4 lattice of spacing 2.5 l0 (every "
                                              "particle has n < beta n0_n)")]
    for pos, words in cases:
        A, b, inner = unpack(f(pos, *args()), words)
        shapes = [np.shape(A), np.shape(b), np.shape(inner)]
        if [tuple(s) for s in shapes] not in ([(0, 0), (0,), (0,)], [(0,), (0,), (0,)]):
            raise gs.GradingFailure(
                f"{CALL} should return an empty system for {words}: every particle is a "
                f"surface particle, so A has shape (0, 0), b and inner shape (0,); got shapes "
                f"{shapes}")


def test_a_lone_particle_beside_a_block(sub):
    c = block(6)
    pos = np.vstack([c.pos, [[3.0, 3.0]]])
    check_system(sub, pos, args(), f"{c.label}, plus one particle (the last) far away at "
                                   f"(3, 3) m",
                 hint_A="the lone particle has n = 0 < beta n0_n: a surface particle, no "
                        "unknown, and no neighbour of anyone")
