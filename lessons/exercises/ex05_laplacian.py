"""Exercise 5 (lesson 05): the Laplacian model, Eq. (6).

Check your work with:  pytest tests/grading --student=lessons/exercises
"""
import numpy as np


def laplacian(pos, phi, re, n0, lam):
    """Eq. (6): the MPS Laplacian of phi at every particle,

        <lap phi>_i = (2d / (lam n0)) sum over j != i of (phi_j - phi_i) w(|r_j - r_i|)

    with d = 2 and the weight of Eq. (5) (only r_ij < re counts).

    Parameters
    ----------
    pos : (N, 2) array of positions [m]
    phi : (N,) array (a scalar field) or (N, 2) array (a vector field such as the
        velocity: then each component is treated as a scalar field)
    re : float, the influence radius [m] (3.1 l0)
    n0 : float, Eq. (4) for this re
    lam : float, lambda0 of Eq. (7) for this re [m^2]

    Returns
    -------
    An array of the same shape as ``phi``.
    """
    raise NotImplementedError("Exercise 5: write the Laplacian model of Eq. (6)")
