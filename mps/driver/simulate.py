"""The run driver: scene -> simulation -> result.

`run` owns the time loop: it picks the time step, calls the backend's step, checks the
state after every step (NaN, Courant number, a particle through a wall, the pressure
solve), feeds the gauges, keeps snapshots, reports progress and honours cancellation.
A run that goes unstable raises `SimulationUnstable` whose ``result`` holds everything
recorded up to the last good step.
"""
from __future__ import annotations

import math
import time
import warnings

import numpy as np

from mps.errors import PressureSolveError, Cancelled
from mps.driver.gauges import default_gauges
from mps.driver.inputs import check_run_inputs
from mps.driver.record import Recorder
from mps.output.result import Result
from mps.driver import loop_kernels
from mps.params import check_positive
from mps.run import check_steps, steps_needed
from mps.physics.kinds import FLUID, GHOST
from mps.physics.step import State, Constants, NumpyBackend

BACKENDS = ("auto", "numpy", "numba")
#: with the adaptive step, a step whose Courant number passes courant_stop is taken again
#: from the same state, shorter (a splash particle the pressure accelerates within the
#: step: the bound |u| + g dt from the step's start cannot see it), at most this many times
COURANT_RETRIES = 8


def numba_available() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def make_backend(name, scene, params, consts, solver="cg", stages=None, threads=1):
    """The stepper of backend ``name`` ('numpy', 'numba' or 'auto'); ``threads`` > 1 only
    for the numba one (`mps.fast.threaded`)."""
    if name not in BACKENDS:
        raise ValueError(f"backend={name!r} is not known; backend must be one of "
                         f"{', '.join(BACKENDS)}")
    if stages is not None or solver != "cg":
        if name == "numba":
            raise ValueError("backend='numba' does not take replacement stages or "
                             "solver='dense'; use backend='numpy' for those")
        name = "numpy"
    if name == "auto":
        name = "numba" if numba_available() else "numpy"
        if name == "numpy":
            warnings.warn("numba is not installed: running the (slower) numpy path",
                          RuntimeWarning, stacklevel=3)
    if threads != 1 and name != "numba":
        raise ValueError(f"threads={threads!r} needs the numba backend (the numpy path is "
                         f"serial); got backend={name!r}")
    if name == "numba":
        if not numba_available():
            raise ValueError("backend='numba' needs the numba package, which is not "
                             "installed: pip install numba, or use backend='numpy'")
        from mps.fast import NumbaBackend
        return NumbaBackend(scene, params, consts, threads=threads)
    return NumpyBackend(scene, params, consts, solver=solver, stages=stages)


def _first_bad(state, fluid_only=True):
    """Index of the first particle with a non-finite position or velocity, or None."""
    if np.isfinite(state.pos).all() and np.isfinite(state.vel).all():
        return None                      # the common case, in two passes
    bad = ~(np.isfinite(state.pos).all(axis=1) & np.isfinite(state.vel).all(axis=1))
    if fluid_only:
        bad &= state.kind == FLUID
    bad &= state.kind != GHOST
    k = np.flatnonzero(bad)
    return int(k[0]) if len(k) else None


def _through_wall(state, solids, l0):
    """First fluid particle whose centre is more than l0 inside a solid, or None.

    Wall particle centres sit l0/2 inside the face; at a coarse l0 a fluid particle can
    slot into the gap between two of the first layer (the collision distance is 0.5 l0),
    which is a blemish, not a breach.  Past the first layer (deeper than l0) it has gone
    through the wall.
    """
    fluid = state.kind == FLUID
    x, y = state.pos[:, 0], state.pos[:, 1]
    h = l0
    for x0, x1, y0, y1 in solids:
        inside = fluid & (x > x0 + h) & (x < x1 - h) & (y > y0 + h) & (y < y1 - h)
        if inside.any():
            return int(np.argmax(inside))
    return None


def _space_is_free(state, scene, rel, l0):
    """True when no fluid particle is within 0.9 l0 of where a later block will appear."""
    from mps.physics.neighbors import neighbor_pairs
    block = scene.pos[rel["start"]:rel["stop"]]
    fluid = state.pos[state.kind == FLUID]
    lo, hi = block.min(axis=0) - l0, block.max(axis=0) + l0
    near = fluid[np.all((fluid >= lo) & (fluid <= hi), axis=1)]
    if len(near) == 0:
        return True
    both = np.concatenate([block, near])
    pairs = neighbor_pairs(both, 0.9 * l0)
    return not np.any((pairs.i < len(block)) != (pairs.j < len(block)))


def _release(state, scene, rel):
    """Turn a later block's particles into fluid at their starting places, at rest."""
    idx = np.arange(rel["start"], rel["stop"])
    state.pos[idx] = scene.pos[idx]
    state.vel[idx] = 0.0
    state.p[idx] = 0.0
    state.kind[idx] = FLUID


