"""The numba path: the same step as `mps.step`, compiled, with cell lists and fused loops.

Stage by stage it computes what the numpy reference computes (tests hold the two to
1e-9); the loops are fused where that saves a pass over the neighbours:

- `_visc_predict`: stages 1-2 (viscosity (6) + gravity, then u*, r*), cell loop at r^k;
- `_collision`: stage 3, cell loop at r*;
- `_neighbor_csr`: one neighbour list within re_lap at r** (after collision) that serves
  stages 4-10;
- `_density`: stage 4 (number density n*; with the 'mixed' source also div u*);
- `_connect`: stage 8's Dirichlet-connectivity check (breadth-first search);
- `_assemble`: stages 6-8, the sparse rows of Eq. (8) for inner particles (CSR);
- `_pcg`: stage 9, Jacobi-preconditioned conjugate gradients, warm-started;
- `_min_pressure`, `_correct`: stages 9-10 (P-hat, gradient (3), correction);
- `_outflow`: stage 11 and the Courant number.

Compiled with ``cache=True`` so later processes skip the compile.  Loops over particles
use ``prange`` (each iteration writes only its own row, so results do not depend on the
number of threads); sums that cross rows (CG dot products) run serially in a fixed order,
so a run is bitwise reproducible.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .errors import PressureSolveError
from .pressure import NO_EQUATION, SURFACE, INNER
from .scene import FLUID, WALL, DUMMY, GHOST
from .step import StepInfo
from .operators import DIM


@njit(cache=True)
def _cells(pos, awake, cell_size):
    """Counting-sort the awake particles into square cells of side ``cell_size``."""
    n = pos.shape[0]
    xmin = np.inf
    ymin = np.inf
    xmax = -np.inf
    ymax = -np.inf
    for i in range(n):
        if awake[i]:
            x = pos[i, 0]
            y = pos[i, 1]
            xmin = min(xmin, x)
            xmax = max(xmax, x)
            ymin = min(ymin, y)
            ymax = max(ymax, y)
    if xmax < xmin:
        xmin = 0.0
        xmax = 0.0
        ymin = 0.0
        ymax = 0.0
    ncx = int((xmax - xmin) / cell_size) + 1
    ncy = int((ymax - ymin) / cell_size) + 1
    cell_of = np.full(n, -1, np.int64)
    start = np.zeros(ncx * ncy + 1, np.int64)
    for i in range(n):
        if awake[i]:
            c = int((pos[i, 0] - xmin) / cell_size) * ncy + int((pos[i, 1] - ymin) / cell_size)
            cell_of[i] = c
            start[c + 1] += 1
    for c in range(ncx * ncy):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    items = np.empty(start[-1], np.int64)
    for i in range(n):
        c = cell_of[i]
        if c >= 0:
            items[fill[c]] = i
            fill[c] += 1
    return ncx, ncy, start, items, cell_of


@njit(cache=True, parallel=True)
def _visc_predict(pos, vel, kind, awake, re, coef, gx, gy, dt, pos_out, vel_out):
    """Stages 1-2: a = nu <lap u> + g (6) over every awake neighbour; u* = u + dt a;
    r* = r + dt u* (fluid only).  ``coef`` = nu 2d/(lambda0 n0_lap)."""
    ncx, ncy, start, items, cell_of = _cells(pos, awake, re)
    n = pos.shape[0]
    re2 = re * re
    for i in prange(n):
        if kind[i] != FLUID:
            pos_out[i, 0] = pos[i, 0]
            pos_out[i, 1] = pos[i, 1]
            vel_out[i, 0] = vel[i, 0]
            vel_out[i, 1] = vel[i, 1]
            continue
        ax = 0.0
        ay = 0.0
        c = cell_of[i]
        cx = c // ncy
        cy = c % ncy
        for ox in range(max(cx - 1, 0), min(cx + 2, ncx)):
            for oy in range(max(cy - 1, 0), min(cy + 2, ncy)):
                cc = ox * ncy + oy
                for q in range(start[cc], start[cc + 1]):
                    j = items[q]
                    if j == i:
                        continue
                    dx = pos[j, 0] - pos[i, 0]
                    dy = pos[j, 1] - pos[i, 1]
                    d2 = dx * dx + dy * dy
                    if d2 < re2:
                        w = re / np.sqrt(d2) - 1.0
                        ax += (vel[j, 0] - vel[i, 0]) * w
                        ay += (vel[j, 1] - vel[i, 1]) * w
        ux = vel[i, 0] + dt * (coef * ax + gx)
        uy = vel[i, 1] + dt * (coef * ay + gy)
        vel_out[i, 0] = ux
        vel_out[i, 1] = uy
        pos_out[i, 0] = pos[i, 0] + dt * ux
        pos_out[i, 1] = pos[i, 1] + dt * uy


@njit(cache=True, parallel=True)
def _collision(pos, vel, kind, awake, cell_size, dcol, e, dt, pos_out, vel_out):
    """Stage 3: remove the approaching normal velocity of pairs closer than ``dcol``.

    As in the textbook (and `mps.step.collision`): i's neighbours in index order, u_i
    updated as it goes, u_j read from before the stage."""
    ncx, ncy, start, items, cell_of = _cells(pos, awake, cell_size)
    n = pos.shape[0]
    d2col = dcol * dcol
    for i in prange(n):
        vx = vel[i, 0]
        vy = vel[i, 1]
        if kind[i] == FLUID:
            cand = np.empty(64, np.int64)
            nc = 0
            c = cell_of[i]
            cx = c // ncy
            cy = c % ncy
            for ox in range(max(cx - 1, 0), min(cx + 2, ncx)):
                for oy in range(max(cy - 1, 0), min(cy + 2, ncy)):
                    cc = ox * ncy + oy
                    for q in range(start[cc], start[cc + 1]):
                        j = items[q]
                        if j == i:
                            continue
                        dx = pos[j, 0] - pos[i, 0]
                        dy = pos[j, 1] - pos[i, 1]
                        if dx * dx + dy * dy < d2col and nc < 64:
                            # insertion keeps the candidates in index order
                            k = nc
                            while k > 0 and cand[k - 1] > j:
                                cand[k] = cand[k - 1]
                                k -= 1
                            cand[k] = j
                            nc += 1
            for k in range(nc):
                j = cand[k]
                dx = pos[j, 0] - pos[i, 0]
                dy = pos[j, 1] - pos[i, 1]
                r = np.sqrt(dx * dx + dy * dy)
                nx = dx / r
                ny = dy / r
                vn = (vx - vel[j, 0]) * nx + (vy - vel[j, 1]) * ny
                if vn > 0.0:
                    f = 0.5 * (1.0 + e) * vn
                    vx -= f * nx
                    vy -= f * ny
        vel_out[i, 0] = vx
        vel_out[i, 1] = vy
        pos_out[i, 0] = pos[i, 0] + (vx - vel[i, 0]) * dt
        pos_out[i, 1] = pos[i, 1] + (vy - vel[i, 1]) * dt


@njit(cache=True, parallel=True)
def _neighbor_csr(pos, awake, radius):
    """Neighbour list in CSR form: for row i, ``nbr[off[i]:off[i+1]]`` are the awake j != i
    with |r_j - r_i| < radius and ``dist`` their distances."""
    ncx, ncy, start, items, cell_of = _cells(pos, awake, radius)
    n = pos.shape[0]
    r2 = radius * radius
    cnt = np.zeros(n + 1, np.int64)
    for i in prange(n):
        c = cell_of[i]
        if c < 0:
            continue
        cx = c // ncy
        cy = c % ncy
        k = 0
        for ox in range(max(cx - 1, 0), min(cx + 2, ncx)):
            for oy in range(max(cy - 1, 0), min(cy + 2, ncy)):
                cc = ox * ncy + oy
                for q in range(start[cc], start[cc + 1]):
                    j = items[q]
                    if j != i:
                        dx = pos[j, 0] - pos[i, 0]
                        dy = pos[j, 1] - pos[i, 1]
                        if dx * dx + dy * dy < r2:
                            k += 1
        cnt[i + 1] = k
    for i in range(n):
        cnt[i + 1] += cnt[i]
    nbr = np.empty(cnt[n], np.int64)
    dist = np.empty(cnt[n])
    for i in prange(n):
        c = cell_of[i]
        if c < 0:
            continue
        cx = c // ncy
        cy = c % ncy
        k = cnt[i]
        for ox in range(max(cx - 1, 0), min(cx + 2, ncx)):
            for oy in range(max(cy - 1, 0), min(cy + 2, ncy)):
                cc = ox * ncy + oy
                for q in range(start[cc], start[cc + 1]):
                    j = items[q]
                    if j != i:
                        dx = pos[j, 0] - pos[i, 0]
                        dy = pos[j, 1] - pos[i, 1]
                        d2 = dx * dx + dy * dy
                        if d2 < r2:
                            nbr[k] = j
                            dist[k] = np.sqrt(d2)
                            k += 1
    return cnt, nbr, dist


@njit(cache=True, parallel=True)
def _density(pos, vel, kind, awake, off, nbr, dist, re_n, n0, want_div, n_out, div_out):
    """Stage 4: n*_i = sum w(r_ij) within re_n over awake j (dummies included); with
    ``want_div`` also div u* (3)'s companion over non-dummy j, fluid velocities only."""
    n = pos.shape[0]
    for i in prange(n):
        s = 0.0
        dv = 0.0
        if awake[i]:
            for q in range(off[i], off[i + 1]):
                r = dist[q]
                if r < re_n:
                    w = re_n / r - 1.0
                    s += w
                    j = nbr[q]
                    if want_div and kind[j] != DUMMY and kind[i] != DUMMY:
                        uix = vel[i, 0] if kind[i] == FLUID else 0.0
                        uiy = vel[i, 1] if kind[i] == FLUID else 0.0
                        ujx = vel[j, 0] if kind[j] == FLUID else 0.0
                        ujy = vel[j, 1] if kind[j] == FLUID else 0.0
                        dx = pos[j, 0] - pos[i, 0]
                        dy = pos[j, 1] - pos[i, 1]
                        dv += ((ujx - uix) * dx + (ujy - uiy) * dy) / (r * r) * w
        n_out[i] = s
        div_out[i] = DIM / n0 * dv


