"""The coarse level of the two-level pressure solver (`mps.fast.solvers.pcg_two_level`):
an addition beyond the paper, which makes Eq. (8) faster to solve on fine resolutions, not
different.

It works on the scaled system of `mps.fast.sparse`: A~ = D^-1/2 A D^-1/2 = I - V, with V =
L + U split into its strictly lower (L) and upper (U = L^T) parts.

- **Aggregates** (`aggregate`).  The rows' positions are binned in square cells of side
  H = c l0 (`mps.fast.solvers.CELLS`); each non-empty cell is one aggregate.  Z is the
  m x mc 0/1 matrix with Z[k, I] = 1 when row k lies in cell I.  Cells are numbered column
  by column (x-major, y-minor), so for a long thin scene (the weir: 10 m x 0.6 m) the
  coarse matrix is banded with a bandwidth of about (cells per column) x (reach in cells).
- **Y = L Z** (`restrict_lower`): row k of L with its entries summed per aggregate, 3-6
  entries a row instead of about 12.  It is all the coarse level needs (restriction,
  prolongation and E); `transpose_lz` stores Y^T too, so that Y^T r is a gather
  (`restrict`).
- **Coarse matrix.**  E = Z^T A~ Z = Z^T Z - Z^T Y - Y^T Z (E[I, J] = sum of A~[k, j] over
  k in I, j in J), stored as an envelope (profile: row I from its first nonzero column to
  the diagonal, `coarse_profile`) and factored E = G G^T by envelope Cholesky
  (`coarse_factor`; the factor has no nonzero outside the envelope), O(sum of squared row
  lengths); `coarse_solve` solves with G.  E is symmetric positive definite whenever A~ is
  (Z has full column rank); a pivot that is not clearly positive makes the solver fall
  back to `mps.fast.solvers.pcg_sgs`.
- **Preconditioner: the symmetric two-grid cycle** for A~ z = r from z = 0: forward
  Gauss-Seidel sweep, coarse correction z += Z E^-1 Z^T (r - A~ z), backward Gauss-Seidel
  sweep.  Its error propagator (I - (I-U)^-1 A~)(I - Z E^-1 Z^T A~)(I - (I-L)^-1 A~) is a
  contraction in the A~-norm, so the cycle is a symmetric positive definite preconditioner
  B.  With K = I - L, (I-L) y1 = r gives r - A~ y1 = U y1 and Z^T U y1 = Y^T y1, and the
  cycle collapses to (`two_grid` does it the long way, in sweeps; the tests hold the two
  equal)
      B = K^-T H K^-1,   H = I + Y E^-1 Y^T,
  i.e. symmetric Gauss-Seidel (K^-T K^-1) with a rank-mc correction in the middle.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from mps.fast.neighbors import grid_box


@njit(cache=True, error_model="numpy")
def aggregate(m, xy, h, agg, cellkey):
    """Bin the m rows' positions ``xy`` in square cells of side ``h``; number the non-empty
    cells 0..mc-1 column by column (x-major, y-minor).  Writes ``agg[k]`` = cell of row k;
    ``cellkey`` (length m) is scratch.  Returns mc."""
    if m == 0:
        return 0
    finite = np.empty(m, np.bool_)
    for k in range(m):
        finite[k] = np.isfinite(xy[k, 0]) and np.isfinite(xy[k, 1])
    xmin, ymin, ncx, ncy = grid_box(xy, finite, h)
    for k in range(m):
        if finite[k]:
            cx = min(int((xy[k, 0] - xmin) / h), ncx - 1)
            cy = min(int((xy[k, 1] - ymin) / h), ncy - 1)
        else:
            cx = cy = 0     # a run gone unstable: any aggregate will do (the solve fails)
        cellkey[k] = cx * ncy + cy
    ncell = ncx * ncy
    mc = 0
    if ncell <= 8 * m + 4096:
        # dense cell table: mark, number in key order, look up
        table = np.full(ncell, -1, np.int64)
        for k in range(m):
            table[cellkey[k]] = 0
        for c in range(ncell):
            if table[c] == 0:
                table[c] = mc
                mc += 1
        for k in range(m):
            agg[k] = table[cellkey[k]]
    else:
        # sparse (a very spread-out system): sort the keys
        order = np.argsort(cellkey[:m], kind="mergesort")
        last = -1
        for q in range(m):
            k = order[q]
            if cellkey[k] != last:
                last = cellkey[k]
                mc += 1
            agg[k] = mc - 1
    return mc


@njit(cache=True, error_model="numpy")
def restrict_lower(m, ptr, mid, col, vs, agg, mc, lzptr, lzcol, lzval, slot):
    """LZ = L Z in CSR (``lzptr, lzcol, lzval``): row k holds, for every aggregate J met
    among k's lower neighbours, the sum of V[k, j] over those j in J (a few entries per
    row instead of a dozen), in the order the aggregates are first met, each sum taken in
    column order.  ``slot`` (length mc) is scratch.  Returns nnz(LZ).

    A row's neighbours come in column order, and neighbours of one aggregate mostly in a
    run, so the running sum of the current aggregate stays in a register and is stored
    only when the aggregate changes (issue 26: 145 -> 72 us per system on the paper scene
    at l0 = 0.02 m, where adding into ``lzval`` at every entry waited on its own store; the
    same bits, tests/fast/test_twolevel.py holds it to the one-entry-at-a-time sum)."""
    for c in range(mc):
        slot[c] = -1
    p = 0
    lzptr[0] = 0
    for k in range(m):
        start = p
        cur = -1            # the aggregate whose sum is in acc, stored at lzval[t]
        t = 0
        acc = 0.0
        for q in range(ptr[k], mid[k]):
            a = agg[col[q]]
            if a != cur:
                if cur >= 0:
                    lzval[t] = acc
                s = slot[a]
                if s < start:           # first met in this row: a new entry
                    s = p
                    lzcol[p] = a
                    slot[a] = p
                    p += 1
                    acc = 0.0
                else:                   # met before in this row: go on with its sum
                    acc = lzval[s]
                t = s
                cur = a
            acc += vs[q]
        if cur >= 0:
            lzval[t] = acc
        lzptr[k + 1] = p
    return p


@njit(cache=True, error_model="numpy")
def transpose_lz(m, mc, lzptr, lzcol, lzval, ytptr, ytrow, ytval):
    """LZ^T in CSR (row J: the rows k with an entry in aggregate J, increasing k), so the
    restriction LZ^T r is a gather."""
    for c in range(mc + 1):
        ytptr[c] = 0
    for q in range(lzptr[m]):
        ytptr[lzcol[q] + 1] += 1
    for c in range(mc):
        ytptr[c + 1] += ytptr[c]
    for k in range(m):
        for q in range(lzptr[k], lzptr[k + 1]):
            c = lzcol[q]
            d = ytptr[c]
            ytrow[d] = k
            ytval[d] = lzval[q]
            ytptr[c] = d + 1
    for c in range(mc, 0, -1):
        ytptr[c] = ytptr[c - 1]
    ytptr[0] = 0


@njit(cache=True, error_model="numpy")
def coarse_profile(m, mc, agg, lzptr, lzcol, first, eoff):
    """Envelope of E = Z^T A~ Z: ``first[I]`` = smallest aggregate J <= I coupled to I
    (every coupling appears in LZ, as (I, J) or as (J, I)); ``eoff`` (length mc+1) =
    offsets of the envelope rows.  Returns the envelope size."""
    for c in range(mc):
        first[c] = c
    for k in range(m):
        a = agg[k]
        for q in range(lzptr[k], lzptr[k + 1]):
            b = lzcol[q]
            hi = a if a > b else b
            lo = a + b - hi
            if lo < first[hi]:
                first[hi] = lo
    eoff[0] = 0
    for c in range(mc):
        eoff[c + 1] = eoff[c] + (c - first[c] + 1)
    return eoff[mc]


@njit(cache=True, error_model="numpy")
def coarse_factor(m, mc, agg, lzptr, lzcol, lzval, first, eoff, ev):
    """E = Z^T A~ Z = Z^T Z - Z^T L Z - (Z^T L Z)^T from LZ in one pass (lower triangle,
    envelope storage ``ev``: row I holds columns first[I]..I), then in place its Cholesky
    factor G (E = G G^T, G lower, same envelope).  Returns False if a pivot is not clearly
    positive (E numerically not positive definite); ``ev`` is then garbage."""
    for q in range(eoff[mc]):
        ev[q] = 0.0
    for k in range(m):
        a = agg[k]
        ev[eoff[a] - first[a] + a] += 1.0        # the unit diagonal of A~
        for q in range(lzptr[k], lzptr[k + 1]):
            b = lzcol[q]
            if b == a:
                ev[eoff[a] - first[a] + a] -= 2.0 * lzval[q]
            elif b < a:
                ev[eoff[a] - first[a] + b] -= lzval[q]
            else:
                ev[eoff[b] - first[b] + a] -= lzval[q]
    # envelope (row-oriented) Cholesky: G[I,J] = (E[I,J] - sum_K G[I,K] G[J,K]) / G[J,J]
    for i in range(mc):
        fi = first[i]
        bi = eoff[i] - fi
        for j in range(fi, i):
            fj = first[j]
            bj = eoff[j] - fj
            lo = fi if fi > fj else fj
            s = ev[bi + j]
            for kk in range(lo, j):
                s -= ev[bi + kk] * ev[bj + kk]
            ev[bi + j] = s / ev[bj + j]
        d = ev[bi + i]
        s = d
        for kk in range(fi, i):
            s -= ev[bi + kk] * ev[bi + kk]
        if not (s > 1e-12 * d) or not (d > 0.0):
            return False
        ev[bi + i] = np.sqrt(s)
    return True


@njit(cache=True, error_model="numpy")
def coarse_solve(mc, first, eoff, ev, y):
    """E e = y in place (G G^T e = y with the envelope factor)."""
    for i in range(mc):
        bi = eoff[i] - first[i]
        s = y[i]
        for kk in range(first[i], i):
            s -= ev[bi + kk] * y[kk]
        y[i] = s / ev[bi + i]
    for i in range(mc - 1, -1, -1):
        bi = eoff[i] - first[i]
        v = y[i] / ev[bi + i]
        y[i] = v
        for kk in range(first[i], i):
            y[kk] -= ev[bi + kk] * v


@njit(cache=True, error_model="numpy")
def two_grid(m, mc, ptr, mid, col, vs, lzptr, lzcol, lzval, first, eoff, ev, r, z, az, y1,
              lw, ec):
    """z = B r for the symmetric two-grid cycle done in sweeps, and az = A~ z; returns r.z.
    Scratch: y1, lw (length m), ec (length mc).  Not used by the solver (which applies the
    same B as K^-T H K^-1, see the module docstring): kept as the readable form of the
    cycle, which the tests hold equal to both the textbook cycle and K^-T H K^-1."""
    # forward sweep y1 = (I-L)^-1 r; restriction ec = Z^T (r - A~ y1) = Z^T U y1 = LZ^T y1
    for c in range(mc):
        ec[c] = 0.0
    for k in range(m):
        acc = r[k]
        for q in range(ptr[k], mid[k]):
            acc += vs[q] * y1[col[q]]
        y1[k] = acc
        for q in range(lzptr[k], lzptr[k + 1]):
            ec[lzcol[q]] += lzval[q] * acc
    # coarse solve: w = Z e with E e = ec (w is never stored: only L w = LZ e is needed)
    coarse_solve(mc, first, eoff, ev, ec)
    # backward sweep: z = y1 + (I-U)^-1 (U y1 + L w), i.e. z_k = y1_k + (LZ e)_k + (U z)_k;
    # L z scattered from the upper entries (U = L^T) into az
    for k in range(m):
        az[k] = 0.0
    for k in range(m - 1, -1, -1):
        acc = 0.0
        for q in range(lzptr[k], lzptr[k + 1]):
            acc += lzval[q] * ec[lzcol[q]]
        lw[k] = acc
        acc += y1[k]
        for q in range(mid[k], ptr[k + 1]):
            acc += vs[q] * z[col[q]]
        z[k] = acc
        for q in range(mid[k], ptr[k + 1]):
            az[col[q]] += vs[q] * acc
    # A~ z = y1 + L w - L z  (from (I-L) y1 = r and (I-U)(z - y1 - w) = r - A~ (y1 + w))
    rz = 0.0
    for k in range(m):
        az[k] = y1[k] + lw[k] - az[k]
        rz += r[k] * z[k]
    return rz


@njit(cache=True, error_model="numpy")
def restrict(mc, ytptr, ytrow, ytval, r, ec, ec0):
    """ec = ec0 = LZ^T r."""
    for c in range(mc):
        acc = 0.0
        for q in range(ytptr[c], ytptr[c + 1]):
            acc += ytval[q] * r[ytrow[q]]
        ec[c] = acc
        ec0[c] = acc

