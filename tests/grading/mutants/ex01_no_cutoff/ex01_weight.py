"""MUTANT ex01_no_cutoff: re/r - 1 everywhere: no cutoff, negative beyond re.

A deliberately wrong ex01_weight.py; every other module of this folder is correct.
"""
import numpy as np


def weight(r, re):
    r = np.asarray(r, dtype=float)
    with np.errstate(divide="ignore"):
        return re / r - 1.0
