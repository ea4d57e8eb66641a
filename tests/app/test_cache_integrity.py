"""Issue 27, finding 2: the dashboard cache proves what it serves.

Every corruption of the issue is made to a good entry (a real run of the class scene,
and an ensemble entry of two members assembled from it as `app.ensemble.assemble` does),
then the entry is asked for: it must not be served, it is moved aside into
``rejected/``, and the next ask computes the run again.  Where an edit could be made
consistent with the digest (the attacker recomputes `app.cache.entry_digest`), the
independent checks must still catch it: kinds among the known codes, finite float
positions, the ensemble's statistics recomputed from its members.

Against the code before this change (ead98e7): every corruption below except the
"digest removed" case (the tag did not exist) was served, and the entry whose drawing
failed stayed in place and failed every click.
"""
from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from app import cache as cache_mod
from app import dashboard as dash_mod
from app import dashboard_figures as dash_figures
from app import ensemble as ens
from app.cache import ResultCache
from mps.driver.hydrograph import peaks
from mps.ensemble.member import JITTER
from mps.output.result import Result

T_RUN = 1.5            # s of the class scene: the surge has passed 4.0 m, peaks are > 0
HANG_S = 300           # hang guard of a dashboard run


def _key(spec):
    return dash_mod.key_and_description(spec, spec.scene(), dash_mod.default_backend())


def _two_members(result):
    """An ensemble of two from one run: member 0 is the run (its peaks its own), member 1
    a record with other peaks (as a finished member's record is laid out)."""
    ex = result.extra
    pk = peaks(ex)["smooth"]
    hyd = dict(t=[float(v) for v in ex["q_t"]], sections=[float(s) for s in ex["q_sections"]],
               q=np.asarray(ex["q_count_smooth"], dtype=float).tolist())
    r0 = dict(index=0, seed=0, jitter=JITTER, tag="", status="ok", message="", **pk,
              hydrograph=hyd, result=result)
    r1 = {k: v for k, v in r0.items() if k != "result"}
    r1.update(index=1, peak_q_weir=pk["peak_q_weir"] * 1.02,
              peak_ratio=pk["peak_ratio"] * 1.02)
    return ens.assemble([r0, r1], seed=0, jitter=JITTER)


@pytest.fixture(scope="module")
def entries(tmp_path_factory, class_run):
    """Bytes of good entries: 'single' (pond: tests/conftest.py's ``class_run``, what the
    dashboard computes for it), 'no_pond' and 'ensemble' (pond, 2 runs)."""
    folder = tmp_path_factory.mktemp("good")
    c = ResultCache(folder)
    out = {}
    pond, no_pond = dash_mod.RunSpec(t_end=T_RUN), dash_mod.RunSpec(t_end=T_RUN, pond=False)
    result = class_run(T_RUN)
    assert peaks(result.extra)["smooth"]["peak_q_in"] > 0
    key, desc = _key(pond)
    c.put(key, result, desc)
    out["single"] = (_key(pond)[0], c.path(_key(pond)[0]).read_bytes())
    dash_mod.run_spec(no_pond, c)
    out["no_pond"] = (_key(no_pond)[0], c.path(_key(no_pond)[0]).read_bytes())
    spec2 = replace(pond, ensemble=2)
    key2, desc2 = _key(spec2)
    c.put(key2, _two_members(result), desc2)
    out["ensemble"] = (key2, c.path(key2).read_bytes())
    out["specs"] = dict(single=pond, ensemble=spec2, no_pond=no_pond)
    return out


def _arrays(path):
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _write(path, arrays, resign=False):
    """Write ``arrays`` as the entry at ``path``; ``resign``: with the digest recomputed
    for the edited content (an attacker who knows the digest's recipe)."""
    if resign:
        meta = json.loads(str(arrays["meta"]))
        tmp = Path(str(path) + ".x.npz")
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
        r = Result.load(tmp)
        tmp.unlink()
        meta["cache_entry"]["digest"] = cache_mod.entry_digest(r)
        arrays = dict(arrays, meta=np.array(json.dumps(meta)))
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


def _edit_meta(arrays, edit):
    meta = json.loads(str(arrays["meta"]))
    edit(meta)
    arrays["meta"] = np.array(json.dumps(meta))


def replace_all_arrays(a, other):
    for k in list(a):
        if k != "meta":
            del a[k]
    a.update({k: v for k, v in other.items() if k != "meta"})


def swap_q(a, other):
    a["extra/q_count_smooth"], a["extra/q_velocity_smooth"] = \
        a["extra/q_velocity_smooth"].copy(), a["extra/q_count_smooth"].copy()


def double_q(a, other):
    a["extra/q_count_smooth"] = a["extra/q_count_smooth"] * 2
    a["extra/q_count"] = a["extra/q_count"] * 2


def double_pos(a, other):
    a["snap/pos"] = a["snap/pos"] * 2


def nan_pos(a, other):
    p = a["snap/pos"].copy()
    p[-1, 5, 0] = np.nan
    a["snap/pos"] = p


def string_pos(a, other):
    a["snap/pos"] = a["snap/pos"].astype(str)


def kind_99(a, other):
    k = a["snap/kind"].copy()
    k[-1, 0] = 99
    a["snap/kind"] = k


