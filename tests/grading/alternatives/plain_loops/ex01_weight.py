"""Eq. (5) with a loop over the entries (correct, deliberately unvectorised)."""
import numpy as np


def _w(r, re):
    return re / r - 1.0 if r < re else 0.0


def weight(r, re):
    a = np.asarray(r, dtype=float)
    if a.ndim == 0:
        return _w(float(a), re)
    out = np.empty(a.shape)
    for idx in np.ndindex(a.shape):
        out[idx] = _w(float(a[idx]), re)
    return out
