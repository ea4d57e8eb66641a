"""Exercise 1 (lesson 02): the weight function, Eq. (5).

Check your work with:  pytest tests/grading --student=lessons/exercises
"""
import numpy as np


def weight(r, re):
    """Eq. (5): the weight function of MPS.

        w(r) = re/r - 1   for r < re
        w(r) = 0          for r >= re

    Parameters
    ----------
    r : float or numpy array of distances [m], every entry > 0
    re : float, the influence radius [m] (2.1 l0 or 3.1 l0)

    Returns
    -------
    An array of the same shape as ``r`` (a float for a float ``r``), computed entry by entry.
    Use numpy operations (for example ``np.where``), not ``if r < re:``, so that whole
    arrays work.  Note that w(re) = re/re - 1 = 0: the weight falls continuously to 0.
    """
    raise NotImplementedError("Exercise 1: write the weight function of Eq. (5)")
