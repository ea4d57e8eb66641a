"""The PyScript page in headless Chromium (Playwright), offline.

The session builds the page with the CI grid (``python -m app.web build --quick``: 2
slopes x pond on/off, 2 runs each (an ensemble), t_end 3 s, about 30-60 s with numba; the runs are cached in
app/web/build/cache) into a temporary folder, serves it with ``python -m app.web serve``
on a free port and drives it (the fixtures ``web_site``, ``web_server`` of
tests/app/conftest.py).  Every request of every page is recorded; anything not on
127.0.0.1 is aborted and fails the test.  This page is built without numpy's wheel
(``--numpy-wheel none``), so the live mode is tested here for its failure path (the
notice, within 10 s) and, with stand-ins, for its protocol; the live run with the real
numpy in the browser is tests/app/test_web_live_browser.py.
"""
from __future__ import annotations

import base64
import hashlib
import io
import json
import os
import statistics
import zipfile

import pytest

from app.web import page
from web_pages import open_page, set_pond, set_range, wait_ready

pytestmark = pytest.mark.browser

#: when numpy cannot be loaded the page gives up by itself (its watchdog: 9 s, which the
#: notice states); the test only waits long enough that a hang fails it  # hang guard
NOTICE_WAIT_S = 120.0


@pytest.fixture(scope="session")
def bundle(web_site):
    return page.Bundle((web_site / "explore.bin").read_bytes())


@pytest.fixture(scope="module")
def booted(browser, web_server):
    context, pg, rec = open_page(browser, web_server)
    yield pg, rec
    context.close()


def canvas_png(pg, which="#scene"):
    url = pg.eval_on_selector(which, "c => c.toDataURL('image/png')")
    return base64.b64decode(url.split(",", 1)[1])


def test_page_boots_offline_from_the_local_runtime(booted, web_server, artifacts_dir):
    pg, rec = booted
    assert rec.outside == [], f"requests outside 127.0.0.1: {rec.outside}"
    assert all(u.startswith(web_server) for u in rec.all)
    assert any(u.startswith(web_server + "pyodide/pyodide.asm.wasm") for u in rec.all)
    assert any(u.startswith(web_server + "pyscript/core.js") for u in rec.all)
    assert any(u.startswith(web_server + "explore.bin") for u in rec.all)
    assert rec.errors == []
    # the page's Python ran in Pyodide's Python 3.14
    assert "Python 3.14" in pg.text_content("#load-info")
    pg.screenshot(path=os.path.join(artifacts_dir, "web_page.png"), full_page=True)


def test_readouts_equal_the_bundle(booted, bundle):
    pg, rec = booted
    for i, slope in enumerate(bundle.slopes):
        for pond in (True, False):
            set_range(pg, "#slope", i)
            set_pond(pg, pond)
            pk = bundle.header["runs"][[r["key"] for r in bundle.header["runs"]]
                                       .index(page.run_key(slope, pond))]["peaks"]
            assert pg.get_attribute("#scene", "data-run") == page.run_key(slope, pond)
            assert pg.text_content("#slope-label") == f"{slope:g}\u00b0"
            got = {k: pg.text_content("#" + k) for k in
                   ("ro-qin", "ro-tin", "ro-qweir", "ro-tweir", "ro-ratio", "ro-run")}
            assert got["ro-run"] == f"slope {slope:g}\u00b0, pond {'on' if pond else 'off'}"
            assert got["ro-qin"] == f"{pk['peak_q_in']:.3f}"
            assert got["ro-tin"] == f"{pk['t_peak_in']:.2f}"
            assert got["ro-qweir"] == f"{pk['peak_q_weir']:.3f}"
            assert got["ro-tweir"] == f"{pk['t_peak_weir']:.2f}"
            ratio = pk["peak_ratio"]
            assert got["ro-ratio"] == (f"{ratio:.3f}" if ratio is not None else "-")
            # the scene's ensemble: mean ± sd of its runs' ratios, and its band is drawn
            ens = bundle.get(slope, pond).ensemble
            ok = [m["peak_ratio"] for m in ens["members"]
                  if m["status"] == "ok" and m["peak_ratio"] is not None]
            if len(ok) == ens["count"] >= 2:
                assert pg.text_content("#ro-ens-ratio") == (
                    f"ratio {statistics.mean(ok):.2f} \u00b1 {statistics.stdev(ok):.2f} "
                    f"({len(ok)} runs)")
            assert pg.get_attribute("#hydro", "data-band") == f"{ens['band']['runs']} runs"
            # the stored peak is the maximum of the stored (smoothed) hydrograph
            h = bundle.get(slope, pond).hydro
            assert max(h["q_in"]) == pytest.approx(pk["peak_q_in"], abs=1e-6)
            assert max(h["q_weir"]) == pytest.approx(pk["peak_q_weir"], abs=1e-6)
    # the runs differ, so the readouts above really changed with the controls
    texts = {json.dumps(r["peaks"], sort_keys=True) for r in bundle.header["runs"]}
    assert len(texts) == len(bundle.header["runs"])
    assert rec.errors == []


