"""The dashboard's results cache under corruption, bad rates files, stale locks and
garbage progress (issue 16, finding 5), without a browser.  Split from
tests/app/test_dashboard.py by topic; the short runs are tests/conftest.py's
``class_run``."""
from __future__ import annotations

import fcntl
import io
import json
import logging
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from app import cache as cache_mod
from app import dashboard as dash_mod
from app.cache import ResultCache
from app.dashboard import RunSpec, build
from mps.errors import Cancelled

#: waits for a run: far longer than any run here takes, so only a hang trips them  # hang guard
HANG_S = 300


# --- the cache under corruption ------------------------------------------------------
# Every case: the bad entry is not served, not fatal, moved aside into rejected/ with a
# line in the log, and the run is computed again and stored good.

T_TINY = 0.3          # s of the class scene: a real entry in about a second


class LogLines(logging.Handler):
    def __init__(self):
        super().__init__(logging.WARNING)
        self.lines = []

    def emit(self, record):
        self.lines.append(record.getMessage())


@pytest.fixture
def cache_log():
    h = LogLines()
    logger = logging.getLogger("app.cache")
    logger.addHandler(h)
    yield h.lines
    logger.removeHandler(h)


def _spec(slope=10.0):
    return RunSpec(slope_deg=slope, t_end=T_TINY)


def _entry(spec, cache):
    """(key, entry path) of ``spec``'s run in ``cache``."""
    key, _ = dash_mod.key_and_description(spec, spec.scene(), dash_mod.default_backend())
    return key, cache.path(key)


@pytest.fixture(scope="module")
def good_entry(tmp_path_factory):
    """The bytes of a good cache entry of the 10 degree tiny run, and its key."""
    folder = tmp_path_factory.mktemp("good")
    c = ResultCache(folder)
    result, how = dash_mod.run_spec(_spec(), c)
    assert how == "computed"
    key, path = _entry(_spec(), c)
    return key, path.read_bytes()


def _rewrite(path, drop=(), change=None):
    """Rewrite the npz at ``path`` without the arrays ``drop``, ``change(arrays)`` applied."""
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if k not in drop}
    if change is not None:
        change(arrays)
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


def _meta_edit(edit):
    def change(arrays):
        meta = json.loads(str(arrays["meta"]))
        edit(meta)
        arrays["meta"] = np.array(json.dumps(meta))
    return lambda p: _rewrite(p, change=change)


def _nan_hydrograph(arrays):
    q = arrays["extra/q_count_smooth"].astype(float)
    q[0, 3] = np.nan
    arrays["extra/q_count_smooth"] = q


CORRUPTIONS = {
    "missing q_sections": lambda p: _rewrite(p, drop=["extra/q_sections"]),
    "missing q_count_smooth": lambda p: _rewrite(p, drop=["extra/q_count_smooth"]),
    "missing snapshot positions": lambda p: _rewrite(p, drop=["snap/pos"]),
    "missing particle groups": lambda p: _rewrite(p, drop=["static/group"]),
    "missing meta": lambda p: _rewrite(p, drop=["meta"]),
    "truncated": lambda p: p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2]),
    "garbage bytes": lambda p: p.write_bytes(bytes(range(256)) * 40),
    "empty file": lambda p: p.write_bytes(b""),
    "a folder in its place": lambda p: (p.unlink(), p.mkdir()),
    "meta not JSON": lambda p: _rewrite(p, change=lambda a: a.update(meta=np.array("{oops"))),
    "meta a list": lambda p: _rewrite(p, change=lambda a: a.update(meta=np.array("[1, 2]"))),
    "no key in the entry": _meta_edit(lambda m: m.pop("cache_entry")),
    "parameters edited": _meta_edit(
        lambda m: m["cache_entry"]["description"]["dashboard"].update(slope_deg=16.0)),
    "status not ok": _meta_edit(lambda m: m.update(status="unstable")),
    "NaN in the hydrograph": lambda p: _rewrite(p, change=_nan_hydrograph),
    "hydrograph of the wrong shape": lambda p: _rewrite(p, change=lambda a: a.update(
        {"extra/q_count": a["extra/q_count"][:1]})),
    "snapshots of unequal length": lambda p: _rewrite(p, change=lambda a: a.update(
        {"snap/t": a["snap/t"][:-1]})),
}


