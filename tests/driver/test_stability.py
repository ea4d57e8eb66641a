"""A run that goes unstable stops with a message naming when, where and why, and the
result recorded so far is kept -- with every pressure scheme (`mps.params.SCHEMES`,
issue 18: each case runs with each; the stop does not depend on the scheme)."""
import warnings

import numpy as np
import pytest

from mps.errors import SimulationUnstable
from mps.params import SCHEMES
from mps.scenes import dam_break
from mps.driver.simulate import run
from mps.physics.step import State

from helpers import run_stable_or_stopped


schemes = pytest.mark.parametrize("scheme", list(SCHEMES))


@schemes
@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_nan_injected_into_one_velocity_is_named(backend, scheme):
    scene = dam_break(l0=0.05, **SCHEMES[scheme])
    st = State(scene.pos.copy(), scene.vel.copy(), np.zeros(scene.n), scene.kind.copy())
    st.vel[17, 0] = np.nan
    with pytest.raises(SimulationUnstable, match="particle 17") as e:
        run(scene, 0.1, backend=backend, state=st)
    assert e.value.reason == "nan" and e.value.particle == 17 and e.value.step == 0


@schemes
@pytest.mark.parametrize("backend,threads", [("numpy", 1), ("numba", 1), ("numba", 2)])
def test_two_particles_at_one_point_stop_the_run_with_a_name(backend, threads, scheme):
    """A given state with two fluid particles at the same point: the weight w(0) is
    infinite, so the first step makes them NaN.  Both paths must stop after that step
    naming the particle and where it was (its finite position at the start of the step),
    not fail inside the neighbour search or the solver (on threads too: the block cuts
    and the separator search must take a NaN position)."""
    scene = dam_break(l0=0.05, **SCHEMES[scheme])
    st = State(scene.pos.copy(), scene.vel.copy(), np.zeros(scene.n), scene.kind.copy())
    fluid = np.flatnonzero(scene.kind == 0)
    a, b = fluid[4], fluid[5]
    st.pos[a] = st.pos[b]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)   # numpy's own: division by zero
        with pytest.raises(SimulationUnstable, match="became NaN or infinite") as e:
            run(scene, 0.1, backend=backend, state=st, threads=threads)
    err = e.value
    assert err.reason == "nan" and err.step == 1 and err.particle in (a, b)
    x, y = st.pos[err.particle]
    assert f"x={x:.4g} m, y={y:.4g} m" in str(err)


@schemes
@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_pressure_solve_capped_at_too_few_iterations(backend, scheme):
    scene = dam_break(l0=0.05, cg_maxiter=3, **SCHEMES[scheme])
    with pytest.raises(SimulationUnstable, match=r"step 1\b.*did not converge") as e:
        run(scene, 0.1, backend=backend)
    assert e.value.reason == "pressure-solve"
    assert e.value.result is not None and e.value.result.meta["status"] == "unstable"


@schemes
def test_time_step_far_past_courant_limit_stops_with_partial_result(scheme):
    scene = dam_break(l0=0.05, dt=0.05, **SCHEMES[scheme])
    with pytest.raises(SimulationUnstable) as e:
        run(scene, 5.0, backend="numba")
    err = e.value
    assert err.reason in ("courant", "through-wall", "nan")
    assert "t=" in str(err) and err.particle is not None
    r = err.result
    assert r.meta["steps"] == err.step - 1
    assert all(np.all(np.isfinite(v)) for v in r.series.values())


@schemes
def test_adaptive_dt_keeps_the_courant_number_at_its_target(scheme):
    """The textbook scheme holds the target; another scheme holds it or stops clearly
    (issue 18, item 4): a divergence-based source may stop on this coarse
    column (5 x 10 particles, steps up to 20 ms at first) with the Courant message."""
    scene = dam_break(l0=0.05, dt=0.02, adaptive_dt=True, courant=0.2, **SCHEMES[scheme])
    r, err = run_stable_or_stopped(scene, 0.5, backend="numba")
    if err is not None:
        assert scheme != "textbook", str(err)
        print(f"{scheme}: stopped clearly: {err}")
        return
    assert r.meta["status"] == "ok"
    # dt is chosen from |u| + g dt at the start of a step; the step's end can exceed 0.2
    # only by what pressure adds within one step: < 0.4 with the textbook scheme; the
    # divergence-based sources add more in a step (mixed+QC: 0.62 measured), which the
    # run's own check bounds by courant_stop
    c = float(r.series["courant"].max())
    print(f"{scheme}: largest Courant number {c:.3f}")
    assert c < (0.4 if scheme == "textbook" else scene.params.courant_stop)
    assert r.series["dt"][1:].min() < 0.02
