"""Eq. (6) with loops; a vector field is done one component at a time."""
import numpy as np

from ex01_weight import weight
from helpers import neighbours


def _scalar(pos, phi, re, n0, lam):
    out = []
    for i in range(len(pos)):
        s = 0.0
        for j, _, _, r in neighbours(pos, i, re):
            s += (phi[j] - phi[i]) * weight(r, re)
        out.append(4.0 / (lam * n0) * s)
    return out


def laplacian(pos, phi, re, n0, lam):
    phi = np.asarray(phi, dtype=float)
    if phi.ndim == 1:
        return np.array(_scalar(pos, [float(v) for v in phi], re, n0, lam))
    cols = [_scalar(pos, [float(v) for v in phi[:, k]], re, n0, lam)
            for k in range(phi.shape[1])]
    return np.array(cols).T.reshape(phi.shape)
