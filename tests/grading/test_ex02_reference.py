"""Exercise 2: the lattice constants n0 (Eq. (4)) and lambda0 (Eq. (7)) on a square lattice."""
import math

import numpy as np
import pytest

import grading_support as gs
import mistakes as M
from grading_support import Mistake, expect_close

EXERCISE = "ex02_reference"
#: edge cases and properties (symmetry, scaling, one particle, an empty system): they gate
#: nothing on their own (gradebook.grade_exercise: 10% of the points, scaled by the
#: share of the main tests, which check values on the main cases, passed)
EDGE = frozenset({
        "test_scaling_with_l0",
})
RTOL = 1e-12   # at most ~50 terms in a different order: rounding ~1e-14


def f(sub, name):
    return sub.function("ex02_reference", name)


def _hand_1p5():
    """re = 1.5 l0: the 4 side neighbours (r = l0, w = 0.5) and the 4 diagonal ones
    (r = sqrt(2) l0, w = 1.5/sqrt(2) - 1); nothing else is closer than 1.5 l0."""
    wd = 1.5 / math.sqrt(2.0) - 1.0
    n0 = 4 * 0.5 + 4 * wd
    lam = (4 * 1.0 * 0.5 + 4 * 2.0 * wd) / n0     # in units of l0^2
    return n0, lam


def test_n0_by_hand_for_re_1p5_l0(sub):
    l0 = 0.02
    got = f(sub, "reference_density")(l0, 1.5 * l0)
    n0, _ = _hand_1p5()
    expect_close(got, n0, call="reference_density(l0, re)", what="n0",
                 inputs="l0 = 0.02 m, re = 1.5 l0 (only the 8 nearest lattice neighbours count)",
                 rtol=RTOL, compared_with="4 x 0.5 + 4 x (1.5/sqrt 2 - 1), worked out by hand",
                 hint="sum w over the lattice neighbours, leaving out the particle itself")


def lambda_mistakes(l0, re):
    n0 = gs.reference().reference_density(l0, re)
    return [Mistake(f"your lambda0 is n0 = {n0:.6g} times too large: divide sum r^2 w by "
                    f"n0 = sum w (Eq. (7) is a weighted mean of r^2)", factor=n0),
            Mistake("your lambda0 is sum |r| w / sum w: Eq. (7) takes the SQUARED distance "
                    "|r_ij|^2", M.lambda_with_r_not_r2(l0, re)),
            Mistake("your lambda0 is the mean over a fixed 5 x 5 patch of the lattice: it "
                    "misses the neighbours farther than 2 l0 (make the lattice reach re)",
                    M.lambda_on_a_5x5_patch(l0, re))]


def test_lambda_by_hand_for_re_1p5_l0(sub):
    l0 = 0.02
    got = f(sub, "reference_lambda")(l0, 1.5 * l0)
    _, lam = _hand_1p5()
    expect_close(got, lam * l0 ** 2, mistakes=lambda_mistakes(l0, 1.5 * l0),
                 call="reference_lambda(l0, re)", what="lambda0",
                 inputs="l0 = 0.02 m, re = 1.5 l0", rtol=RTOL,
                 compared_with="(4 l0^2 x 0.5 + 4 x 2 l0^2 x w(sqrt 2 l0)) / n0, by hand",
                 hint="lambda0 = sum(r^2 w) / sum(w): squared distances, divided by n0")


@pytest.mark.parametrize("ratio", [2.1, 3.1, 4.5])
@pytest.mark.parametrize("l0", [0.02, 1.0])
def test_n0_matches_reference(sub, l0, ratio):
    got = f(sub, "reference_density")(l0, ratio * l0)
    small = Mistake("your n0 is the sum over a fixed 5 x 5 patch of the lattice: it misses "
                    "the neighbours farther than 2 l0 (make the lattice reach re)",
                    M.n0_on_a_5x5_patch(l0, ratio * l0))
    expect_close(got, gs.reference().reference_density(l0, ratio * l0), mistakes=[small],
                 call="reference_density(l0, re)", what="n0", rtol=RTOL,
                 inputs=f"l0 = {l0} m, re = {ratio} l0",
                 hint="is your lattice large enough? it must reach every neighbour closer "
                      "than re (for re = 3.1 l0 that includes (3, 0) l0 at r = 3 l0)")


@pytest.mark.parametrize("ratio", [2.1, 3.1, 4.5])
@pytest.mark.parametrize("l0", [0.02, 1.0])
def test_lambda_matches_reference(sub, l0, ratio):
    got = f(sub, "reference_lambda")(l0, ratio * l0)
    expect_close(got, gs.reference().reference_lambda(l0, ratio * l0),
                 mistakes=lambda_mistakes(l0, ratio * l0),
                 call="reference_lambda(l0, re)", what="lambda0", rtol=RTOL,
                 inputs=f"l0 = {l0} m, re = {ratio} l0",
                 hint="lambda0 = sum |r_ij|^2 w(r_ij) / sum w(r_ij) (units m^2)")


def test_scaling_with_l0(sub):
    """With re = 3.1 l0, n0 does not depend on l0 and lambda0 grows as l0^2."""
    n0f, lamf = f(sub, "reference_density"), f(sub, "reference_lambda")
    a_n, a_l = n0f(1.0, 3.1), lamf(1.0, 3.1)
    expect_close(n0f(0.02, 3.1 * 0.02), a_n, call="reference_density(0.02, 3.1 * 0.02)",
                 what="n0", inputs="l0 = 0.02 m against l0 = 1 m, both with re = 3.1 l0",
                 rtol=RTOL, compared_with="your reference_density(1, 3.1): n0 is a pure number")
    expect_close(lamf(0.02, 3.1 * 0.02), a_l * 0.02 ** 2,
                 call="reference_lambda(0.02, 3.1 * 0.02)", what="lambda0", rtol=RTOL,
                 inputs="l0 = 0.02 m against l0 = 1 m, both with re = 3.1 l0",
                 compared_with="your reference_lambda(1, 3.1) times 0.02^2: lambda0 is an "
                               "area")
