"""One run spec (`mps.run`): built and checked by one function, one cache key, and the
faces (ensembles, sweep, dashboard, command line) take it.

The references: the scene factories themselves (`mps.scenes.weir.class_scene`,
`weir_surge`, `mps.scenes.tank.dam_break`): a spec's scene must be theirs exactly (the
dashboard cache's key, which hashes the scene's description and every particle array, is
equal), so naming a run through the registry changes no result.
"""
from __future__ import annotations

import numpy as np
import pytest

from app.cache import run_key
from mps.ensemble import ensemble_stats, run_ensemble
from mps.ensemble.member import member_specs, run_member
from mps.params import SCHEMES
from mps.run import RunSpec, class_spec, make_spec, steps_needed, weir_spec
from mps.scenes.tank import dam_break
from mps.scenes.weir import class_scene, weir_surge


def same_scene(a, b):
    return run_key(a, 3.0, 0.05, "numba") == run_key(b, 3.0, 0.05, "numba")


@pytest.mark.parametrize("slope, pond, changes", [
    (10.0, True, {}), (7.0, False, {}), (10.0, True, {"l0": 0.03}),
    (12.0, True, {"dt": 0.001, "adaptive_dt": False})])
def test_the_class_spec_is_the_class_scene(slope, pond, changes):
    assert same_scene(class_spec(slope, pond, **changes).build(),
                      class_scene(slope, pond, **changes))


@pytest.mark.parametrize("scheme", list(SCHEMES))
def test_a_scheme_is_the_scene_with_its_changes(scheme):
    ref = class_scene(10.0, True)
    if SCHEMES[scheme]:
        ref = ref.with_params(**SCHEMES[scheme])
    assert same_scene(class_spec(scheme=scheme).build(), ref)


def test_the_full_weir_and_the_dam_break_through_the_registry():
    assert same_scene(weir_spec(l0=0.04, pond=False).build(), weir_surge(l0=0.04, pond=False))
    assert same_scene(make_spec("dam-break", dict(geometry="textbook"), dict(l0=0.04)).build(),
                      dam_break("textbook", l0=0.04))


def test_a_spec_is_hashable_data_with_one_key():
    a, b = class_spec(count=4), class_spec(count=4)
    assert a == b and hash(a) == hash(b) and a.key() == b.key()
    assert RunSpec.from_dict(a.to_dict()) == a
    keys = {s.key() for s in (a, class_spec(count=2), class_spec(pond=False),
                              class_spec(scheme="hs"), class_spec(seed=1),
                              class_spec(t_end=2.0), weir_spec())}
    assert len(keys) == 7
    assert class_spec().t_end == 3.0                  # the weir's default t_end
    assert make_spec("dam-break", dict(geometry="martin-moyce")).t_end == 0.2


@pytest.mark.parametrize("kw, name", [
    (dict(scene="tsunami"), "scene"),
    (dict(options=dict(slope_deg=50.0)), "slope_deg"),
    (dict(options=dict(wave=1)), "wave"),
    (dict(params=dict(dt=0.0)), "dt"),
    (dict(params=dict(dx=1.0)), "dx"),
    (dict(changes=dict(source="magic")), "source"),
    (dict(scheme="magic"), "scheme"),
    (dict(t_end=-1.0), "t_end"), (dict(t_end=float("nan")), "t_end"),
    (dict(t_end=2e4), "t_end"),
    (dict(backend="gpu"), "backend"),
    (dict(count=0), "count"), (dict(count=2.5), "count"),
    (dict(seed=-1), "seed"), (dict(jitter=0.2), "jitter"),
    (dict(options=5), "options"), (dict(params=[("dt", 1e-3)]), "params"),
    (dict(changes="source=mixed"), "changes"),
])
def test_bad_input_names_the_parameter(kw, name):
    kw = dict(dict(scene="weir"), **kw)
    with pytest.raises(ValueError, match=name):
        make_spec(**kw)


def test_the_step_count_is_computed_in_one_place():
    from mps.cli import flags
    from mps.driver import simulate
    assert flags.steps_needed is steps_needed and simulate.steps_needed is steps_needed
    p = class_scene().params.replace(adaptive_dt=False)
    assert steps_needed(3.0, p) == 1500 and steps_needed(3.0 + 1e-12, p) == 1500
    assert steps_needed(0.0021, p) == 2


def test_an_ensemble_of_the_dam_break_reports_its_front():
    """A scene without hydrograph sections (the dam break declares the surge front):
    members run and carry the front's series; member 0 is the plain run's."""
    from mps.driver.simulate import run
    spec = make_spec("dam-break", dict(geometry="textbook"), dict(l0=0.05), t_end=0.05,
                     count=2, jitter=1e-3, backend="numba")
    recs = [run_member(m) for m in member_specs(spec, tag="db")]
    assert [r["status"] for r in recs] == ["ok", "ok"]
    plain = run(dam_break("textbook", l0=0.05), 0.05, backend="numba")
    front = np.asarray(plain.series["front"])
    assert recs[0]["gauges"]["front"] == pytest.approx(list(front[::10]), abs=0)
    assert recs[0]["gauges"]["max_front"] == pytest.approx(float(front.max()), abs=0)
    assert recs[0]["digest"] != recs[1]["digest"]            # the jitter moved member 1
    stats = ensemble_stats(recs, seed=spec.seed, jitter=spec.jitter)
    assert stats["finished"] == 2 and stats["count"] == 2


def test_run_ensemble_takes_the_spec_in_the_pool():
    spec = make_spec("dam-break", dict(geometry="textbook"), dict(l0=0.05), t_end=0.02,
                     count=2, backend="numba")
    out = run_ensemble(spec, workers=1)
    assert out["finished"] == 2 and all("gauges" in r for r in out["records"])
    with pytest.raises(ValueError, match="RunSpec"):
        run_ensemble("class_scene")
