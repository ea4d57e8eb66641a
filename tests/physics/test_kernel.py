"""Eq. (5) the weight, Eqs. (4) and (7) on a lattice, against the textbook's values."""
import math

import numpy as np
import pytest

from mps.physics.kernel import weight, reference_density, reference_lambda


def test_weight_values():
    # w(r) = re/r - 1 inside, 0 at and beyond re (exact arithmetic on these inputs)
    assert weight(1.0, 2.0) == 1.0
    assert weight(0.5, 2.0) == 3.0
    assert weight(2.0, 2.0) == 0.0          # r = re is outside (strict inequality)
    assert weight(3.0, 2.0) == 0.0
    np.testing.assert_array_equal(weight(np.array([0.25, 1.0, 2.1]), 2.1),
                                  [2.1 / 0.25 - 1.0, 1.1, 0.0])


@pytest.mark.parametrize("l0", [1.0, 0.025, 0.004])
def test_textbook_lattice_constants(l0):
    # values printed by the textbook program (10 significant digits)
    assert reference_density(l0, 2.1 * l0) == pytest.approx(6.5396969620, abs=5e-11)
    assert reference_density(l0, 3.1 * l0) == pytest.approx(18.9764166318, abs=5e-11)
    assert reference_lambda(l0, 3.1 * l0) / l0 ** 2 == pytest.approx(2.4484722940, abs=5e-11)


def test_n0_by_hand_for_re_2_1():
    # within 2.1 l0 a square lattice has 4 neighbours at l0, 4 at sqrt(2) l0, 4 at 2 l0
    expected = 4 * (2.1 - 1) + 4 * (2.1 / math.sqrt(2) - 1) + 4 * (2.1 / 2 - 1)
    assert reference_density(1.0, 2.1) == pytest.approx(expected, rel=1e-15)
