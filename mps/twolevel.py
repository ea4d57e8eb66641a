"""A two-level (coarse-grid) preconditioner for the pressure system: an addition beyond
the paper.  The paper's Eq. (8) is solved unchanged, to the same criterion; only faster
on fine resolutions.

Why.  `mps.fast._pcg_sgs` (CG + symmetric Gauss-Seidel) needs a number of iterations that
grows like 1/l0: Gauss-Seidel only smooths the error locally, and the smooth error
components spanning the whole water body take many iterations to die out.  A coarse grid
removes them in one go, so the iteration count becomes (nearly) independent of l0.

What is computed.  The system is the unit-diagonal scaled one built by
`mps.fast._assemble`: A~ = D^-1/2 A D^-1/2 = I - V, with V = L + U split into its strictly
lower (L) and upper (U = L^T) parts; the rows of ``vs``/``col`` hold the lower entries
first (``ptr[k]:mid[k]``), then the upper ones (``mid[k]:ptr[k+1]``).

- **Aggregates.**  The rows' positions are binned in square cells of side H = c l0
  (c = ``cells`` l0 per cell side, default 4); each non-empty cell is one aggregate.  Z is
  the m x mc 0/1 matrix with Z[k, I] = 1 when row k lies in cell I.  Cells are numbered
  column by column (x-major, y-minor), so for a long thin scene (the weir: 10 m x 0.6 m)
  the coarse matrix is banded with a bandwidth of about (cells per column) x (reach).
- **Coarse matrix.**  E = Z^T A~ Z (E[I, J] = sum of A~[k, j] over k in I, j in J), built
  in one pass over the CSR, stored as an envelope (profile: row I from its first nonzero
  column to the diagonal) and factored E = G G^T by envelope Cholesky (the factor has no
  nonzero outside the envelope).  E is symmetric positive definite whenever A~ is (Z has
  full column rank); a pivot that is not clearly positive makes the solver fall back to
  `mps.fast._pcg_sgs`.
- **Preconditioner** (``cycle="mult"``, the default): one symmetric two-grid cycle for
  A~ z = r from z = 0: forward Gauss-Seidel sweep, coarse correction
  z += Z E^-1 Z^T (r - A~ z), backward Gauss-Seidel sweep.  Its error propagator is
  (I - (I-U)^-1 A~)(I - Z E^-1 Z^T A~)(I - (I-L)^-1 A~), an A~-norm contraction, so the
  preconditioner is symmetric positive definite and CG applies.  Implemented in two passes
  over the matrix (`_two_grid`):
      y1 = (I-L)^-1 r                      forward sweep; r1 = r - A~ y1 = U y1 (scattered)
      w  = Z E^-1 Z^T r1                   coarse correction
      d' = (I-U)^-1 (r1 + L w)             backward sweep (equals w + post-smoothing step)
      z  = y1 + d',   A~ z = r - L (d' - w)  (scattered in the same backward sweep)
  so the product A~ z that CG needs comes for free and an iteration costs about 1.5
  matrix passes (`_pcg_sgs`: 1) plus the two triangular solves with G.
  ``cycle="add"`` is the additive variant z = (I-U)^-1 (I-L)^-1 r + Z E^-1 Z^T r (plus a
  separate product A~ z: about 2 passes), kept for comparison.
- **CG** on A~ x~ = D^-1/2 b, x~ = D^1/2 x, warm-started from the given x, stopping when the
  ORIGINAL residual |b - A x| = |D^1/2 (D^-1/2 b - A~ x~)| <= tol |b|, the criterion of
  `_pcg_sgs` and of the reference solver.  The recursively updated residual is checked
  against a freshly computed one before stopping (and CG restarts from it if rounding made
  the two differ).

The entry point is `solve_twolevel`; `TwoLevelWork` holds the work arrays (allocated once,
grown when a system is larger).  Every kernel is a serial loop in a fixed order, so the
result is bitwise reproducible.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .fast import _pcg_sgs

#: below this many unknowns `solve_twolevel` hands the system to `_pcg_sgs` (measured
#: crossover on the weir scene, see the module's test and the measurement note)
MIN_ROWS = 1500


@njit(cache=True)
def _aggregate(m, xy, h, agg, cellkey):
    """Bin the m rows' positions ``xy`` in square cells of side ``h``; number the non-empty
    cells 0..mc-1 column by column (x-major, y-minor).  Writes ``agg[k]`` = cell of row k;
    ``cellkey`` (length m) is scratch.  Returns mc."""
    if m == 0:
        return 0
    xmin = np.inf
    ymin = np.inf
    xmax = -np.inf
    ymax = -np.inf
    for k in range(m):
        xmin = min(xmin, xy[k, 0])
        xmax = max(xmax, xy[k, 0])
        ymin = min(ymin, xy[k, 1])
        ymax = max(ymax, xy[k, 1])
    ncx = int((xmax - xmin) / h) + 1
    ncy = int((ymax - ymin) / h) + 1
    for k in range(m):
        cx = min(int((xy[k, 0] - xmin) / h), ncx - 1)
        cy = min(int((xy[k, 1] - ymin) / h), ncy - 1)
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


@njit(cache=True)
def _restrict_lower(m, ptr, mid, col, vs, agg, mc, lzptr, lzcol, lzval, slot):
    """LZ = L Z in CSR (``lzptr, lzcol, lzval``): row k holds, for every aggregate J met
    among k's lower neighbours, the sum of V[k, j] over those j in J (a few entries per
    row instead of a dozen).  ``slot`` (length mc) is scratch.  Returns nnz(LZ)."""
    for c in range(mc):
        slot[c] = -1
    p = 0
    lzptr[0] = 0
    for k in range(m):
        start = p
        for q in range(ptr[k], mid[k]):
            # branch-free (the test is unpredictable): a new aggregate takes slot p
            a = agg[col[q]]
            s = slot[a]
            new = s < start
            t = p if new else s
            lzval[p] = 0.0                # p is free: clearing it never touches an entry
            lzval[t] += vs[q]
            lzcol[t] = a
            slot[a] = t
            p += new
        lzptr[k + 1] = p
    return p


@njit(cache=True)
def _coarse_profile(m, mc, agg, lzptr, lzcol, first, eoff):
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


@njit(cache=True)
def _coarse_factor(m, mc, agg, lzptr, lzcol, lzval, first, eoff, ev):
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


@njit(cache=True)
def _coarse_solve(mc, first, eoff, ev, y):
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


@njit(cache=True)
def _two_grid(m, mc, ptr, mid, col, vs, lzptr, lzcol, lzval, first, eoff, ev, r, z, az, y1,
              lw, ec):
    """z = B r for the symmetric two-grid cycle (see the module docstring) and az = A~ z;
    returns r.z.  Scratch: y1, lw (length m), ec (length mc)."""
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
    _coarse_solve(mc, first, eoff, ev, ec)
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


@njit(cache=True)
def _matvec(m, ptr, col, vs, x, out):
    """out = A~ x = x - V x."""
    for k in range(m):
        acc = x[k]
        for q in range(ptr[k], ptr[k + 1]):
            acc -= vs[q] * x[col[q]]
        out[k] = acc


@njit(cache=True)
def _pcg_two_level(m, mc, ptr, mid, col, vs, sq, b, x, tol, maxiter, lzptr, lzcol, lzval,
                   first, eoff, ev, xt, r, z, az, p, ap, y1, lw, ec):
    """CG on A~ x~ = D^-1/2 b preconditioned by the two-grid cycle (E already factored),
    warm-started from ``x`` (original variables; overwritten with the solution).  Stops
    when |D^1/2 (D^-1/2 b - A~ x~)| = |b - A x| <= tol |b|, checked on a freshly computed
    residual (CG restarts from it if the recursive one had drifted).
    Returns (iterations, relative residual, ok)."""
    if m == 0:
        return 0, 0.0, True
    bnorm = 0.0
    for k in range(m):
        bnorm += b[k] * b[k]
    bnorm = np.sqrt(bnorm)
    if bnorm == 0.0:
        for k in range(m):
            x[k] = 0.0
        return 0, 0.0, True
    goal = tol * bnorm
    for k in range(m):
        xt[k] = sq[k] * x[k]
    it = 0
    res = 0.0
    ok = False
    starts = 0
    while True:
        # true residual r = D^-1/2 b - A~ x~ and |b - A x| = |D^1/2 r|
        _matvec(m, ptr, col, vs, xt, r)
        tn = 0.0
        for k in range(m):
            r[k] = b[k] / sq[k] - r[k]
            v = sq[k] * r[k]
            tn += v * v
        tn = np.sqrt(tn)
        res = tn / bnorm
        if tn <= goal:
            ok = True
            break
        if it >= maxiter or starts > 10:
            break
        starts += 1
        rz = _two_grid(m, mc, ptr, mid, col, vs, lzptr, lzcol, lzval, first, eoff, ev, r, z,
                       az, y1, lw, ec)
        pap = 0.0
        for k in range(m):
            p[k] = z[k]
            ap[k] = az[k]
            pap += z[k] * az[k]
        while it < maxiter:
            if not (pap > 0.0 and rz > 0.0):
                break                          # breakdown (rounding): restart
            alpha = rz / pap
            tn = 0.0
            for k in range(m):
                xt[k] += alpha * p[k]
                r[k] -= alpha * ap[k]
                v = sq[k] * r[k]
                tn += v * v
            it += 1
            if np.sqrt(tn) <= goal:
                break                          # to be confirmed by the true residual
            rz_new = _two_grid(m, mc, ptr, mid, col, vs, lzptr, lzcol, lzval, first, eoff, ev,
                               r, z, az, y1, lw, ec)
            beta = rz_new / rz
            rz = rz_new
            # p = z + beta p and, without a product, A~ p = A~ z + beta A~ p
            pap = 0.0
            for k in range(m):
                pk = z[k] + beta * p[k]
                apk = az[k] + beta * ap[k]
                p[k] = pk
                ap[k] = apk
                pap += pk * apk
    for k in range(m):
        x[k] = xt[k] / sq[k]
    return it, res, ok


class TwoLevelWork:
    """Work arrays of `solve_twolevel`, allocated on first use and grown (never shrunk)
    when a larger system comes; keep one per backend and pass it to every solve.

    After a solve: ``mc`` (coarse unknowns), ``nenv`` (envelope size of E), ``nlz``
    (entries of LZ), ``used`` ("two-level", or "sgs" when the system was handed to
    `_pcg_sgs`) and ``fallback`` (True if that was because E was not positive definite)."""

    def __init__(self):
        self._m = -1
        self._nz = -1
        self._env = -1
        self.mc = self.nenv = self.nlz = 0
        self.fallback = False
        self.used = ""

    def ensure(self, m, nnz):
        """Room for m rows (and m aggregates) and nnz matrix entries."""
        if m > self._m:
            cap = int(m * 1.25) + 16
            self.agg = np.empty(cap, np.int64)
            self.key = np.empty(cap, np.int64)
            self.first = np.empty(cap, np.int64)
            self.slot = np.empty(cap, np.int64)
            self.eoff = np.empty(cap + 1, np.int64)
            self.lzptr = np.empty(cap + 1, np.int64)
            self.ec = np.empty(cap)
            self.dh = np.ones(cap)
            self.vec = [np.empty(cap) for _ in range(8)]
            self._m = cap
        if nnz > self._nz:
            self._nz = int(nnz * 1.25) + 16
            self.lzcol = np.empty(self._nz, np.int64)
            self.lzval = np.empty(self._nz)

    def ensure_env(self, nenv):
        if nenv > self._env:
            self._env = int(nenv * 1.25) + 16
            self.ev = np.empty(self._env)


def solve_twolevel(m, ptr, mid, col, vs, sq, b, x, xy, l0, tol, maxiter, work, cells=3.0,
                   min_rows=MIN_ROWS):
    """Solve the scaled pressure system of `mps.fast._assemble` by two-level PCG.

    Arguments are those of `mps.fast._pcg_sgs` without ``dh`` and the work vectors (``m``
    rows; CSR ``ptr, mid, col, vs`` of V with lower entries first; ``sq`` = sqrt of the
    original diagonal; ``b`` the original right-hand side; ``x`` the warm start in
    original variables, overwritten with the solution; ``tol``, ``maxiter``), plus ``xy``
    (positions of the m rows' particles, m x 2, for the aggregates), ``l0``, ``work`` (a
    `TwoLevelWork`), ``cells`` (side of an aggregate's cell, in l0) and ``min_rows``
    (smaller systems go to `_pcg_sgs`, which is faster there).

    Stops on the original system's residual |b - A x| <= tol |b|, as `_pcg_sgs`.
    Returns (iterations, relative residual, ok)."""
    nnz = int(ptr[m]) if m > 0 else 0
    work.ensure(max(m, 1), max(nnz, 1))
    work.mc = work.nenv = work.nlz = 0
    work.fallback = False
    if m < max(min_rows, 1):
        work.used = "sgs"
        return _sgs(m, ptr, mid, col, vs, sq, b, x, tol, maxiter, work)
    mc = _aggregate(m, xy, cells * l0, work.agg, work.key)
    nlz = _restrict_lower(m, ptr, mid, col, vs, work.agg, mc, work.lzptr, work.lzcol,
                          work.lzval, work.slot)
    nenv = _coarse_profile(m, mc, work.agg, work.lzptr, work.lzcol, work.first, work.eoff)
    work.ensure_env(nenv)
    work.mc, work.nenv, work.nlz = mc, nenv, nlz
    if not _coarse_factor(m, mc, work.agg, work.lzptr, work.lzcol, work.lzval, work.first,
                          work.eoff, work.ev):
        work.used, work.fallback = "sgs", True
        return _sgs(m, ptr, mid, col, vs, sq, b, x, tol, maxiter, work)
    work.used = "two-level"
    it, res, ok = _pcg_two_level(m, mc, ptr, mid, col, vs, sq, b, x, tol, maxiter,
                                 work.lzptr, work.lzcol, work.lzval, work.first, work.eoff,
                                 work.ev, *work.vec, work.ec)
    return int(it), float(res), bool(ok)


def _sgs(m, ptr, mid, col, vs, sq, b, x, tol, maxiter, work):
    it, res, ok = _pcg_sgs(m, ptr, mid, col, vs, sq, work.dh, b, x, tol, maxiter,
                           *work.vec[:6])
    return int(it), float(res), bool(ok)