def test_controls_change_the_animation(booted, bundle):
    pg, rec = booted
    set_range(pg, "#slope", 0)
    set_pond(pg, True)
    set_range(pg, "#frame", 0)
    first = canvas_png(pg)
    hydro0 = canvas_png(pg, "#hydro")
    run = bundle.get(bundle.slopes[0], True)
    assert pg.text_content("#ro-t") == f"{run.t[0]:.2f} s"
    # scrub to the end: another picture, the time readout, fewer particles (outflow)
    pg.focus("#frame")
    pg.keyboard.press("End")
    last = run.n_frames - 1
    assert pg.get_attribute("#scene", "data-frame") == str(last)
    assert pg.text_content("#ro-t") == f"{run.t[last]:.2f} s"
    c = run.count(last)
    assert pg.text_content("#ro-count") == f"{c[1]} block + {c[2]} pond"
    end = canvas_png(pg)
    assert end != first
    assert canvas_png(pg, "#hydro") != hydro0  # the time cursor moved
    # pond off: another run, no pond particles
    set_pond(pg, False)
    assert pg.get_attribute("#scene", "data-run") == page.run_key(bundle.slopes[0], False)
    assert pg.text_content("#ro-count").endswith("+ 0 pond")
    assert canvas_png(pg) != end
    # another slope: another picture at the same frame
    dry = canvas_png(pg)
    set_range(pg, "#slope", 1)
    assert canvas_png(pg) != dry
    # play from the start: the frame advances by itself, pause stops it
    pg.focus("#frame")
    pg.keyboard.press("Home")
    pg.click("#play")
    pg.wait_for_function("document.getElementById('scene').dataset.frame >= 5",
                         timeout=10_000)
    pg.click("#play")
    stopped = pg.get_attribute("#scene", "data-frame")
    pg.wait_for_timeout(300)
    assert pg.get_attribute("#scene", "data-frame") == stopped
    assert rec.errors == []


def test_missing_numpy_notice_instead_of_a_hang(booted, bundle):
    pg, rec = booted
    pg.fill("#live-slope", "12.5")  # not on the bundle's grid
    pg.click("#live-run")
    pg.wait_for_selector('#live-status[data-state="unavailable"]',
                         timeout=NOTICE_WAIT_S * 1000)
    text = pg.text_content("#live-status")
    assert "not available" in text and "numpy" in text and "explore mode" in text
    assert "--numpy-wheel none" in text and "python -m app.web build" in text
    # explore mode still works and the live button can be tried again
    assert pg.get_attribute("#status", "data-state") == "ready"
    assert pg.is_enabled("#live-run")
    pg.focus("#frame")
    pg.keyboard.press("Home")
    pg.keyboard.press("ArrowRight")
    assert pg.get_attribute("#scene", "data-frame") == "1"
    # a run that is in the bundle is shown from it, without the worker
    pg.fill("#live-slope", f"{bundle.slopes[0]:g}")
    pg.click("#live-run")
    assert "in the explore bundle" in pg.text_content("#live-status")
    assert pg.get_attribute("#scene", "data-run").startswith(
        page.run_key(bundle.slopes[0], True))
    assert rec.outside == [] and rec.errors == []


