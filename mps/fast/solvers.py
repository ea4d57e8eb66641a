"""The pressure solvers of the fast path (stage 9, twin of `mps.physics.pressure.solve_cg`):
conjugate gradients on the scaled system of `mps.fast.sparse`, warm-started from the given
x, stopping on the same criterion as the numpy path (relative residual of the original
system |b - A x| <= cg_tol |b|).

- `pcg_sgs`: CG preconditioned by **symmetric Gauss-Seidel** with Eisenstat's trick (one
  forward and one backward triangular sweep per iteration, about the cost of one
  matrix-vector product, roughly half the iterations of Jacobi).  Its iteration count
  grows like 1/l0: Gauss-Seidel only smooths the error locally, and the smooth error
  components spanning the whole water body take many iterations to die out.
- `pcg_two_level`: the same CG with a **coarse grid** (`mps.fast.coarse`) that removes
  them in one go, so the iteration count becomes (nearly) independent of l0; an addition
  beyond the paper (Eq. (8) unchanged, solved faster).  CG runs exactly as `pcg_sgs` does,
  on K^-1 A~ K^-T y = K^-1 D^-1/2 b with x~ = K^-T y, x = D^-1/2 x~ and Eisenstat's trick
  (one matrix pass per product), plus the preconditioner H = I + Y E^-1 Y^T: a gather over
  Y^T, two triangular solves with G, a gather over Y.  An iteration costs about 1.4-1.7
  `pcg_sgs` iterations; the iteration count is 5-6 times smaller at l0 = 0.01 m and nearly
  independent of l0 (11 at 0.04, 13 at 0.02, 15 at 0.01 on the weir scene, against 22, 40,
  75).  It confirms the stopping test on a freshly computed residual b - A x before
  returning (restarting CG from it if rounding made the recursive residual drift).
- `pcg_two_level_blocks`: `pcg_two_level` on K threads for rows numbered in blocks
  (`mps.fast.sparse.block_order`).

`solve_twolevel` is the entry point the backend calls (two-level from `MIN_ROWS` rows on,
`pcg_sgs` below; blocks when given); `TwoLevelWork` holds its work arrays (allocated
once, grown when a system is larger).  The serial kernels are loops in a fixed order, so
the result is bitwise reproducible.

Measured and dropped: DIC (incomplete-Cholesky diagonal) instead of the Gauss-Seidel
diagonal (3% fewer iterations for one extra half sweep, no net gain); the additive
preconditioner (I-U)^-1 (I-L)^-1 + Z E^-1 Z^T (twice the iterations of the two-grid cycle
and a separate product A~ z per iteration); CG on A~ with the cycle applied in sweeps
(`mps.fast.coarse.two_grid`: same iterates, ~25% more per iteration); aggregates of 2 l0
(fewer iterations, larger E and Y: slower).

Measured in issue 26's second session (paper scene, l0 = 0.02 m) and dropped:
- a better warm start: the extrapolated start 2 x^k - x^(k-1) leaves a relative residual of
  about 0.2 (geometric mean over the first 1000 steps; the source term is new every
  step), so any start saves little: the Galerkin projection onto the last 2 or 3
  solutions gave 11.99 / 11.94 iterations per step against 12.07, quadratic
  extrapolation 12.33 (worse);
- IC(0) on the matrix's own pattern: 24 PCG iterations against symmetric Gauss-Seidel's
  41 on one system (m = 2118, from zero), but an IC(0) iteration costs a matrix product
  and two triangular solves (Eisenstat's trick needs the matrix's own off-diagonal), about
  two Gauss-Seidel iterations: no gain alone, none expected as the two-level smoother;
- fusing `pcg_two_level`'s vector loops into its sweeps (the prolongation into the
  backward sweep, q and p.q into the forward one, the restriction scattered into the
  residual update): the same bits, no faster (2.24 against 2.17 ms per solve, best of
  40); the restriction scattered instead of gathered was slower still.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from mps.fast.coarse import (aggregate, restrict_lower, transpose_lz, coarse_profile,
                             coarse_factor, coarse_solve, restrict)
from mps.fast.sparse import (lower_solve, lower_rows, upper_solve, upper_rows, residual_rows,
                             true_norm, true_norm_rows, rhs_norm)

#: below this many unknowns `solve_twolevel` hands the system to `pcg_sgs`: measured on
#: the weir scene, the two-level solver is 10-25% faster at m ~ 600 while the surge runs
#: (t = 0.3 s) but 10-20% slower in the calmer pond (t = 1.5 s), and faster in both from
#: m ~ 1000 on (0.35 x the time of `pcg_sgs` at m ~ 7300, l0 = 0.01 m)
MIN_ROWS = 1000
#: side of an aggregate's cell, in l0 (3 did as well within the noise; 2 needs fewer
#: iterations but a larger coarse matrix and more LZ entries: slower)
CELLS = 4.0


@njit(cache=True, error_model="numpy")
def pcg_sgs(m, ptr, mid, col, vs, sq, dh, b, x, tol, maxiter, rh, p, q, t, u, s):
    """Stage 9, twin of `mps.physics.pressure.solve_cg`: A x = b (Eq. (8)) by CG
    preconditioned with symmetric Gauss-Seidel, split form with Eisenstat's trick,
    warm-started from ``x`` (overwritten with the solution).

    With the unit-diagonal scaling A~ = D^-1/2 A D^-1/2 = I - V and K = I - V_lower,
    CG runs on K^-1 A~ K^-T (applied as t = K^-T w; t + K^-1 (w - t)), whose residual
    maps back to the original one by r = D^1/2 K r^.  It stops when |r| <= tol |b|, the
    criterion of the numpy path's solver.  ``dh`` is the preconditioner's diagonal (ones:
    the scaled system's own); ``rh, p, q, t, u, s`` are work vectors of length m.
    Returns (iterations, relative residual, ok)."""
    bnorm = rhs_norm(m, b, x)
    if bnorm == 0.0:
        return 0, 0.0, True
    # x~ = D^1/2 x;  r~ = D^-1/2 b - A~ x~  (in u);  r^ = K^-1 r~;  y^ = K^T x~ (in t)
    for k in range(m):
        t[k] = sq[k] * x[k]
    for k in range(m):
        acc = b[k] / sq[k] - dh[k] * t[k]
        for qq in range(ptr[k], ptr[k + 1]):
            acc += vs[qq] * t[col[qq]]
        u[k] = acc
    lower_solve(m, ptr, mid, col, vs, u, rh)
    for k in range(m):
        acc = t[k]
        for qq in range(mid[k], ptr[k + 1]):
            acc -= vs[qq] * t[col[qq]]
        x[k] = acc                       # x now holds y^
    rr = 0.0
    for k in range(m):
        p[k] = rh[k]
        rr += rh[k] * rh[k]
    true = true_norm(m, ptr, mid, col, vs, sq, rh)
    ratio = true / np.sqrt(rr) if rr > 0.0 else 1.0
    goal = tol * bnorm
    res = true / bnorm
    it = 0
    ok = true <= goal
    while not ok and it < maxiter:
        # q = A^ p
        upper_solve(m, ptr, mid, col, vs, p, t)
        for k in range(m):
            u[k] = p[k] + (dh[k] - 2.0) * t[k]
        lower_solve(m, ptr, mid, col, vs, u, s)
        pq = 0.0
        for k in range(m):
            q[k] = t[k] + s[k]
            pq += p[k] * q[k]
        alpha = rr / pq
        rr_new = 0.0
        for k in range(m):
            x[k] += alpha * p[k]
            rh[k] -= alpha * q[k]
            rr_new += rh[k] * rh[k]
        it += 1
        est = ratio * np.sqrt(rr_new)
        if est <= 2.0 * goal or it == maxiter:
            true = true_norm(m, ptr, mid, col, vs, sq, rh)
            ratio = true / np.sqrt(rr_new) if rr_new > 0.0 else 1.0
            res = true / bnorm
            ok = true <= goal
        if ok:
            break
        beta = rr_new / rr
        rr = rr_new
        for k in range(m):
            p[k] = rh[k] + beta * p[k]
    # x = D^-1/2 K^-T y^
    upper_solve(m, ptr, mid, col, vs, x, t)
    for k in range(m):
        x[k] = t[k] / sq[k]
    return it, res, ok


@njit(cache=True, error_model="numpy")
def pcg_two_level(m, mc, ptr, mid, col, vs, sq, b, x, tol, maxiter, lzptr, lzcol, lzval,
                  ytptr, ytrow, ytval, first, eoff, ev, yh, rh, p, q, t, u, ec, ec0):
    """Stage 9 (Eq. (8)) by two-level PCG: CG on K^-1 A~ K^-T y = K^-1 D^-1/2 b
    (x~ = K^-T y, K = I - L) preconditioned by H = I + LZ E^-1 LZ^T.  Same iterates as CG
    on A~ with the two-grid cycle, since K^-T H K^-1 is that cycle; the product with
    K^-1 A~ K^-T costs one matrix pass (Eisenstat's trick, as `pcg_sgs`) and H only the LZ
    entries.  The coarse level (``lzptr, lzcol, lzval`` = Y, ``ytptr, ytrow, ytval`` =
    Y^T, the factor ``first, eoff, ev`` of E) comes from `mps.fast.coarse`."""
    bnorm = rhs_norm(m, b, x)
    if bnorm == 0.0:
        return 0, 0.0, True
    goal = tol * bnorm
    # y = K^T x~, x~ = D^1/2 x
    for k in range(m):
        t[k] = sq[k] * x[k]
    for k in range(m):
        acc = t[k]
        for qq in range(mid[k], ptr[k + 1]):
            acc -= vs[qq] * t[col[qq]]
        yh[k] = acc
    it = 0
    res = 0.0
    ok = False
    starts = 0
    while True:
        # x~ = K^-T y (in t; on the first pass t holds x~ already), u = D^-1/2 b - A~ x~
        # and |b - A x| = |D^1/2 u|
        if starts > 0 or it > 0:
            upper_solve(m, ptr, mid, col, vs, yh, t)
        tn = np.sqrt(residual_rows(0, m, ptr, col, vs, sq, b, t, u))
        res = tn / bnorm
        if tn <= goal:
            ok = True
            break
        if it >= maxiter or starts > 10:
            break
        starts += 1
        # r^ = K^-1 u; z = H r^ = r^ + LZ e with E e = LZ^T r^; p = z
        lower_solve(m, ptr, mid, col, vs, u, rh)
        rr = 0.0
        for k in range(m):
            rr += rh[k] * rh[k]
        restrict(mc, ytptr, ytrow, ytval, rh, ec, ec0)
        ratio = tn / np.sqrt(rr) if rr > 0.0 else 1.0
        coarse_solve(mc, first, eoff, ev, ec)
        rz = rr
        for c in range(mc):
            rz += ec0[c] * ec[c]
        for k in range(m):
            acc = rh[k]
            for qq in range(lzptr[k], lzptr[k + 1]):
                acc += lzval[qq] * ec[lzcol[qq]]
            p[k] = acc
        while it < maxiter:
            # q = K^-1 A~ K^-T p = t + K^-1 (p - t), t = K^-T p
            upper_solve(m, ptr, mid, col, vs, p, t)
            for k in range(m):
                u[k] = p[k] - t[k]
            lower_solve(m, ptr, mid, col, vs, u, q)
            pq = 0.0
            for k in range(m):
                q[k] += t[k]
                pq += p[k] * q[k]
            if not (pq > 0.0 and rz > 0.0):
                break                          # breakdown (rounding): restart
            alpha = rz / pq
            rr = 0.0
            for k in range(m):
                yh[k] += alpha * p[k]
                rk = rh[k] - alpha * q[k]
                rh[k] = rk
                rr += rk * rk
            it += 1
            if ratio * np.sqrt(rr) <= 2.0 * goal or it == maxiter:
                # |b - A x| = |D^1/2 K r^| for the recursive r^ (confirmed above on exit)
                tn = true_norm(m, ptr, mid, col, vs, sq, rh)
                ratio = tn / np.sqrt(rr) if rr > 0.0 else 1.0
                if tn <= goal:
                    break
            restrict(mc, ytptr, ytrow, ytval, rh, ec, ec0)
            coarse_solve(mc, first, eoff, ev, ec)
            rz_new = rr
            for c in range(mc):
                rz_new += ec0[c] * ec[c]
            beta = rz_new / rz
            rz = rz_new
            for k in range(m):
                acc = rh[k]
                for qq in range(lzptr[k], lzptr[k + 1]):
                    acc += lzval[qq] * ec[lzcol[qq]]
                p[k] = acc + beta * p[k]
    for k in range(m):
        x[k] = t[k] / sq[k]
    return it, res, ok


@njit(cache=True, error_model="numpy")
def _prolong_rows(lo, hi, lzptr, lzcol, lzval, rh, ec, beta, fresh, p):
    """Rows lo..hi-1 of the new search direction p = H r^ + beta p, H r^ = r^ + Y e
    (``fresh``: p = H r^, at a (re)start)."""
    for k in range(lo, hi):
        acc = rh[k]
        for qq in range(lzptr[k], lzptr[k + 1]):
            acc += lzval[qq] * ec[lzcol[qq]]
        p[k] = acc if fresh else acc + beta * p[k]


@njit(cache=True, error_model="numpy")
def _norm_restrict_rows(lo, hi, mc, lzptr, lzcol, lzval, rh, ecp_c):
    """|r^|^2 over rows lo..hi-1, and their share of e = Y^T r^ added into ``ecp_c``
    (zeroed first)."""
    for c in range(mc):
        ecp_c[c] = 0.0
    rr = 0.0
    for k in range(lo, hi):
        rk = rh[k]
        rr += rk * rk
        for qq in range(lzptr[k], lzptr[k + 1]):
            ecp_c[lzcol[qq]] += lzval[qq] * rk
    return rr


@njit(cache=True, error_model="numpy")
def _sum_parts(nb, mc, ecp, ec, ec0):
    """ec = ec0 = the sum of the blocks' shares of Y^T r^."""
    for c in range(mc):
        acc = 0.0
        for j in range(nb):
            acc += ecp[j, c]
        ec[c] = acc
        ec0[c] = acc


@njit(parallel=True, cache=True, error_model="numpy")
def pcg_two_level_blocks(blocks, m, mc, ptr, mid, col, vs, sq, b, x, tol, maxiter, lzptr,
                         lzcol, lzval, first, eoff, ev, yh, rh, p, q, t, u, ec, ec0, ecp,
                         parts):
    """`pcg_two_level` (the same CG, preconditioner, warm start and stopping test) on K
    threads, for rows numbered in K blocks and a separator by
    `mps.fast.sparse.block_order` (``blocks``, length K + 2).

    The control flow (warm start, restarts, the stopping test confirmed on a fresh
    residual) is the serial solver's line for line; the row loops are split by block.
    Each iteration has two parallel regions, one block per thread, so that a thread
    keeps working on its own rows: (A) the new direction p, then t = K^-T p, then
    K^-1 (p - t) in place of u, q and this block's share of p.q, with the separator's
    rows done just before (backward) and after (forward); (B) the updates of y and r^,
    |r^|^2 and this block's share of the restriction Y^T r^ (Y = LZ, scattered row by
    row instead of gathered over Y^T).  The coarse solve stays serial (about 200
    unknowns at l0 = 0.02 m).  Rounding differs from the serial solver's (other
    summation orders); the iterates agree otherwise.  ``ecp`` (K x mc) and ``parts``
    (K + 1) are scratch.  Returns (iterations, relative residual, ok)."""
    K = blocks.shape[0] - 2
    s0 = blocks[K]
    bnorm = rhs_norm(m, b, x)
    if bnorm == 0.0:
        return 0, 0.0, True
    goal = tol * bnorm
    # x~ = D^1/2 x (in t) and y = K^T x~; part c is block c, the last with the separator
    for c in prange(K):
        lo = blocks[c]
        hi = blocks[c + 1] if c < K - 1 else m
        for k in range(lo, hi):
            t[k] = sq[k] * x[k]
            acc = t[k]
            for qq in range(mid[k], ptr[k + 1]):
                acc -= vs[qq] * (sq[col[qq]] * x[col[qq]])
            yh[k] = acc
    it = 0
    res = 0.0
    ok = False
    starts = 0
    while True:
        # x~ = K^-T y (in t; on the first pass t holds x~ already), u = D^-1/2 b - A~ x~
        # and |b - A x| = |D^1/2 u|
        if starts > 0 or it > 0:
            upper_rows(s0, m, ptr, mid, col, vs, yh, t)
            for c in prange(K):
                upper_rows(blocks[c], blocks[c + 1], ptr, mid, col, vs, yh, t)
        for c in prange(K):
            parts[c] = residual_rows(blocks[c], blocks[c + 1] if c < K - 1 else m, ptr,
                                      col, vs, sq, b, t, u)
        tn = np.sqrt(parts[:K].sum())
        res = tn / bnorm
        if tn <= goal:
            ok = True
            break
        if it >= maxiter or starts > 10:
            break
        starts += 1
        # r^ = K^-1 u; z = H r^ = r^ + LZ e with E e = LZ^T r^; p = z
        for c in prange(K):
            lower_rows(blocks[c], blocks[c + 1], ptr, mid, col, vs, u, rh)
        lower_rows(s0, m, ptr, mid, col, vs, u, rh)
        for c in prange(K):
            parts[c] = _norm_restrict_rows(blocks[c], blocks[c + 1] if c < K - 1 else m, mc,
                                           lzptr, lzcol, lzval, rh, ecp[c])
        rr = parts[:K].sum()
        _sum_parts(K, mc, ecp, ec, ec0)
        ratio = tn / np.sqrt(rr) if rr > 0.0 else 1.0
        coarse_solve(mc, first, eoff, ev, ec)
        rz = rr
        for c in range(mc):
            rz += ec0[c] * ec[c]
        fresh = True
        beta = 0.0
        while it < maxiter:
            # (A) p = H r^ + beta p; q = K^-1 A~ K^-T p = t + K^-1 (p - t), t = K^-T p
            _prolong_rows(s0, m, lzptr, lzcol, lzval, rh, ec, beta, fresh, p)
            upper_rows(s0, m, ptr, mid, col, vs, p, t)
            for c in prange(K):
                lo = blocks[c]
                hi = blocks[c + 1]
                _prolong_rows(lo, hi, lzptr, lzcol, lzval, rh, ec, beta, fresh, p)
                upper_rows(lo, hi, ptr, mid, col, vs, p, t)
                for k in range(lo, hi):
                    u[k] = p[k] - t[k]
                lower_rows(lo, hi, ptr, mid, col, vs, u, u)
                s2 = 0.0
                for k in range(lo, hi):
                    qk = u[k] + t[k]
                    q[k] = qk
                    s2 += p[k] * qk
                parts[c] = s2
            for k in range(s0, m):
                u[k] = p[k] - t[k]
            lower_rows(s0, m, ptr, mid, col, vs, u, u)    # (reads the blocks' rows of u)
            pq = parts[:K].sum()
            for k in range(s0, m):
                q[k] = u[k] + t[k]
                pq += p[k] * q[k]
            fresh = False
            if not (pq > 0.0 and rz > 0.0):
                break                          # breakdown (rounding): restart
            alpha = rz / pq
            # (B) y += alpha p, r^ -= alpha q, |r^|^2, Y^T r^
            for c in prange(K):
                lo = blocks[c]
                hi = blocks[c + 1] if c < K - 1 else m
                for k in range(lo, hi):
                    yh[k] += alpha * p[k]
                    rh[k] -= alpha * q[k]
                parts[c] = _norm_restrict_rows(lo, hi, mc, lzptr, lzcol, lzval, rh, ecp[c])
            rr = parts[:K].sum()
            it += 1
            if ratio * np.sqrt(rr) <= 2.0 * goal or it == maxiter:
                # |b - A x| = |D^1/2 K r^| for the recursive r^ (confirmed above on exit)
                for c in prange(K):
                    parts[c] = true_norm_rows(blocks[c], blocks[c + 1] if c < K - 1 else m,
                                               ptr, mid, col, vs, sq, rh)
                tn = np.sqrt(parts[:K].sum())
                ratio = tn / np.sqrt(rr) if rr > 0.0 else 1.0
                if tn <= goal:
                    break
            _sum_parts(K, mc, ecp, ec, ec0)
            coarse_solve(mc, first, eoff, ev, ec)
            rz_new = rr
            for c in range(mc):
                rz_new += ec0[c] * ec[c]
            beta = rz_new / rz
            rz = rz_new
    for k in range(m):
        x[k] = t[k] / sq[k]
    return it, res, ok


class TwoLevelWork:
    """Work arrays of `solve_twolevel`, allocated on first use and grown (never shrunk)
    when a larger system comes; keep one per backend and pass it to every solve.

    After a solve: ``mc`` (coarse unknowns), ``nenv`` (envelope size of E), ``nlz``
    (entries of Y = L Z), ``used`` ("two-level", or "sgs" when the system was handed to
    `pcg_sgs`) and ``fallback`` (True if that was because E was not positive definite)."""

    def __init__(self):
        self._m = -1
        self._nz = -1
        self._env = -1
        self.mc = self.nenv = self.nlz = 0
        self.fallback = False
        self.used = ""
        self.ecp = self.parts = None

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
            self.ytptr = np.empty(cap + 1, np.int64)
            self.ec = np.empty(cap)
            self.ec0 = np.empty(cap)
            self.dh = np.ones(cap)
            self.vec = [np.empty(cap) for _ in range(6)]
            self._m = cap
        if nnz > self._nz:
            self._nz = int(nnz * 1.25) + 16
            self.lzcol = np.empty(self._nz, np.int32)
            self.lzval = np.empty(self._nz)
            self.ytrow = np.empty(self._nz, np.int32)
            self.ytval = np.empty(self._nz)

    def ensure_parts(self, nblocks, mc):
        """Room for the per-block partial sums of `pcg_two_level_blocks`."""
        if self.ecp is None or self.ecp.shape[0] != nblocks or self.ecp.shape[1] < mc:
            self.ecp = np.zeros((nblocks, max(mc, self._m)))
            self.parts = np.zeros(nblocks + 1)

    def ensure_env(self, nenv):
        if nenv > self._env:
            self._env = int(nenv * 1.25) + 16
            self.ev = np.empty(self._env)


def solve_twolevel(m, ptr, mid, col, vs, sq, b, x, xy, l0, tol, maxiter, work, cells=CELLS,
                   min_rows=MIN_ROWS, blocks=None):
    """Solve the scaled pressure system of `mps.fast.sparse.assemble` by two-level PCG.

    Arguments are those of `pcg_sgs` without ``dh`` and the work vectors (``m``
    rows; CSR ``ptr, mid, col, vs`` of V with lower entries first; ``sq`` = sqrt of the
    original diagonal; ``b`` the original right-hand side; ``x`` the warm start in
    original variables, overwritten with the solution; ``tol``, ``maxiter``), plus ``xy``
    (positions of the m rows' particles, m x 2, for the aggregates: in NumbaBackend.step
    ``self.pos2[self.rows[:m]]``), ``l0``, ``work`` (a `TwoLevelWork`), ``cells`` (side
    of an aggregate's cell, in l0) and ``min_rows`` (smaller systems go to `pcg_sgs`,
    which is faster there), ``blocks`` (the row blocks of `mps.fast.sparse.block_order`,
    for a solve on one thread per block; None: serial).

    Stops on the original system's residual |b - A x| <= tol |b|, as `pcg_sgs`.
    Returns (iterations, relative residual, ok)."""
    nnz = int(ptr[m]) if m > 0 else 0
    work.ensure(max(m, 1), max(nnz, 1))
    work.mc = work.nenv = work.nlz = 0
    work.fallback = False
    if m < max(min_rows, 1):
        work.used = "sgs"
        return _sgs(m, ptr, mid, col, vs, sq, b, x, tol, maxiter, work)
    mc = aggregate(m, xy, cells * l0, work.agg, work.key)
    nlz = restrict_lower(m, ptr, mid, col, vs, work.agg, mc, work.lzptr, work.lzcol,
                         work.lzval, work.slot)
    nenv = coarse_profile(m, mc, work.agg, work.lzptr, work.lzcol, work.first, work.eoff)
    work.ensure_env(nenv)
    work.mc, work.nenv, work.nlz = mc, nenv, nlz
    if not coarse_factor(m, mc, work.agg, work.lzptr, work.lzcol, work.lzval, work.first,
                         work.eoff, work.ev):
        work.used, work.fallback = "sgs", True
        return _sgs(m, ptr, mid, col, vs, sq, b, x, tol, maxiter, work)
    work.used = "two-level"
    if blocks is not None and len(blocks) > 3:
        K = len(blocks) - 2
        work.ensure_parts(K, mc)
        it, res, ok = pcg_two_level_blocks(blocks, m, mc, ptr, mid, col, vs, sq, b, x, tol,
                                           maxiter, work.lzptr, work.lzcol, work.lzval,
                                           work.first, work.eoff, work.ev, *work.vec[:6],
                                           work.ec, work.ec0, work.ecp, work.parts)
        return int(it), float(res), bool(ok)
    transpose_lz(m, mc, work.lzptr, work.lzcol, work.lzval, work.ytptr, work.ytrow,
                 work.ytval)
    it, res, ok = pcg_two_level(m, mc, ptr, mid, col, vs, sq, b, x, tol, maxiter,
                                work.lzptr, work.lzcol, work.lzval, work.ytptr,
                                work.ytrow, work.ytval, work.first, work.eoff, work.ev,
                                *work.vec[:6], work.ec, work.ec0)
    return int(it), float(res), bool(ok)


def _sgs(m, ptr, mid, col, vs, sq, b, x, tol, maxiter, work):
    it, res, ok = pcg_sgs(m, ptr, mid, col, vs, sq, work.dh, b, x, tol, maxiter,
                          *work.vec[:6])
    return int(it), float(res), bool(ok)

