"""Ensembles on the dashboard: the spread in the readout and the plot, failed and lost
members, the scheme menu, a real small ensemble on worker processes (issue 17, item 5),
without a browser.  Split from tests/app/test_dashboard.py by topic."""
from __future__ import annotations

import csv
import io
import re
import time

import numpy as np
import pytest

from dashboard_html import data_value, link
from app import ensemble as ens_mod
from app import dashboard as dash_mod
from app import precompute, serve
from app.dashboard import RunSpec, build
from mps.driver.hydrograph import peaks
from mps.ensemble import ensemble_stats
from mps.ensemble.stats import describe, pond_effect
from mps.params import SCHEMES

#: waits for a run: far longer than any run here takes, so only a hang trips them  # hang guard
HANG_S = 300
T_TINY = 0.3          # s of the class scene: a real entry in about a second


# The view logic runs on members made up here (`fake_members`: app.ensemble's pool replaced
# by an in-process stand-in); one real small ensemble checks the pool's path end to end.



def _text(html_text):
    return re.sub(r"<[^>]+>", "", html_text)


def test_readout_says_mean_sd_and_the_number_of_runs():
    ratios = [1.40, 1.45, 1.42, 1.46]
    members = [dict(index=i, seed=0, status="ok", peak_q_in=0.40, t_peak_in=1.1,
                    peak_q_weir=0.40 * r, t_peak_weir=1.5, peak_ratio=r)
               for i, r in enumerate(ratios)]
    stats = ensemble_stats(members, seed=0, jitter=1e-6)
    want = f"ratio {np.mean(ratios):.2f} ± {np.std(ratios, ddof=1):.2f} (4 runs)"
    assert want == "ratio 1.43 ± 0.03 (4 runs)"          # the format
    text = _text(dash_mod.readout_html(stats))
    assert want in text
    assert data_value(dash_mod.readout_html(stats), "mps-peak-ratio") == np.mean(ratios)
    # a member that did not finish is reported, not hidden
    members[2] = dict(index=2, seed=0, status="unstable", message="run unstable at t=2.1 s",
                      **{k: None for k in ens_mod.PEAK_KEYS})
    stats = ensemble_stats(members, seed=0, jitter=1e-6)
    assert "(3 of 4 runs)" in _text(dash_mod.readout_html(stats))
    assert "run 2: unstable: run unstable at t=2.1 s" in ens_mod.failures_text(stats)
    # one run: no ± at all
    one = ensemble_stats(members[:1], seed=0, jitter=0.0)
    assert "ratio 1.40 (1 run)" in _text(dash_mod.readout_html(one))


@pytest.fixture(scope="module")
def tiny_run(class_run):
    """A real short class-scene run: run 0 of the made-up ensembles (its snapshots and
    hydrograph arrays are what the dashboard draws); tests/conftest.py's ``class_run``."""
    return class_run(T_TINY)


def fake_members(tiny_run, calls, status=None):
    """A stand-in for `mps.ensemble.execute`: member i's hydrograph is run 0's times
    (1 + 0.1 i), its weir peak 0.50 + 0.01 i (pond) or 0.30 + 0.02 i (no pond), its
    inflow peak 0.40; ``status`` {index: (status, message)} makes members fail."""
    status = status or {}

    def execute(specs, *, workers, backend, on_result, fn):
        calls.append([dict(s.to_dict(), jitter=s.jitter) for s in specs])
        out = []
        for s in specs:
            q = np.asarray(tiny_run.extra["q_count_smooth"]) * (1 + 0.1 * s.index)
            weir = (0.50 + 0.01 * s.index) if s.run.options_dict["pond"] else 0.30 + 0.02 * s.index
            rec = dict(index=s.index, seed=s.seed, jitter=s.jitter, tag=s.tag, status="ok",
                       message="", peak_q_in=0.40, t_peak_in=1.0, peak_q_weir=weir,
                       t_peak_weir=1.5, peak_ratio=weir / 0.40,
                       hydrograph=dict(t=list(tiny_run.extra["q_t"]), q=q.tolist()))
            if s.index in status:
                rec.update(status=status[s.index][0], message=status[s.index][1],
                           **{k: None for k in ens_mod.PEAK_KEYS})
            if s.index == 0:
                rec["result"] = tiny_run
            on_result(s, rec)
            out.append(rec)
        return out
    return execute