def ratio(value):
    def edit(a, other):
        _edit_meta(a, lambda m: m["ensemble"]["peak_ratio"].update(mean=value))
    return edit


def member_ratio(value):
    def edit(a, other):
        _edit_meta(a, lambda m: m["ensemble"]["members"][1].update(peak_ratio=value))
    return edit


def drop_digest(a, other):
    _edit_meta(a, lambda m: m["cache_entry"].pop("digest"))


def ens_q_doubled(a, other):
    a["extra/ensemble_q"] = a["extra/ensemble_q"] * 2


#: (entry, edit, also try it with the digest recomputed)
CORRUPTIONS = {
    "all arrays replaced by the no-pond run's": ("single", replace_all_arrays, False),
    "two q arrays swapped": ("single", swap_q, False),
    "hydrograph values doubled": ("single", double_q, False),
    "positions doubled": ("single", double_pos, False),
    "NaN snapshot position": ("single", nan_pos, True),
    "string snapshot positions": ("single", string_pos, True),
    "kind 99": ("single", kind_99, True),
    "digest removed": ("single", drop_digest, False),
    "ensemble peak_ratio 99": ("ensemble", ratio(99.0), True),
    "ensemble peak_ratio NaN": ("ensemble", ratio(float("nan")), True),
    "member peak_ratio NaN": ("ensemble", member_ratio(float("nan")), True),
    "member peak_ratio a string": ("ensemble", member_ratio("1.3"), True),
    "ensemble hydrographs doubled": ("ensemble", ens_q_doubled, False),
    "ensemble arrays all doubled": ("ensemble", double_q, False),
    "ensemble, arrays of the no-pond run": ("ensemble", replace_all_arrays, False),
}
CASES = [(n, False) for n in CORRUPTIONS] + \
        [(n, True) for n, (_, _, resign) in CORRUPTIONS.items() if resign]


def test_good_entries_are_served(tmp_path, entries):
    for which in ("single", "ensemble"):
        key, data = entries[which]
        c = ResultCache(tmp_path)
        c.path(key).write_bytes(data)
        _, desc = _key(entries["specs"][which])
        r = c.get(key, desc)
        assert r is not None, which
        if which == "ensemble":
            assert ens.stats_of(r)["count"] == 2


@pytest.mark.parametrize("how, resign", CASES,
                         ids=[f"{n}{' (digest recomputed)' if r else ''}" for n, r in CASES])
def test_corrupt_entry_is_refused_and_recomputed(tmp_path, entries, how, resign, caplog):
    which, edit, _ = CORRUPTIONS[how]
    key, data = entries[which]
    c = ResultCache(tmp_path)
    path = c.path(key)
    path.write_bytes(data)
    a = _arrays(path)
    other = _arrays_of_bytes(tmp_path, entries["no_pond"][1])
    edit(a, other)
    _write(path, a, resign=resign)
    _, desc = _key(entries["specs"][which])
    with caplog.at_level("WARNING", logger="app.cache"):
        assert c.get(key, desc) is None, how
    assert list((tmp_path / "rejected").glob(f"{key}.*")), how
    why = " ".join(r.getMessage() for r in caplog.records)
    assert "moved aside" in why, why
    if resign:                        # the digest matches: an independent check caught it
        assert "digest" not in why, why
    if which == "single":             # the next ask computes the run again
        result, got = dash_mod.run_spec(entries["specs"]["single"], ResultCache(tmp_path))
        assert got == "computed" and result.ok


def _arrays_of_bytes(tmp_path, data):
    p = tmp_path / "other.npz"
    p.write_bytes(data)
    out = _arrays(p)
    p.unlink()
    return out


def test_entry_that_crashes_the_drawing_is_moved_aside(tmp_path, entries, monkeypatch):
    """A served entry whose drawing fails is moved aside: the next click recomputes it and
    is drawn, instead of failing on every click."""
    key, data = entries["single"]
    ResultCache(tmp_path).path(key).write_bytes(data)
    real = dash_mod.FrameRenderer
    calls = []

    def crashing(result, *a, **k):
        calls.append(result.meta.get("cache_entry") is not None)
        if result.meta.get("cache_entry") is not None:
            raise IndexError("index 1173 is out of bounds")
        return real(result, *a, **k)
    monkeypatch.setattr(dash_figures, "FrameRenderer", crashing)   # what the page draws with
    d = dash_mod.build(cache_folder=tmp_path, t_end=T_RUN, runs=1)
    d.start()
    assert d.wait(HANG_S)
    assert "mps-failed" in d.status.value and "IndexError" in d.message.value
    assert list((tmp_path / "rejected").glob(f"{key}.*"))
    d.start()
    assert d.wait(HANG_S)
    assert "mps-done" in d.status.value and "(computed" in d.status.value, d.status.value
    assert calls == [True, False]


def test_shown_leaves_results_of_no_entry_alone(tmp_path):
    c = ResultCache(tmp_path)
    r = Result(meta={"status": "ok"})
    with pytest.raises(ZeroDivisionError):
        c.shown(r, lambda: 1 / 0)
    assert not (tmp_path / "rejected").exists()
    assert c.shown(r, lambda: 7) == 7
