"""The one driver takes a backend object as well as a name (`mps.driver.backend`).

A backend object runs through the same loop as a name: ``NumpyBackend(solver=...)`` handed
unbuilt to ``run`` gives bit for bit the run of ``backend="numpy", solver=...``; an object
without ``prepare`` (built for its scene) is used as it is; options that configure a
backend by name are refused for an object, and anything that is no backend is refused.
"""
from __future__ import annotations

import numpy as np
import pytest

from mps.driver.backend import Backend
from mps.driver.simulate import run
from mps.physics.step import Constants, NumpyBackend
from mps.scenes import dam_break


@pytest.fixture(scope="module")
def scene():
    return dam_break("textbook", l0=0.05)


def same_run(a, b):
    for k in ("pos", "vel", "p", "kind"):
        assert np.array_equal(a.snapshots[k], b.snapshots[k]), k
    for k in ("cg_iterations", "courant", "n_surface", "front"):
        assert np.array_equal(a.series[k], b.series[k]), k


@pytest.mark.parametrize("solver", ["cg", "dense"])
def test_an_unbuilt_numpy_backend_is_the_named_one(scene, solver):
    t_end = 8 * scene.params.dt
    by_name = run(scene, t_end, backend="numpy", solver=solver, snapshot_interval=t_end)
    be = NumpyBackend(solver=solver)
    assert isinstance(be, Backend)
    by_object = run(scene, t_end, backend=be, snapshot_interval=t_end)
    same_run(by_name, by_object)
    assert (by_object.meta["backend"], by_object.meta["solver"]) == ("numpy", solver)
    # the same object again: prepare starts it afresh (no cache kept from the first run)
    same_run(by_name, run(scene, t_end, backend=be, snapshot_interval=t_end))


def test_an_object_without_prepare_is_used_as_built(scene):
    """A stepper built for its scene (as `mps.fast.NumbaBackend(scene, params, consts)` is)
    needs no prepare; its name and its steps are the run's."""
    inner = NumpyBackend(scene, scene.params, Constants.of(scene.params))

    class Built:
        name = "built"

        def __init__(self):
            self.calls = 0

        def step(self, state, dt):
            self.calls += 1
            return inner.step(state, dt)
    t_end = 5 * scene.params.dt
    be = Built()
    res = run(scene, t_end, backend=be, snapshot_interval=t_end)
    assert be.calls == 5 and res.meta["backend"] == "built" and res.meta["steps"] == 5
    same_run(res, run(scene, t_end, backend="numpy", snapshot_interval=t_end))


def test_an_object_is_configured_when_made_and_a_non_backend_is_refused(scene):
    with pytest.raises(ValueError, match="solver=, stages= and threads="):
        run(scene, 0.01, backend=NumpyBackend(), solver="dense")
    with pytest.raises(ValueError, match="solver=, stages= and threads="):
        run(scene, 0.01, backend=NumpyBackend(), threads=2)
    with pytest.raises(ValueError, match="backend=.*neither a name"):
        run(scene, 0.01, backend=object())
    with pytest.raises(ValueError, match="backend='fast' is not known"):
        run(scene, 0.01, backend="fast")