def test_an_ensemble_shows_its_spread_band_and_pond_effect_and_a_cached_one_runs_nothing(
        tmp_path, tiny_run, monkeypatch):
    calls = []
    monkeypatch.setattr(ens_mod, "execute", fake_members(tiny_run, calls))
    d = build(cache_folder=tmp_path, t_end=T_TINY, runs=4, workers=2)
    assert d.spec().ensemble == 4 and "4 runs on 2 worker processes" in d.estimate_html.value
    d.start()
    assert d.wait(HANG_S) and "mps-done" in d.status.value, d.status.value + d.message.value
    assert len(calls) == 1 and [m["index"] for m in calls[0]] == [0, 1, 2, 3]
    assert {m["jitter"] for m in calls[0]} == {ens_mod.JITTER}     # member i: (seed, i)
    weir = [0.50 + 0.01 * i for i in range(4)]
    ratios = [w / 0.40 for w in weir]
    assert (f"ratio {np.mean(ratios):.2f} ± {np.std(ratios, ddof=1):.2f} (4 runs)"
            in _text(d.readout_html.value))
    # the band is the members' lowest and highest hydrograph, the line their mean
    result = d.current[1]
    secs = list(np.asarray(tiny_run.extra["q_sections"]))
    for x in (4.0, 6.02):
        base = np.asarray(tiny_run.extra["q_count_smooth"])[secs.index(x)]
        members = np.array([base * (1 + 0.1 * i) for i in range(4)])
        t, mean, lo, hi = ens_mod.band_of(result, x)
        np.testing.assert_array_equal(t, tiny_run.extra["q_t"])
        np.testing.assert_allclose(mean, members.mean(axis=0), rtol=1e-12)
        np.testing.assert_array_equal(lo, members.min(axis=0))
        np.testing.assert_array_equal(hi, members.max(axis=0))
    # ... and that is what the figure shades: the filled area spans lo..hi at the weir
    from matplotlib.figure import Figure
    ax = Figure().add_subplot()
    dash_mod.draw_hydrographs(ax, [("x", result)])
    ys = np.concatenate([p.vertices[:, 1] for c in ax.collections for p in c.get_paths()])
    assert ys.max() == pytest.approx(max(hi.max(), ens_mod.band_of(result, 4.0)[3].max()))
    _, _, data = link(d.downloads.value, "mps-download-csv")   # the CSV has the band
    rows = list(csv.reader(io.StringIO(data.decode())))
    col = rows[0].index("q at x=6.02 m, smoothed 0.1 s, max of 4 runs [m^2/s]")
    np.testing.assert_allclose([float(r[col]) for r in rows[1:]], hi, rtol=1e-5)
    assert d.pond_effect_html.value == ""                 # no pond-off run of 10° yet
    # pond off: the pond effect appears, with its bootstrap interval over the members
    d.pond.value = False
    d.start()
    assert d.wait(HANG_S) and "mps-done" in d.status.value
    dry = [0.30 + 0.02 * i for i in range(4)]
    want = pond_effect(weir, dry, seed=0)
    m = re.search(r"data-difference='([^']+)' data-lo90='([^']+)' data-hi90='([^']+)'",
                  d.pond_effect_html.value)
    assert m and [float(v) for v in m.groups()] == [want["difference"][k]
                                                    for k in ("value", "lo90", "hi90")]
    assert (f"pond effect on the weir peak: {np.mean(weir) - np.mean(dry):+.3f} m²/s"
            in _text(d.pond_effect_html.value))
    # asking again is answered from the cache: nothing runs
    monkeypatch.setattr(ens_mod, "execute", lambda *a, **k: pytest.fail("a member ran"))
    d.pond.value = True
    assert "in the cache" in d.estimate_html.value
    d.start()
    assert d.wait(HANG_S) and "from the cache" in d.status.value, d.status.value
    assert (f"ratio {np.mean(ratios):.2f} ± {np.std(ratios, ddof=1):.2f} (4 runs)"
            in _text(d.readout_html.value))
    assert f"{np.mean(weir) - np.mean(dry):+.3f}" in _text(d.pond_effect_html.value)
    assert len(calls) == 2


def test_a_failed_member_is_reported_and_a_lost_one_not_cached(tmp_path, tiny_run,
                                                               monkeypatch):
    calls = []
    monkeypatch.setattr(ens_mod, "execute", fake_members(
        tiny_run, calls, {2: ("unstable", "run unstable at t=0.2 s: courant")}))
    d = build(cache_folder=tmp_path, t_end=T_TINY, runs=4)
    d.start()
    assert d.wait(HANG_S) and "mps-done" in d.status.value
    assert "(3 of 4 runs)" in _text(d.readout_html.value)
    assert "run 2: unstable: run unstable at t=0.2 s" in d.message.value
    assert d.cache.has(*dash_mod.key_and_description(d.spec(), d.spec().scene(),
                                                      d.backend))   # deterministic: kept
    # a member whose worker died is reported and the ensemble is not cached
    monkeypatch.setattr(ens_mod, "execute", fake_members(
        tiny_run, calls, {1: ("failed", "its worker process died 2 times")}))
    d.slope.value = 12.0
    d.start()
    assert d.wait(HANG_S) and "mps-done" in d.status.value
    assert "run 1: failed: its worker process died" in d.message.value
    assert "Not stored in the cache" in d.message.value
    assert not d.cache.has(*dash_mod.key_and_description(d.spec(), d.spec().scene(),
                                                          d.backend))
    # run 0 (the animated one) unstable: the run is reported unstable, with its frames
    monkeypatch.setattr(ens_mod, "execute", fake_members(
        tiny_run, calls, {0: ("unstable", "run unstable at t=0.1 s: Courant number 3")}))
    d.slope.value = 14.0
    d.start()
    assert d.wait(HANG_S) and "mps-failed" in d.status.value
    assert "Courant number 3" in d.message.value and "run 0 of 4" in d.message.value
    assert d.frame.max > 0 and not d.run_button.disabled


