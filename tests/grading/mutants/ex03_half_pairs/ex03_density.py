"""MUTANT ex03_half_pairs: each pair counted for one particle only (its own helpers.py gives i < j pairs).

A deliberately wrong ex03_density.py; every other module of this folder is correct.
"""
import numpy as np

from helpers import neighbours


def number_density(pos, re):
    i, j, r = neighbours(pos, re)
    return np.bincount(i, weights=re / r - 1.0, minlength=len(pos))
