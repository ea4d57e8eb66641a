"""MUTANT ex01_squared: (re/r - 1)^2: a different weight function.

A deliberately wrong ex01_weight.py; every other module of this folder is correct.
"""
import numpy as np


def weight(r, re):
    r = np.asarray(r, dtype=float)
    with np.errstate(divide="ignore"):
        return np.where(r < re, (re / r - 1.0) ** 2, 0.0)
