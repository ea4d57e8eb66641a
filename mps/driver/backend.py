"""The backend protocol: what the driver (`mps.driver.simulate.run`) asks of a stepper.

A backend advances the particles by one time step; the driver owns everything else (the
time step, the stability checks, gauges, snapshots, released blocks, progress and
cancellation).  ``run(scene, t_end, backend=...)`` takes either a backend's name
(`mps.driver.simulate.BACKENDS`: "auto", "numpy", "numba") or an object that has

``name`` (str)
    recorded as ``result.meta["backend"]``.
``step(state, dt) -> (State, StepInfo)``
    one step of ``dt`` seconds from ``state`` (an `mps.physics.step.State`), returning the
    new state and its diagnostics, an `mps.physics.step.StepInfo` (the one record of a step
    for every backend).  ``state`` itself must not be changed: the driver keeps it to fall
    back on when the step goes wrong.
``prepare(scene, params)`` (optional)
    called once by ``run`` before the first step (and before the clock of the run starts:
    its time and the first step's are ``meta["compile_seconds"]``, since numba compiles
    lazily in the first step), with the scene and the run's parameters.  A
    backend built for its scene already (``NumbaBackend(scene, params, consts)``) may
    leave it out; `mps.physics.step.NumpyBackend` has it, so ``NumpyBackend(solver="dense")``
    can be handed to ``run`` unbuilt.

and, optionally, ``solver`` and ``threads`` (recorded in ``meta``; default "cg" and 1) and
``meta``, a dict of further entries for ``result.meta``.

The backends of the project: `mps.physics.step.NumpyBackend` (the numpy reference path),
`mps.fast.NumbaBackend` (its compiled twin), `mps.course.student.StudentBackend` (the
step made of a student's exercise functions); the benchmark wraps any of them to time it.
As `scipy.integrate.solve_ivp` takes a method class as well as a name, a new stepper is a
class with these members, and nothing in the driver changes.
"""
from __future__ import annotations

from typing import Protocol, runtime_checkable

from mps.physics.step import State, StepInfo


@runtime_checkable
class Backend(Protocol):
    """A stepper the driver can run (see the module docstring)."""
    name: str

    def step(self, state: State, dt: float) -> tuple[State, StepInfo]:
        """One step of ``dt`` from ``state`` (not changed); the new state and its diagnostics."""
        ...
