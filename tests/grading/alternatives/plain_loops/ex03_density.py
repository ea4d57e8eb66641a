"""Number density with a double loop (via this folder's helpers.neighbours)."""
import numpy as np

from ex01_weight import weight
from helpers import neighbours


def number_density(pos, re):
    n = []
    for i in range(len(pos)):
        n.append(sum(weight(r, re) for _, _, _, r in neighbours(pos, i, re)))
    return np.array(n, dtype=float)
