"""mps.course.student: the semi-implicit step built from the exercise functions (lesson 07),
run through the one driver as a backend (``run(scene, backend=StudentBackend(funcs))``).

The exercise functions are the reference solutions (mps.course.solutions) unless a test says
otherwise.  Runtime: a few seconds (the dam-break comparison is the longest, ~5 s).
"""
from __future__ import annotations

import numpy as np
import pytest

from mps.physics import step as stp
from mps.errors import SimulationUnstable
from mps.params import Params
from mps.physics.kinds import FLUID, GHOST
from mps.scenes import dam_break
from mps.driver.backend import Backend
from mps.driver.simulate import run
from mps.course.student import (Functions, StudentBackend, functions, reference_functions,
                                student_functions, teaching_step)


def water_patch(nx=14, ny=10, l0=0.02, jitter=0.1, seed=0):
    """A lattice patch of water, every particle nudged by up to ``jitter`` l0, moving."""
    rng = np.random.default_rng(seed)
    gx, gy = np.meshgrid(np.arange(nx) * l0, np.arange(ny) * l0, indexing="ij")
    pos = np.column_stack([gx.ravel(), gy.ravel()])
    pos += rng.uniform(-jitter, jitter, pos.shape) * l0
    vel = rng.normal(0.0, 0.05, pos.shape)
    return pos, vel


def test_all_fluid_step_is_the_engine_step():
    """With every particle fluid, no compressibility term and the dense solver, the
    teaching step with the reference functions and mps.physics.step.step are the same algorithm
    (same stages, same order), so they must agree to rounding: 1e-9 relative."""
    l0 = 0.02
    params = Params(l0=l0, dt=0.002, compressibility=0.0)
    pos, vel = water_patch(l0=l0)
    g = np.array([0.0, -params.g])
    state = stp.State(pos.copy(), vel.copy(), np.zeros(len(pos)),
                      np.full(len(pos), FLUID, np.int8))
    inf = float("inf")
    ref, ref_info = stp.step(state, params, stp.Constants.of(params), g,
                             (-inf, inf, -inf, inf), params.dt, solver="dense")
    p_pos, p_vel, p, info = teaching_step(pos, vel, params.dt, params=params, gravity=g)
    assert ref.p.max() > 1.0, "the patch should build up pressure (the test needs it)"
    np.testing.assert_allclose(p, ref.p, rtol=1e-9, atol=1e-9 * ref.p.max())
    np.testing.assert_allclose(p_vel, ref.vel, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(p_pos, ref.pos, rtol=1e-12, atol=1e-14)
    # one StepInfo for both: the same free surface and rows (the same rule on the same n*)
    assert isinstance(info, stp.StepInfo)
    assert (info.n_surface, info.n_inner, info.n_fluid_inner) == \
        (ref_info.n_surface, ref_info.n_inner, ref_info.n_fluid_inner)
    assert 0 < info.n_surface < len(pos)
    assert info.courant == pytest.approx(ref_info.courant, rel=1e-9)


def test_inputs_not_changed_and_walls_held():
    """Solid particles end where they were, at rest; the caller's arrays are untouched."""
    scene = dam_break("textbook")
    pos, vel = scene.pos.copy(), scene.vel.copy()
    vel[scene.kind == FLUID] = [0.3, -0.1]
    vel0 = vel.copy()
    solid = scene.kind != FLUID
    new_pos, new_vel, p, _ = teaching_step(pos, vel, 0.001, params=scene.params, solid=solid)
    assert np.array_equal(pos, scene.pos) and np.array_equal(vel, vel0)
    assert np.array_equal(new_pos[solid], pos[solid])
    assert not new_vel[solid].any()
    assert np.all(new_pos[~solid] != pos[~solid])        # the water did move
    assert (p >= 0).all()                                 # step 9: P >= 0


def test_dam_break_front_follows_the_engine():
    """The textbook dam break run with the exercise functions against the engine (numba).

    The two differ only in how walls enter the pressure equation (see mps.course.student's
    docstring), which changes the wall pressure, not the gravity-driven collapse: by
    t = 0.2 s the front (about 0.57 m from the wall) must agree within one particle size
    l0, and it must really have moved (more than 0.25 m past its start at 0.25 m).
    l0 = 0.05 m (258 particles) keeps the dense pressure solves of the reference cheap.
    """
    scene = dam_break("textbook", l0=0.05)
    mine = run(scene, 0.2, backend=StudentBackend(), snapshot_interval=0.1)
    engine = run(scene, 0.2, backend="numba", snapshot_interval=0.1)
    front_mine, front_engine = mine.series["front"][-1], engine.series["front"][-1]
    assert front_engine > 0.25 + 0.25
    assert abs(front_mine - front_engine) < scene.l0, (front_mine, front_engine)
    steps = round(0.2 / scene.params.dt)
    assert mine.meta["status"] == "ok" and mine.meta["steps"] == steps
    assert mine.snapshots["pos"].shape == (3, scene.n, 2)
    assert mine.meta["functions"]["pressure"] == "mps.course.engine_stages.pressure"
    assert (mine.meta["backend"], mine.meta["solver"]) == ("teaching", "exercise")
    # the driver's series of every backend, the exercise's rows in them
    assert set(engine.series) == set(mine.series)
    assert mine.series["n_fluid_inner"][1:].min() > 0


def test_the_given_functions_are_the_ones_used():
    """A predict that forgets gravity leaves a resting patch at rest; the reference's
    predict makes it fall (the step really calls the functions it is given)."""
    ref = reference_functions()

    def no_gravity(pos, vel, dt, nu, g, re, n0, lam):
        return ref.predict(pos, vel, dt, nu, np.zeros(2), re, n0, lam)

    pos, _ = water_patch(jitter=0.0)
    vel = np.zeros_like(pos)
    params = Params(l0=0.02)
    _, v_ref, _, _ = teaching_step(pos, vel, 0.001, params=params)
    _, v_no, _, _ = teaching_step(pos, vel, 0.001, params=params,
                                  funcs=functions(predict=no_gravity))
    assert v_ref[:, 1].mean() < -0.5 * params.g * 0.001
    assert np.abs(v_no).max() < 1e-12


def test_student_functions_from_a_folder(tmp_path):
    """A student's folder: ex08 imports a helper of its own; the unnamed stages fall back
    to the reference.  Editing the file and loading again gives the new code."""
    (tmp_path / "ex05_laplacian.py").write_text(
        "from mps.course.solutions import laplacian\n")
    (tmp_path / "ex08_predict.py").write_text(
        "import numpy as np\nfrom ex05_laplacian import laplacian\n"
        "def predict(pos, vel, dt, nu, g, re, n0, lam):\n"
        "    v = vel + dt * (nu * laplacian(pos, vel, re, n0, lam) + np.asarray(g))\n"
        "    return pos + dt * v, v\n")
    f = student_functions(tmp_path, use=("predict",))
    assert isinstance(f, Functions) and f.predict.__module__ == "ex08_predict"
    assert f.pressure is reference_functions().pressure
    pos, vel = water_patch()
    args = (pos, vel, 0.001, 1e-6, np.array([0.0, -9.81]), 0.062, 18.97, 2.45 * 0.02 ** 2)
    for a, b in zip(f.predict(*args), reference_functions().predict(*args)):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)
    (tmp_path / "ex08_predict.py").write_text(
        "def predict(pos, vel, dt, nu, g, re, n0, lam):\n    return pos, vel * 0 + 7.0\n")
    assert student_functions(tmp_path, use=("predict",)).predict(*args)[1][0, 0] == 7.0
    with pytest.raises(ValueError, match="use"):
        student_functions(tmp_path, use=("gradient",))
    with pytest.raises(ValueError, match="ex07_solve"):
        student_functions(tmp_path, use=("solve",))


