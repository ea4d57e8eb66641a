"""The numba path on several threads (``NumbaBackend(threads=K)``, opt-in): the same row
kernels as the serial path (`mps.fast.stages`, `mps.fast.neighbors`), run on K chunks of
particles at once.

Why chunks of equal *work*, not equal length.  The scenes number their fluid first (on
the weir at l0 = 0.02 m, particles 0-1534 of 3721 are water), and a fluid row costs far
more than a wall row (dummies have no row at all).  An index range cut into equal halves,
which is what ``prange`` does by default, gave one thread nearly all the work: measured on
the viscosity kernel mid-surge, two threads took 0.213 ms against 0.212 serial.  Cut where
the candidate count reaches half, they took 0.115 ms (1.85x).  `balanced_bounds` makes
those cuts, once per candidate-list rebuild.

Every row kernel here (`candidates`, `viscosity_and_gravity`, `collision`,
`number_density_and_source`, `correct`, each named as its serial twin) computes each row
exactly as the serial one, through the same row-range function (``*_rows``), so its
results do not depend on the thread count: the tests hold them bitwise equal.  The
pressure system is different only in its numbering: `mps.fast.sparse.assemble_blocks`
builds it in blocks along x, one block per thread, and
`mps.fast.solvers.pcg_two_level_blocks` runs both triangular sweeps of each CG iteration
one block per thread (see `mps.fast.sparse`).

Measured on this 2-vCPU VM (paper scene, 3 s of flow, serial and threaded runs in turns):
0.76-0.87x the serial wall time while the machine was quiet; 1.0-1.06x (no gain) in a
phase where the serial runs themselves were 50% slower than usual; and in one benchmark
the first threaded runs took 12x (class scene, 16.3 s) and 1.6x (paper, 19.7 s) the
serial time, with both vCPUs busy: a parallel region waits for its slowest thread, and
a vCPU the host does not run stalls every region.  The row kernels gain 1.5-1.85x on two
threads, the triangular sweeps only about 1.3x even with no synchronisation at all (each
thread sweeping its own block 2,000 times: 14-19 against 23 us serial), so the solve, 40%
of a step, limits the gain.

Hence opt-in, and the serial path is the default everywhere (the dashboard, the web
page, the lessons, the benchmark's ladders): on a machine shared with other work (a
browser, a notebook kernel, another run, another tenant of the host) a descheduled
thread stalls the whole step.

Two defences against that (issue 21).  (1) `prefer_short_wait`: numba picks its OpenMP
layer here (GNU libgomp), whose threads spin up to ~300,000 times at each region's end
before they sleep; beside a busy process the spinning thread takes the time slices its
partner needs, and a step took 20-30x the serial time (measured, class scene beside a
busy loop, see `mps.fast.thread_guard`).  With ``OMP_WAIT_POLICY=PASSIVE`` a waiting
thread sleeps at once: 0.3-1.1x.  (2) The backend's `mps.fast.thread_guard.ThreadGuard`
times its steps and steps serially while threads lose.

Why a short spin, not the passive wait (issue 26, third session).  A sleeping thread must
be woken at each of the step's ~40 parallel regions, and on this VM a wake-up costs tens
of microseconds: on a quiet machine (load < 1.5, paper scene at l0 = 0.02 m, 1.5 s, best
of 3 interleaved runs each) the passive wait gave 4.42 ms per step against 4.91 serial
(1.11x); ``GOMP_SPINCOUNT`` 1000 / 3000 / 10000 (spin that many times, then sleep) gave
3.77 / 3.74 / 3.77 ms (1.30-1.31x), 3000 with the least CPU time (5.68 against 7.4 ms of
CPU per step at 10000).  Beside a CPU hog the unguarded threaded run with 3000 took
2.35x the serial one and the guarded one 0.84x (`benchmarks.hog`): the guard, not the
wait policy, is what keeps a loaded machine safe, and the short spin costs it nothing.
"""
from __future__ import annotations

import os

import numpy as np
from numba import njit, prange

from mps.fast.neighbors import cell_grid, rooms, search_rows, merge_rows
from mps.fast.stages import (viscosity_and_gravity_rows, collision_rows,
                             number_density_and_source_rows, pressure_from_solution,
                             correct_rows, remove_outflow)
from mps.physics.kinds import FLUID


#: libgomp's spin count before a waiting thread sleeps (``GOMP_SPINCOUNT``), asked for by
#: `prefer_short_wait` (see the module docstring for the measurements behind 3000)
SPIN_COUNT = 3000


def prefer_short_wait(environ=None):
    """Ask OpenMP's threads to spin only briefly, then sleep, while they wait
    (``GOMP_SPINCOUNT`` = `SPIN_COUNT` in the process environment, read by libgomp when
    numba first starts its threads; its default spins 100 times longer).

    Done only if nobody chose a wait policy (``OMP_WAIT_POLICY`` or ``GOMP_SPINCOUNT`` set:
    theirs is kept) and numba has not started its threads yet (the policy is read once);
    the process environment, and so child processes, keep it.  Returns True if it set
    the policy.  ``environ`` (default ``os.environ``) is for the tests."""
    env = os.environ if environ is None else environ
    if "OMP_WAIT_POLICY" in env or "GOMP_SPINCOUNT" in env or layer_name() is not None:
        return False
    env["GOMP_SPINCOUNT"] = str(SPIN_COUNT)
    return True


def layer_name():
    """numba's threading layer in use ("omp", "tbb", "workqueue"), or None before numba
    started its threads."""
    import numba
    try:
        return numba.threading_layer()
    except ValueError:
        return None


