"""Hard cases for the weir scene: each run is stable, or stops with a clear message —
never a NaN in a result, never a hang.  Short runs at coarse l0 keep the suite fast.

Every case runs with every pressure scheme (`mps.params.SCHEMES`, issue 18): the textbook
scheme must pass each case as stated; another scheme passes it as stated or stops with the
clear message (when, where, why) and a finite partial result, which the case prints (the
stability rule of issue 18, item 4).  A case whose point is the stop stops for all."""

import numpy as np
import pytest

from mps.errors import SimulationUnstable
from mps.params import Params, SCHEMES
from mps.scenes.base import assemble_scene, fill_rectangle
from mps.physics.kinds import FLUID
from mps.scenes.weir import weir_surge, class_scene
from mps.driver.simulate import run

from helpers import all_finite, run_stable_or_stopped

schemes = pytest.mark.parametrize("scheme", list(SCHEMES))


def stable_or_stopped(scheme, scene, t_end, **kw):
    """The run of ``scene``; None when a scheme other than the textbook's stopped clearly
    (which the case then accepts), the result otherwise."""
    r, err = run_stable_or_stopped(scene, t_end, **kw)
    if err is not None:
        assert scheme != "textbook", f"the textbook scheme stopped: {err}"
        print(f"{scheme}: stopped clearly: {err}")
        return None
    assert all_finite(r)
    return r


@schemes
def test_thin_supercritical_layer_is_detected_and_warned(scheme):
    # one particle deep on a 30 degree bed: every particle is free surface, P = 0 everywhere
    # (min_cells=1: the scene means the one-particle layer the weir scene otherwise refuses)
    scene = weir_surge(l0=0.04, slope_deg=30, pond=False, weir_height=0.0,
                       block=((2.0, 0.04),), x_end=7.0, min_cells=1, **SCHEMES[scheme])
    with pytest.warns(RuntimeWarning, match="every fluid particle is free surface"):
        r = run(scene, 0.5, backend="numba")
    assert r.meta["status"] == "ok" and r.meta["warnings"]
    if SCHEMES[scheme].get("laplacian") == "higher-order":
        # the higher-order Laplacian lets the 50-particle layer bunch: measured at most 3
        # particles at once with full neighbourhoods (inner), never more than a tenth
        assert r.series["n_fluid_inner"][1:].max() <= 0.1 * r.series["n_fluid"].max()
    else:
        assert np.all(r.series["n_fluid_inner"][1:] == 0)
    assert all_finite(r)


@schemes
def test_fixed_dt_far_past_the_courant_limit_stops_clearly(scheme):
    # 20x the paper's dt at l0 = 0.04
    scene = class_scene(adaptive_dt=False, dt=0.02, **SCHEMES[scheme])
    with pytest.raises(SimulationUnstable, match=r"unstable at t=.*step \d+.*particle \d+") as e:
        run(scene, 3.0, backend="numba")
    assert e.value.reason in ("courant", "through-wall", "nan")
    assert all_finite(e.value.result)


@schemes
def test_adaptive_dt_handles_the_same_request(scheme):
    # the same maximum dt with the adaptive step: it runs, holding the Courant number
    scene = class_scene(adaptive_dt=True, dt=0.02, **SCHEMES[scheme])
    r = stable_or_stopped(scheme, scene, 1.0, backend="numba")
    if r is not None:
        # the step is set from the velocities at its start, so a kick inside one step can
        # overshoot the target (0.2); the CMPS gradient, first-order wrong at the free
        # surface (mps.physics.operators.gradient_cmps), kicks surface particles: measured
        # 0.59 with the textbook source, still under 1 (the step stays stable)
        limit = 1.0 if SCHEMES[scheme].get("gradient") == "cmps" else 0.5
        assert r.meta["status"] == "ok" and r.series["courant"].max() < limit