@njit(cache=True)
def _connect(bc, kind, off, nbr):
    """Stage 8: mark inner particles reachable from a free-surface particle."""
    n = bc.shape[0]
    conn = np.zeros(n, np.bool_)
    queue = np.empty(n, np.int64)
    head = 0
    tail = 0
    for i in range(n):
        if bc[i] == SURFACE:
            conn[i] = True
            queue[tail] = i
            tail += 1
    while head < tail:
        i = queue[head]
        head += 1
        for q in range(off[i], off[i + 1]):
            j = nbr[q]
            if bc[j] == INNER and not conn[j]:
                conn[j] = True
                queue[tail] = j
                tail += 1
    return conn


@njit(cache=True, parallel=True)
def _assemble(bc, kind, off, nbr, dist, conn, re_lap, a_coef, diag_add):
    """Stages 7-8: CSR rows of Eq. (8) for inner particles (local numbering).

    Off-diagonal -c_ij = -a w(r_ij) to inner neighbours; diagonal sum c_ij over every
    non-dummy neighbour + diag_add (compressibility/dt^2), doubled if not connected."""
    n = bc.shape[0]
    local = np.full(n, -1, np.int64)
    m = 0
    for i in range(n):
        if bc[i] == INNER:
            local[i] = m
            m += 1
    rows = np.empty(m, np.int64)
    for i in range(n):
        if local[i] >= 0:
            rows[local[i]] = i
    cnt = np.zeros(m + 1, np.int64)
    for k in prange(m):
        i = rows[k]
        c = 0
        for q in range(off[i], off[i + 1]):
            if bc[nbr[q]] == INNER:
                c += 1
        cnt[k + 1] = c
    for k in range(m):
        cnt[k + 1] += cnt[k]
    col = np.empty(cnt[m], np.int64)
    val = np.empty(cnt[m])
    diag = np.empty(m)
    n_unconn = 0
    for k in prange(m):
        i = rows[k]
        d = 0.0
        p = cnt[k]
        for q in range(off[i], off[i + 1]):
            j = nbr[q]
            if kind[j] == DUMMY:
                continue
            c = a_coef * (re_lap / dist[q] - 1.0)
            d += c
            if bc[j] == INNER:
                col[p] = local[j]
                val[p] = c
                p += 1
        d += diag_add
        if not conn[i]:
            d *= 2.0
        diag[k] = d
    for k in range(m):
        if not conn[rows[k]]:
            n_unconn += 1
    return rows, cnt, col, val, diag, n_unconn


