"""A small semi-implicit MPS step built from the exercise functions (lesson 07b).

The exercises (``lessons/exercises/ex06_assemble.py``, ``ex07_solve.py``,
``ex08_predict.py``, ``ex09_correct.py``) are written for a cloud in which *every particle
is fluid* and every pair counts.  This module strings them together into the textbook's step, exactly in the
order of `mps.physics.step.step`, so that a student can run a whole simulation with their own
code and compare it with the engine:

    1-2. ``predict``   Eq. (2) without pressure:  u* = u + dt (nu lap u + g),  r* = r + dt u*
    3.   collision     the engine's `mps.physics.step.collision` (not an exercise)
    5-8. ``pressure``  Eq. (8) at r*:  ``assemble`` the system (P = 0 on the free surface,
                       a row per inner particle), ``solve`` it (`pressure_from`)
    9.   P >= 0        the engine's `mps.physics.pressure.clip_negative`
    10.  ``correct``   Eq. (3) with P-hat:  u = u* - dt/rho grad P,  r = r* + dt (u - u*)
    11.  outflow       fluid that left the scene's domain is dropped (becomes a ghost)

`teaching_step` is one such step on arrays; `StudentBackend` makes it a backend of the one
driver, so a whole run is ``mps.driver.simulate.run(scene, t_end,
backend=StudentBackend(funcs))`` with the engine's checks, gauges, snapshots and `Result`.

Walls: the simplification
-------------------------
The exercise functions know only fluid.  A scene with walls (e.g. the textbook dam break,
`mps.scenes.dam_break`) is run by handing them *every* particle -- water, wall and dummy
alike -- and then putting the solid particles back where they were, at rest, after each
stage.  So a wall is "water that is not allowed to move":

- in the viscous term the walls count with zero velocity, exactly as in the engine;
- in the number density the wall and dummy layers complete the water's neighbourhood,
  exactly as in the engine;
- in the pressure equation every solid particle takes a row, like water.  The outermost
  solid layer has too few neighbours and becomes a "free surface" (P = 0), so the wall
  pressure falls to zero across the solid instead of the engine's treatment (walls take
  a row, dummies take none and are left out of the sums -- a Neumann wall).  The pressure
  the water feels from the wall is therefore a little lower, and the water presses a
  little harder into the wall layer; the flow is close to the engine's (lesson 07b
  compares the two), not equal to it.
- the engine's artificial compressibility term is not in the exercise (Eq. (8) as
  printed), and the exercise ``pressure`` is solved densely: keep teaching scenes small
  (a few hundred to about a thousand particles).

With no walls at all (every particle fluid) and ``compressibility=0`` in the parameters,
`teaching_step` with the reference functions is the engine's `mps.physics.step.step` (dense
solver) to rounding: tests/course/test_teaching.py checks that.
"""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np

from mps.physics.neighbors import neighbor_pairs
from mps.params import Params, check_positive
from mps.physics.operators import number_density
from mps.physics.pressure import INNER, SURFACE, classify, clip_negative
from mps.physics.kinds import FLUID, WALL, GHOST
from mps.physics.step import Constants, State, StepInfo, collision, remove_outflow

#: the exercise functions of the step and the module each one is in, in the lessons' order
EXERCISES = {"assemble": "ex06_assemble", "solve": "ex07_solve", "predict": "ex08_predict",
             "correct": "ex09_correct"}


class Functions(NamedTuple):
    """The three stages a step is built from (exercise signatures; ``pressure`` is
    `pressure_from` an ``assemble`` and a ``solve``)."""
    predict: Callable
    pressure: Callable
    correct: Callable


def reference_functions() -> Functions:
    """The engine's own stages under the exercises' signatures (`mps.course.engine_stages`;
    the student edition has no `mps.course.solutions`): the default of every function here."""
    from mps.course import engine_stages as reference
    return Functions(reference.predict, reference.pressure, reference.correct)


def pressure_from(assemble, solve):
    """The pressure stage made of exercise 6 and exercise 7: ``solve(*assemble(...), N)``."""
    def pressure(pos, dt, rho, beta, re_n, n0_n, re_lap, n0_lap, lam, gamma=1.0):
        A, b, inner = assemble(pos, dt, rho, beta, re_n, n0_n, re_lap, n0_lap, lam, gamma)
        return solve(A, b, inner, len(pos))
    pressure.__module__ = (f"{getattr(assemble, '__module__', '?')}.assemble + "
                           f"{getattr(solve, '__module__', '?')}.solve")
    pressure.__name__ = "pressure"
    return pressure


def functions(predict=None, pressure=None, correct=None, *, assemble=None,
              solve=None) -> Functions:
    """A `Functions` with some stages replaced; the others are the reference's.  ``assemble``
    and ``solve`` (either or both, the reference's for the other) make the pressure stage."""
    from mps.course import engine_stages as reference
    ref = reference_functions()
    if assemble is not None or solve is not None:
        if pressure is not None:
            raise ValueError("give pressure= or assemble=/solve=, not both")
        pressure = pressure_from(assemble or reference.assemble, solve or reference.solve)
    return Functions(predict or ref.predict, pressure or ref.pressure, correct or ref.correct)