def test_scene_overlapping_a_wall_is_refused():
    p = Params(l0=0.05)
    water = fill_rectangle(0.0, 0.5, -0.1, 0.3, 0.05)          # reaches into the bed
    with pytest.raises(ValueError, match="overlap"):
        assemble_scene("bad", [(water, 1)], [(-0.2, 1.2, -0.2, 0.0)], p,
                       bbox=(0.0, 1.0, 0.0, 1.0))


@schemes
def test_fast_impact_on_the_weir_at_30_degrees(scheme):
    r = stable_or_stopped(scheme, class_scene(slope_deg=30.0, **SCHEMES[scheme]), 2.0,
                          backend="numba")
    if r is not None:
        assert r.meta["status"] == "ok"
        assert r.series["n_ghost"][-1] > 0                     # water went over and out


@schemes
def test_still_pond_for_10_s(scheme):
    """No block: the pond must stay put.  Surface drift <= 2 l0 (the issue's bound; the
    textbook scheme's surface jitters by about one l0 particle by particle, the mean level
    must not move), and nothing leaks THROUGH the weir: the run's own check stops any
    particle that gets past the first wall layer, and no snapshot has water inside the
    weir's body.  Particles that jitter over the crest (the surface stands at the crest)
    and fall down its far side are counted and reported, not forbidden."""
    scene = weir_surge(l0=0.04, block=(), x_end=7.0, **SCHEMES[scheme])
    r = stable_or_stopped(scheme, scene, 10.0, backend="numba", snapshot_interval=0.25)
    if r is None:
        return
    assert r.meta["status"] == "ok"
    l0, crest = scene.l0, scene.info["weir_height"]
    snaps = r.snapshots
    cols = np.arange(5.2, 6.0, l0) + l0 / 2

    def mean_surface(k):
        p = snaps["pos"][k][snaps["kind"][k] == FLUID]
        tops = [p[np.abs(p[:, 0] - c) < l0 / 2, 1].max() for c in cols
                if np.any(np.abs(p[:, 0] - c) < l0 / 2)]
        return float(np.mean(tops))

    s0 = mean_surface(0)
    drift = max(abs(mean_surface(k) - s0) for k in range(len(snaps["t"])))
    spilled = int(r.extra["q_crossings"][1].sum())
    print(f"{scheme}: still pond 10 s: mean surface drift {drift / l0:.2f} l0, {spilled} of "
          f"{scene.counts()['fluid']} particles jittered over the crest")
    assert drift <= 2 * l0
    for k in range(len(snaps["t"])):
        p = snaps["pos"][k][snaps["kind"][k] == FLUID]
        x1 = 6.0 + scene.info["weir_thickness"]
        inside = (p[:, 0] > 6.0 + l0) & (p[:, 0] < x1 - l0) & (p[:, 1] < crest - l0)
        assert not inside.any(), f"water inside the weir at t={snaps['t'][k]}"


@schemes
def test_water_dropped_1_m_onto_the_bed(scheme):
    l0 = 0.02
    p = Params(l0=l0, dt=0.001, **SCHEMES[scheme])
    water = fill_rectangle(0.4, 0.6, 1.0, 1.2, l0)
    t = 4 * l0
    solids = [(-t, 0.0, -t, 1.4), (1.0, 1.0 + t, -t, 1.4), (-t, 1.0 + t, -t, 0.0)]
    scene = assemble_scene("drop", [(water, 1)], solids, p, bbox=(0.0, 1.0, 0.0, 1.4),
                           domain=(-t, 1.0 + t, -t, 3.0))
    # free fall from 1.0 m: impact at about 0.45 s with 4.4 m/s (Courant 0.22 at dt = 1 ms)
    r = stable_or_stopped(scheme, scene, 0.9, backend="numba")
    if r is None:
        return
    assert r.meta["status"] == "ok"
    last = r.snapshots["pos"][-1][r.snapshots["kind"][-1] == FLUID]
    assert last[:, 1].min() > 0.0 and last[:, 1].mean() < 0.3     # landed, none in the bed
    assert r.series["n_ghost"][-1] == 0
