"""``meta["compile_seconds"]`` is what its name says (issue 29, item 6): building the stepper
*and* the first step, since numba compiles each kernel lazily at its first call.

Before, it timed building the stepper only, so a cold run printed "compile 0.2 s" of 76 s.
The test runs on a fake clock that only the backend moves (no wall time is measured or
asserted): building the stepper takes 0.5 "s", the first step 7 (the compile), every later
step 0.01.  The reference is that script: compile_seconds is 0.5 + 7 exactly, and
wall_seconds (from the clock's start after the build) 7 + 0.01 per later step.
"""
from __future__ import annotations

import types

import pytest

from mps.driver import record, simulate
from mps.physics.step import NumpyBackend
from mps.scenes import dam_break

BUILD_S, FIRST_S, LATER_S = 0.5, 7.0, 0.01


class Clock:
    def __init__(self):
        self.now = 100.0

    def perf_counter(self):
        return self.now


@pytest.fixture
def clock(monkeypatch):
    c = Clock()
    fake = types.SimpleNamespace(perf_counter=c.perf_counter)
    monkeypatch.setattr(simulate, "time", fake)
    monkeypatch.setattr(record, "time", fake)
    return c


class LazyCompiling(NumpyBackend):
    """The numpy step, on the fake clock: the build and the first step are slow."""

    def __init__(self, clock):
        super().__init__()
        self.clock, self.steps = clock, 0

    def prepare(self, scene, params):
        super().prepare(scene, params)
        self.clock.now += BUILD_S

    def step(self, state, dt):
        self.steps += 1
        self.clock.now += FIRST_S if self.steps == 1 else LATER_S
        return super().step(state, dt)


@pytest.mark.parametrize("steps", [1, 6])
def test_compile_seconds_holds_the_build_and_the_first_step(clock, steps):
    scene = dam_break("textbook", l0=0.05)
    be = LazyCompiling(clock)
    t_end = steps * scene.params.dt
    res = simulate.run(scene, t_end, backend=be, snapshot_interval=t_end)
    assert res.meta["steps"] == be.steps == steps
    # exact: the fake clock moves by these sums only (float sums of a few terms, 1e-9)
    assert res.meta["compile_seconds"] == pytest.approx(BUILD_S + FIRST_S, abs=1e-9)
    assert res.meta["wall_seconds"] == pytest.approx(FIRST_S + (steps - 1) * LATER_S, abs=1e-9)


def test_a_run_refused_before_its_first_step_keeps_the_build_only(clock):
    """A run that stops in its first step (here: a NaN in the initial state) never finished
    a first step: compile_seconds is the build alone."""
    import numpy as np
    from mps.errors import SimulationUnstable
    from mps.physics.kinds import FLUID
    from mps.physics.step import State
    scene = dam_break("textbook", l0=0.05)
    state = State(scene.pos.astype(float).copy(), scene.vel.astype(float).copy(),
                  np.zeros(scene.n), scene.kind.astype(np.int8).copy())
    state.vel[np.flatnonzero(scene.kind == FLUID)[0]] = np.nan
    with pytest.raises(SimulationUnstable) as err:
        simulate.run(scene, 0.01, backend=LazyCompiling(clock), state=state)
    assert err.value.result.meta["compile_seconds"] == pytest.approx(BUILD_S, abs=1e-9)
