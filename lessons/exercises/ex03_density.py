"""Exercise 3 (lesson 03): the particle number density.

Every particle is fluid and every pair may be used: for N particles you may simply look
at all N x N pairs (leave out j = i).  You may use your weight() from ex01_weight.

Check your work with:  pytest tests/grading --student=lessons/exercises
"""
import numpy as np


def number_density(pos, re):
    """n_i = sum over j != i of w(|r_j - r_i|), with the weight of Eq. (5).

    The same sum as Eq. (4), but at the particles' actual positions.

    Parameters
    ----------
    pos : (N, 2) array of positions [m]; no two particles share a point
    re : float, the influence radius [m] (2.1 l0)

    Returns
    -------
    n, a (N,) array.  Particles at exactly re or farther count 0 (w(re) = 0); the
    particle itself is not counted (its r = 0 would divide by zero).
    """
    raise NotImplementedError("Exercise 3: write the particle number density")
