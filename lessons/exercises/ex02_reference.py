"""Exercise 2 (lesson 03): the reference number density n0, Eq. (4), and lambda0, Eq. (7).

Both are computed once, on a perfect square lattice of spacing l0: put one particle at
the origin and the others at (ix l0, iy l0) for integers ix, iy, (ix, iy) != (0, 0).
Make the lattice big enough to hold every neighbour closer than re (re may be 3.1 l0 or
larger: take |ix|, |iy| up to ceil(re/l0)).  You may use your weight() from ex01_weight:

    from ex01_weight import weight

Check your work with:  pytest tests/grading --student=lessons/exercises
"""
import numpy as np


def reference_density(l0, re):
    """Eq. (4): n0 = sum over j != i of w(|r_j0 - r_i0|) on the square lattice.

    Parameters
    ----------
    l0 : float, the lattice spacing (particle size) [m]
    re : float, the influence radius [m]

    Returns
    -------
    n0, a float (a pure number: for re = 2.1 l0 it does not depend on l0).
    The particle itself (r = 0) is not part of the sum.
    """
    raise NotImplementedError("Exercise 2: write n0 of Eq. (4)")


def reference_lambda(l0, re):
    """Eq. (7): lambda0 = sum |r_ij|^2 w(r_ij) / sum w(r_ij) over the same lattice.

    Parameters
    ----------
    l0 : float, the lattice spacing [m]
    re : float, the influence radius [m] (the Laplacian's, 3.1 l0)

    Returns
    -------
    lambda0, a float [m^2]: the weighted mean of the squared neighbour distance.
    """
    raise NotImplementedError("Exercise 2: write lambda0 of Eq. (7)")