def test_stalled_pyodide_download_gives_up_by_itself(booted):
    """A distribution that never answers (a network that drops packets): the watchdog
    ends the wait and says after how long (its own 9 s; how long it really took on this
    machine is not asserted: `python -m app.timings --web` measures it)."""
    pg, rec = booted
    stalled = []
    pattern = "**/pyodide/pyodide-lock.json"
    pg.route(pattern, lambda route: stalled.append(route))  # never answered
    try:
        pg.fill("#live-slope", "13.5")
        pg.click("#live-run")
        pg.wait_for_selector('#live-status[data-state="unavailable"]',
                             timeout=NOTICE_WAIT_S * 1000)
    finally:
        for r in stalled:
            r.abort()
        pg.unroute(pattern)
    assert stalled, "the worker's request was not held back"
    assert "within 9 s" in pg.text_content("#live-status")
    assert pg.get_attribute("#status", "data-state") == "ready"
    assert rec.errors == []


def test_cold_and_warm_loads_report_their_times(browser, web_server, artifacts_dir):
    """The page loads cold and again warm, and reports its load times in data attributes
    (written to web_load_times.json).  How long they are is not a test: a loaded machine
    is slower; `python -m app.timings --web` prints them."""
    context, pg, rec = open_page(browser, web_server)
    try:
        cold = int(pg.get_attribute("#status", "data-ready-ms"))
        bundle_ms = int(pg.get_attribute("#status", "data-bundle-ms"))
        size = int(pg.get_attribute("#status", "data-bundle-bytes"))
        pg.reload()
        wait_ready(pg)
        warm = int(pg.get_attribute("#status", "data-ready-ms"))
    finally:
        context.close()
    times = {"cold_ms": cold, "warm_ms": warm, "bundle_fetch_parse_ms": bundle_ms,
             "bundle_bytes": size}
    with open(os.path.join(artifacts_dir, "web_load_times.json"), "w") as fh:
        json.dump(times, fh, indent=1)
    print(f"\nload times: {times}")
    assert rec.outside == [] and rec.errors == []
    assert 0 < warm and 0 < cold and 0 <= bundle_ms and size > 0


