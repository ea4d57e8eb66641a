"""The dashboard's builder and logic, without a browser (the browser tests are in
tests/app/test_dashboard_browser.py).

Runs are short (t_end = 1.5 s of the class scene: the surge has passed x = 4.0 m by then)
so that the file takes well under a minute.  The engine is deterministic, so the
dashboard's readout must equal the engine's own numbers exactly.
"""
from __future__ import annotations

import base64
import csv
import fcntl
import io
import json
import logging
import os
import re
import subprocess
import sys
import tarfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from app import cache as cache_mod
from app import dashboard as dash_mod
from app import precompute, serve, setup_assets
from app.cache import ResultCache, run_key
from app.dashboard import RunSpec, build
from mps.errors import Cancelled
from mps.driver.hydrograph import peaks
from mps.output.result import Result
from mps.scenes.weir import class_scene

ROOT = Path(__file__).resolve().parents[2]
T_SHORT = 1.5
#: waits for a run: far longer than any run here takes, so only a hang trips them  # hang guard
HANG_S = 300


@pytest.fixture(scope="module")
def engine_run(class_run):
    """The engine's own result for what the dashboard runs by default: the class scene,
    pond on, 10 degrees, by its own step rule, t_end 1.5 s (tests/conftest.py's
    ``class_run``, shared with tests/app/test_cache_integrity.py)."""
    return class_run(T_SHORT)


def _data_value(html_text, cls):
    m = re.search(rf"class='{cls}' data-value='([^']*)'", html_text)
    assert m, f"{cls} not in {html_text!r}"
    return None if m.group(1) == "None" else float(m.group(1))


def _link(html_text, cls):
    m = re.search(rf'class="{cls}" download="([^"]+)" href="data:([^;]+);base64,([^"]+)"',
                  html_text)
    assert m, f"no {cls} link in {html_text[:300]!r}"
    return m.group(1), m.group(2), base64.b64decode(m.group(3))


# --- the run specification -------------------------------------------------------------

def test_spec_rejects_bad_input_naming_the_parameter():
    with pytest.raises(ValueError, match="slope_deg"):
        RunSpec(slope_deg=30.0).scene()
    with pytest.raises(ValueError, match="resolution"):
        RunSpec(resolution="huge").scene()


def test_resolutions_are_the_ones_the_issue_names():
    assert RunSpec().scene().l0 == pytest.approx(0.04)
    assert RunSpec(resolution="fine").scene().l0 == pytest.approx(0.03)
    paper = RunSpec(resolution="paper").scene()
    assert paper.l0 == pytest.approx(0.02)
    assert paper.info["x_end"] == pytest.approx(10.0)     # the paper's whole channel


# --- the cache ---------------------------------------------------------------------------

def test_cache_key_covers_every_parameter():
    base = RunSpec()
    key = run_key(base.scene(), 3.0, 0.05, "numba")
    assert key == run_key(RunSpec().scene(), 3.0, 0.05, "numba")       # stable
    variants = [RunSpec(pond=False), RunSpec(slope_deg=11.0), RunSpec(dt=0.001),
                RunSpec(resolution="fine")]
    keys = {run_key(s.scene(), 3.0, 0.05, "numba") for s in variants}
    keys |= {run_key(base.scene(), 2.0, 0.05, "numba"), run_key(base.scene(), 3.0, 0.1, "numba"),
             run_key(base.scene(), 3.0, 0.05, "numpy"),
             run_key(base.scene().with_params(beta=0.95), 3.0, 0.05, "numba")}
    assert key not in keys and len(keys) == 8


