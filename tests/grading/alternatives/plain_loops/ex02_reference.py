"""Eqs. (4) and (7) by walking the lattice with two loops."""
import math

from ex01_weight import weight


def _terms(l0, re):
    m = int(math.ceil(re / l0))
    for ix in range(-m, m + 1):
        for iy in range(-m, m + 1):
            if ix == 0 and iy == 0:
                continue
            r = l0 * math.sqrt(ix * ix + iy * iy)
            yield r, weight(r, re)


def reference_density(l0, re):
    return sum(w for _, w in _terms(l0, re))


def reference_lambda(l0, re):
    num = sum(r * r * w for r, w in _terms(l0, re))
    return num / reference_density(l0, re)
