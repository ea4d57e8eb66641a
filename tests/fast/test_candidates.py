"""The numba path's Verlet candidate list (`mps.fast.neighbors.candidates` with its static
part `mps.fast.neighbors.static_list`) against a brute-force all-pairs search.

Reference: for every pair of non-ghost particles the distance computed directly, pair by
pair (numpy, no cells).  The list must hold exactly the pairs closer than the radius in
every fluid and wall row, each row sorted by index, and nothing in dummy and ghost rows.
Exact comparison (no tolerance): both sides compare the same squared distance with the
same radius, and a test scene with distances near the radius is checked separately.
"""
from __future__ import annotations

import numpy as np

from mps.fast import NumbaBackend
from mps.fast.neighbors import candidates, static_list
from mps.physics.kinds import FLUID, WALL, DUMMY, GHOST
from mps.scenes.weir import weir_surge
from mps.physics.step import Constants, State


def brute_rows(pos, kind, radius):
    """Row i: sorted j != i, non-ghost, closer than radius; empty for dummies, ghosts."""
    d = pos[:, None, :] - pos[None, :, :]
    d2 = d[..., 0] ** 2 + d[..., 1] ** 2
    ok = (kind != GHOST)
    near = (d2 < radius * radius) & ok[None, :] & ok[:, None]
    np.fill_diagonal(near, False)
    rows = []
    for i in range(len(kind)):
        rows.append(np.nonzero(near[i])[0] if kind[i] in (FLUID, WALL)
                    else np.zeros(0, np.int64))
    return rows


def list_rows(pos, kind, radius):
    soff, scol = static_list(pos, kind, radius)
    off, cand, width = candidates(pos, kind, radius, soff, scol)
    rows = [cand[off[i]:off[i + 1]] for i in range(len(kind))]
    assert width == max(len(r) for r in rows)
    return rows


def mixed_scene(seed):
    """Fluid scattered over a box of walls and dummies (with a few ghosts), so every kind
    meets every other kind."""
    rng = np.random.default_rng(seed)
    l0 = 0.02
    xs, ys = np.meshgrid(np.arange(-3, 23) * l0, np.arange(-3, 13) * l0, indexing="ij")
    grid = np.column_stack([xs.ravel(), ys.ravel()])
    gx, gy = xs.ravel(), ys.ravel()
    layer = np.minimum.reduce([gx / l0 + 3, 22 - gx / l0, gy / l0 + 3, 12 - gy / l0])
    keep = layer < 3
    wall_pos = grid[keep]
    wall_kind = np.where(layer[keep] >= 2, WALL, DUMMY).astype(np.int8)
    nf = 150
    fluid = rng.uniform([0.0, 0.0], [19 * l0, 9 * l0], size=(nf, 2))
    fluid_kind = np.full(nf, FLUID, np.int8)
    fluid_kind[:7] = GHOST
    pos = np.vstack([fluid[:75], wall_pos, fluid[75:]])
    kind = np.concatenate([fluid_kind[:75], wall_kind, fluid_kind[75:]])
    return pos, kind, 3.7 * l0


def test_list_matches_brute_force_on_a_mixed_box():
    for seed in range(3):
        pos, kind, R = mixed_scene(seed)
        assert {FLUID, WALL, DUMMY, GHOST} <= set(kind.tolist())
        got, want = list_rows(pos, kind, R), brute_rows(pos, kind, R)
        for i, (g, w) in enumerate(zip(got, want)):
            assert np.array_equal(g, w), (seed, i, int(kind[i]))


def test_list_matches_brute_force_on_the_weir_mid_surge():
    sc = weir_surge(l0=0.04)
    P = sc.params
    be = NumbaBackend(sc, P, Constants.of(P))
    st = State(sc.pos.copy(), sc.vel.copy(), np.zeros(sc.n), sc.kind.astype(np.int8).copy())
    for _ in range(300):
        st, _info = be.step(st, P.dt)
    R = P.re_lap + be.skin
    got, want = list_rows(st.pos, st.kind, R), brute_rows(st.pos, st.kind, R)
    assert sum(len(w) for w in want) > 10 * sc.n
    for i, (g, w) in enumerate(zip(got, want)):
        assert np.array_equal(g, w), i