def ready(two_level=True):
    """True if numba's threads run and the threaded step's kernels are loaded in this
    process (a first threaded step then costs what any other does); ``two_level``: the
    step will solve on blocks (`mps.fast.solvers.pcg_two_level_blocks`; small systems
    do not)."""
    from mps.fast.sparse import assemble_blocks
    from mps.fast.solvers import pcg_two_level_blocks
    kernels = [viscosity_and_gravity, collision, number_density_and_source, correct,
               assemble_blocks]                     # (candidates: not every step)
    if two_level:
        kernels.append(pcg_two_level_blocks)
    return layer_name() is not None and all(k.signatures for k in kernels)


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
def candidates(pos, kind, radius, soff, scol, nparts):
    """`mps.fast.neighbors.candidates` (the Verlet candidate list) with its distance tests
    on ``nparts`` threads, each on a range of rows of equal room
    (`mps.fast.neighbors.rooms`); the same list."""
    grid = cell_grid(pos, kind, radius, FLUID)
    base = rooms(kind, -1, grid)
    n = kind.shape[0]
    tmp = np.empty(base[n], np.int32)
    cnt = np.zeros(n, np.int64)
    bounds = np.empty(nparts + 1, np.int64)
    bounds[0] = 0
    bounds[nparts] = n
    for c in range(1, nparts):
        bounds[c] = min(np.searchsorted(base, base[n] * c // nparts), n)
    for c in prange(nparts):
        search_rows(bounds[c], bounds[c + 1], pos, radius, grid, base, cnt, tmp)
    return merge_rows(kind, soff, scol, base, cnt, tmp)


@njit(parallel=True, cache=True, error_model="numpy")
def viscosity_and_gravity(bounds, pos, vel, kind, awake, coff, cand, re, coef, gx, gy, dt,
                          pos_out, vel_out, tmpj, tmpd):
    """`mps.fast.stages.viscosity_and_gravity` (stages 1-2, Eqs. (6), (2)) on one thread
    per range of ``bounds``, each with its own part of the scratch ``tmpj``/``tmpd`` (each
    part must hold the widest candidate row)."""
    nc = bounds.shape[0] - 1
    w = tmpj.shape[0] // nc
    for c in prange(nc):
        viscosity_and_gravity_rows(bounds[c], bounds[c + 1], pos, vel, kind, awake, coff,
                                   cand, re, coef, gx, gy, dt, pos_out, vel_out,
                                   tmpj[c * w:(c + 1) * w], tmpd[c * w:(c + 1) * w])


@njit(parallel=True, cache=True, error_model="numpy")
def collision(bounds, pos, vel, kind, awake, coff, cand, dcol, e, dt, pos_out, vel_out):
    """`mps.fast.stages.collision` (stage 3) on one thread per range of ``bounds``."""
    for c in prange(bounds.shape[0] - 1):
        collision_rows(bounds[c], bounds[c + 1], pos, vel, kind, awake, coff, cand, dcol,
                       e, dt, pos_out, vel_out)


@njit(parallel=True, cache=True, error_model="numpy")
def number_density_and_source(bounds, pos, vel, kind, awake, coff, cand, radius, re_n, n0,
                              beta, mixed, gamma, mw, dt, off, offn, nbr, inv, tmpj, tmpd,
                              n_out, bc, b_all, ends):
    """`mps.fast.stages.number_density_and_source` (stages 4-6, Eqs. (4), (5), (8)) on one
    thread per range of ``bounds``.

    Range c writes its neighbours from ``coff[bounds[c]]`` on (a row has no more
    neighbours than candidates, so the ranges cannot overlap), with its own part of the
    scratch ``tmpj``/``tmpd`` (each part must hold twice the widest candidate row); the ranges
    are then moved down to close the gaps, which gives the serial kernel's ``off``,
    ``offn``, ``nbr`` and ``inv`` exactly.  ``ends`` (length nc) is scratch."""
    nc = bounds.shape[0] - 1
    w = tmpj.shape[0] // nc
    counts = np.zeros((nc, 3), np.int64)
    for c in prange(nc):
        lo = bounds[c]
        kn, ns, ni, nfi = number_density_and_source_rows(
            lo, bounds[c + 1], coff[lo], pos, vel, kind, awake, coff, cand, radius, re_n, n0,
            beta, mixed, gamma, mw, dt, off, offn, nbr, inv, tmpj[c * w:(c + 1) * w],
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


@njit(parallel=True, cache=True, error_model="numpy")
def correct(bounds, m, rows, x, pos, vel, kind, awake, off, offn, nbr, inv, re_n, coef, dt,
            xmin, xmax, ymin, ymax, p, x_hist, pm, phat, pos_out, vel_out, cmps=False):
    """`mps.fast.stages.correct` (stages 9b-11, Eq. (3); with ``cmps`` the CMPS gradient,
    `mps.fast.stages.correct_cmps`) with P-hat, the gradient and the correction on one
    thread per range of ``bounds``."""
    pressure_from_solution(m, rows, x, kind, p, x_hist, pm)
    for c in prange(bounds.shape[0] - 1):
        correct_rows(bounds[c], bounds[c + 1], pos, vel, kind, awake, off, offn, nbr, inv,
                     re_n, coef, dt, p, pm, phat, pos_out, vel_out, cmps)
    return remove_outflow(pos_out, vel_out, kind, xmin, xmax, ymin, ymax, p)

