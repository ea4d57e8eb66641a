"""Helper of this student's own: the neighbours of one particle, with plain Python.

(Another graded folder, mutants/ex03_half_pairs, also has a helpers.py with a function
`neighbours` of a different meaning: grading both in one run checks that each folder
gets its own.)
"""
import math


def neighbours(pos, i, re):
    """List of (j, dx, dy, r) for every j != i with r = |r_j - r_i| < re."""
    xi, yi = float(pos[i][0]), float(pos[i][1])
    out = []
    for j in range(len(pos)):
        if j == i:
            continue
        dx = float(pos[j][0]) - xi
        dy = float(pos[j][1]) - yi
        r = math.sqrt(dx * dx + dy * dy)
        if r < re:
            out.append((j, dx, dy, r))
    return out


def to_lists(a):
    """A numpy array or nested sequence as nested Python lists of floats."""
    return [[float(v) for v in row] for row in a]