def test_cache_key_follows_the_engine_source(monkeypatch, tmp_path):
    import shutil
    from mps.output import provenance
    engine_hash = provenance.engine_hash
    # the hash: a physics file changes it, a command-line file does not
    copy = tmp_path / "mps"
    shutil.copytree(provenance.PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    h0 = engine_hash(copy)
    (copy / "cli" / "main.py").write_text("# another command line\n")
    assert engine_hash(copy) == h0
    (copy / "physics" / "kernel.py").write_text("# another Eq. (5)\n")
    assert engine_hash(copy) != h0
    # and the cache key follows the hash
    scene = RunSpec().scene()
    key = run_key(scene, 3.0, 0.05, "numba")
    monkeypatch.setattr(provenance, "engine_hash", lambda: "another engine")
    assert run_key(scene, 3.0, 0.05, "numba") != key


def test_cache_round_trip_and_one_computation(tmp_path, engine_run):
    c = ResultCache(tmp_path)
    calls = []

    def compute(progress, cancel):
        calls.append(1)
        return engine_run

    r1, how1 = c.get_or_compute("k1", compute)
    r2, how2 = c.get_or_compute("k1", compute)
    assert (how1, how2) == ("computed", "cache") and len(calls) == 1
    stored = {k: v for k, v in r2.meta.items() if k != "cache_entry"}
    assert stored == json.loads(json.dumps(engine_run.meta, default=cache_mod._jsonable))
    assert r2.meta["cache_entry"]["key"] == "k1"         # the entry carries its key
    np.testing.assert_array_equal(r2.extra["q_count_smooth"], engine_run.extra["q_count_smooth"])
    assert c.entries()[0][0] == "k1"


def test_cache_does_not_store_failed_or_unfinished_runs(tmp_path):
    c = ResultCache(tmp_path)

    def boom(progress, cancel):
        raise ValueError("bad")

    with pytest.raises(ValueError):
        c.get_or_compute("k", boom)
    cancelled = Result(meta={"status": "cancelled"})
    r, how = c.get_or_compute("k", lambda p, q: cancelled)
    assert how == "computed" and not c.has("k")


def test_cache_drops_a_damaged_entry(tmp_path):
    c = ResultCache(tmp_path)
    c.path("bad").write_bytes(b"not an npz")
    assert c.get("bad") is None and not c.has("bad")
    assert len(list((tmp_path / "rejected").glob("bad.*.npz"))) == 1   # kept aside, not lost


def test_sessions_asking_for_the_same_run_share_one_computation(tmp_path, engine_run):
    """Two callers (as two kernels would be) ask for one key at once: one computes, the
    other waits, sees the first one's progress and gets the same result."""
    c1, c2 = ResultCache(tmp_path), ResultCache(tmp_path)
    release = threading.Event()
    seen = []

    def slow(progress, cancel):
        progress(0.5, 1.0, 10, 0.1)
        release.wait(10)
        return engine_run

    def never(progress, cancel):
        raise AssertionError("the second session computed too")

    out = {}
    t = threading.Thread(target=lambda: out.update(first=c1.get_or_compute("k", slow)))
    t.start()
    time.sleep(0.3)
    w = threading.Thread(target=lambda: out.update(second=c2.get_or_compute(
        "k", never, progress=lambda *a: seen.append(a), poll=0.05)))
    w.start()
    time.sleep(0.5)
    release.set()
    t.join(10)
    w.join(10)
    assert out["first"][1] == "computed" and out["second"][1] == "shared"
    assert seen and seen[0][0] == 0.5
    # a waiter may stop waiting; the computation is not affected
    release.clear()
    t = threading.Thread(target=lambda: c1.get_or_compute("k2", slow))
    t.start()
    time.sleep(0.3)
    with pytest.raises(Cancelled):
        c2.get_or_compute("k2", never, cancel=lambda: True, poll=0.05)
    release.set()
    t.join(10)
    assert c1.has("k2")


# --- the dashboard -----------------------------------------------------------------------

def test_dashboard_run_shows_the_engines_numbers(tmp_path, engine_run):
    d = build(cache_folder=tmp_path, t_end=T_SHORT, runs=1)       # single runs
    assert "expected run time" in d.estimate_html.value
    assert f"{class_scene(10.0, True).n} particles" in d.estimate_html.value
    d.start()
    assert d.wait(HANG_S)
    assert "mps-done" in d.status.value, d.status.value + d.message.value
    assert d.progress.value == 1.0
    want = peaks(engine_run.extra)["smooth"]
    assert want["peak_q_in"] > 0          # the surge has passed x = 4.0 m within 1.5 s
    assert _data_value(d.readout_html.value, "mps-peak-in") == want["peak_q_in"]
    assert _data_value(d.readout_html.value, "mps-peak-weir") == want["peak_q_weir"]
    assert _data_value(d.readout_html.value, "mps-peak-ratio") == want["peak_ratio"]
    # animation: one frame per snapshot, scrubbing draws another picture
    assert d.frame.max == len(engine_run.snapshots["t"]) - 1
    first = d.frame_image.value
    d.frame.value = 0
    assert d.frame_image.value[:8] == b"\x89PNG\r\n\x1a\n" and d.frame_image.value != first
    # downloads: the CSV is the hydrograph; the PNG is the figure
    name, mime, data = _link(d.downloads.value, "mps-download-csv")
    assert name.endswith(".csv") and mime == "text/csv"
    rows = list(csv.reader(io.StringIO(data.decode())))
    assert rows[0][0] == "t [s]" and len(rows) - 1 == len(engine_run.extra["q_t"])
    col = rows[0].index("q at x=4 m, smoothed 0.1 s [m^2/s]")
    assert max(float(r[col]) for r in rows[1:]) == pytest.approx(want["peak_q_in"], rel=1e-5)
    name, mime, data = _link(d.downloads.value, "mps-download-png")
    assert mime == "image/png" and data[:8] == b"\x89PNG\r\n\x1a\n"
    # asking again answers from the cache, and the estimate says so beforehand
    assert "in the cache" in d.estimate_html.value
    d.start()
    assert d.wait(HANG_S)
    assert "from the cache" in d.status.value


def test_overlay_collects_runs_and_clears(tmp_path, engine_run):
    d = build(cache_folder=tmp_path, t_end=T_SHORT)
    for spec in (RunSpec(t_end=T_SHORT), RunSpec(t_end=T_SHORT, pond=False),
                 RunSpec(t_end=T_SHORT)):       # the repeat moves to the end, no duplicate
        d.start(spec)
        assert d.wait(HANG_S)
    assert d.overlay_html.value.count("mps-overlay-row") == 2
    assert [s.pond for s, _ in d.runs] == [False, True]
    d.clear_overlay()
    assert d.overlay_html.value.count("mps-overlay-row") == 1
    assert d.runs[0][0].pond is True


def test_unstable_run_shows_a_message_and_the_controls_stay_usable(tmp_path):
    d = build(cache_folder=tmp_path, t_end=T_SHORT, runs=1)
    d.adaptive.value = False              # a fixed dt = 0.01 s: Courant number > 1 by
    d.dt.value = 0.01                     # t = 0.7 s (0.4 s of computing)
    d.start()
    assert d.wait(HANG_S)
    assert "mps-failed" in d.status.value
    assert "unstable" in d.message.value and "Courant" in d.message.value
    assert not d.run_button.disabled and d.cancel_button.disabled
    assert not list(tmp_path.glob("*.npz"))          # nothing cached
    assert d.frame.max > 0                            # the particles up to then are shown
    d.start(RunSpec(slope_deg=50.0))                  # bad input from code: a message
    assert d.wait(HANG_S)
    assert "Invalid input" in d.message.value and "slope_deg" in d.message.value
    d.dt.value = dash_mod.DT_SCENE
    d.adaptive.value = True
    d.t_end = 0.2
    d.start()
    assert d.wait(HANG_S) and "mps-done" in d.status.value


def test_cancel_stops_a_run_and_stores_nothing(tmp_path):
    d = build(cache_folder=tmp_path, runs=1)    # the full 3 s run: long enough to cancel
    d.start()
    deadline = time.time() + 60
    while d.progress.value == 0 and time.time() < deadline:
        time.sleep(0.05)
    assert d.running
    d.cancel()
    assert d.wait(HANG_S)
    assert "mps-cancelled" in d.status.value, d.status.value
    assert not list(tmp_path.glob("*.npz"))
    assert not d.run_button.disabled


# --- precompute, assets, serve, the notebook ---------------------------------------------

def test_precompute_grid_flags():
    import argparse
    ns = argparse.Namespace(slopes=[5.0, 20.0], slope_range=None, pond="on",
                            resolution=["class", "fine"], dt=None, t_end=3.0)
    specs = precompute.grid(ns)
    assert [(s.resolution, s.slope_deg, s.pond) for s in specs] == [
        ("class", 5.0, True), ("class", 20.0, True), ("fine", 5.0, True), ("fine", 20.0, True)]
    ns.slope_range, ns.pond = (5.0, 20.0, 5.0), "both"
    assert len(precompute.grid(ns)) == 4 * 2 * 2
    with pytest.raises(SystemExit):          # a slope the slider does not offer
        precompute.main(["--slopes", "30", "--dry-run"])


def test_precompute_fills_the_cache_the_dashboard_reads(tmp_path, capsys):
    # the default: an ensemble of the dashboard's runs per click (real worker processes)
    assert precompute.main(["--slopes", "10", "--pond", "on", "--t-end", "0.2",
                            "--cache-dir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "computed" in out and f"({dash_mod.CLASS_RUNS} runs)" in out
    d = build(cache_folder=tmp_path, t_end=0.2)
    assert "in the cache" in d.estimate_html.value
    assert precompute.main(["--slopes", "10", "--pond", "on", "--t-end", "0.2",
                            "--cache-dir", str(tmp_path)]) == 0
    assert "nothing to compute" in capsys.readouterr().out


def test_setup_assets_refuses_a_tarball_with_the_wrong_digest(tmp_path):
    fake = tmp_path / "fa.tgz"
    with tarfile.open(fake, "w:gz") as tf:
        info = tarfile.TarInfo("package/css/all.min.css")
        info.size = 0
        tf.addfile(info, io.BytesIO(b""))
    with pytest.raises(RuntimeError, match="SHA-256"):
        setup_assets.install(fake, target=tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_template_links_only_what_setup_assets_installs():
    text = (setup_assets.TEMPLATE_DIR / "index.html.j2").read_text()
    linked = re.findall(r'include_url\("static/fontawesome/([^"]+)"\)', text)
    assert linked and all(f in setup_assets.NEEDED for f in linked)
    conf = json.loads((setup_assets.TEMPLATE_DIR / "conf.json").read_text())
    assert conf["base_template"] == "lab"


def test_serve_runs_voila_with_the_offline_template():
    cmd = serve.voila_command(port=1234, no_browser=True)
    assert "--template=mps" in cmd and str(serve.NOTEBOOK) in cmd and "--port=1234" in cmd
    env = serve.voila_env(base={"JUPYTER_PATH": "/elsewhere"})
    first = env["JUPYTER_PATH"].split(":")[0]
    assert (Path(first) / "voila" / "templates" / "mps" / "conf.json").is_file()
    assert env["JUPYTER_PATH"].endswith("/elsewhere") and env["NUMBA_NUM_THREADS"] == "1"


def test_serve_rejects_a_negative_thread_count(capsys):
    with pytest.raises(SystemExit):
        serve.main(["--threads", "-2", "--print"])
    assert "--threads=-2 must be 0" in capsys.readouterr().err


def test_notebook_only_calls_the_builder():
    import nbformat
    nb = nbformat.read(ROOT / "app" / "dashboard.ipynb", as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert not any(c.get("outputs") for c in code), "commit the notebook without outputs"
    lines = [ln.strip() for c in code for ln in c.source.splitlines()
             if ln.strip() and not ln.strip().startswith("#")]
    assert lines == ["from app.dashboard import build", "build()"]


def test_notebook_runs_headless_and_shows_the_dashboard(tmp_path, monkeypatch):
    import nbformat
    from app.nbrun import NotebookRunner
    monkeypatch.setenv("MPS_CACHE_DIR", str(tmp_path))
    nb = nbformat.read(ROOT / "app" / "dashboard.ipynb", as_version=4)
    NotebookRunner(nb, timeout=120, kernel_name="python3",
                   resources={"metadata": {"path": str(ROOT / "app")}}).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    assert any("application/vnd.jupyter.widget-view+json" in o.get("data", {})
               for o in outputs)


# --- the cache under corruption (issue 16, finding 5) ----------------------------------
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


# --- ensembles: the spread in the readout and the plot (issue 17, item 5) ----------------
# The view logic runs on members made up here (`fake_members`: app.ensemble's pool replaced
# by an in-process stand-in); one real small ensemble checks the pool's path end to end.

from mps.ensemble import ensemble_stats
from mps.ensemble.stats import describe, pond_effect
from mps.params import SCHEMES
from app import ensemble as ens_mod


def _text(html_text):
    return re.sub(r"<[^>]+>", "", html_text)


def test_readout_says_mean_sd_and_the_number_of_runs():
    ratios = [1.40, 1.45, 1.42, 1.46]
    members = [dict(index=i, seed=0, status="ok", peak_q_in=0.40, t_peak_in=1.1,
                    peak_q_weir=0.40 * r, t_peak_weir=1.5, peak_ratio=r)
               for i, r in enumerate(ratios)]
    stats = ensemble_stats(members, seed=0, jitter=1e-6)
    want = f"ratio {np.mean(ratios):.2f} ± {np.std(ratios, ddof=1):.2f} (4 runs)"
    assert want == "ratio 1.43 ± 0.03 (4 runs)"          # the issue's format
    text = _text(dash_mod.readout_html(stats))
    assert want in text
    assert _data_value(dash_mod.readout_html(stats), "mps-peak-ratio") == np.mean(ratios)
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
    _, _, data = _link(d.downloads.value, "mps-download-csv")   # the CSV has the band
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
