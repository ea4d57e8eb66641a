"""Eq. (8): the pressure Poisson equation and everything the textbook does around it.

Free-surface detection, the Dirichlet-connectivity check, assembly of the sparse system
for inner particles, a Jacobi-preconditioned conjugate-gradient solver (warm-started;
`NumpyBackend` adds a coarse-grid correction, `CoarseCorrection`, for fewer iterations
to the same tolerance), a dense direct solve (the oracle for tests and small teaching
cases), negative-pressure clipping, and the neighbourhood minimum pressure P-hat used by
the gradient (3).

Source terms (step 6; ``Params.source``): the textbook's `source_term`, Tanaka &
Masunaga's `mixed_source_term`, Khayyer & Gotoh's higher-order `hs_source_term` and their
error-compensating `ecs_term`; ``Params.compressibility_form`` 'quasi-compressible' adds
`quasi_compressible_term`.  (`mps.physics.step.pressure_source` picks them.)

Sign convention (the textbook's): the rows are  -<lap P>_i / rho + c/dt^2 P_i = b_i  with
b_i = gamma/dt^2 (n*_i - n0)/n0, i.e. <lap P> = -gamma rho/dt^2 (n* - n0)/n0, Eq. (8) with
relaxation gamma.  The matrix is symmetric and, with at least one Dirichlet particle in
every connected region (or the doubled diagonal where there is none), positive definite.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from mps.errors import PressureSolveError
from mps.physics.operators import laplacian_coefficients

# Boundary classes of step 5.
NO_EQUATION = 0   # ghost or dummy particle: no pressure equation, P = 0, not a neighbour
SURFACE = 1       # n* < beta n0: Dirichlet boundary, P = 0
INNER = 2         # every other fluid or wall particle: one row of the system


def classify(kind: np.ndarray, n_star: np.ndarray, n0: float, beta: float) -> np.ndarray:
    """Step 5: boundary class of every particle from its number density n* (Eq. (8) BCs).

    Dummy and ghost particles take no equation; a particle with n* < beta n0 is free
    surface (Dirichlet, P = 0); every other fluid or wall particle is inner.
    """
    from mps.physics.kinds import FLUID, WALL
    bc = np.full(len(kind), NO_EQUATION, dtype=np.int8)
    takes = (kind == FLUID) | (kind == WALL)
    bc[takes & (n_star < beta * n0)] = SURFACE
    bc[takes & ~(n_star < beta * n0)] = INNER
    return bc


def dirichlet_connected(pairs, bc: np.ndarray) -> np.ndarray:
    """Step 8: which inner particles are linked to a free-surface particle.

    Follows neighbour links (the Laplacian's pairs, within 3.1 l0) outward from every
    surface particle through inner particles.  Returns a boolean array: True for surface
    particles and for inner particles reached; an inner particle left False sits in a
    region with no Dirichlet boundary, where the system would be singular.
    """
    connected = bc == SURFACE
    inner = bc == INNER
    # the links that can still reach someone: from an inner particle not yet reached.
    # The set reached in the end does not depend on the order of the passes, so each
    # pass marks what it reaches at once and drops the links of those it reached.
    k = np.flatnonzero(inner[pairs.i] & ~connected[pairs.i])
    pi, pj = pairs.i.take(k), pairs.j.take(k)
    while len(pi):
        hit = np.flatnonzero(connected.take(pj))
        if len(hit) == 0:
            break
        connected[pi.take(hit)] = True
        k = np.flatnonzero(~connected.take(pi))
        pi, pj = pi.take(k), pj.take(k)
    return connected


class PPESystem(NamedTuple):
    """The sparse pressure system for the inner particles.

    ``rows`` are the particle indices of the unknowns; the matrix is
    A = diag(``diag``) - C with C_kl = ``coef`` at (``k``, ``l``) (local indices, C symmetric).
    """
    rows: np.ndarray
    diag: np.ndarray
    k: np.ndarray
    l: np.ndarray
    coef: np.ndarray
    b: np.ndarray
    n_unconnected: int

    def matvec(self, x: np.ndarray) -> np.ndarray:
        return self.diag * x - np.bincount(self.k, weights=self.coef * x[self.l],
                                           minlength=len(self.rows))

    def dense(self) -> np.ndarray:
        """The matrix as a dense array (small systems and tests only)."""
        a = np.diag(self.diag.astype(float))
        np.subtract.at(a, (self.k, self.l), self.coef)
        return a


def source_term(bc, n_star, n0, dt, gamma) -> np.ndarray:
    """Step 6: b_i = gamma/dt^2 (n*_i - n0)/n0 for inner particles, 0 elsewhere (Eq. (8))."""
    b = gamma / (dt * dt) * (n_star - n0) / n0
    return np.where(bc == INNER, b, 0.0)


def mixed_source_term(bc, n_star, n0, div_u, dt, weight_n) -> np.ndarray:
    """Tanaka & Masunaga (2010) mixed source: -(1-a) div u*/dt + a (n* - n0)/(n0 dt^2).

    An accuracy option beyond the paper ('mixed' in Params.source); ``weight_n`` is a.
    """
    b = -(1.0 - weight_n) * div_u / dt + weight_n * (n_star - n0) / (n0 * dt * dt)
    return np.where(bc == INNER, b, 0.0)


def hs_source_term(bc, dndt, n0, dt) -> np.ndarray:
    """Khayyer & Gotoh (2009) higher-order source (HS): b_i = (1/(n0 dt)) (Dn/Dt)*_i.

    Coastal Eng. 56 (2009) 419-440: the PPE's source is the time derivative of the number
    density, written with the differentiated weight (`mps.physics.operators.
    number_density_rate`) instead of the difference (n* - n0)/dt:

        <lap P^{k+1}>_i = -(rho/(n0 dt)) (Dn/Dt)*_i
                        = (rho/(n0 dt)) Sigma_{j != i} re/r_ij^3 (r_j - r_i).(u*_j - u*_i)

    written here in this module's sign convention (-<lap P>/rho = b): b = (Dn/Dt)*/(n0 dt),
    positive where the particles approach.  No relaxation gamma (the paper has none).
    ('hs' in Params.source; inner rows only, 0 elsewhere.)
    """
    b = np.asarray(dndt, dtype=float) / (n0 * dt)
    return np.where(bc == INNER, b, 0.0)


def ecs_term(bc, n, dndt, n0, dt) -> np.ndarray:
    """Khayyer & Gotoh (2011) error-compensating source (ECS), added to the HS source.

    J. Comput. Phys. 230 (2011) 3093-3118: two terms with dynamic, dimensionless
    coefficients, in this module's sign convention (-<lap P>/rho = b):

        b_ECS,i = |(n_i - n0)/n0| (1/(n0 dt)) (Dn/Dt)_i
                + |(dt/n0) (Dn/Dt)_i| (1/dt^2) (n_i - n0)/n0

    The first adds the divergence error in proportion to the density error, the second
    the density error (n - n0)/n0 -- the textbook source without a fixed relaxation -- in
    proportion to the instantaneous rate of change: both vanish for an undisturbed
    lattice at rest and grow where the density is wrong and changing.  The paper takes n
    and Dn/Dt at step k; this engine's pressure stage sees the predicted state, so it
    takes n* and (Dn/Dt)* at r*, u* (the variant implemented: one step's explicit motion
    later than the paper's).  ('hs-ecs' in Params.source = `hs_source_term` + this.)
    """
    n = np.asarray(n, dtype=float)
    dndt = np.asarray(dndt, dtype=float)
    err = (n - n0) / n0
    b = np.abs(err) * dndt / (n0 * dt) + np.abs(dt * dndt / n0) * err / (dt * dt)
    return np.where(bc == INNER, b, 0.0)


def quasi_compressible_term(bc, p_prev, compressibility, dt) -> np.ndarray:
    """The partner of the diagonal c/dt^2: + c/dt^2 P^k_i on the right-hand side.

    With it the rows read  -<lap P^{k+1}>_i/rho + c (P^{k+1}_i - P^k_i)/dt^2 = b_i: the
    compressible continuity equation (1/rho) D rho/Dt = c DP/Dt discretised over the
    step, the standard quasi-compressible form ('quasi-compressible' in
    Params.compressibility_form).  Without it (the textbook's form) the term is
    c/dt^2 P^{k+1} alone, a pull of P towards 0 whose weight against the Laplacian grows
    as 1/dt^2 (100 times from dt = 1 ms to 0.1 ms); with it a steady pressure field is the
    same at every dt.  ``p_prev`` is the previous step's pressure P^k; inner rows only.
    Measured (issue 18): the still tank's mean is the same at dt = 1 and 0.25 ms and at
    any c, but its noise grows as dt falls (the form damps pressure waves less than the
    textbook's), and with the mixed source at a fixed 1 ms the textbook dam break blows up
    at 0.149 s (c = 1e-7; with HS+ECS, the textbook source or c = 1e-8 it runs).
    """
    b = compressibility / (dt * dt) * np.asarray(p_prev, dtype=float)
    return np.where(bc == INNER, b, 0.0)


def assemble(pairs_lap, bc, b, n0_lap, lambda0, re_lap, rho, dt, compressibility,
             connected, laplacian="textbook") -> PPESystem:
    """Step 7 and 8: the rows of Eq. (8) for inner particles.

    ``pairs_lap`` holds every pair of non-dummy, non-ghost particles within re_lap.  For an
    inner row i and each such neighbour j the coefficient is (2d/(n0 lambda0)) w(r_ij)/rho
    (Eq. (6); with ``laplacian`` 'higher-order' Khayyer & Gotoh's higher-order Laplacian
    3 re/(n0 r^3)/rho, `mps.physics.operators.laplacian_coefficients`);
    the diagonal is the sum of them plus compressibility/dt^2, doubled where i is not
    connected to any free surface (the textbook's remedy for a singular region).
    """
    n = len(bc)
    inner = bc == INNER
    rows = np.flatnonzero(inner)
    local = np.full(n, -1, dtype=np.int64)
    local[rows] = np.arange(len(rows))
    c = laplacian_coefficients(pairs_lap.r, re_lap, n0_lap, lambda0, laplacian) / rho
    row_pair = inner[pairs_lap.i]
    diag_full = np.bincount(pairs_lap.i[row_pair], weights=c[row_pair], minlength=n)
    diag = diag_full[rows] + compressibility / (dt * dt)
    unconnected = ~connected[rows]
    diag = np.where(unconnected, 2.0 * diag, diag)
    both = row_pair & inner[pairs_lap.j]
    return PPESystem(rows, diag, local[pairs_lap.i[both]], local[pairs_lap.j[both]], c[both],
                     np.asarray(b, dtype=float)[rows], int(unconnected.sum()))


def _row_operator(system: PPESystem):
    """y = A x for the CG loop: the same product as `PPESystem.matvec`, faster.

    The off-diagonal entries are put in row order once (`assemble` already gives them so)
    and each row's sum is one `np.add.reduceat` segment, into preallocated buffers; it
    differs from ``matvec`` only in the order of additions (round-off).
    """
    m = len(system.rows)
    k, l, coef = system.k, system.l, np.asarray(system.coef, dtype=float)
    if len(k) > 1 and np.any(k[1:] < k[:-1]):
        o = np.argsort(k, kind="stable")
        k, l, coef = k[o], l[o], coef[o]
    diag = np.asarray(system.diag, dtype=float)
    if len(k) == 0:
        return lambda x, out: np.multiply(diag, x, out=out)
    count = np.bincount(k, minlength=m)
    nonempty = np.flatnonzero(count)
    starts = (np.cumsum(count) - count)[nonempty]
    every_row = len(nonempty) == m
    buf = np.empty(len(k))
    acc = np.empty(len(nonempty))

    def apply(x, out):
        np.take(x, l, out=buf, mode="clip")   # "raise" would buffer the output
        np.multiply(buf, coef, out=buf)
        if every_row:
            np.add.reduceat(buf, starts, out=out)
        else:
            np.add.reduceat(buf, starts, out=acc)
            out[:] = 0.0
            out[nonempty] = acc
        np.subtract(diag * x, out, out=out)     # A x = diag x - C x
        return out
    return apply


def solve_cg(system: PPESystem, x0: np.ndarray | None, tol: float, maxiter: int,
             precond=None, callback=None):
    """Solve A x = b by preconditioned conjugate gradients.

    The preconditioner is Jacobi (diagonal: z = r / diag) unless ``precond`` gives
    another: a function r -> z = M^-1 r with M symmetric positive definite and fixed for
    the solve (e.g. `CoarseCorrection.operator`); it changes the path to the solution and
    the number of iterations, not the solution (the same stopping test).  Starts from
    ``x0`` (the previous step's pressure: a warm start), stops when |b - A x| <= tol |b|.
    Returns (x, iterations, relative residual).  Raises ``PressureSolveError`` when
    ``maxiter`` iterations do not reach ``tol``.  ``callback(k, residual)``, when given, is
    called with the relative residual |b - A x_k| / |b| of every iterate, k = 0 (the start)
    to the last (the residual history of lesson 06).
    """
    b = system.b
    m = len(b)
    bnorm = float(np.sqrt(b @ b)) if m else 0.0
    if bnorm == 0.0:
        if callback is not None:
            callback(0, 0.0)
        return np.zeros(m), 0, 0.0
    matvec = _row_operator(system)
    if precond is None:
        inv_diag = 1.0 / np.asarray(system.diag, dtype=float)

        def precond(r):
            return r * inv_diag
    x = np.zeros(m) if x0 is None else np.array(x0, dtype=float)
    ap = np.empty(m)
    step = np.empty(m)
    r = b - matvec(x, ap)
    z = precond(r)
    p = z.copy()
    rz = r @ z
    for it in range(maxiter + 1):
        res = float(np.sqrt(r @ r)) / bnorm
        if callback is not None:
            callback(it, res)
        if res <= tol:
            return x, it, res
        if it == maxiter:
            break
        matvec(p, ap)
        alpha = rz / (p @ ap)
        x += np.multiply(alpha, p, out=step)
        r -= np.multiply(alpha, ap, out=step)
        z = precond(r)
        rz_new = r @ z
        p *= rz_new / rz
        p += z
        rz = rz_new
    raise PressureSolveError(
        f"pressure solve did not converge: relative residual {res:.3e} after {maxiter} "
        f"iterations (cg_tol={tol:g}, cg_maxiter={maxiter}); raise cg_maxiter or check "
        f"the scene", iterations=maxiter, residual=res)


class CoarseCorrection:
    """A two-level preconditioner for `solve_cg`:  M^-1 r = D^-1 r + Z E^-1 Z^T r.

    D is the diagonal of A (Jacobi, the fine level).  Z is piecewise constant on
    aggregates: the unknowns binned by position into square cells of side ``cell`` [m]
    (Z_ka = 1 when row k lies in cell a).  E = Z^T A Z is the coarse (Galerkin) matrix,
    small and dense, inverted through its Cholesky factor (numpy.linalg).  Jacobi alone
    removes the particle-scale part of the error quickly but the smooth part (over the
    depth of the water) slowly; the coarse correction takes that part, so CG needs
    several times fewer iterations.

    M is symmetric positive definite for any aggregates and any symmetric positive
    definite E^-1, so CG reaches the same solution to the same tolerance.  That is why
    E^-1 may be kept for ``refresh`` steps (the particles move a fraction of l0 per step,
    so the old coarse matrix stays a good one, and the inversion is the costly part):
    in between, rows are matched to the kept cells by their cell, and rows in a cell not
    kept get the Jacobi part only.  One object serves one run (`NumpyBackend` holds it).
    """

    def __init__(self, cell: float, refresh: int = 20):
        self.cell = float(cell)
        self.refresh = int(refresh)
        self.inversions = 0
        self._cells = None          # sorted cell keys of the kept E^-1
        self._einv = None
        self._age = 0

    def _keys(self, pos):
        c = np.floor(np.asarray(pos, dtype=float) / self.cell).astype(np.int64)
        return c[:, 0] * (1 << 32) + c[:, 1]

    def operator(self, system: PPESystem, pos_rows: np.ndarray):
        """The function r -> M^-1 r for ``system``; ``pos_rows`` are the positions [m] of
        its unknowns (the particles ``system.rows``), shape (m, 2)."""
        inv_diag = 1.0 / np.asarray(system.diag, dtype=float)
        m = len(inv_diag)
        key = self._keys(pos_rows) if m else np.zeros(0, dtype=np.int64)
        if self._einv is None or self._age >= self.refresh:
            self._build(system, key)
        self._age += 1
        cells, einv = self._cells, self._einv
        if einv is None:
            return lambda r: r * inv_diag
        nc = len(cells)
        loc = np.minimum(np.searchsorted(cells, key), nc - 1)
        agg = np.where(cells[loc] == key, loc, nc)   # nc: a cell not kept, no correction
        coarse = np.zeros(nc + 1)

        def apply(r):
            coarse[:nc] = einv @ np.bincount(agg, weights=r, minlength=nc + 1)[:nc]
            z = r * inv_diag
            z += coarse.take(agg)
            return z
        return apply

    def _build(self, system, key):
        self._age = 0
        self._cells = self._einv = None
        if len(key) == 0:
            return
        cells, agg = np.unique(key, return_inverse=True)
        agg = agg.ravel()
        nc = len(cells)
        e = np.bincount(agg * (nc + 1), weights=system.diag, minlength=nc * nc)
        e -= np.bincount(agg[system.k] * nc + agg[system.l], weights=system.coef,
                         minlength=nc * nc)
        try:
            li = _lower_inverse(np.linalg.cholesky(e.reshape(nc, nc)))
        except np.linalg.LinAlgError:
            return                  # not positive definite: Jacobi alone (CG still correct)
        einv = li.T @ li            # E^-1 = L^-T L^-1
        if not np.all(np.isfinite(einv)):
            return
        self._cells, self._einv = cells, 0.5 * (einv + einv.T)
        self.inversions += 1


def _lower_inverse(low, leaf=48):
    """The inverse of a lower-triangular matrix, by halves: [[A, 0], [B, C]]^-1 =
    [[A^-1, 0], [-C^-1 B A^-1, C^-1]] (matrix products do the work; about a third of the
    arithmetic of a general inverse)."""
    n = len(low)
    if n <= leaf:
        return np.linalg.inv(low)
    h = n // 2
    a = _lower_inverse(low[:h, :h], leaf)
    c = _lower_inverse(low[h:, h:], leaf)
    out = np.zeros_like(low)
    out[:h, :h] = a
    out[h:, h:] = c
    out[h:, :h] = -(c @ (low[h:, :h] @ a))
    return out


def solve_dense(system: PPESystem) -> np.ndarray:
    """Direct solve of the same system (Gaussian elimination, as the textbook does)."""
    if len(system.rows) == 0:
        return np.zeros(0)
    return np.linalg.solve(system.dense(), system.b)


def clip_negative(p: np.ndarray) -> np.ndarray:
    """Step 9a: negative pressure is set to zero (the textbook's removeNegativePressure)."""
    return np.maximum(p, 0.0)


def minimum_pressure(pairs_n, p: np.ndarray, takes_part: np.ndarray) -> np.ndarray:
    """Step 9b: P-hat_i = min(P_i, P_j over neighbours j within re_n that take part).

    ``pairs_n`` are the pairs within 2.1 l0 among particles that take part (non-dummy,
    non-ghost).  Used in place of P_i in the gradient (3): every pair then pushes apart,
    which is what keeps the textbook scheme stable.
    """
    phat = np.where(takes_part, p, 0.0).astype(float)
    np.minimum.at(phat, pairs_n.i, p[pairs_n.j])
    return phat
