"""Helper: the neighbour pairs of a cloud (this student's own module)."""
import numpy as np


def neighbours(pos, re):
    """Pairs (i, j) closer than re, with their distances."""
    pos = np.asarray(pos, dtype=float)
    i, j = np.triu_indices(len(pos), k=1)          # each pair once
    r = np.hypot(*(pos[j] - pos[i]).T)
    keep = r < re
    return i[keep], j[keep], r[keep]