def test_too_large_dt_stops_with_the_result_so_far():
    """dt = 0.02 s at l0 = 0.025 m: the falling water passes Courant number 1 within a few
    steps (|u| ~ g k dt); the run must stop with SimulationUnstable carrying its result."""
    scene = dam_break("textbook", dt=0.02)
    with pytest.raises(SimulationUnstable) as err:
        run(scene, 1.0, backend=StudentBackend())
    e = err.value
    assert e.reason in ("courant", "nan") and e.step < 20
    assert e.result is not None and e.result.meta["status"] == "unstable"
    assert len(e.result.series["t"]) == e.step          # steps 0 .. step-1 recorded


def test_bad_input():
    pos, vel = water_patch()
    with pytest.raises(ValueError, match="dt"):
        teaching_step(pos, vel, 0.0)
    with pytest.raises(ValueError, match="solid"):
        teaching_step(pos, vel, 0.001, solid=np.zeros(3, bool))
    with pytest.raises(ValueError, match="shape"):
        teaching_step(pos, vel[:-1], 0.001)
    with pytest.raises(ValueError, match="t_end"):
        run(dam_break("textbook"), -1.0, backend=StudentBackend())
    # a backend object is configured when it is made, not by run's options
    with pytest.raises(ValueError, match="solver=, stages= and threads="):
        run(dam_break("textbook"), 0.01, backend=StudentBackend(), solver="dense")


