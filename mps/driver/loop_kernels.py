"""Compiled bookkeeping of the run loop: the per-step checks and gauge sums in one pass.

`mps.driver.simulate.run` checks the state after every step (finite values, a fluid particle
through a wall) and the gauges sum over the particles (counts, energies, discharge
through a section).  In numpy each of these is a handful of whole-array operations, a
few microseconds each; at a millisecond per step on the class scene they added up to a
fifth of the run.  With numba installed the same quantities come from the single loops
below; without it (in the browser) the numpy code in `mps.driver.simulate`, `mps.driver.gauges` and
`mps.driver.hydrograph` runs instead.  ``tests/driver/test_loop_kernels.py`` holds the two to the
same answers.

``AVAILABLE`` says whether the compiled versions exist.
"""
from __future__ import annotations

import numpy as np

from mps.physics.kinds import FLUID, GHOST
try:
    from numba import njit
except ImportError:                      # pragma: no cover - the browser has no numba
    njit = None

AVAILABLE = njit is not None


def _step_checks(pos, vel, p, kind, solids, h):
    """After a step: (first bad particle, first particle through a wall, non-ghost
    count, max |u|^2 over fluid).

    *bad*: the first fluid particle with a non-finite position or velocity, else the first
    particle with a non-finite pressure, else -1 (`mps.driver.simulate._first_bad` and the
    pressure test that follows it).  *wall*: for the first solid (x0, x1, y0, y1) that
    holds one, the first fluid particle more than ``h`` inside it, else -1
    (`mps.driver.simulate._through_wall`).
    """
    n = kind.shape[0]
    ns = solids.shape[0]
    first_wall = np.full(max(ns, 1), -1, np.int64)
    bad_fluid = -1
    bad_p = -1
    active = 0
    umax2 = 0.0
    for i in range(n):
        k = kind[i]
        if k != GHOST:
            active += 1
        if bad_p < 0 and not np.isfinite(p[i]):
            bad_p = i
        if k != FLUID:
            continue
        x = pos[i, 0]
        y = pos[i, 1]
        ux = vel[i, 0]
        uy = vel[i, 1]
        if not (np.isfinite(x) and np.isfinite(y) and np.isfinite(ux) and np.isfinite(uy)):
            if bad_fluid < 0:
                bad_fluid = i
            continue
        u2 = ux * ux + uy * uy
        if u2 > umax2:
            umax2 = u2
        for s in range(ns):
            if first_wall[s] < 0 and (x > solids[s, 0] + h) and (x < solids[s, 1] - h) \
                    and (y > solids[s, 2] + h) and (y < solids[s, 3] - h):
                first_wall[s] = i
    wall = -1
    for s in range(ns):
        if first_wall[s] >= 0:
            wall = first_wall[s]
            break
    bad = bad_fluid if bad_fluid >= 0 else bad_p
    return bad, wall, active, umax2


def _totals(pos, vel, kind, gx, gy):
    """(fluid count, ghost count, sum |u|^2 over fluid, sum r.g over fluid)."""
    nf = 0
    ng = 0
    v2 = 0.0
    rg = 0.0
    for i in range(kind.shape[0]):
        if kind[i] == FLUID:
            nf += 1
            v2 += vel[i, 0] * vel[i, 0] + vel[i, 1] * vel[i, 1]
            rg += pos[i, 0] * gx + pos[i, 1] * gy
        elif kind[i] == GHOST:
            ng += 1
    return nf, ng, v2, rg


def _front(pos, kind):
    """(number of fluid particles, largest x among them)."""
    nf = 0
    xmax = -np.inf
    for i in range(kind.shape[0]):
        if kind[i] == FLUID:
            nf += 1
            if pos[i, 0] > xmax:
                xmax = pos[i, 0]
    return nf, xmax


def _crossings(x, prev_x, prev_fluid, kind, u, sections, half, count, usum):
    """For each section X: net number of particles that were fluid at the previous
    record and crossed X downstream (``count``), and the sum of u_x over fluid particles
    with |x - X| < ``half`` (``usum``); both accumulated into the given arrays."""
    ns = sections.shape[0]
    for s in range(ns):
        count[s] = 0
        usum[s] = 0.0
    for i in range(x.shape[0]):
        xi = x[i]
        if prev_fluid[i]:
            xp = prev_x[i]
            for s in range(ns):
                X = sections[s]
                before = xp < X
                after = xi >= X
                if before and after:
                    count[s] += 1
                elif (not before) and (not after):
                    count[s] -= 1
        if kind[i] == FLUID:
            for s in range(ns):
                if abs(xi - sections[s]) < half:
                    usum[s] += u[i]


if AVAILABLE:
    step_checks = njit(cache=True)(_step_checks)
    totals = njit(cache=True)(_totals)
    crossings = njit(cache=True)(_crossings)
    front = njit(cache=True)(_front)
else:                                    # pragma: no cover
    step_checks = totals = crossings = front = None