@njit(cache=True)
def _matvec(ptr, col, val, diag, x, out):
    m = diag.shape[0]
    for k in range(m):
        s = diag[k] * x[k]
        for q in range(ptr[k], ptr[k + 1]):
            s -= val[q] * x[col[q]]
        out[k] = s


@njit(cache=True)
def _pcg(ptr, col, val, diag, b, x, tol, maxiter):
    """Stage 9: Jacobi-preconditioned CG from the warm start ``x`` (updated in place).

    Returns (iterations, relative residual, converged)."""
    m = b.shape[0]
    bnorm = 0.0
    for k in range(m):
        bnorm += b[k] * b[k]
    bnorm = np.sqrt(bnorm)
    if m == 0:
        return 0, 0.0, True
    if bnorm == 0.0:
        x[:] = 0.0
        return 0, 0.0, True
    r = np.empty(m)
    z = np.empty(m)
    p = np.empty(m)
    ap = np.empty(m)
    _matvec(ptr, col, val, diag, x, ap)
    rz = 0.0
    rr = 0.0
    for k in range(m):
        r[k] = b[k] - ap[k]
        z[k] = r[k] / diag[k]
        p[k] = z[k]
        rz += r[k] * z[k]
        rr += r[k] * r[k]
    it = 0
    while True:
        res = np.sqrt(rr) / bnorm
        if res <= tol:
            return it, res, True
        if it == maxiter:
            return it, res, False
        _matvec(ptr, col, val, diag, p, ap)
        pap = 0.0
        for k in range(m):
            pap += p[k] * ap[k]
        alpha = rz / pap
        rz_new = 0.0
        rr = 0.0
        for k in range(m):
            x[k] += alpha * p[k]
            r[k] -= alpha * ap[k]
            z[k] = r[k] / diag[k]
            rz_new += r[k] * z[k]
            rr += r[k] * r[k]
        beta = rz_new / rz
        rz = rz_new
        for k in range(m):
            p[k] = z[k] + beta * p[k]
        it += 1


