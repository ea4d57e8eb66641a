"""The compiled twins of the numpy stages in `mps.physics.step`, one particle row at a time.

Each stage is a serial function over all particles and a ``*_rows(lo, hi, ...)`` function
for the rows lo..hi-1 that does the work; rows are independent, so `mps.fast.threaded`
runs the same ``*_rows`` on several ranges at once and gets the same bits.  Stage by stage,
here and its numpy twin (the tests hold the two paths to 1e-9):

- `active_mask`: `mps.physics.step.active_mask` (idle walls);
- `viscosity_and_gravity` (stages 1-2, Eqs. (6) and (2)):
  `mps.physics.step.viscosity_and_gravity` followed by `mps.physics.step.predict`;
- `collision` (stage 3): `mps.physics.step.collision`;
- `number_density_and_source` (stages 4-6, Eqs. (4), (5) and the source of (8)):
  `mps.physics.operators.number_density`, `mps.physics.pressure.classify` and
  `mps.physics.pressure.source_term` (or `mps.physics.pressure.mixed_source_term`);
- `correct` (stages 9b-11, Eq. (3)): the end of `mps.physics.step.pressure_step` (P >= 0
  and P-hat), `mps.physics.step.correct` and `mps.physics.step.remove_outflow`;
- the schemes of issue 18 (each run after the stage it modifies, serially also on threads):
  `hs_source` (``Params.source`` 'hs', 'hs-ecs'): `mps.physics.operators.
  number_density_rate` with `mps.physics.pressure.hs_source_term` (+ `ecs_term`), written
  over the textbook source `number_density_and_source` left in ``b_all``;
  `quasi_compressible` (``Params.compressibility_form``): `mps.physics.pressure.
  quasi_compressible_term`, added to ``b_all``; `correct_cmps` (``Params.gradient``
  'cmps'): `correct` with `mps.physics.operators.gradient_cmps` (P_i + P_j) in place of
  Eq. (3).

The pressure system in between (assembly and solve, stages 7-9) is in `mps.fast.sparse`
and `mps.fast.solvers`.  Every weight is Eq. (5) of `mps.fast.kernel.weight`.  The kernels
read the candidate list of `mps.fast.neighbors` (CSR ``coff, cand``) and take only the
pairs within their own radius among awake particles; their inner loops are branch-free
where the distance tests are unpredictable (a mispredicted branch costs more than a sqrt).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from mps.fast.kernel import weight
from mps.physics.kinds import FLUID, WALL, DUMMY, GHOST
from mps.physics.operators import DIM
from mps.physics.pressure import NO_EQUATION, SURFACE, INNER


@njit(cache=True, error_model="numpy")
def active_mask(kind, pos, idle, R, out):
    """Twin of `mps.physics.step.active_mask` (the particles that take part in the loops),
    written to ``out``: non-ghosts; with ``idle`` only the walls and dummies in the 3x3
    block of cells (side R = 2 re_lap + l0) around a cell holding fluid."""
    n = kind.shape[0]
    nfluid = 0
    for i in range(n):
        out[i] = kind[i] != GHOST
        if kind[i] == FLUID:
            nfluid += 1
    if not idle:
        return
    if nfluid == 0:
        for i in range(n):
            out[i] = False
        return
    ox = np.inf
    oy = np.inf
    for i in range(n):
        if out[i]:
            ox = min(ox, pos[i, 0])
            oy = min(oy, pos[i, 1])
    cx = np.zeros(n, np.int64)
    cy = np.zeros(n, np.int64)
    mx = 0
    my = 0
    for i in range(n):
        if out[i]:
            cx[i] = int(math.floor((pos[i, 0] - ox) / R)) + 1
            cy[i] = int(math.floor((pos[i, 1] - oy) / R)) + 1
            mx = max(mx, cx[i])
            my = max(my, cy[i])
    nx = mx + 2
    ny = my + 2
    wet = np.zeros((nx, ny), np.bool_)
    for i in range(n):
        if kind[i] == FLUID:
            wet[cx[i], cy[i]] = True
    for i in range(n):
        if out[i] and kind[i] != FLUID:
            near = False
            for a in range(cx[i] - 1, cx[i] + 2):
                for b in range(cy[i] - 1, cy[i] + 2):
                    if wet[a, b]:
                        near = True
            out[i] = near


@njit(cache=True, error_model="numpy", inline="always")
def within(i, pos, awake, coff, cand, r2, tmpj, tmpd):
    """The awake candidates of particle ``i`` closer than sqrt(``r2``), compacted into the
    scratch: their indices in ``tmpj[:k]``, their distances r in ``tmpd[:k]``; returns k.
    Every candidate is written and the end advanced only for those inside (no branch),
    then the square roots are taken in a loop of their own (`fluid_row`,
    `viscosity_and_gravity_rows`)."""
    x = pos[i, 0]
    y = pos[i, 1]
    kc = 0
    for q in range(coff[i], coff[i + 1]):
        j = cand[q]
        dx = pos[j, 0] - x
        dy = pos[j, 1] - y
        d2 = dx * dx + dy * dy
        tmpj[kc] = j
        tmpd[kc] = d2
        kc += awake[j] & (d2 < r2)
    for q in range(kc):
        tmpd[q] = np.sqrt(tmpd[q])
    return kc


@njit(cache=True, error_model="numpy")
def viscosity_and_gravity(pos, vel, kind, awake, coff, cand, re, coef, gx, gy, dt, pos_out,
                          vel_out, tmpj, tmpd):
    """Stages 1-2, twin of `mps.physics.step.viscosity_and_gravity` followed by
    `mps.physics.step.predict`: a = nu <lap u> + g with the Laplacian of Eq. (6) over every
    awake neighbour within ``re`` (= re_lap); then Eq. (2)'s explicit part u* = u + dt a,
    r* = r + dt u* (fluid only; other rows copied).  ``coef`` = nu 2d/(lambda0 n0_lap).
    ``tmpj``/``tmpd``: scratch of the widest candidate row."""
    viscosity_and_gravity_rows(0, pos.shape[0], pos, vel, kind, awake, coff, cand, re, coef,
                               gx, gy, dt, pos_out, vel_out, tmpj, tmpd)


@njit(cache=True, error_model="numpy")
def viscosity_and_gravity_rows(lo, hi, pos, vel, kind, awake, coff, cand, re, coef, gx, gy,
                               dt, pos_out, vel_out, tmpj, tmpd):
    """`viscosity_and_gravity` (Eqs. (6), (2)) for the particles lo..hi-1 (rows are
    independent).  As `fluid_row` does, a row first compacts its candidates within ``re``
    (awake) into the scratch ``tmpj``/``tmpd``, takes their square roots in a loop of
    their own, then sums: 18% less CPU time than the one branch-free loop over every
    candidate it replaced (paper scene, l0 = 0.02 m), the same bits (the terms it skips
    were exact zeros)."""
    re2 = re * re
    for i in range(lo, hi):
        if kind[i] != FLUID:
            pos_out[i, 0] = pos[i, 0]
            pos_out[i, 1] = pos[i, 1]
            vel_out[i, 0] = vel[i, 0]
            vel_out[i, 1] = vel[i, 1]
            continue
        vix = vel[i, 0]
        viy = vel[i, 1]
        kc = within(i, pos, awake, coff, cand, re2, tmpj, tmpd)
        ax = 0.0
        ay = 0.0
        for q in range(kc):
            j = tmpj[q]
            w = weight(re, 1.0 / tmpd[q])
            ax += (vel[j, 0] - vix) * w
            ay += (vel[j, 1] - viy) * w
        ux = vel[i, 0] + dt * (coef * ax + gx)
        uy = vel[i, 1] + dt * (coef * ay + gy)
        vel_out[i, 0] = ux
        vel_out[i, 1] = uy
        pos_out[i, 0] = pos[i, 0] + dt * ux
        pos_out[i, 1] = pos[i, 1] + dt * uy


@njit(cache=True, error_model="numpy")
def collision(pos, vel, kind, awake, coff, cand, dcol, e, dt, pos_out, vel_out):
    """Stage 3, twin of `mps.physics.step.collision`: remove the approaching normal
    velocity of pairs closer than ``dcol`` (restitution ``e``).

    As in the textbook: i's neighbours in index order (the candidate rows are sorted), u_i
    updated as it goes, u_j read from before the stage."""
    collision_rows(0, pos.shape[0], pos, vel, kind, awake, coff, cand, dcol, e, dt, pos_out,
                   vel_out)


@njit(cache=True, error_model="numpy")
def collision_rows(lo, hi, pos, vel, kind, awake, coff, cand, dcol, e, dt, pos_out,
                   vel_out):
    """`collision` for the particles lo..hi-1 (each row reads u_j from before the stage,
    so rows are independent)."""
    d2col = dcol * dcol
    for i in range(lo, hi):
        vx = vel[i, 0]
        vy = vel[i, 1]
        if kind[i] == FLUID:
            x = pos[i, 0]
            y = pos[i, 1]
            for q in range(coff[i], coff[i + 1]):
                j = cand[q]
                if not awake[j]:
                    continue
                dx = pos[j, 0] - x
                dy = pos[j, 1] - y
                d2 = dx * dx + dy * dy
                if d2 < d2col:
                    r = np.sqrt(d2)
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


@njit(cache=True, error_model="numpy")
def number_density_and_source(pos, vel, kind, awake, coff, cand, radius, re_n, n0, beta,
                              mixed, gamma, mw, dt, off, offn, nbr, inv, tmpj, tmpd, n_out,
                              bc, b_all):
    """Stages 4-6 with the neighbour filter they need, in one pass over the particles:
    twin of `mps.physics.operators.number_density` (Eq. (4) with the weight (5)),
    `mps.physics.pressure.classify` and the source term of Eq. (8)
    (`mps.physics.pressure.source_term`, or `mps.physics.pressure.mixed_source_term` with
    ``mixed``), the first part of `mps.physics.step.pressure_step`.

    Neighbours within ``radius`` at ``pos`` among awake particles (CSR, ``inv`` = 1/r):
    row i holds first the neighbours closer than ``re_n`` (``off[i]:offn[i]``), then the
    others up to ``radius`` (``offn[i]:off[i+1]``), each group in index order.  Dummies
    get empty rows: nothing is computed *for* a dummy, it only appears as a neighbour.
    A fluid row compacts its candidates within the radius first and then takes their
    square roots in a loop of their own (`fluid_row`: its radius test is unpredictable);
    a wall row branches on the radius test (predictable there, and it skips a sqrt and a
    division for the ~30 % of candidates outside).  ``tmpj``/``tmpd``: scratch of twice
    the widest candidate row.

    Then n*_i = sum w(r_ij) within re_n over awake j (dummies included); the boundary
    class; the source term (textbook, or with ``mixed`` the Tanaka & Masunaga mix with
    div u* over non-dummy j, fluid velocities only).
    Returns (n_surface, n_inner, n_fluid_inner)."""
    off[0] = 0
    kn, ns, ni, nfi = number_density_and_source_rows(
        0, pos.shape[0], 0, pos, vel, kind, awake, coff, cand, radius, re_n, n0, beta, mixed,
        gamma, mw, dt, off, offn, nbr, inv, tmpj, tmpd, n_out, bc, b_all)
    return ns, ni, nfi


@njit(cache=True, error_model="numpy")
def fluid_row(i, kn, pos, awake, coff, cand, r2, re_n, offn, nbr, inv, tmpj, tmpd):
    """The neighbour row of a fluid particle i for `number_density_and_source_rows`, in
    three branch-free passes over its candidates (issue 26; the same bits as the one
    branching loop it replaced, and 25-40% less CPU time on the fluid rows of the paper
    scene at l0 = 0.02 m, whose radius test is unpredictable): (1) the candidates within
    the radius (squared distance below ``r2``, awake) compacted into ``tmpj``/``tmpd``
    (every candidate written, the end advanced only for those); (2) their distances r =
    sqrt(d^2), a loop with no branch and no gather; (3) the split at ``re_n``: the near
    ones written to ``nbr``/``inv`` from ``kn`` on, summing w(r) (Eq. (5)), the others
    to the scratch's upper half and then after the near ones (``offn[i]`` between).
    ``tmpj``/``tmpd`` must hold twice the widest candidate row.  Returns (entries end,
    n*_i)."""
    kc = within(i, pos, awake, coff, cand, r2, tmpj, tmpd)
    half = tmpj.shape[0] // 2
    kf = 0
    s = 0.0
    for q in range(kc):
        r = tmpd[q]
        ir = 1.0 / r
        near = r < re_n
        j = tmpj[q]
        nbr[kn] = j
        inv[kn] = ir
        kn += near
        tmpj[half + kf] = j
        tmpd[half + kf] = ir
        kf += 1 - near
        s += weight(re_n, ir) if near else 0.0
    offn[i] = kn
    for q in range(kf):
        nbr[kn] = tmpj[half + q]
        inv[kn] = tmpd[half + q]
        kn += 1
    return kn, s


@njit(cache=True, error_model="numpy")
def number_density_and_source_rows(lo, hi, kn, pos, vel, kind, awake, coff, cand, radius,
                                   re_n, n0, beta, mixed, gamma, mw, dt, off, offn, nbr, inv,
                                   tmpj, tmpd, n_out, bc, b_all):
    """`number_density_and_source` (Eqs. (4), (5), (8)) for the particles lo..hi-1, their
    neighbours written from ``nbr[kn]`` on (``off[i + 1]`` and ``offn[i]`` for i in
    lo..hi-1; ``off[lo]`` is the caller's).  Fluid rows by `fluid_row` (so ``tmpj``/``tmpd``
    hold twice the widest candidate row), wall rows by a branching loop.  Returns (entries
    end, n_surface, n_inner, n_fluid_inner) of these rows."""
    r2 = radius * radius
    ns = 0
    ni = 0
    nfi = 0
    for i in range(lo, hi):
        s = 0.0
        ki = kind[i]
        start = kn
        if awake[i] and ki == FLUID:
            kn, s = fluid_row(i, kn, pos, awake, coff, cand, r2, re_n, offn, nbr, inv, tmpj,
                              tmpd)
        elif awake[i] and ki != DUMMY:
            x = pos[i, 0]
            y = pos[i, 1]
            kf = 0
            for q in range(coff[i], coff[i + 1]):
                j = cand[q]
                dx = pos[j, 0] - x
                dy = pos[j, 1] - y
                d2 = dx * dx + dy * dy
                # a wall row: a branch on "within radius" (its candidates are mostly the
                # wall lattice, so the branch is predictable; 13% faster here than the
                # compacting loop of `fluid_row`)
                if awake[j] and d2 < r2:
                    r = np.sqrt(d2)
                    ir = 1.0 / r
                    if r < re_n:
                        nbr[kn] = j
                        inv[kn] = ir
                        kn += 1
                        s += weight(re_n, ir)
                    else:
                        tmpj[kf] = j
                        tmpd[kf] = ir
                        kf += 1
            offn[i] = kn
            for q in range(kf):
                nbr[kn] = tmpj[q]
                inv[kn] = tmpd[q]
                kn += 1
        else:
            offn[i] = kn
        off[i + 1] = kn
        n_out[i] = s
        if awake[i] and (ki == FLUID or ki == WALL):
            if s < beta * n0:
                bc[i] = SURFACE
                ns += 1
            else:
                bc[i] = INNER
                ni += 1
                if ki == FLUID:
                    nfi += 1
        elif ki == WALL:
            # an idle wall (out of every loop): n* = 0 < beta n0, a free-surface particle
            # as in `mps.physics.pressure.classify`; it has no neighbours, so it changes
            # nothing but the count
            bc[i] = SURFACE
            ns += 1
        else:
            bc[i] = NO_EQUATION
        if mixed:
            dv = 0.0
            if ki != DUMMY:
                uix = vel[i, 0] if ki == FLUID else 0.0
                uiy = vel[i, 1] if ki == FLUID else 0.0
                for q in range(start, offn[i]):
                    j = nbr[q]
                    if kind[j] != DUMMY:
                        ir = inv[q]
                        ujx = vel[j, 0] if kind[j] == FLUID else 0.0
                        ujy = vel[j, 1] if kind[j] == FLUID else 0.0
                        dx = pos[j, 0] - pos[i, 0]
                        dy = pos[j, 1] - pos[i, 1]
                        dv += (((ujx - uix) * dx + (ujy - uiy) * dy) * ir * ir
                               * weight(re_n, ir))
            div = DIM / n0 * dv
            b_all[i] = -(1.0 - mw) * div / dt + mw * (s - n0) / (n0 * dt * dt)
        else:
            b_all[i] = gamma / (dt * dt) * (s - n0) / n0
    return kn, ns, ni, nfi


@njit(cache=True, error_model="numpy")
def correct(m, rows, x, pos, vel, kind, awake, off, offn, nbr, inv, re_n, coef, dt,
            xmin, xmax, ymin, ymax, p, x_hist, pm, phat, pos_out, vel_out, cmps=False):
    """Stages 9b-11 in one pass, twin of the end of `mps.physics.step.pressure_step`
    (`mps.physics.pressure.clip_negative`, `mps.physics.pressure.minimum_pressure`), of
    `mps.physics.step.correct` and of `mps.physics.step.remove_outflow`.

    P from the solution (negative values clipped, 0 off the system; the unclipped solution
    also goes to ``x_hist`` for the next warm start); P-hat_i = min(P_i, P_j) over
    non-dummy awake j within re_n; grad P by Eq. (3) with (P_j - P-hat_i) over non-dummy j
    within re_n; u = u* - dt/rho grad P, r = r* - dt^2/rho grad P (fluid; ``coef`` =
    d/(n0 rho)); then fluid outside the domain becomes ghost (P = 0).  Reads r*, u*,
    writes new arrays.  Returns (outflow count, max |u| over fluid that stayed).  ``cmps``:
    the CMPS pair term instead (`correct_cmps`)."""
    pressure_from_solution(m, rows, x, kind, p, x_hist, pm)
    correct_rows(0, pos.shape[0], pos, vel, kind, awake, off, offn, nbr, inv, re_n, coef,
                 dt, p, pm, phat, pos_out, vel_out, cmps)
    return remove_outflow(pos_out, vel_out, kind, xmin, xmax, ymin, ymax, p)


@njit(cache=True, error_model="numpy")
def pressure_from_solution(m, rows, x, kind, p, x_hist, pm):
    """P of every particle from the solution ``x`` of the system's rows ``rows[:m]``
    (`correct`'s first part; `mps.physics.pressure.clip_negative`)."""
    n = kind.shape[0]
    for i in range(n):
        p[i] = 0.0
        x_hist[i] = 0.0
    for k in range(m):
        v = x[k]
        x_hist[rows[k]] = v
        p[rows[k]] = v if v > 0.0 else 0.0
    # pm: P with +inf for dummies (they take no part in P-hat), so the min has no branch
    for i in range(n):
        pm[i] = np.inf if kind[i] == DUMMY else p[i]


@njit(cache=True, error_model="numpy")
def correct_rows(lo, hi, pos, vel, kind, awake, off, offn, nbr, inv, re_n, coef, dt, p, pm,
                 phat, pos_out, vel_out, cmps=False):
    """P-hat, the gradient (3) and the correction of `correct` for particles lo..hi-1
    (rows are independent: they read P, not each other's results).  Twin of
    `mps.physics.pressure.minimum_pressure` and `mps.physics.step.correct`; with ``cmps``
    the pair term is CMPS's (P_i + P_j) (`correct_cmps`)."""
    for i in range(lo, hi):
        ki = kind[i]
        if not awake[i] or ki == DUMMY:
            phat[i] = 0.0
        else:
            mn = p[i]
            for q in range(off[i], offn[i]):
                mn = min(mn, pm[nbr[q]])
            phat[i] = mn
        if ki != FLUID:
            vel_out[i, 0] = vel[i, 0]
            vel_out[i, 1] = vel[i, 1]
            pos_out[i, 0] = pos[i, 0]
            pos_out[i, 1] = pos[i, 1]
            continue
        gx = 0.0
        gy = 0.0
        xi = pos[i, 0]
        yi = pos[i, 1]
        ph = phat[i]
        for q in range(off[i], offn[i]):
            j = nbr[q]
            ir = inv[q]
            pij = (p[i] + p[j]) if cmps else (p[j] - ph)
            f = (pij * ir * ir * weight(re_n, ir)) if kind[j] != DUMMY else 0.0
            gx += f * (pos[j, 0] - xi)
            gy += f * (pos[j, 1] - yi)
        ux = vel[i, 0] - dt * coef * gx
        uy = vel[i, 1] - dt * coef * gy
        px = pos[i, 0] - dt * dt * coef * gx
        py = pos[i, 1] - dt * dt * coef * gy
        vel_out[i, 0] = ux
        vel_out[i, 1] = uy
        pos_out[i, 0] = px
        pos_out[i, 1] = py


@njit(cache=True, error_model="numpy")
def remove_outflow(pos_out, vel_out, kind, xmin, xmax, ymin, ymax, p):
    """Stage 11 of `correct`, after every gradient is taken (they read P of the particles
    leaving): fluid outside the domain becomes ghost.  Returns (outflow count, max |u|
    over fluid that stayed)."""
    out = 0
    umax2 = 0.0
    for i in range(kind.shape[0]):
        if kind[i] != FLUID:
            continue
        px = pos_out[i, 0]
        py = pos_out[i, 1]
        if px < xmin or px > xmax or py < ymin or py > ymax:
            kind[i] = GHOST
            p[i] = 0.0
            out += 1
            continue
        u2 = vel_out[i, 0] * vel_out[i, 0] + vel_out[i, 1] * vel_out[i, 1]
        if u2 > umax2:
            umax2 = u2
    return out, np.sqrt(umax2)



# the schemes of issue 18 -------------------------------------------------------------

@njit(cache=True, error_model="numpy")
def hs_source(pos, vel, kind, bc, off, offn, nbr, inv, re_n, n0, dt, n_star, ecs, b_all):
    """Stage 6 for ``Params.source`` 'hs' (``ecs`` False) or 'hs-ecs' (True), inner rows:
    the twin of `mps.physics.operators.number_density_rate`,
    `mps.physics.pressure.hs_source_term` and `mps.physics.pressure.ecs_term`.

    (Dn/Dt)_i = -sum_j re/r_ij^3 (r_j - r_i).(u_j - u_i) over non-dummy j within re_n
    (``nbr[off[i]:offn[i]]``; u* of fluid, 0 for walls); b_i = (Dn/Dt)_i/(n0 dt), plus with
    ``ecs`` |(n*_i - n0)/n0| (Dn/Dt)_i/(n0 dt) + |dt (Dn/Dt)_i/n0| (n*_i - n0)/(n0 dt^2).
    (dw/dr = -re/r^2 is the derivative of Eq. (5), `mps.fast.kernel.weight`.)"""
    for i in range(kind.shape[0]):
        if bc[i] != INNER:
            continue
        ki = kind[i]
        uix = vel[i, 0] if ki == FLUID else 0.0
        uiy = vel[i, 1] if ki == FLUID else 0.0
        s = 0.0
        for q in range(off[i], offn[i]):
            j = nbr[q]
            kj = kind[j]
            if kj == DUMMY:
                continue
            ujx = vel[j, 0] if kj == FLUID else 0.0
            ujy = vel[j, 1] if kj == FLUID else 0.0
            ir = inv[q]
            dx = pos[j, 0] - pos[i, 0]
            dy = pos[j, 1] - pos[i, 1]
            s += -re_n * ir * ir * ir * ((ujx - uix) * dx + (ujy - uiy) * dy)
        b = s / (n0 * dt)
        if ecs:
            err = (n_star[i] - n0) / n0
            b = b + (abs(err) * s / (n0 * dt) + abs(dt * s / n0) * err / (dt * dt))
        b_all[i] = b


@njit(cache=True, error_model="numpy")
def quasi_compressible(bc, p_prev, coef, b_all):
    """b_i += coef P^k_i for the inner rows, ``coef`` = compressibility/dt^2: the twin of
    `mps.physics.pressure.quasi_compressible_term`."""
    for i in range(bc.shape[0]):
        if bc[i] == INNER:
            b_all[i] = b_all[i] + coef * p_prev[i]


@njit(cache=True, error_model="numpy")
def correct_cmps(m, rows, x, pos, vel, kind, awake, off, offn, nbr, inv, re_n, coef, dt,
                 xmin, xmax, ymin, ymax, p, x_hist, pm, phat, pos_out, vel_out):
    """`correct` with the CMPS gradient (``Params.gradient`` 'cmps'): the twin of
    `mps.physics.step.correct` with `mps.physics.operators.gradient_cmps`:
    (d/n0) sum (P_i + P_j)/r^2 (r_j - r_i) w over non-dummy j within re_n corrects u* and
    r* of fluid particles.  P-hat is still computed (the state reports it, as `correct`
    does) but the pair term does not read it (why: `operators.gradient_cmps`).  The rows
    are `correct_rows` with ``cmps`` (so `mps.fast.threaded.correct` runs them on
    threads too)."""
    return correct(m, rows, x, pos, vel, kind, awake, off, offn, nbr, inv, re_n, coef, dt,
                   xmin, xmax, ymin, ymax, p, x_hist, pm, phat, pos_out, vel_out, True)