def test_pairs_at_the_radius():
    """Pairs a hair inside and a hair outside the radius, between every pair of kinds."""
    R = 0.05
    pos, kind = [], []
    for a, ka in enumerate((FLUID, WALL, DUMMY)):
        for b, kb in enumerate((FLUID, WALL, DUMMY)):
            for s, f in enumerate((1 - 1e-12, 1 + 1e-12)):
                x0, y0 = 0.3 * (3 * a + b), 0.3 * s
                pos += [(x0, y0), (x0 + R * f * 0.6, y0 + R * f * 0.8)]
                kind += [ka, kb]
    pos, kind = np.array(pos), np.array(kind, np.int8)
    got, want = list_rows(pos, kind, R), brute_rows(pos, kind, R)
    for g, w in zip(got, want):
        assert np.array_equal(g, w)
    # the inside pair of every kind pair is in the rows of its non-dummy ends, the outside
    # pair nowhere: of the 9 inside pairs 4 have two non-dummy ends (fluid or wall), 4 one
    # (with a dummy) and 1 none (dummy-dummy)
    assert sum(len(g) for g in got) == 4 * 2 + 4 * 1


def test_static_part_is_rebuilt_when_a_wall_moves():
    """The static list is cached per backend; moving a wall (a caller's choice: the step
    never moves one) must rebuild it, so no pair is lost."""
    sc = weir_surge(l0=0.04)
    P = sc.params
    be = NumbaBackend(sc, P, Constants.of(P))
    kind = sc.kind.astype(np.int8)
    pos = sc.pos.copy()
    awake = np.ones(sc.n, bool)
    be.candidate_list(pos, kind, awake)
    first = be.soff
    walls = np.nonzero(kind == WALL)[0]
    pos[walls[0]] += (5 * P.l0, 0.0)
    be.coff = None                           # force a rebuild of the list at pos
    off, cand = be.candidate_list(pos, kind, awake)
    assert be.soff is not first
    R = P.re_lap + be.skin
    want = brute_rows(pos, kind, R)
    for i in range(sc.n):
        assert np.array_equal(cand[off[i]:off[i + 1]], want[i]), i


def test_list_in_use_holds_every_pair_within_re_lap_between_rebuilds():
    """The rebuild test (`mps.fast.neighbors.moved`: displacements relative to their common
    centre for fluid pairs, absolute against walls) must keep every pair now within re_lap
    in the list it reuses.  Checked at every step of a surge (fast bulk motion and a still pond
    at once), on every fifth step where the list was reused rather than rebuilt (a fresh
    list is checked by the brute-force tests above), against all pairs within re_lap."""
    sc = weir_surge(l0=0.04)
    P = sc.params
    be = NumbaBackend(sc, P, Constants.of(P))
    st = State(sc.pos.copy(), sc.vel.copy(), np.zeros(sc.n), sc.kind.astype(np.int8).copy())
    reused = checked = 0
    for _ in range(400):
        st, _info = be.step(st, P.dt)
        before = be.rebuilds
        off, cand = be.candidate_list(st.pos, st.kind, st.kind != GHOST)
        if be.rebuilds != before:
            continue
        reused += 1
        if reused % 5:          # every fifth reused list (a dense check costs ~0.1 s)
            continue
        checked += 1
        d = st.pos[:, None, :] - st.pos[None, :, :]
        ok = st.kind != GHOST
        near = (d[..., 0] ** 2 + d[..., 1] ** 2 < P.re_lap ** 2) & ok[:, None] & ok[None, :]
        np.fill_diagonal(near, False)
        near[(st.kind != FLUID) & (st.kind != WALL)] = False     # rows of dummies: none
        listed = np.zeros_like(near)
        listed[np.repeat(np.arange(sc.n), np.diff(off)), cand] = True
        missing = np.argwhere(near & ~listed)
        assert len(missing) == 0, (checked, missing[:3])
    assert checked > 0 and be.rebuilds > 1     # both outcomes occurred in the surge
