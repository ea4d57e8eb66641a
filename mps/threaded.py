"""The numba path on several threads (``NumbaBackend(threads=K)``, opt-in): the same
kernels as `mps.fast`, run on K chunks of particles at once.

Why chunks of equal *work*, not equal length.  The scenes number their fluid first (on
the weir at l0 = 0.02 m, particles 0-1534 of 3721 are water), and a fluid row costs far
more than a wall row (dummies have no row at all).  An index range cut into equal halves,
which is what ``prange`` does by default, gave one thread nearly all the work: measured on
the viscosity kernel mid-surge, two threads took 0.213 ms against 0.212 serial.  Cut where
the candidate count reaches half, they took 0.115 ms (1.85x).  `balanced_bounds` makes
those cuts, once per candidate-list rebuild.

Every row kernel here computes each row exactly as its serial twin (`mps.fast._visc_rows`,
`_collision_rows`, `_density_rows` do the work in both), so the results do not depend on
the thread count: the tests hold them bitwise equal.  The pressure solve on threads is in
`mps.twolevel` (`solve_twolevel` with ``blocks``, the row blocks of `x_cuts` and
`mps.fast._block_order`).

Opt-in, because on a 2-core machine shared with other work (a browser, a notebook kernel,
another run) a parallel region waits for its slowest thread: a thread that the system
has descheduled stalls the whole step.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .fast import _visc_rows, _collision_rows, _density_rows
from .pressure import INNER
from .scene import FLUID


@njit(cache=True, error_model="numpy")
def balanced_bounds(coff, kind, fluid_only, out):
    """Cut particles 0..n-1 into ``len(out) - 1`` index ranges of about equal work: the
    candidate count of a row (``coff``, CSR offsets), counted only for fluid rows if
    ``fluid_only``.  Writes the range bounds to ``out`` (out[0] = 0, out[-1] = n)."""
    n = kind.shape[0]
    nc = out.shape[0] - 1
    total = 0
    for i in range(n):
        if kind[i] == FLUID or not fluid_only:
            total += coff[i + 1] - coff[i]
    out[0] = 0
    c = 1
    acc = 0
    for i in range(n):
        if c < nc and acc * nc >= total * c:
            out[c] = i
            c += 1
        if kind[i] == FLUID or not fluid_only:
            acc += coff[i + 1] - coff[i]
    while c <= nc:
        out[c] = n
        c += 1


@njit(parallel=True, cache=True, error_model="numpy")
def visc_predict(bounds, pos, vel, kind, awake, coff, cand, re, coef, gx, gy, dt, pos_out,
                 vel_out):
    """`mps.fast._visc_predict` (stages 1-2) on one thread per range of ``bounds``."""
    for c in prange(bounds.shape[0] - 1):
        _visc_rows(bounds[c], bounds[c + 1], pos, vel, kind, awake, coff, cand, re, coef,
                   gx, gy, dt, pos_out, vel_out)


@njit(parallel=True, cache=True, error_model="numpy")
def collision(bounds, pos, vel, kind, awake, coff, cand, dcol, e, dt, pos_out, vel_out):
    """`mps.fast._collision` (stage 3) on one thread per range of ``bounds``."""
    for c in prange(bounds.shape[0] - 1):
        _collision_rows(bounds[c], bounds[c + 1], pos, vel, kind, awake, coff, cand, dcol,
                        e, dt, pos_out, vel_out)


@njit(parallel=True, cache=True, error_model="numpy")
def neighbours_density(bounds, pos, vel, kind, awake, coff, cand, radius, re_n, n0, beta,
                       mixed, gamma, mw, dt, off, offn, nbr, inv, tmpj, tmpd, n_out, bc,
                       b_all, ends):
    """`mps.fast._neighbours_density` (stages 4-6) on one thread per range of ``bounds``.

    Range c writes its neighbours from ``coff[bounds[c]]`` on (a row has no more
    neighbours than candidates, so the ranges cannot overlap), with its own part of the
    scratch ``tmpj``/``tmpd`` (each part must hold the widest candidate row); the ranges
    are then moved down to close the gaps, which gives the serial kernel's ``off``,
    ``offn``, ``nbr`` and ``inv`` exactly.  ``ends`` (length nc) is scratch."""
    nc = bounds.shape[0] - 1
    w = tmpj.shape[0] // nc
    counts = np.zeros((nc, 3), np.int64)
    for c in prange(nc):
        lo = bounds[c]
        kn, ns, ni, nfi = _density_rows(lo, bounds[c + 1], coff[lo], pos, vel, kind, awake,
                                        coff, cand, radius, re_n, n0, beta, mixed, gamma,
                                        mw, dt, off, offn, nbr, inv, tmpj[c * w:(c + 1) * w],
                                        tmpd[c * w:(c + 1) * w], n_out, bc, b_all)
        ends[c] = kn
        counts[c, 0] = ns
        counts[c, 1] = ni
        counts[c, 2] = nfi
    off[0] = 0
    top = ends[0]
    for c in range(1, nc):
        lo, hi = bounds[c], bounds[c + 1]
        start = coff[lo]
        shift = start - top
        if shift > 0:
            for q in range(start, ends[c]):
                nbr[q - shift] = nbr[q]
                inv[q - shift] = inv[q]
            for i in range(lo, hi):
                off[i + 1] -= shift
                offn[i] -= shift
        top = ends[c] - shift
    return counts[:, 0].sum(), counts[:, 1].sum(), counts[:, 2].sum()


@njit(cache=True, error_model="numpy")
def x_cuts(bc, pos, off, xmin, xmax, hist, cuts):
    """Cuts in x that split the inner rows into ``len(cuts) + 1`` groups of about equal
    work (1 + neighbour count of a row), for `mps.fast._block_order`: the quantiles of a
    histogram of the rows' x in ``len(hist)`` bins over [xmin, xmax]."""
    nb = hist.shape[0]
    h = (xmax - xmin) / nb
    for k in range(nb):
        hist[k] = 0.0
    total = 0.0
    for i in range(bc.shape[0]):
        if bc[i] == INNER:
            k = int((pos[i, 0] - xmin) / h) if np.isfinite(pos[i, 0]) else 0
            k = min(max(k, 0), nb - 1)
            w = 1.0 + (off[i + 1] - off[i])
            hist[k] += w
            total += w
    K = cuts.shape[0] + 1
    c = 1
    acc = 0.0
    for k in range(nb):
        acc += hist[k]
        while c < K and acc * K >= total * c:
            cuts[c - 1] = xmin + (k + 1) * h
            c += 1
    while c < K:
        cuts[c - 1] = xmax
        c += 1
