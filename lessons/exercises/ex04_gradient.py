"""Exercise 4 (lesson 04): the gradient model, Eq. (3).

Check your work with:  pytest tests/grading --student=lessons/exercises
"""
import numpy as np


def gradient(pos, phi, re, n0):
    """Eq. (3): the MPS gradient of a scalar field phi at every particle,

        <grad phi>_i = (d/n0) sum over j != i of (phi_j - phi_i) / |r_j - r_i|^2
                                                  * (r_j - r_i) * w(|r_j - r_i|)

    with d = 2 (two dimensions) and the weight of Eq. (5) (only r_ij < re counts).

    Parameters
    ----------
    pos : (N, 2) array of positions [m]
    phi : (N,) array, the field's value at each particle
    re : float, the influence radius [m] (2.1 l0)
    n0 : float, the reference number density of Eq. (4) for this re

    Returns
    -------
    A (N, 2) array: row i is the vector <grad phi>_i.
    (The pressure form with the minimum pressure P-hat is exercise 9, not this one.)
    """
    raise NotImplementedError("Exercise 4: write the gradient model of Eq. (3)")
