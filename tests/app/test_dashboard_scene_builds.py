"""How often one class click builds a scene (issue 25: "an uncached class click builds the
scene K + 3 times").

The scene registry's `SceneEntry.build` is counted while one uncached click of K = 4 runs
goes from Run to done, with the members run in this process (`mps.ensemble.execute`
replaced by a loop over the real member function, so their builds are counted too).  The
page builds each scene it asks for once (`Dashboard.scene_of`) and hands it to the
members, which perturb a copy (`mps.ensemble.member.build`): the click builds only the
pond counterpart's scene (for its cache lookup), a second click of that counterpart none.
"""
from __future__ import annotations

import pytest

from app import dashboard as dash_mod
from app import ensemble as ens_mod
from mps.scenes import registry

T_CLICK = 0.05        # s of the class scene: the members really run, briefly
RUNS = 4
HANG_S = 600          # hang guard


def in_process(specs, *, workers, backend, on_result, fn):
    """`mps.ensemble.execute` without worker processes: every member in this process."""
    out = []
    for s in specs:
        rec = fn(s)
        on_result(s, rec)
        out.append(rec)
    return out


@pytest.fixture
def builds(monkeypatch):
    calls = []
    real = registry.SceneEntry.build

    def counting(self, *a, **k):
        calls.append(self.name)
        return real(self, *a, **k)
    monkeypatch.setattr(registry.SceneEntry, "build", counting)
    monkeypatch.setattr(ens_mod, "execute", in_process)
    return calls


def click(d):
    d.start()
    assert d.wait(HANG_S)
    assert "mps-done" in d.status.value, d.status.value + d.message.value


def test_an_uncached_class_click_builds_only_the_counterparts_scene(tmp_path, builds):
    d = dash_mod.build(cache_folder=tmp_path, t_end=T_CLICK, runs=RUNS, workers=1)
    assert d.spec().ensemble == RUNS
    builds.clear()                       # the page's own estimate built the first scene
    click(d)
    assert d.current[2] == "computed"
    # before: K members + the run + the counterpart + the estimate after = K + 3 = 7
    assert len(builds) == 1, builds
    assert ens_mod.stats_of(d.current[1])["finished"] == RUNS
    builds.clear()
    d.pond.value = not d.pond.value       # the counterpart: built already, not again
    click(d)
    assert d.current[2] == "computed" and len(builds) == 0, builds