@njit(cache=True, parallel=True)
def _min_pressure(p, kind, awake, off, nbr, dist, re_n, phat):
    """Stage 9b: P-hat_i = min(P_i, P_j) over non-dummy awake j within re_n."""
    n = p.shape[0]
    for i in prange(n):
        if not awake[i] or kind[i] == DUMMY:
            phat[i] = 0.0
            continue
        m = p[i]
        for q in range(off[i], off[i + 1]):
            j = nbr[q]
            if dist[q] < re_n and kind[j] != DUMMY and p[j] < m:
                m = p[j]
        phat[i] = m


@njit(cache=True, parallel=True)
def _correct(pos, vel, p, phat, kind, off, nbr, dist, re_n, coef, dt, pos_out, vel_out):
    """Stage 10: grad P by (3) with (P_j - P-hat_i) over non-dummy j within re_n;
    u = u* - dt/rho grad P, r = r* - dt^2/rho grad P (fluid).  ``coef`` = d/(n0 rho).
    Reads r*, u* and writes the new values to separate arrays (no row sees another
    row's update)."""
    n = p.shape[0]
    for i in prange(n):
        gx = 0.0
        gy = 0.0
        if kind[i] == FLUID:
            for q in range(off[i], off[i + 1]):
                r = dist[q]
                j = nbr[q]
                if r < re_n and kind[j] != DUMMY:
                    w = re_n / r - 1.0
                    f = (p[j] - phat[i]) / (r * r) * w
                    gx += f * (pos[j, 0] - pos[i, 0])
                    gy += f * (pos[j, 1] - pos[i, 1])
        vel_out[i, 0] = vel[i, 0] - dt * coef * gx
        vel_out[i, 1] = vel[i, 1] - dt * coef * gy
        pos_out[i, 0] = pos[i, 0] - dt * dt * coef * gx
        pos_out[i, 1] = pos[i, 1] - dt * dt * coef * gy