def _fake_numpy_wheel():
    """A pure-Python stand-in named numpy: it imports (so Pyodide's loadPackage and the
    worker's `import numpy` succeed) and fails on first use with a recognisable message."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("numpy/__init__.py",
                   "__version__ = '0.0+fake'\n"
                   "def __getattr__(name):\n"
                   "    raise AttributeError(f'fake numpy has no {name!r}')\n")
        di = "numpy-2.4.6.dist-info/"
        z.writestr(di + "METADATA", "Metadata-Version: 2.1\nName: numpy\nVersion: 2.4.6\n")
        z.writestr(di + "WHEEL", "Wheel-Version: 1.0\nGenerator: test\n"
                                 "Root-Is-Purelib: true\nTag: py3-none-any\n")
        z.writestr(di + "RECORD", "")
    return buf.getvalue()


def test_worker_reaches_the_engine_when_a_numpy_loads(booted, web_site):
    """The live path of a full distribution (``--pyodide-url``: numpy from its lock), with
    a fake numpy served in place of the real one: the worker boots Pyodide, loads "numpy", reports it,
    unpacks live.zip and runs `app.web.live.run_live`, whose first numpy use fails: the
    page must show that failure as a live-run error and stay in explore mode."""
    pg, rec = booted
    wheel = _fake_numpy_wheel()
    lock = json.loads((web_site / "pyodide/pyodide-lock.json").read_text())
    entry = lock["packages"]["numpy"]
    entry["sha256"] = hashlib.sha256(wheel).hexdigest()
    served = []

    def lock_route(route):
        served.append(route.request.url)
        route.fulfill(status=200, content_type="application/json", body=json.dumps(lock))

    def wheel_route(route):
        served.append(route.request.method + " " + route.request.url)
        route.fulfill(status=200, content_type="application/octet-stream", body=wheel)

    lock_pat, wheel_pat = "**/pyodide/pyodide-lock.json", "**/pyodide/" + entry["file_name"]
    pg.route(lock_pat, lock_route)
    pg.route(wheel_pat, wheel_route)
    try:
        pg.fill("#live-slope", "14.5")
        pg.fill("#live-tend", "0.05")
        pg.click("#live-run")
        pg.wait_for_selector('#live-status[data-state="running"], '
                             '#live-status[data-state="error"], '
                             '#live-status[data-state="unavailable"]', timeout=60_000)
        pg.wait_for_selector('#live-status[data-state="error"], '
                             '#live-status[data-state="unavailable"], '
                             '#live-status[data-state="done"]', timeout=60_000)
    finally:
        pg.unroute(lock_pat)
        pg.unroute(wheel_pat)
    text = pg.text_content("#live-status")
    assert pg.get_attribute("#live-status", "data-state") == "error", text
    assert "Live run failed" in text and "fake numpy has no" in text
    assert any(s.startswith("GET ") for s in served)  # loadPackage fetched the wheel
    assert pg.is_enabled("#live-run") and not pg.is_enabled("#live-cancel")
    assert pg.get_attribute("#status", "data-state") == "ready"
    assert rec.outside == [] and rec.errors == []


STUB_WORKER = """
self.addEventListener("message", async (e) => {
  const m = e.data;
  self.postMessage({type: "found", file: "stub"});
  self.postMessage({type: "ready", numpy: "stub"});
  self.postMessage({type: "progress", t: m.t_end / 2, t_end: m.t_end, step: 7, wall: 0.5});
  const q = new URLSearchParams({slope: m.slope_deg, pond: m.pond, t_end: m.t_end,
                                 url: m.pyodide_url});
  const r = await fetch("./stub-live-result.bin?" + q);
  const bytes = new Uint8Array(await r.arrayBuffer());
  self.postMessage({type: "done", bytes}, [bytes.buffer]);
});
"""


def test_page_shows_a_live_run(booted, bundle):
    """The main thread's side of the live protocol, with the worker replaced by a stub
    that answers with a run computed here by `app.web.live.run_live` (CPython, numpy):
    the request reaches the worker, progress shows, the result is drawn and read out like
    a bundle run, and moving a control goes back to the bundle."""
    from app.web import live
    pg, rec = booted
    data = live.run_live(14.5, False, 0.1, frame_interval=0.02)
    run = page.single_run(data)
    asked = []

    def result_route(route):
        asked.append(route.request.url)
        route.fulfill(status=200, content_type="application/octet-stream", body=data)

    pg.route("**/worker.mjs", lambda route: route.fulfill(
        status=200, content_type="text/javascript", body=STUB_WORKER))
    pg.route("**/stub-live-result.bin*", result_route)
    try:
        pg.fill("#live-slope", "14.5")
        pg.fill("#live-tend", "0.1")
        if pg.is_checked("#live-pond"):
            pg.click("#live-pond")
        pg.click("#live-run")
        pg.wait_for_selector('#live-status[data-state="done"], #live-status[data-state="error"],'
                             ' #live-status[data-state="unavailable"]', timeout=20_000)
    finally:
        pg.unroute("**/worker.mjs")
        pg.unroute("**/stub-live-result.bin*")
    text = pg.text_content("#live-status")
    assert pg.get_attribute("#live-status", "data-state") == "done", text
    assert "slope 14.5\u00b0, pond off, t_end 0.1 s" in text
    (url,) = asked
    assert "slope=14.5" in url and "pond=false" in url and "t_end=0.1" in url
    assert "url=.%2Fpyodide%2F" in url  # the build's default: the page's own runtime
    assert pg.eval_on_selector("#live-progress", "p => p.value") == 1
    # shown like a bundle run: readouts from the live run, frames from its frame count
    assert pg.text_content("#ro-run") == "slope 14.5\u00b0, pond off (live run)"
    assert pg.text_content("#slope-label") == "14.5\u00b0 (live)"
    assert pg.get_attribute("#frame", "max") == str(run.n_frames - 1)
    assert pg.text_content("#ro-qin") == page.fmt(run.peaks["peak_q_in"])
    pg.focus("#frame")
    pg.keyboard.press("End")
    assert pg.text_content("#ro-t") == f"{run.t[-1]:.2f} s"
    c = run.count(run.n_frames - 1)
    assert pg.text_content("#ro-count") == f"{c[1]} block + {c[2]} pond"
    # a control of the explore mode brings the bundle back
    pg.click("#pond")
    assert not pg.get_attribute("#scene", "data-run").startswith("s14.5")
    assert pg.get_attribute("#frame", "max") == str(bundle.runs[
        pg.get_attribute("#scene", "data-run")].n_frames - 1)
    assert rec.outside == [] and rec.errors == []
