"""The run loop's compiled checks and gauge sums give the numpy code's answers.

`mps.driver.loop_kernels` replaces whole-array numpy operations by one loop when numba is
installed; the browser runs the numpy code.  Both must say the same thing: same first
bad particle, same particle through a wall, same counts (exactly) and the same sums (to
1e-12 relative: only the order of the floating-point additions differs).  numba is in
requirements.txt, so these run everywhere the suite runs (no skip).
"""
import numpy as np
import pytest

from mps.driver import loop_kernels
from mps.driver.gauges import Totals, FrontGauge
from mps.driver.hydrograph import HydrographGauge
from mps.physics.kinds import FLUID, WALL, DUMMY, GHOST
from mps.driver.simulate import _first_bad, _through_wall
from mps.physics.step import State


SOLIDS = ((0.0, 1.0, -0.2, 0.0), (2.0, 2.3, 0.0, 0.2), (-0.2, 0.0, 0.0, 1.0))


def _state(rng, n=400):
    pos = rng.uniform([-0.3, -0.3], [3.0, 1.0], size=(n, 2))
    vel = rng.normal(size=(n, 2))
    p = rng.uniform(0, 100, size=n)
    kind = rng.choice(np.array([FLUID, FLUID, FLUID, WALL, DUMMY, GHOST], np.int8), size=n)
    return State(pos, vel, p, kind)


def _numpy_checks(state, l0):
    bad = _first_bad(state)
    if bad is None and not np.isfinite(state.p).all():
        bad = int(np.flatnonzero(~np.isfinite(state.p))[0])
    wall = None if bad is not None else _through_wall(state, SOLIDS, l0)
    return bad, wall


def _compiled_checks(state, l0):
    bad, wall, active, umax2 = loop_kernels.step_checks(
        state.pos, state.vel, state.p, state.kind, np.asarray(SOLIDS).reshape(-1, 4), l0)
    return (None if bad < 0 else int(bad)), (None if wall < 0 else int(wall)), active, umax2


@pytest.mark.parametrize("seed", range(6))
def test_step_checks_agree_with_numpy(seed):
    rng = np.random.default_rng(seed)
    st = _state(rng)
    l0 = 0.02
    # plant faults by seed: nothing, NaN velocity of a fluid particle, NaN pressure, a NaN
    # in a wall (ignored for positions), an infinite position
    fluid = np.flatnonzero(st.kind == FLUID)
    walls = np.flatnonzero(st.kind == WALL)
    if seed == 1:
        st.vel[fluid[7], 1] = np.nan
    if seed == 2:
        st.p[walls[3]] = np.inf
    if seed == 3:
        st.pos[walls[2], 0] = np.nan
    if seed == 4:
        st.pos[fluid[5], 0] = -np.inf
        st.p[fluid[1]] = np.nan
    bad_np, wall_np = _numpy_checks(st, l0)
    bad_c, wall_c, active, umax2 = _compiled_checks(st, l0)
    assert bad_c == bad_np
    if bad_np is None:
        assert wall_c == wall_np
        f = st.kind == FLUID
        assert umax2 == pytest.approx(float(np.max(np.sum(st.vel[f] ** 2, axis=1))), rel=1e-12)
    assert active == int(np.count_nonzero(st.kind != GHOST))


def test_through_wall_first_solid_wins_and_depth_counts():
    # one particle deep in the second solid (index 0), one in the first (index 1):
    # the numpy code returns the first solid's particle; a particle only l0/2 inside is
    # not a breach
    l0 = 0.02
    pos = np.array([[2.15, 0.1], [0.5, -0.1], [0.5, -0.005]])
    st = State(pos, np.zeros((3, 2)), np.zeros(3), np.full(3, FLUID, np.int8))
    assert _numpy_checks(st, l0)[1] == 1
    assert _compiled_checks(st, l0)[1] == 1
    st.pos[1] = [0.5, -0.01]               # only l0/2 deep: not through
    assert _numpy_checks(st, l0)[1] == 0 == _compiled_checks(st, l0)[1]


def _run_gauges(monkeypatch, compiled):
    monkeypatch.setattr(loop_kernels, "AVAILABLE", compiled)
    rng = np.random.default_rng(11)
    st = _state(rng, 600)
    tot = Totals(0.02, 1000.0, (0.0, -9.8))
    hyd = HydrographGauge([0.5, 1.5, 2.5], 0.02, 0.2)
    front = FrontGauge(0.1, 0.02)
    t = 0.0
    for k in range(60):
        tot.record(t, st)
        hyd.record(t, st)
        front.record(t, st)
        st = State(st.pos + 0.02 * rng.normal(size=st.pos.shape) + [0.01, 0.0], st.vel * 0.99,
                   st.p, st.kind.copy())
        if k == 20:
            st.kind[np.flatnonzero(st.kind == FLUID)[:30]] = GHOST
        if k == 50:
            st.kind[st.kind == FLUID] = GHOST        # no water left: the front reads 0
        t += 0.003
    return {**tot.series(), **front.series()}, hyd.extra()


def test_gauges_agree_with_numpy(monkeypatch):
    s_np, h_np = _run_gauges(monkeypatch, False)
    s_c, h_c = _run_gauges(monkeypatch, True)
    for key in ("n_fluid", "n_ghost"):
        assert np.array_equal(s_np[key], s_c[key])
    for key in ("kinetic_energy", "potential_energy"):
        np.testing.assert_allclose(s_c[key], s_np[key], rtol=1e-12)
    assert np.array_equal(s_np["front"], s_c["front"]) and s_c["front"][-1] == 0.0
    assert np.array_equal(h_np["q_crossings"], h_c["q_crossings"])
    assert np.abs(h_np["q_crossings"]).sum() > 0          # something did cross
    np.testing.assert_allclose(h_c["q_velocity"], h_np["q_velocity"], rtol=1e-12, atol=1e-15)