@pytest.mark.parametrize("how", list(CORRUPTIONS), ids=list(CORRUPTIONS))
def test_a_corrupt_entry_is_moved_aside_and_recomputed(tmp_path, good_entry, cache_log, how):
    key, data = good_entry
    c = ResultCache(tmp_path)
    path = c.path(key)
    path.write_bytes(data)
    assert c.has(key)                      # the good entry is accepted as it is
    CORRUPTIONS[how](path)
    c2 = ResultCache(tmp_path)             # another session (nothing remembered)
    est = dash_mod.estimate(_spec(), c2)
    assert not est["cached"], how          # the page does not promise the cache ...
    result, got = dash_mod.run_spec(_spec(), c2)
    assert got == "computed", how          # ... and the run does not come from it
    assert result.ok and dash_mod.readout(result)["peak_q_in"] is not None
    aside = list((tmp_path / "rejected").glob(f"{key}.*"))
    assert aside, f"{how}: the bad entry was not kept aside"
    assert any(key in line and "moved aside" in line for line in cache_log), cache_log
    # the new entry is good: the next ask is answered from the cache
    assert dash_mod.run_spec(_spec(), ResultCache(tmp_path))[1] == "cache"


def test_an_entry_copied_under_another_key_is_not_served(tmp_path, good_entry, cache_log):
    """The issue's case: a 10 degree entry copied under the 16 degree key was shown as 16."""
    key10, data = good_entry
    c = ResultCache(tmp_path)
    key16, path16 = _entry(_spec(16.0), c)
    assert key16 != key10
    path16.write_bytes(data)
    assert not dash_mod.estimate(_spec(16.0), c)["cached"]
    result, how = dash_mod.run_spec(_spec(16.0), c)
    assert how == "computed"
    assert result.meta["info"]["slope_deg"] == 16.0
    stored = ResultCache(tmp_path).get(key16)
    assert stored.meta["cache_entry"]["key"] == key16
    assert stored.meta["info"]["slope_deg"] == 16.0
    assert any(key16 in line and key10 in line for line in cache_log), cache_log


def test_a_dangling_link_in_place_of_an_entry_is_replaced(tmp_path, good_entry):
    key, _ = good_entry
    c = ResultCache(tmp_path)
    tmp_path.mkdir(exist_ok=True)
    c.path(key).symlink_to(tmp_path / "nowhere.npz")
    assert dash_mod.run_spec(_spec(), c)[1] == "computed"
    assert dash_mod.run_spec(_spec(), ResultCache(tmp_path))[1] == "cache"


def test_dashboard_recovers_from_an_entry_missing_an_array(tmp_path, good_entry, cache_log):
    """The issue's case: an entry without q_sections failed every Run with KeyError."""
    key, data = good_entry
    c = ResultCache(tmp_path)
    c.path(key).write_bytes(data)
    _rewrite(c.path(key), drop=["extra/q_sections"])
    d = build(cache_folder=tmp_path, t_end=T_TINY, runs=1)
    for attempt in range(2):
        d.start()
        assert d.wait(HANG_S)
        assert "mps-done" in d.status.value, d.status.value + d.message.value
    assert "(computed" in d.status.value or "from the cache" in d.status.value
    assert "KeyError" not in d.message.value


BAD_RATES = {"null": "null", "a list": "[]", "a string": '"x"', "not JSON": "{oops",
             "empty": "", "negative": '{"class": -1}', "zero": '{"class": 0}',
             "NaN": '{"class": NaN}', "Infinity": '{"class": Infinity}',
             "huge": '{"class": 1e308}', "tiny": '{"class": 1e-300}',
             "a word": '{"class": "fast"}', "a bool": '{"class": true}',
             "nested": '{"class": {"x": 1}}'}


@pytest.mark.parametrize("how", list(BAD_RATES), ids=list(BAD_RATES))
def test_bad_rates_file_is_ignored_and_rewritten(tmp_path, cache_log, how):
    (tmp_path / "rates.json").write_text(BAD_RATES[how])
    c = ResultCache(tmp_path)
    e = dash_mod.estimate(RunSpec(), c)
    default = dash_mod.RESOLUTIONS["class"].default_rate
    # the estimate is what the typical speed gives: particles x steps x default rate
    assert e["seconds"] == pytest.approx(e["particles"] * e["steps"] * default)
    assert "a typical speed" in e["text"] and "-" not in e["text"].split("about")[1][:3]
    assert json.loads((tmp_path / "rates.json").read_text()) == {}
    assert cache_log, "nothing logged"
    # a good rate is kept beside a bad one
    (tmp_path / "rates.json").write_text('{"class": 2e-6, "fine": -1}')
    assert c.rates() == {"class": 2e-6}
    assert json.loads((tmp_path / "rates.json").read_text()) == {"class": 2e-6}


