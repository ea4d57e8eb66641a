"""Exercise 1: the weight function, Eq. (5): w(r) = re/r - 1 for r < re, 0 otherwise."""
import numpy as np
import pytest

import grading_support as gs
import mistakes as M
from grading_support import GradingFailure, Mistake, expect_close

EXERCISE = "ex01_weight"
#: edge cases and properties (symmetry, scaling, one particle, an empty system): they gate
#: nothing on their own (gradebook.grade_exercise: 10% of the points, scaled by the
#: share of the main tests, which check values on the main cases, passed)
EDGE = frozenset({
        "test_zero_at_and_beyond_re",
        "test_a_single_number",
        "test_depends_only_on_r_over_re",
})
RE = 0.042   # 2.1 l0 for l0 = 0.02 m, the paper's particle size


def weight(sub):
    return sub.function("ex01_weight", "weight")


def mistakes(r, re):
    """What the common mistakes give at the distances r."""
    return [Mistake("w = re/r - 1 also for r >= re: the cutoff (w = 0 for r >= re) is "
                    "missing", M.weight_without_cutoff(r, re)),
            Mistake("w = re/r: the '- 1' of Eq. (5) is missing", M.weight_without_minus_one(r, re)),
            Mistake("w = (re/r - 1)^2: Eq. (5) has no square", M.weight_squared(r, re))]


def test_values_you_can_check_by_hand(sub):
    """At r = re/2 the weight is 2 - 1 = 1, at r = re/4 it is 3, at r = re/10 it is 9."""
    r = RE * np.array([0.5, 0.25, 0.1])
    got = weight(sub)(r, RE)
    expect_close(got, [1.0, 3.0, 9.0], call="weight(r, re)", what="w(r)",
                 inputs=f"r = re/2, re/4, re/10 with re = {RE} m", index_name="entry",
                 compared_with="re/r - 1 worked out by hand: 1, 3 and 9", mistakes=mistakes(r, RE),
                 hint="w(r) = re/r - 1 inside the radius (not r/re - 1, not re/r, no square)")


def test_zero_at_and_beyond_re(sub):
    """r = re exactly gives 0 (re/re - 1 = 0 and the cutoff agree); beyond re it is 0."""
    r = RE * np.array([1.0, 1.000001, 1.5, 3.0, 100.0])
    got = weight(sub)(r, RE)
    expect_close(got, np.zeros(5), call="weight(r, re)", what="w(r)",
                 inputs=f"r = re, 1.000001 re, 1.5 re, 3 re, 100 re with re = {RE} m",
                 index_name="entry", scale=1.0, rtol=1e-12,
                 compared_with="0: a particle at or beyond re does not count",
                 mistakes=mistakes(r, RE),
                 hint="the cutoff is missing (re/r - 1 is negative beyond re)")


@pytest.mark.parametrize("seed", [0, 1])
def test_matches_reference_on_random_distances(sub, seed):
    r = np.random.default_rng(seed).uniform(0.05 * RE, 2.0 * RE, 50)
    got = weight(sub)(r, RE)
    expect_close(got, gs.reference().weight(r, RE), call="weight(r, re)", what="w(r)",
                 inputs=f"50 random distances between 0.05 re and 2 re (seed {seed}), "
                        f"re = {RE} m", index_name="entry", mistakes=mistakes(r, RE))


def test_elementwise_on_a_2d_array(sub):
    """Eq. (5) works entry by entry: a (3, 4) array of distances gives a (3, 4) array."""
    r = RE * np.linspace(0.2, 1.4, 12).reshape(3, 4)
    got = weight(sub)(r, RE)
    expect_close(got, gs.reference().weight(r, RE), call="weight(r, re)", what="w(r)",
                 inputs="a (3, 4) array of distances from 0.2 re to 1.4 re",
                 index_name="row", hint="use numpy operations (np.where) rather than "
                 "`if r < re:` so that it works on whole arrays")


def test_a_single_number(sub):
    got = weight(sub)(0.5 * RE, RE)
    arr = gs.as_array(got, what="w(r)", call="weight(r, re)", inputs="r = re/2 (a float)")
    if arr.size != 1:
        raise GradingFailure(f"weight(re/2, re) should give one number, got shape {arr.shape}")
    expect_close(arr.reshape(()), 1.0, call="weight(r, re)", what="w(r)",
                 inputs=f"r = re/2 given as a plain float, re = {RE}",
                 compared_with="re/(re/2) - 1 = 1")


def test_depends_only_on_r_over_re(sub):
    """w(r) = re/r - 1 depends on r/re only: w(k r, k re) = w(r, re) for any k > 0."""
    r = np.array([0.3, 0.6, 0.95, 1.2])
    f = weight(sub)
    a = gs.as_array(f(r, 1.0), what="w(r)", call="weight(r, re)", shape=(4,),
                    inputs="r = 0.3, 0.6, 0.95, 1.2, re = 1")
    for k in (0.02, 7.0):
        expect_close(f(k * r, k * 1.0), a, call="weight(k r, k re)", what="w(r)",
                     inputs=f"the same distances scaled by k = {k}", index_name="entry",
                     compared_with="your own weight(r, re) before scaling (w depends on r/re "
                                   "only)")
