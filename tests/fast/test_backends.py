"""The numpy reference and the numba fast path mean the same thing, for every option.

Every combination of the options that change what a step or a run does is compared, the
numba backend against the numpy one:

- ``source``: every value `mps.params.Params` allows (read from the field's metadata, so a
  later scheme is covered without touching this file); ``gradient``,
  ``compressibility_form`` and ``laplacian``: every value but the default, with the
  sources (see `OPTIONS`);
- ``idle_walls`` True/False (the scenes below have walls far from any water, so the option
  really leaves particles out of the loops; each case asserts that);
- ``adaptive_dt`` True/False.  The backends never read it: it is the driver's choice of a
  dt below ``params.dt``.  One step is taken at the dt the driver chooses (asserted to be
  smaller than ``params.dt``), and the 200-step run goes through the driver;
- ``threads`` 1/2 of the numba backend (the numpy path is serial).  Two threads need
  numba's thread count >= 2 (``NUMBA_NUM_THREADS``, the number of cores by default); where
  it is 1 the threads=2 cases check the refusal instead, which is what threads=2 means
  there.

Two checks per combination:

(a) one step from a non-trivial state (a dam break and a weir surge part-way, with moving
    water, a free surface, walls and, for the weir, tilted gravity): positions, velocities
    and pressures agree to 1e-9 of their natural scales: l0; sqrt(g H) and rho g H with H
    the water depth, or the step's largest |u| and P where they are larger (a short
    adaptive step drives the pressure up, its source term being ~1/dt^2: up to 1.5e3
    rho g H in the jostled state below).  Both backends solve the same linear system with
    CG to cg_tol = 1e-14.  They differ only in summation order and preconditioner
    (Jacobi/coarse correction in numpy, SGS, two-level or blocked PCG in numba), so the
    solutions differ by round-off (~1e-16 per operation) plus the CG stopping error, at
    most cg_tol times the condition number of the Jacobi-scaled matrix (8 to 110 in these
    states, measured): ~1e-12 of the pressure.  1e-9 leaves a factor 1000 above that
    (measured over all cases: 6e-14 for the pressure, 8e-15 for the velocity, 4e-15 l0
    for the positions), while any difference in meaning (a missing term, another
    neighbour set, another collision order) changes a field by far more: one neighbour
    more or less (at 2 l0) changes n* by about 1e-2 of n0.
    The numba backend takes two steps of its own first, so the compared step runs with its
    Verlet list, its set of awake walls and its warm-start history in use.  A third,
    jostled state has collisions (see `JOSTLE`).
(b) 200 steps of the textbook dam break (0.2 s; more, shorter steps with adaptive_dt)
    through `mps.driver.simulate.run`: every particle within 0.5 l0 (the issue's bound).
    These runs solve to the default cg_tol = 1e-8, so the backends' pressures differ by
    ~1e-8 relative each step (CG stopping error, not only round-off), and the flow can
    amplify such differences (a particle near the free-surface threshold n* = beta n0 can
    be classified differently, which changes its neighbours' pressures); the adaptive dt,
    chosen from max |u|, can drift too.  Half a particle is the largest difference that still means "the same
    flow" particle by particle, and a run that meant something else moves particles by
    more: the other source term moves one by 2.5 l0 in these 200 steps (measured).
    Measured numba against numpy: 0.009 l0 at most (mixed source, idle walls, adaptive
    dt), 2e-6 l0 or less in the other cases.  This check sees what one step from a fresh
    state cannot: the state a backend carries from step to step.

Plus: a run is bitwise deterministic for the same inputs on the same thread count, and a
closed box (no free surface at all) steps alike.
"""
from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from mps.params import Params
from mps.scenes import dam_break
from mps.scenes.weir import weir_surge
from mps.driver.simulate import run
from mps.physics.kinds import FLUID, GHOST
from mps.physics.step import NumpyBackend, Constants, State, active_mask
from mps.fast import NumbaBackend

from helpers import evolve_numpy

def _choices(name):
    return next(f for f in dataclasses.fields(Params) if f.name == name).metadata["choices"]


SOURCES = tuple(_choices("source"))
OPTIONS = [dict(source=s, idle_walls=i, adaptive_dt=a)
           for s, i, a in itertools.product(SOURCES, (False, True), (False, True))]