def test_a_bad_measured_rate_is_not_stored(tmp_path):
    c = ResultCache(tmp_path)
    for bad in (float("nan"), -1.0, 0.0, 1e308, float("inf")):
        c.record_rate("class", bad)
    assert c.rates() == {}
    c.record_rate("class", 1.5e-6)
    assert c.rates() == {"class": 1.5e-6}


def test_estimates_and_time_left_are_clipped():
    assert cache_mod.clip_seconds(float("nan")) == 0.0
    assert cache_mod.clip_seconds(-4237500) == 0.0
    assert cache_mod.clip_seconds(float("inf")) == cache_mod.ESTIMATE_MAX_S
    assert cache_mod.clip_seconds(1e308) == cache_mod.ESTIMATE_MAX_S
    assert cache_mod.clip_seconds("x") == 0.0
    assert dash_mod.duration_text(1e308) == "6.0 h or more"
    assert dash_mod.duration_text(-5) == "0 s"


def test_progress_with_garbage_numbers_shows_no_nonsense(tmp_path):
    d = build(cache_folder=tmp_path, t_end=T_TINY)
    for active in (RunSpec(), RunSpec(ensemble=4)):       # a single run, an ensemble
        d._active = active
        for args in ((float("nan"), 3.0, 1, 1.0), (1.0, 3.0, 1, float("nan")),
                     (5.0, 3.0, 1, -2.0), (1.0, 0.0, 1, 1.0), (1e-300, 3.0, 1, 1e308),
                     (1.0, 12.0, -3, 1.0), (1.0, 12.0, 99, 1.0)):
            d._on_progress(*args)
            text = d.status.value
            assert "nan" not in text.lower() and "inf" not in text.lower(), (args, text)
            assert "about -" not in text and "99 of" not in text, (args, text)
            assert 0.0 <= d.progress.value <= 1.0


def _dead_pid():
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def _hold(lock_path, owner):
    """Take the lock as another holder would (another open file) and write its owner."""
    fh = open(lock_path, "a+")
    fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    fh.write(json.dumps(owner))
    fh.flush()
    return fh


def test_a_lock_whose_process_is_gone_is_broken(tmp_path, engine_run, cache_log):
    """The lock file is held (a child that inherited it lives on) but names a process that
    no longer exists: a waiter breaks it and computes."""
    c = ResultCache(tmp_path)
    tmp_path.mkdir(exist_ok=True)
    fh = _hold(tmp_path / "k.lock", dict(pid=_dead_pid(), host=os.uname().nodename,
                                         started=time.time(), estimate_s=3.0, token="t"))
    try:
        result, how = c.get_or_compute("k", lambda p, q: engine_run, poll=0.05)
        assert how == "computed"
        assert any("broken" in line and "gone" in line for line in cache_log), cache_log
    finally:
        fh.close()


STUCK_HOLDER = r"""
import fcntl, json, os, sys, time
fh = open(sys.argv[1], "a+")
fcntl.flock(fh, fcntl.LOCK_EX)
fh.write(json.dumps(dict(pid=os.getpid(), host=os.uname().nodename,
                         started=time.time() - 100, estimate_s=2.0, token="stuck")))
fh.flush()
print("held", flush=True)
time.sleep(3600)
"""