def test_the_scheme_menu_offers_the_schemes_by_name_and_changes_the_run(tmp_path):
    d = build(cache_folder=tmp_path, runs=4)
    assert list(d.scheme.options) == list(SCHEMES) and d.scheme.value == "textbook"
    keys = set()
    for name, changes in SCHEMES.items():
        d.scheme.value = name
        spec = d.spec()
        params = spec.scene().params
        for field, value in changes.items():
            assert getattr(params, field) == value, (name, field)
        assert all(m.run.changes_dict == changes for m in spec.members())     # every member
        key, desc = dash_mod.key_and_description(spec, spec.scene(), d.backend)
        assert desc["dashboard"]["scheme"] == name
        keys.add(key)
        assert (name in spec.label()) == (name != "textbook")
    assert len(keys) == len(SCHEMES)                      # each scheme its own cache entry
    with pytest.raises(ValueError, match="scheme"):
        RunSpec(scheme="magic").scene()


def test_a_real_ensemble_on_worker_processes_and_its_cancel(tmp_path, tiny_run):
    """Two members on two worker processes: run 0 is bitwise the single run, the readout
    gives their statistics; then Cancel stops a running ensemble and stores nothing."""
    d = build(cache_folder=tmp_path, t_end=T_TINY, runs=2, workers=2)
    seen = []
    progress = d._on_progress
    d._on_progress = lambda *a: (seen.append(a), progress(*a))
    d.start()
    assert d.wait(HANG_S) and "mps-done" in d.status.value, d.status.value + d.message.value
    result = d.current[1]
    np.testing.assert_array_equal(result.snapshots["pos"], tiny_run.snapshots["pos"])
    np.testing.assert_array_equal(result.extra["ensemble_q"][0],
                                  tiny_run.extra["q_count_smooth"])
    stats = result.meta["ensemble"]
    assert stats["count"] == stats["finished"] == 2
    assert stats["members"][0]["peak_q_in"] == peaks(tiny_run.extra)["smooth"]["peak_q_in"]
    assert stats["peak_q_in"] == describe([m["peak_q_in"] for m in stats["members"]])
    assert "(2 runs)" in _text(d.readout_html.value)
    assert seen and seen[-1][1] == pytest.approx(2 * T_TINY) and seen[-1][2] == 2
    # Cancel: every member stops; nothing is stored
    d.t_end = 3.0
    d.start()
    deadline = time.time() + HANG_S
    while d.progress.value == 0 and d.running and time.time() < deadline:
        time.sleep(0.05)
    d.cancel()
    assert d.wait(HANG_S)
    assert "mps-cancelled" in d.status.value, d.status.value + d.message.value
    assert len(list(tmp_path.glob("*.npz"))) == 1          # only the finished ensemble


def test_runs_per_click_and_workers_are_checked_where_they_are_given(tmp_path, monkeypatch,
                                                                     capsys):
    env = serve.voila_env(base={}, runs=2, workers=1)
    assert env[dash_mod.RUNS_ENV] == "2" and env[dash_mod.WORKERS_ENV] == "1"
    monkeypatch.setenv(dash_mod.RUNS_ENV, "2")
    d = build(cache_folder=tmp_path)                   # a kernel started by app.serve
    assert d.class_runs == 2 and d.spec().ensemble == 2
    d.resolution.value = "fine"                        # the finer scenes: one run a click
    assert d.spec().ensemble == 1
    monkeypatch.setenv(dash_mod.RUNS_ENV, "four")
    with pytest.raises(ValueError, match=dash_mod.RUNS_ENV):
        build(cache_folder=tmp_path)
    monkeypatch.setenv(dash_mod.RUNS_ENV, "0")
    with pytest.raises(ValueError, match="runs"):
        build(cache_folder=tmp_path)
    for argv, flag in ((["--runs", "0", "--print"], "--runs"),
                       (["--workers", "2000", "--print"], "--workers")):
        with pytest.raises(SystemExit):
            serve.main(argv)
        assert f"{flag}=" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        precompute.main(["--workers", "0", "--dry-run"])
    assert "--workers=0" in capsys.readouterr().err