# the other scheme options (issue 18), read from the metadata like the sources: every
# gradient but the default with every source (fixed dt, all walls awake) and once with
# idle walls and the adaptive step; every compressibility form but the default with a
# compressibility large enough to matter (1e-7 1/Pa): with HS+ECS at the fixed step and
# with the mixed source at the adaptive one (mixed + the quasi-compressible form at the
# fixed 1 ms blows up in this dam break at 0.149 s, on both backends: measured, issue 18)
for g in _choices("gradient")[1:]:
    OPTIONS += [dict(source=s, gradient=g, idle_walls=False, adaptive_dt=False)
                for s in SOURCES]
    OPTIONS += [dict(source="hs-ecs", gradient=g, idle_walls=True, adaptive_dt=True)]
for form in _choices("compressibility_form")[1:]:
    OPTIONS += [dict(source=src, compressibility=1e-7, compressibility_form=form,
                     idle_walls=False, adaptive_dt=a)
                for src, a in (("hs-ecs", False), ("mixed", True))]
# every PPE Laplacian but the default, once, with the source it was made for (HS+ECS,
# Khayyer & Gotoh) and with idle walls and the adaptive step: the matrix assembly is
# the one place it enters, and threads=2 takes its block-numbered twin
for lap in _choices("laplacian")[1:]:
    OPTIONS += [dict(source="hs-ecs", laplacian=lap, idle_walls=True, adaptive_dt=True)]
THREADS = (1, 2)


def _case_id(o, t):
    more = "".join(f"-{o[k]}" for k in ("gradient", "compressibility_form", "laplacian")
                   if k in o)
    return (f"{o['source']}{more}-idle{int(o['idle_walls'])}-adaptive{int(o['adaptive_dt'])}"
            f"-threads{t}")


CASES = [pytest.param(o, t, id=_case_id(o, t)) for o in OPTIONS for t in THREADS]

# the Courant target of the adaptive cases: small enough that the driver's dt is below
# params.dt in these states (each case asserts it), so the option changes something
COURANT_ONE_STEP = 0.01
COURANT_RUN = 0.05
ONE_STEP_REL = 1e-9      # (a), see the module docstring
RUN_L0 = 0.5             # (b), in l0, see the module docstring


def _numba_threads():
    import numba
    return numba.config.NUMBA_NUM_THREADS


def _numba_backend(scene, params, consts, threads):
    """A NumbaBackend on ``threads`` threads, every step threaded (no guard: the guard's
    serial steps are the threads=1 case); None (after checking the refusal) when numba
    has fewer threads in this process."""
    if threads > _numba_threads():
        with pytest.raises(ValueError, match=f"threads={threads} is more than numba's"):
            NumbaBackend(scene, params, consts, threads=threads)
        return None
    return NumbaBackend(scene, params, consts, threads=threads, guard=False)


def _options(params, opts, courant):
    return params.replace(courant=courant if opts["adaptive_dt"] else params.courant, **opts)


def _idle_walls_are_idle(state, params):
    """idle_walls=True must leave some walls out in the compared state (else the case
    would not test the option)."""
    awake = active_mask(state.kind, state.pos, params)
    assert awake.sum() < np.count_nonzero(state.kind != GHOST), \
        "every wall is near water: this state does not exercise idle_walls"


# (a) one step ------------------------------------------------------------------------

SCENES = {
    # name: (scene factory, numpy warm-up steps, water depth H [m] for the scales)
    # the dam break before its front reaches the far wall (walls far from water; the
    # adaptive dt shrinks); the weir as the surge runs down the slope towards the pond
    # (tilted gravity; the dry bed between block and pond is idle)
    "dam-break": (lambda: dam_break(l0=0.025), 150, 0.5),       # the column's height
    "weir": (lambda: weir_surge(l0=0.05, x_end=7.0), 60, 0.4),   # the surge block's height
}
# Neither has collisions in these steps (they are rare in these flows: the first in the
# weir at t = 0.16 s, in the dam break when the front hits the far wall), so a third state
# has them: the dam break's, with every fluid particle moved by up to JOSTLE l0 and its
# velocity changed by up to JOSTLE sqrt(g H) (fixed seed) just before the compared step,
# so that many pairs are closer than the collision distance and approaching, at any dt.
# Each of its cases asserts that the collision stage acts.
JOSTLE = 0.25


def _jostled(state, depth, l0, g):
    rng = np.random.default_rng(15)
    s = state.copy()
    fluid = s.kind == FLUID
    s.pos[fluid] += JOSTLE * l0 * rng.uniform(-1.0, 1.0, (int(fluid.sum()), 2))
    s.vel[fluid] += JOSTLE * np.sqrt(g * depth) * rng.uniform(-1.0, 1.0,
                                                               (int(fluid.sum()), 2))
    return s


