"""Eq. (8) assembled with loops and solved by my own Gaussian elimination
(partial pivoting), without numpy.linalg."""
import numpy as np

from ex01_weight import weight
from ex03_density import number_density
from helpers import neighbours


def _solve(a, b):
    m = len(b)
    a = [row[:] + [b[k]] for k, row in enumerate(a)]
    for col in range(m):
        piv = max(range(col, m), key=lambda k: abs(a[k][col]))
        a[col], a[piv] = a[piv], a[col]
        for k in range(col + 1, m):
            f = a[k][col] / a[col][col]
            if f != 0.0:
                for c in range(col, m + 1):
                    a[k][c] -= f * a[col][c]
    x = [0.0] * m
    for k in range(m - 1, -1, -1):
        s = a[k][m] - sum(a[k][c] * x[c] for c in range(k + 1, m))
        x[k] = s / a[k][k]
    return x


def pressure(pos, dt, rho, beta, re_n, n0_n, re_lap, n0_lap, lam, gamma=1.0):
    n = [float(v) for v in number_density(pos, re_n)]
    inner = [i for i in range(len(pos)) if not n[i] < beta * n0_n]
    row_of = {i: k for k, i in enumerate(inner)}
    coef = 4.0 / (lam * n0_lap)
    a = [[0.0] * len(inner) for _ in inner]
    b = [0.0] * len(inner)
    for k, i in enumerate(inner):
        for j, _, _, r in neighbours(pos, i, re_lap):
            c = coef * weight(r, re_lap)
            a[k][k] -= c
            if j in row_of:
                a[k][row_of[j]] += c
        b[k] = -gamma * rho / (dt * dt) * (n[i] - n0_n) / n0_n
    x = _solve(a, b) if inner else []
    p = [0.0] * len(pos)
    for k, i in enumerate(inner):
        p[i] = x[k]
    return np.array(p)
