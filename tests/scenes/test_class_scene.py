"""One class scene everywhere (issue 17, item 4).

The dashboard's default run, the web bundle's runs, the lessons (which call
``class_scene()``) and `mps.scenes.weir.class_scene` must be one scene with one step rule,
so that a teacher who shows two views sees one answer.  The reference here is not a number
but `class_scene()` itself: every view's scene must equal it field by field, and a short
run of each must give bitwise the same series and peaks (the engine is deterministic, so
any difference means a different scene or step rule, not noise).
"""
from __future__ import annotations

import numpy as np

from app import dashboard
from app.dashboard import RunSpec, run_spec
from app.web import build as web_build
from mps.driver.hydrograph import peaks
from mps.scenes.weir import class_dt, class_scene

SLOPE, POND = 10.0, True
#: a short run: the surge is still on its way, but every step rule and particle counts
T_SHORT = 0.3


def _assert_same_scene(a, b):
    assert a.name == b.name
    for field in ("pos", "vel", "kind", "group"):
        x, y = getattr(a, field), getattr(b, field)
        assert x.dtype == y.dtype and np.array_equal(x, y), field
    assert a.params == b.params
    assert (a.gravity_dir, a.domain, a.solids) == (b.gravity_dir, b.domain, b.solids)
    assert a.group_names == b.group_names
    assert repr(a.info) == repr(b.info)


def view_scenes():
    return {"dashboard": RunSpec().scene(),
            "dashboard (slope 10, pond)": RunSpec(slope_deg=SLOPE, pond=POND).scene(),
            "web bundle": web_build.bundle_scene(SLOPE, POND)}


def test_every_view_builds_the_class_scene():
    ref = class_scene(slope_deg=SLOPE, pond=POND)
    # the class scene's step rule: adaptive, under the paper's step scaled with l0 (2 ms)
    assert ref.params.adaptive_dt and ref.params.dt == class_dt(ref.l0) == 0.002
    for view, scene in view_scenes().items():
        try:
            _assert_same_scene(scene, ref)
        except AssertionError as e:
            raise AssertionError(f"{view}: not class_scene(): {e}") from e


def test_the_dashboard_page_starts_on_the_class_scene(tmp_path):
    d = dashboard.build(cache_folder=tmp_path)
    assert d.dt.value == dashboard.DT_SCENE          # the dt menu's default entry
    # a click runs an ensemble of the class scene (app.ensemble); its run 0 is RunSpec()
    assert d.spec() == RunSpec(ensemble=dashboard.CLASS_RUNS)
    assert d.spec().scene().params == RunSpec().scene().params
    _assert_same_scene(d.spec().scene(), class_scene(slope_deg=SLOPE, pond=POND))
    # an explicit dt equal to the scene's own step is the same run (one cache entry)
    assert RunSpec(dt=0.002).normalized() == RunSpec()
    assert RunSpec(dt=0.001).normalized() != RunSpec()   # the Advanced menu's change


def test_one_short_run_of_each_view_gives_the_same_answer(tmp_path, class_run):
    backend = dashboard.default_backend()
    ref = class_run(T_SHORT)       # class_scene(SLOPE, POND) on it, dashboard.SNAPSHOT_INTERVAL
    ref_peaks = peaks(ref.extra)
    assert ref.meta["steps"] > 0

    dash, how = run_spec(RunSpec(t_end=T_SHORT), backend=backend)
    assert how == "computed"
    assert dash.meta["steps"] == ref.meta["steps"]
    assert np.array_equal(dash.snapshots["pos"], ref.snapshots["pos"])
    assert dash.series.keys() == ref.series.keys()
    for key in ref.series:                     # wall times are not part of the answer
        if "wall" not in key:
            assert np.array_equal(np.asarray(dash.series[key]), np.asarray(ref.series[key])), key
    for key in ("q_sections", "q_count", "q_count_smooth"):
        assert np.array_equal(np.asarray(dash.extra[key]), np.asarray(ref.extra[key])), key
    assert peaks(dash.extra) == ref_peaks

    info, _, _, cached = web_build.compute_run(SLOPE, POND, T_SHORT, dashboard.SNAPSHOT_INTERVAL,
                                               backend, tmp_path, web_build.engine_hash())
    assert not cached and info["meta"]["status"] == "ok"
    assert info["peaks"] == {k: (None if v is None else float(v))
                             for k, v in ref_peaks["smooth"].items()}