@pytest.fixture(scope="module")
def warm_states():
    """Each scene and its state after some numpy steps, built once for all cases."""
    out = {}
    for name, (make, warm, depth) in SCENES.items():
        scene = make()
        state, consts = evolve_numpy(scene, warm)
        out[name] = scene, state, consts, depth, False
    out["dam-break-jostled"] = out["dam-break"][:4] + (True,)
    return out


def _collisions_act(scene, state, params, consts, dt, stepped):
    """True when the collision stage acts in this step: the numpy step (``stepped``, at
    ``params``) changes with the coefficient of restitution."""
    other = params.replace(restitution=0.5 * (1.0 + params.restitution))
    b, _ = NumpyBackend(scene, other, consts).step(state.copy(), dt)
    return not np.array_equal(stepped.vel, b.vel)


def _assert_scaled(name, x, y, scale, what):
    err = float(np.max(np.abs(x - y))) / scale
    assert err <= ONE_STEP_REL, (f"{what}: {name} differs between numpy and numba by "
                                 f"{err:.2e} of its scale, allowed {ONE_STEP_REL:g}")
    return err


@pytest.mark.parametrize("scene_name", [*SCENES, "dam-break-jostled"])
@pytest.mark.parametrize("opts, threads", CASES)
def test_one_step_agrees(warm_states, scene_name, opts, threads):
    scene, warm, consts, depth, jostle = warm_states[scene_name]
    P = _options(scene.params, opts, COURANT_ONE_STEP).replace(cg_tol=1e-14,
                                                               cg_maxiter=20000)
    fast = _numba_backend(scene, P, consts, threads)
    if fast is None:
        return
    state = warm.copy()
    for _ in range(2):                       # the numba backend mid-run (see docstring)
        state, _ = fast.step(state, P.dt)
    if jostle:
        state = _jostled(state, depth, P.l0, P.g)
    dt = P.dt
    if P.adaptive_dt:
        # the dt the driver picks for this state (series["dt"][0] is the t = 0 record)
        dt = float(run(scene, P.dt, params=P, state=state.copy(), backend="numba",
                       gauges=[]).series["dt"][1])
        assert dt < P.dt, "the adaptive dt should be below params.dt in this state"
    if P.idle_walls:
        _idle_walls_are_idle(state, P)
    a, ia = NumpyBackend(scene, P, consts).step(state.copy(), dt)
    if jostle:
        assert _collisions_act(scene, state, P, consts, dt, a), \
            "this step should have collisions"
    b, ib = fast.step(state, dt)
    assert ia.n_inner > 50 and ia.n_surface > 10, "the state should be non-trivial"
    assert np.array_equal(a.kind, b.kind)
    g = P.g
    what = f"{scene_name}, {opts}, threads={threads}, dt={dt:.3g} s"
    _assert_scaled("position", a.pos, b.pos, P.l0, what)
    _assert_scaled("velocity", a.vel, b.vel,
                   max(np.sqrt(g * depth), float(np.max(np.abs(a.vel)))), what)
    _assert_scaled("pressure", a.p, b.p, max(P.rho * g * depth, float(np.max(a.p))), what)
    counts = ("n_surface", "n_inner", "n_unconnected", "n_outflow", "n_fluid_inner")
    assert [getattr(ia, k) for k in counts] == [getattr(ib, k) for k in counts], what
    assert abs(ia.courant - ib.courant) <= ONE_STEP_REL, what


# (b) 200 steps of the dam break -----------------------------------------------------

@pytest.fixture(scope="module")
def dam_break_runs():
    """The numpy run of each option set (shared by the thread counts), on demand."""
    scene, cache = dam_break(l0=0.025), {}

    def numpy_run(opts):
        key = tuple(sorted(opts.items()))
        if key not in cache:
            P = _options(scene.params, opts, COURANT_RUN)
            cache[key] = run(scene, 0.2, params=P, backend="numpy", snapshot_interval=0.2)
        return cache[key]
    return scene, numpy_run


