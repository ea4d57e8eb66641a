"""ex01_weight: a correct solution over all N x N pairs with numpy."""
import numpy as np


def weight(r, re):
    r = np.asarray(r, dtype=float)
    with np.errstate(divide="ignore"):
        return np.where(r < re, re / r - 1.0, 0.0)