def stepper_of(backend, scene, params, consts, solver="cg", stages=None, threads=1):
    """The stepper ``run`` uses: `make_backend` for a name; an object with the members of
    `mps.driver.backend.Backend` as it is, after its ``prepare(scene, params)`` if it has
    one.  ``solver``, ``stages`` and ``threads`` configure a backend by name only: an
    object is configured when it is made."""
    if isinstance(backend, str):
        return make_backend(backend, scene, params, consts, solver=solver, stages=stages,
                            threads=threads)
    if not callable(getattr(backend, "step", None)) or not isinstance(
            getattr(backend, "name", None), str):
        raise ValueError(f"backend={backend!r} is neither a name ({', '.join(BACKENDS)}) nor "
                         f"an object with a name and step(state, dt) (mps.driver.backend)")
    if stages is not None or solver != "cg" or threads != 1:
        raise ValueError("solver=, stages= and threads= configure a backend given by name; "
                         f"backend={backend.name!r} is an object: configure it when you make "
                         f"it (e.g. NumpyBackend(solver='dense', stages=...))")
    prepare = getattr(backend, "prepare", None)
    if prepare is not None:
        prepare(scene, params)
    return backend


def run(scene, t_end: float, *, params=None, backend="auto", gauges=None,
        snapshot_interval: float = 0.05, progress=None, cancel=None, solver: str = "cg",
        stages=None, state=None, threads: int = 1) -> Result:
    """Run ``scene`` from t = 0 to ``t_end`` seconds and return a `Result`.

    ``params`` overrides the scene's parameters (same l0).  ``gauges`` defaults to the
    scene's (`mps.driver.gauges.default_gauges`).  ``progress(t, t_end, step, wall_seconds)`` is
    called about every 0.25 s of wall time; ``cancel()`` returning True stops the run with
    `Cancelled` (its ``result`` holds what was recorded).  ``state`` replaces the scene's
    initial state (tests inject faults this way).  ``threads`` (numba only, 1 to 64):
    the step on that many threads (`mps.fast.threaded`); the default 1 is serial.

    ``backend`` is a name ("auto", "numpy", "numba"; ``solver``, ``stages`` and
    ``threads`` choose its options) or a backend object (`mps.driver.backend`: a ``name``,
    ``step(state, dt)`` and optionally ``prepare(scene, params)``), e.g.
    ``NumpyBackend(solver="dense")`` or `mps.course.student.StudentBackend`, configured
    when it was made.
    """
    check_run_inputs(scene, t_end, params, cancel=cancel, progress=progress,
                     gauges=gauges)             # ValueError naming the argument
    params = scene.params if params is None else params
    if abs(params.l0 - scene.l0) > 1e-12 * scene.l0:
        raise ValueError(f"params.l0={params.l0:g} differs from the scene's l0={scene.l0:g}; "
                         f"build the scene at the l0 you want")
    t_end = check_positive("t_end", t_end, 1.0e4)
    snapshot_interval = check_positive("snapshot_interval", snapshot_interval, 1.0e4)
    if solver not in ("cg", "dense"):
        raise ValueError(f"solver={solver!r} is not known; solver must be 'cg' or 'dense'")
    if not params.adaptive_dt:          # the adaptive step stops by itself (its guard)
        check_steps(t_end, params, one_step=False)
    consts = Constants.of(params)
    t_compile = time.perf_counter()
    stepper = stepper_of(backend, scene, params, consts, solver=solver, stages=stages,
                         threads=threads)
    compile_seconds = time.perf_counter() - t_compile
    if state is None:
        state = State(scene.pos.astype(float).copy(), scene.vel.astype(float).copy(),
                      np.zeros(scene.n), scene.kind.astype(np.int8).copy())
    gauges = default_gauges(scene, t_end) if gauges is None else list(gauges)
    l0 = params.l0

    rec = Recorder(scene, params, gauges, stepper, solver=solver, threads=threads,
                   t_end=t_end, compile_seconds=compile_seconds)

    t, k = 0.0, 0
    bad = _first_bad(state)
    if bad is not None:
        rec.fail(state, "nan", "non-finite position or velocity in the initial state", t, k,
                 bad)
    rec.record(0.0, (0.0, 0, 0.0, 0.0, 0, 0, 0, 0, 0), state)
    rec.snapshot(0.0, state)
    next_snap = snapshot_interval
    next_report = rec.wall0
    thin_warned = False
    n_fixed = steps_needed(t_end, params)
    # the per-step checks in one compiled pass when numba is there (same answers)
    fast_checks = loop_kernels.AVAILABLE
    solids = np.asarray(scene.solids, dtype=float).reshape(-1, 4)
    active = umax2 = None
    while (k < n_fixed) if not params.adaptive_dt else (t < t_end - 1e-9 * params.dt):
        if cancel is not None and cancel():
            raise Cancelled(f"run cancelled at t={t:.3f} s",
                            result=rec.result("cancelled", "cancelled"))
        # 1 the scene's later blocks (a surge train)
        if release_blocks(rec, state, scene, t, params.dt, l0):
            active = umax2 = None        # kinds changed: count afresh
        # 2 the time step
        dt = params.dt
        if params.adaptive_dt:
            if umax2 is None:
                fluid = state.kind == FLUID
                umax2 = float(np.max(np.sum(state.vel[fluid] ** 2, axis=1))) \
                    if fluid.any() else 0.0
            umax = math.sqrt(umax2)
            # the velocity can grow by g dt during the step: bound |u| + g dt
            umax = umax + params.g * dt
            dt = min(params.dt, params.courant * l0 / umax) if umax > 0 else params.dt
            dt = min(dt, t_end - t)
        if active is None:
            active = int(np.count_nonzero(state.kind != GHOST))
        # 3 the step (the backend)
        previous = state
        tries = 0
        while True:
            try:
                state, info = stepper.step(previous, dt)
            except PressureSolveError as e:
                state = previous
                rec.fail(state, "pressure-solve", str(e), t + dt, k + 1)
            if not (params.adaptive_dt and info.courant > params.courant_stop
                    and tries < COURANT_RETRIES):
                break
            tries += 1                   # again from `previous`, shorter: see COURANT_RETRIES
            dt *= min(0.5, params.courant / info.courant)
        rec.courant_retries += tries
        k += 1
        t = k * params.dt if not params.adaptive_dt else t + dt
        rec.particle_steps += active
        # 4 the checks: NaN, a particle through a wall, the Courant number
        if fast_checks:
            bad, wall_hit, active, umax2 = loop_kernels.step_checks(
                state.pos, state.vel, state.p, state.kind, solids, l0)
            bad = None if bad < 0 else int(bad)
            wall_hit = None if wall_hit < 0 else int(wall_hit)
        else:
            active = umax2 = None
            bad = _first_bad(state)
            if bad is None and not np.isfinite(state.p).all():
                bad = int(np.flatnonzero(~np.isfinite(state.p))[0])
            wall_hit = None if bad is not None else _through_wall(state, scene.solids, l0)
        if bad is not None:
            state = previous        # keep the last finite state; name where the particle was
            rec.fail(state, "nan", "a position, velocity or pressure became NaN or infinite "
                     "in this step (the position given is the particle's at the start of "
                     "the step)", t, k, bad)
        if info.courant > params.courant_stop:
            fluid = state.kind == FLUID
            speed = np.where(fluid, np.hypot(state.vel[:, 0], state.vel[:, 1]), -1.0)
            rule = (f"adaptive step (courant={params.courant:g}, at most dt={params.dt:g} s; "
                    f"this step retried {tries} times down to dt={dt:g} s)"
                    if params.adaptive_dt else f"fixed step dt={dt:g} s")
            fix = ("use a smaller dt or a smaller courant" if params.adaptive_dt else
                   "use a smaller dt or adaptive_dt=True")
            rec.fail(state, "courant", f"Courant number {info.courant:.3g} exceeds "
                     f"courant_stop={params.courant_stop:g} under the {rule}, l0={l0:g} m: "
                     f"{fix}", t, k, int(np.argmax(speed)))
        if wall_hit is not None:
            rec.fail(state, "through-wall", "a fluid particle went through a wall", t, k,
                     wall_hit)
        if info.n_fluid_inner == 0 and np.any(state.kind == FLUID) and not thin_warned:
            thin_warned = True
            text = (f"at t={t:.3f} s every fluid particle is free surface: pressure "
                    f"vanishes (the water is a layer only a particle or two deep, l0 = "
                    f"{l0:g} m); from here on it moves under gravity, viscosity and "
                    f"collisions only: use a smaller l0 to resolve it")
            rec.warnings.append(text)
            warnings.warn(text, RuntimeWarning, stacklevel=2)
        # 5 the output: gauges, snapshots, progress
        rec.record(t, (dt,) + tuple(info), state)
        if k == 1:
            rec.first_step_done()     # numba compiles lazily, in the first step
        if t >= next_snap - 1e-9:
            rec.snapshot(t, state)
            next_snap += snapshot_interval
        if progress is not None:
            now = time.perf_counter()
            if now >= next_report or t >= t_end - 1e-9 * dt:
                progress(t, t_end, k, now - rec.wall0)
                next_report = now + 0.25
    return rec.result("ok")


def release_blocks(rec, state, scene, t, dt, l0) -> bool:
    """The later blocks of ``scene`` due by ``t`` whose space is free of water become fluid
    (in ``state``, in place; ``rec`` notes each release and a late one); True if any
    did."""
    changed = False
    for r in [r for r in rec.pending if t >= r["t"] - 1e-9 * dt]:
        if _space_is_free(state, scene, r, l0):
            _release(state, scene, r)
            changed = True
            rec.pending.remove(r)
            rec.released.append(dict(t_planned=r["t"], t_released=t, delay=t - r["t"],
                                     group=r["group"], particles=r["stop"] - r["start"]))
            if t - r["t"] > 0.5 * dt:
                rec.warnings.append(f"the block planned for t={r['t']:g} s waited "
                                    f"{t - r['t']:.3f} s for its space to clear")
    return changed