@njit(cache=True)
def _outflow(pos, vel, p, kind, xmin, xmax, ymin, ymax):
    """Stage 11: fluid outside the domain becomes ghost; returns (count, max |u|)."""
    out = 0
    umax2 = 0.0
    for i in range(pos.shape[0]):
        if kind[i] != FLUID:
            continue
        x = pos[i, 0]
        y = pos[i, 1]
        if x < xmin or x > xmax or y < ymin or y > ymax:
            kind[i] = GHOST
            p[i] = 0.0
            out += 1
            continue
        u2 = vel[i, 0] * vel[i, 0] + vel[i, 1] * vel[i, 1]
        if u2 > umax2:
            umax2 = u2
    return out, np.sqrt(umax2)


class NumbaBackend:
    """The fast path; same interface and meaning as `mps.step.NumpyBackend`."""
    name = "numba"

    def __init__(self, scene, params, consts):
        self.params, self.c = params, consts
        g = np.asarray(scene.gravity_dir, dtype=float) * params.g
        self.gx, self.gy = float(g[0]), float(g[1])
        self.domain = tuple(float(v) for v in scene.domain)

    def step(self, state, dt):
        from .step import State, active_mask
        P, C = self.params, self.c
        pos, vel = state.pos, state.vel
        kind = state.kind.astype(np.int8)
        n = len(kind)
        awake = active_mask(kind, pos, P) if P.idle_walls else (kind != GHOST)
        pos1, vel1 = np.empty_like(pos), np.empty_like(vel)
        coef_visc = P.nu * 2 * DIM / (C.lambda0 * C.n0_lap)
        _visc_predict(pos, vel, kind, awake, P.re_lap, coef_visc, self.gx, self.gy, dt,
                      pos1, vel1)
        pos2, vel2 = np.empty_like(pos), np.empty_like(vel)
        _collision(pos1, vel1, kind, awake, P.re_lap, P.collision_distance, P.restitution,
                   dt, pos2, vel2)
        off, nbr, dist = _neighbor_csr(pos2, awake, P.re_lap)
        n_star = np.empty(n)
        div = np.empty(n)
        mixed = P.source == "mixed"
        _density(pos2, vel2, kind, awake, off, nbr, dist, P.re_n, C.n0_n, mixed, n_star, div)
        takes = awake & ((kind == FLUID) | (kind == WALL))
        surface = n_star < P.beta * C.n0_n
        bc = np.where(takes, np.where(surface, SURFACE, INNER), NO_EQUATION).astype(np.int8)
        if mixed:
            b_all = -(1.0 - P.mixed_weight) * div / dt + \
                P.mixed_weight * (n_star - C.n0_n) / (C.n0_n * dt * dt)
        else:
            b_all = P.gamma / (dt * dt) * (n_star - C.n0_n) / C.n0_n
        conn = _connect(bc, kind, off, nbr)
        a_coef = 2 * DIM / (C.n0_lap * C.lambda0) / P.rho
        rows, ptr, col, val, diag, n_unconn = _assemble(
            bc, kind, off, nbr, dist, conn, P.re_lap, a_coef, P.compressibility / (dt * dt))
        b = b_all[rows]
        x = state.p[rows].astype(float)
        iters, res, ok = _pcg(ptr, col, val, diag, b, x, P.cg_tol, P.cg_maxiter)
        if not ok:
            raise PressureSolveError(
                f"pressure solve did not converge: relative residual {res:.3e} after "
                f"{iters} iterations (cg_tol={P.cg_tol:g}, cg_maxiter={P.cg_maxiter}); "
                f"raise cg_maxiter or check the scene", iterations=iters, residual=res)
        p = np.zeros(n)
        p[rows] = np.maximum(x, 0.0)
        phat = np.empty(n)
        _min_pressure(p, kind, awake, off, nbr, dist, P.re_n, phat)
        pos3, vel3 = np.empty_like(pos), np.empty_like(vel)
        _correct(pos2, vel2, p, phat, kind, off, nbr, dist, P.re_n, DIM / (C.n0_n * P.rho), dt,
                 pos3, vel3)
        xmin, xmax, ymin, ymax = self.domain
        n_out, umax = _outflow(pos3, vel3, p, kind, xmin, xmax, ymin, ymax)
        n_fluid_inner = int(np.sum((bc == INNER) & (state.kind == FLUID)))
        return State(pos3, vel3, p, kind), StepInfo(
            int(iters), float(res), umax * dt / P.l0, int(np.sum(bc == SURFACE)), len(rows),
            int(n_unconn), int(n_out), n_fluid_inner)