def test_a_lock_held_far_past_its_estimate_is_broken(tmp_path, engine_run, cache_log):
    """A live process holds the lock for ever (started 100 s ago, its run's estimate 2 s):
    past 3 x the estimate the waiter breaks it, computes and stores; the stuck process
    keeps its (now orphaned) lock and changes nothing."""
    c = ResultCache(tmp_path, min_stale_s=5.0)
    tmp_path.mkdir(exist_ok=True)
    p = subprocess.Popen([sys.executable, "-c", STUCK_HOLDER, str(tmp_path / "k.lock")],
                         stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "held"
        result, how = c.get_or_compute("k", lambda q, r: engine_run, poll=0.05,
                                       estimate_s=2.0)
        assert how == "computed" and c.has("k")
        assert p.poll() is None               # the holder still runs: the lock was broken
        assert any("broken" in line and "estimate" in line for line in cache_log)
    finally:
        p.kill()
        p.wait()


def test_a_fresh_lock_of_a_live_process_is_not_broken(tmp_path, engine_run):
    """The control: a live holder within its time is waited for (a cancel ends the wait)."""
    c = ResultCache(tmp_path, min_stale_s=5.0)
    tmp_path.mkdir(exist_ok=True)
    fh = _hold(tmp_path / "k.lock", dict(pid=os.getpid(), host=os.uname().nodename,
                                         started=time.time(), estimate_s=60.0, token="t"))
    polls = []
    try:
        with pytest.raises(Cancelled):
            c.get_or_compute("k", lambda p, q: engine_run, poll=0.02,
                             cancel=lambda: polls.append(1) or len(polls) > 20)
        assert (tmp_path / "k.lock").exists() and not c.has("k")
    finally:
        fh.close()


def test_a_held_lock_with_garbage_in_it_is_broken_once_old(tmp_path, engine_run, cache_log):
    c = ResultCache(tmp_path, min_stale_s=5.0)
    tmp_path.mkdir(exist_ok=True)
    fh = open(tmp_path / "k.lock", "a+")
    fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    fh.write("\x00garbage")
    fh.flush()
    old = time.time() - 3600 * 24
    os.utime(tmp_path / "k.lock", (old, old))
    try:
        assert c.get_or_compute("k", lambda p, q: engine_run, poll=0.05)[1] == "computed"
        assert any("broken" in line for line in cache_log)
    finally:
        fh.close()


def test_a_waiter_ignores_a_garbage_progress_file(tmp_path, engine_run):
    c = ResultCache(tmp_path, min_stale_s=5.0)
    tmp_path.mkdir(exist_ok=True)
    owner = dict(pid=os.getpid(), host=os.uname().nodename, started=time.time(),
                 estimate_s=60.0, token="t")
    fh = _hold(tmp_path / "k.lock", owner)
    seen = []
    try:
        for text in ("{oops", "null", '{"t": "x", "t_end": 3, "step": 1, "wall": 1, '
                     '"token": "t"}', '{"t": NaN, "t_end": 3, "step": 1, "wall": 1, '
                     '"token": "t"}', '{"t": 1, "t_end": 3, "step": 1, "wall": 1, '
                     '"token": "someone else"}'):
            (tmp_path / "k.progress.json").write_text(text)
            polls = []
            with pytest.raises(Cancelled):
                c.get_or_compute("k", lambda p, q: engine_run, poll=0.01,
                                 progress=lambda *a: seen.append(a),
                                 cancel=lambda: polls.append(1) or len(polls) > 3)
        assert seen == []
        (tmp_path / "k.progress.json").write_text(
            '{"t": 1.5, "t_end": 3, "step": 7, "wall": 2, "token": "t"}')
        polls = []
        with pytest.raises(Cancelled):
            c.get_or_compute("k", lambda p, q: engine_run, poll=0.01,
                             progress=lambda *a: seen.append(a),
                             cancel=lambda: polls.append(1) or len(polls) > 3)
        assert seen and seen[0] == (1.5, 3.0, 7, 2.0)
    finally:
        fh.close()


def test_cache_warnings_go_to_the_server_log_not_the_page(monkeypatch):
    """In a kernel, stderr is shown in the page; ipykernel keeps the server's stderr as
    ``sys.stderr._original_stdstream_copy``: the cache's log lines must go there."""
    read_fd, write_fd = os.pipe()

    class KernelStderr(io.StringIO):
        _original_stdstream_copy = write_fd

    page = KernelStderr()
    monkeypatch.setattr(sys, "stderr", page)
    name = "app.test_server_log"               # a fresh logger: no handler added yet
    handler = dash_mod.log_to_server(name)
    try:
        logging.getLogger(name).warning("cache entry k moved aside: test")
        handler.flush()
        os.close(write_fd)
        assert "cache entry k moved aside: test" in os.read(read_fd, 4096).decode()
        assert page.getvalue() == ""
        assert dash_mod.log_to_server(name) is handler       # added once
    finally:
        logging.getLogger(name).removeHandler(handler)
        handler.stream.close()
        os.close(read_fd)