@pytest.mark.parametrize("opts, threads", CASES)
def test_dam_break_agrees_after_200_steps(dam_break_runs, opts, threads):
    scene, numpy_run = dam_break_runs
    P = _options(scene.params, opts, COURANT_RUN)
    if threads > _numba_threads():
        _numba_backend(scene, P, Constants.of(P), threads)    # checks the refusal
        return
    if P.idle_walls:
        _idle_walls_are_idle(State(scene.pos, scene.vel, np.zeros(scene.n), scene.kind), P)
    ra = numpy_run(opts)
    rb = run(scene, 0.2, params=P, snapshot_interval=0.2,
             backend=_numba_backend(scene, P, Constants.of(P), threads))
    what = f"{opts}, threads={threads}"
    assert ra.meta["steps"] >= 200 and rb.meta["steps"] >= 200, what
    if P.adaptive_dt:
        assert ra.series["dt"][1:].min() < P.dt, "the adaptive dt should shrink in this run"
    for r in (ra, rb):
        assert r.meta["status"] == "ok" and abs(r.snapshots["t"][-1] - 0.2) < 1e-9, what
    ka, kb = ra.snapshots["kind"][-1], rb.snapshots["kind"][-1]
    assert np.array_equal(ka, kb), f"{what}: particle kinds differ after the run"
    live = ka != GHOST
    d = np.max(np.abs(ra.snapshots["pos"][-1][live].astype(float) -
                      rb.snapshots["pos"][-1][live].astype(float))) / scene.l0
    assert d <= RUN_L0, f"{what}: a particle differs by {d:.3f} l0 after the run"
    front = abs(ra.series["front"][-1] - rb.series["front"][-1]) / scene.l0
    assert front <= RUN_L0, f"{what}: fronts differ by {front:.3f} l0"


# determinism and a closed box -------------------------------------------------------

def test_numba_run_is_bitwise_deterministic():
    scene = dam_break()
    r1 = run(scene, 0.1, backend="numba")
    r2 = run(scene, 0.1, backend="numba")
    for k in ("pos", "vel", "p"):
        assert np.array_equal(r1.snapshots[k], r2.snapshots[k]), k
    assert np.array_equal(r1.series["cg_iterations"], r2.series["cg_iterations"])


def test_numpy_run_is_bitwise_deterministic():
    scene = dam_break()
    r1 = run(scene, 0.02, backend="numpy")
    r2 = run(scene, 0.02, backend="numpy")
    assert np.array_equal(r1.snapshots["pos"], r2.snapshots["pos"])


@pytest.mark.parametrize("threads", THREADS)
def test_one_step_agrees_in_a_closed_full_box(threads):
    """A box full of water with a lid: no particle is free surface, so no row of the
    pressure system is connected to a Dirichlet condition and every diagonal is doubled
    (stage 8).  The numba assembly scales such rows after its connectivity search; the
    step must still agree with the numpy reference."""
    from mps.scenes.base import assemble_scene, fill_rectangle
    from mps.scenes.tank import hydrostatic_tank
    params = hydrostatic_tank(l0=0.05, height=0.2, width=0.2).params.replace(
        cg_tol=1e-14, cg_maxiter=20000)
    l0, w, h, t = 0.05, 0.2, 0.2, 4 * 0.05
    solids = [(-t, 0.0, -t, h + t), (w, w + t, -t, h + t), (-t, w + t, -t, 0.0),
              (-t, w + t, h, h + t)]
    scene = assemble_scene("closed box", [(fill_rectangle(0.0, w, 0.0, h, l0), 1)], solids,
                           params, bbox=(0.0, w, 0.0, h), domain=(-t, w + t, -t, h + t))
    st, c = evolve_numpy(scene, 5, params)
    fast = _numba_backend(scene, params, c, threads)
    if fast is None:
        return
    a, ia = NumpyBackend(scene, params, c).step(st.copy(), params.dt)
    b, ib = fast.step(st.copy(), params.dt)
    assert ia.n_surface == 0 and ia.n_unconnected == ia.n_inner > 0
    assert (ia.n_surface, ia.n_inner, ia.n_unconnected) == (ib.n_surface, ib.n_inner,
                                                            ib.n_unconnected)
    # the water barely moves in a closed box: compare each field to its own size (stricter
    # than the scales of (a)), the positions by this step's displacement
    what = f"closed box, threads={threads}"
    for name, x, y in (("displacement", a.pos - st.pos, b.pos - st.pos),
                       ("velocity", a.vel, b.vel), ("pressure", a.p, b.p)):
        _assert_scaled(name, x, y, max(float(np.max(np.abs(x))), 1e-300), what)
