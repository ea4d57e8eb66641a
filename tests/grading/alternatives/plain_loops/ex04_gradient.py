"""Eq. (3) with loops."""
import numpy as np

from ex01_weight import weight
from helpers import neighbours


def gradient(pos, phi, re, n0):
    out = []
    for i in range(len(pos)):
        gx = gy = 0.0
        for j, dx, dy, r in neighbours(pos, i, re):
            f = (float(phi[j]) - float(phi[i])) / (r * r) * weight(r, re)
            gx += f * dx
            gy += f * dy
        out.append([2.0 / n0 * gx, 2.0 / n0 * gy])
    return np.array(out, dtype=float).reshape(len(pos), 2)