def test_student_backend_is_a_backend_and_steps_only_the_live_particles():
    """StudentBackend meets the driver's protocol; a ghost particle is not handed to the
    functions (it stays where it was), and fluid pushed out of the domain becomes a ghost
    with P = 0 (step 11), counted in n_outflow; the given state is not changed."""
    scene = dam_break("textbook", l0=0.05)
    be = StudentBackend()
    assert isinstance(be, Backend)
    be.prepare(scene, scene.params)
    kind = scene.kind.astype(np.int8).copy()
    fluid = np.flatnonzero(kind == FLUID)
    ghost, leaving = fluid[0], fluid[-1]
    kind[ghost] = GHOST
    pos = scene.pos.astype(float).copy()
    pos[ghost] = [123.0, 456.0]                 # far away: it would have no neighbours
    vel = np.zeros_like(pos)
    vel[leaving] = [0.0, 1e4]                   # leaves the domain within one step
    state = stp.State(pos, vel, np.zeros(scene.n), kind)
    before = state.copy()
    new, info = be.step(state, scene.params.dt)
    for a, b in zip((state.pos, state.vel, state.p, state.kind),
                    (before.pos, before.vel, before.p, before.kind)):
        assert np.array_equal(a, b)
    assert np.array_equal(new.pos[ghost], [123.0, 456.0]) and new.kind[ghost] == GHOST
    assert new.kind[leaving] == GHOST and new.p[leaving] == 0.0
    assert info.n_outflow == 1


def test_written_functions_use_the_reference_for_stubs(tmp_path):
    """A stub (raises NotImplementedError) is replaced by the reference; a written function
    is used; any other error in the student's code is raised, not hidden."""
    (tmp_path / "ex08_predict.py").write_text(
        "def predict(pos, vel, dt, nu, g, re, n0, lam):\n    return pos.copy(), vel.copy()\n")
    for name in ("ex06_assemble", "ex07_solve", "ex09_correct"):
        (tmp_path / f"{name}.py").write_text(
            "def assemble(*a, **k):\n    raise NotImplementedError\n"
            "def solve(*a, **k):\n    raise NotImplementedError\n"
            "def correct(*a, **k):\n    raise NotImplementedError\n")
    from mps.course.student import written_functions
    f, report = written_functions(tmp_path)
    assert list(report) == ["assemble", "solve", "predict", "correct"]
    assert f.predict.__module__ == "ex08_predict" and report["predict"].startswith("yours")
    assert f.pressure is reference_functions().pressure
    assert f.correct is reference_functions().correct
    assert report["assemble"].startswith("reference") and report["solve"].startswith("reference")
    (tmp_path / "ex08_predict.py").write_text(
        "def predict(pos, vel, dt, nu, g, re, n0, lam):\n    return 1 / 0\n")
    with pytest.raises(ZeroDivisionError):
        written_functions(tmp_path)


def test_pressure_stage_is_the_students_assemble_then_solve(tmp_path):
    """A written ex06 with the stub ex07: the pressure stage is the student's assemble and
    the reference's solve, and with the reference's assemble it is the reference pressure
    (the same numbers, to the bit: the same operations in the same order)."""
    from mps.course import solutions as R
    from mps.course.student import pressure_from, written_functions
    (tmp_path / "ex06_assemble.py").write_text(
        "from mps.course.solutions import assemble as _a\n"
        "def assemble(*a):\n    A, b, inner = _a(*a)\n    return 2 * A, 2 * b, inner\n")
    (tmp_path / "ex07_solve.py").write_text("def solve(*a):\n    raise NotImplementedError\n")
    for name in ("ex08_predict", "ex09_correct"):
        (tmp_path / f"{name}.py").write_text("def predict(*a):\n    raise NotImplementedError\n"
                                             "def correct(*a):\n    raise NotImplementedError\n")
    f, report = written_functions(tmp_path)
    assert report["assemble"].startswith("yours") and report["solve"].startswith("reference")
    pos, _ = water_patch()
    p = Params(l0=0.02)
    c = stp.Constants.of(p)
    a = (pos, p.dt, p.rho, p.beta, p.re_n, c.n0_n, p.re_lap, c.n0_lap, c.lambda0, p.gamma)
    ref = R.pressure(*a)
    assert ref.max() > 0
    np.testing.assert_allclose(f.pressure(*a), ref, rtol=1e-12, atol=1e-12 * ref.max())
    assert np.array_equal(pressure_from(R.assemble, R.solve)(*a), ref)
    assert "ex06_assemble" in f.pressure.__module__
