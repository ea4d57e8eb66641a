"""The compacting row loops of the fast path (issue 26: `mps.fast.stages.fluid_row` in the
number-density pass, and `mps.fast.stages.viscosity_and_gravity_rows`) against a plain
Python reference that knows nothing of candidate lists or scratch arrays.

The reference takes every particle pair by brute force (all j, not the Verlet candidates)
and sums in the kernels' documented order (neighbours by increasing index, the ones
within re_n first), with Python floats, so its results are the exact bits the kernels
must give: the tests compare with ``==``, no tolerance.  (The compaction is a pure
reorganisation: the pairs a kernel skips contribute exact zeros in the loop it
replaced.)  The states are real ones: the paper's weir scene at l0 = 0.08 m stepped a
few dozen steps, mid-surge, and the class scene (its idle walls asleep) likewise.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from mps.fast import NumbaBackend, stages
from mps.physics.kinds import FLUID
from mps.physics.operators import DIM
from mps.physics.step import Constants, State
from mps.scenes.weir import class_scene, weir_surge


def _state(scene, steps):
    P = scene.params
    be = NumbaBackend(scene, P, Constants.of(P))
    st = State(scene.pos.copy(), scene.vel.copy(), np.zeros(scene.n),
               scene.kind.astype(np.int8).copy())
    for _ in range(steps):
        st, _ = be.step(st, P.dt)
    kind = st.kind.astype(np.int8)
    awake = np.empty(scene.n, np.bool_)
    stages.active_mask(kind, st.pos, P.idle_walls, 2 * P.re_lap + P.l0, awake)
    coff, cand = be.candidate_list(st.pos, kind, awake)
    return be, st, kind, awake, coff, cand


@pytest.fixture(scope="module", params=["paper", "class"])
def case(request):
    sc = weir_surge(l0=0.08) if request.param == "paper" else class_scene(l0=0.08)
    return (sc,) + _state(sc, 60)


def _within(pos, awake, i, radius):
    """Brute force: awake j != i with |r_j - r_i|^2 < radius^2, by increasing j, with r."""
    x, y = float(pos[i, 0]), float(pos[i, 1])
    out = []
    for j in range(pos.shape[0]):
        if j == i or not awake[j]:
            continue
        dx = float(pos[j, 0]) - x
        dy = float(pos[j, 1]) - y
        d2 = dx * dx + dy * dy
        if d2 < radius * radius:
            out.append((j, math.sqrt(d2)))
    return out


def test_fluid_rows_of_the_number_density_pass_are_the_brute_force_rows(case):
    sc, be, st, kind, awake, coff, cand = case
    P, C = sc.params, Constants.of(sc.params)
    n = sc.n
    off, offn = np.zeros(n + 1, np.int64), np.zeros(n, np.int64)
    nbr, inv = np.zeros(len(cand), np.int32), np.zeros(len(cand))
    n_out, bc, b_all = np.zeros(n), np.zeros(n, np.int8), np.zeros(n)
    width = int(np.max(np.diff(coff)))
    stages.number_density_and_source(
        st.pos, st.vel, kind, awake, coff, cand, P.re_lap, P.re_n, C.n0_n, P.beta, False,
        P.gamma, P.mixed_weight, P.dt, off, offn, nbr, inv, np.empty(2 * width, np.int32),
        np.empty(2 * width), n_out, bc, b_all)
    fluid = [i for i in range(n) if kind[i] == FLUID and awake[i]]
    assert len(fluid) > 50
    checked = 0
    for i in fluid[::3]:
        pairs = _within(st.pos, awake, i, P.re_lap)
        near = [(j, r) for j, r in pairs if r < P.re_n]
        far = [(j, r) for j, r in pairs if not r < P.re_n]
        want_j = [j for j, _ in near + far]
        want_inv = [1.0 / r for _, r in near + far]
        n_star = 0.0
        for _, r in near:
            n_star += P.re_n * (1.0 / r) - 1.0          # Eq. (5), in the kernel's order
        assert list(nbr[off[i]:off[i + 1]]) == want_j, i
        assert list(inv[off[i]:off[i + 1]]) == want_inv, i
        assert offn[i] - off[i] == len(near), i
        assert n_out[i] == n_star, i
        checked += 1
    assert checked > 15


def test_viscosity_rows_are_the_brute_force_sums(case):
    sc, be, st, kind, awake, coff, cand = case
    P, C = sc.params, Constants.of(sc.params)
    n = sc.n
    coef = P.nu * 2 * DIM / (C.lambda0 * C.n0_lap)
    pos1, vel1 = np.empty((n, 2)), np.empty((n, 2))
    width = int(np.max(np.diff(coff)))
    stages.viscosity_and_gravity(st.pos, st.vel, kind, awake, coff, cand, P.re_lap, coef,
                                 be.gx, be.gy, P.dt, pos1, vel1, np.empty(width, np.int32),
                                 np.empty(width))
    vel = st.vel
    for i in [i for i in range(n) if kind[i] == FLUID][::4]:
        ax = ay = 0.0
        for j, r in _within(st.pos, awake, i, P.re_lap):
            w = P.re_lap * (1.0 / r) - 1.0
            ax += (float(vel[j, 0]) - float(vel[i, 0])) * w
            ay += (float(vel[j, 1]) - float(vel[i, 1])) * w
        ux = float(vel[i, 0]) + P.dt * (coef * ax + be.gx)
        uy = float(vel[i, 1]) + P.dt * (coef * ay + be.gy)
        assert (vel1[i, 0], vel1[i, 1]) == (ux, uy), i
        assert (pos1[i, 0], pos1[i, 1]) == (float(st.pos[i, 0]) + P.dt * ux,
                                            float(st.pos[i, 1]) + P.dt * uy), i
    others = kind != FLUID
    assert np.array_equal(pos1[others], st.pos[others])
    assert np.array_equal(vel1[others], vel[others])


def test_the_backend_scratch_holds_two_rows_per_thread():
    """`fluid_row` writes up to twice the widest candidate row into each thread's part of
    the scratch: the backend sizes it so (a short write there would corrupt memory, not
    raise)."""
    sc = weir_surge(l0=0.08)
    P = sc.params
    for threads in (1, 2):
        be = NumbaBackend(sc, P, Constants.of(P), threads=threads, guard=False)
        st = State(sc.pos.copy(), sc.vel.copy(), np.zeros(sc.n),
                   sc.kind.astype(np.int8).copy())
        for _ in range(5):
            st, _ = be.step(st, P.dt)
        width = int(np.max(np.diff(be.coff)))
        assert len(be.tmpj) // threads >= 2 * width
        assert len(be.tmpd) == len(be.tmpj)