def load_module(folder, module: str):
    """Import ``module`` (e.g. ``"ex08_predict"``) fresh from ``folder``.

    The folder is put at the front of ``sys.path`` while it loads, so a student's module may
    import its neighbours (ex08 may use ex05's ``laplacian``).  A fresh import each call:
    edit the file, call again, get the new code.
    """
    folder = Path(folder).resolve()
    path = folder / f"{module}.py"
    if not path.is_file():
        raise ValueError(f"folder={str(folder)!r} has no {module}.py")
    for name in [m for m in sys.modules if m.startswith("ex0") or m.startswith("ex1")]:
        mod = sys.modules[name]
        if getattr(mod, "__file__", None) and Path(mod.__file__).resolve().parent == folder:
            del sys.modules[name]          # let neighbours be imported fresh as well
    sys.path.insert(0, str(folder))
    try:
        spec = importlib.util.spec_from_file_location(module, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[module] = mod
        spec.loader.exec_module(mod)
    finally:
        sys.path.remove(str(folder))
    return mod


def student_functions(folder, use=tuple(EXERCISES)) -> Functions:
    """The student's functions from ``folder`` for the exercise functions named in ``use``
    (``assemble``, ``solve``, ``predict``, ``correct``); the reference's for the others (so
    ex08 can be tried before ex09 is written)."""
    unknown = set(use) - set(EXERCISES)
    if unknown:
        raise ValueError(f"use={sorted(unknown)} is not known; use may name "
                         f"{', '.join(EXERCISES)}")
    chosen = {name: getattr(load_module(folder, EXERCISES[name]), name) for name in use}
    return functions(**chosen)


def _probe_args(name):
    """Arguments for one quick call of exercise function ``name`` on a small water patch."""
    params = Params()
    c = Constants.of(params)
    gx, gy = np.meshgrid(np.arange(6) * params.l0, np.arange(5) * params.l0, indexing="ij")
    pos = np.column_stack([gx.ravel(), gy.ravel()])
    vel = np.zeros_like(pos)
    if name == "predict":
        return (pos, vel, params.dt, params.nu, np.array([0.0, -params.g]), params.re_lap,
                c.n0_lap, c.lambda0)
    ppe = (pos, params.dt, params.rho, params.beta, params.re_n, c.n0_n, params.re_lap,
           c.n0_lap, c.lambda0, params.gamma)
    if name == "assemble":
        return ppe
    if name == "solve":
        from mps.course import engine_stages as reference
        return (*reference.assemble(*ppe), len(pos))
    return (pos, vel, np.zeros(len(pos)), params.dt, params.rho, params.re_n, c.n0_n)


def written_functions(folder):
    """The student's functions from ``folder`` where they are written, the reference's where
    not; returns (Functions, {stage: "yours" | "reference (not written yet)"}).

    "Written" means: one call on a small water patch does not raise NotImplementedError
    (the shipped stubs raise it).  Any other error is the student's to see, so it is raised.
    The report names every exercise function (``assemble``, ``solve``, ``predict``,
    ``correct``); the pressure stage is `pressure_from` the two pressure exercises.
    """
    chosen, report = {}, {}
    for name, module in EXERCISES.items():
        f = getattr(load_module(folder, module), name)
        try:
            f(*_probe_args(name))
        except NotImplementedError:
            report[name] = f"reference ({module}.py not written yet)"
            continue
        chosen[name] = f
        report[name] = f"yours ({module}.py)"
    return functions(**chosen), report


def teaching_step(pos, vel, dt, *, funcs: Functions | None = None, params: Params | None = None,
                  solid=None, gravity=None):
    """One semi-implicit step of the particles ``pos``, ``vel`` ((N, 2) arrays) by ``dt``.

    ``funcs`` are the exercise functions (default: the reference solutions);
    ``params`` the run parameters (default `Params()`: nu, rho, beta, gamma, the radii and
    the collision model are read from it; l0 sets the lattice constants n0 and lambda0);
    ``solid`` a boolean (N,) mask of wall and dummy particles, which are put back at rest
    where they were after every stage (default: none, every particle is water);
    ``gravity`` the acceleration vector [m/s^2] (default (0, -params.g)).

    Returns (pos, vel, p, StepInfo); the inputs are not changed.  The `StepInfo` is the
    engine's (`mps.physics.step.StepInfo`).  The exercise ``pressure`` solves densely
    (``cg_iterations`` 0, ``cg_residual`` 0) and returns only P, so the counts of its system
    are the exercise's rule applied at r*: ``n_surface`` the particles with n* < beta n0
    (every particle handed counting in n*, as in the exercise), ``n_inner`` the others,
    ``n_fluid_inner`` the fluid among them; ``n_unconnected`` and ``n_outflow`` are 0 (no
    outflow within `teaching_step`).
    """
    funcs = reference_functions() if funcs is None else funcs
    params = Params() if params is None else params
    dt = check_positive("dt", dt, 0.1)
    pos0 = np.array(pos, dtype=float)
    vel0 = np.array(vel, dtype=float)
    n = len(pos0)
    if pos0.shape != (n, 2) or vel0.shape != (n, 2):
        raise ValueError(f"pos and vel must both have shape (N, 2); got {pos0.shape} and "
                         f"{vel0.shape}")
    solid = np.zeros(n, dtype=bool) if solid is None else np.asarray(solid, dtype=bool)
    if solid.shape != (n,):
        raise ValueError(f"solid must be a boolean mask of shape ({n},), got {solid.shape}")
    g = np.array([0.0, -params.g] if gravity is None else gravity, dtype=float)
    c = Constants.of(params)
    fluid = ~solid

    def hold_walls(p, v):
        """Undo whatever a stage did to the solid particles."""
        p, v = np.array(p, dtype=float), np.array(v, dtype=float)
        p[solid], v[solid] = pos0[solid], 0.0
        return p, v

    # 1-2. viscosity and gravity -> u*, r*  (exercise 08)
    pos_s, vel_s = hold_walls(*funcs.predict(pos0, vel0, dt, params.nu, g, params.re_lap,
                                             c.n0_lap, c.lambda0))
    # 3. collisions at r* (the engine's model; walls are not moved by it)
    kind = np.where(fluid, FLUID, WALL).astype(np.int8)
    close = neighbor_pairs(pos_s, params.collision_distance)
    pos_s, vel_s = collision(close, pos_s, vel_s, kind, params.restitution, dt)
    # 5-8. the pressure Poisson equation at r*  (exercises 06 and 07), then 9. P >= 0
    p = np.asarray(funcs.pressure(pos_s, dt, params.rho, params.beta, params.re_n, c.n0_n,
                                  params.re_lap, c.n0_lap, c.lambda0, params.gamma),
                   dtype=float)
    if p.shape != (n,):
        raise ValueError(f"pressure() returned shape {p.shape}; it must return one value per "
                         f"particle, shape ({n},)")
    p = clip_negative(p)
    # 10. pressure gradient corrects u*, r*  (exercise 09)
    pos1, vel1 = hold_walls(*funcs.correct(pos_s, vel_s, p, dt, params.rho, params.re_n,
                                           c.n0_n))
    speed = np.hypot(vel1[fluid, 0], vel1[fluid, 1])
    umax = float(speed.max()) if speed.size else 0.0
    # the exercise's boundary classes at r* (every particle handed counts), for StepInfo
    bc = classify(kind, number_density(neighbor_pairs(pos_s, params.re_n), params.re_n, n),
                  c.n0_n, params.beta)
    info = StepInfo(cg_iterations=0, cg_residual=0.0, courant=umax * dt / params.l0,
                    n_surface=int(np.sum(bc == SURFACE)), n_inner=int(np.sum(bc == INNER)),
                    n_unconnected=0, n_outflow=0,
                    n_fluid_inner=int(np.sum(fluid & (bc == INNER))))
    return pos1, vel1, p, info


class StudentBackend:
    """A backend of the driver (`mps.driver.backend`) that steps with `teaching_step`:
    ``run(scene, t_end, backend=StudentBackend(funcs))`` runs the exercise functions
    ``funcs`` (default: the reference solutions) through `mps.driver.simulate.run`, with its
    checks, gauges, snapshots and `Result`.

    Every step hands the live (non-ghost) particles to `teaching_step`, dummies and walls
    as solid (see the module docstring); fluid that leaves ``scene.domain`` then becomes a
    ghost (`mps.physics.step.remove_outflow`) and drops out.  ``result.meta["functions"]``
    names the three functions used.
    """
    name = "teaching"
    solver = "exercise"

    def __init__(self, funcs: Functions | None = None):
        self.funcs = reference_functions() if funcs is None else funcs
        self.meta = {"functions": {k: f"{getattr(f, '__module__', '?')}."
                                      f"{getattr(f, '__name__', '?')}"
                                   for k, f in self.funcs._asdict().items()}}

    def prepare(self, scene, params):
        self.params, self.domain = params, scene.domain
        self.gravity = np.asarray(scene.gravity_dir, dtype=float) * params.g

    def step(self, state: State, dt: float):
        live = state.kind != GHOST
        pos_l, vel_l, p_l, info = teaching_step(state.pos[live], state.vel[live], dt,
                                                funcs=self.funcs, params=self.params,
                                                solid=state.kind[live] != FLUID,
                                                gravity=self.gravity)
        pos, vel, p = state.pos.copy(), state.vel.copy(), state.p.copy()
        pos[live], vel[live], p[live] = pos_l, vel_l, p_l
        kind, n_out = remove_outflow(pos, state.kind, self.domain)
        p[kind == GHOST] = 0.0
        return State(pos, vel, p, kind), info._replace(n_outflow=n_out)
