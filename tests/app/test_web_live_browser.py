"""The live mode with the real numpy, in headless Chromium, offline.

The session builds the page as `python -m app.web build --quick` does by default
(the fixtures ``live_site``, ``live_server`` of tests/app/conftest.py): the
pinned numpy wheel for Pyodide (app/web/wheel.py, fetched by pip, cached) beside the
page's own Pyodide runtime; serves it with ``python -m app.web serve``; every request of
every page is recorded and anything not on 127.0.0.1 is aborted and fails the test.

The live run is compared with CPython's numpy path on the same scene (`app.web.live.run_live`
here, numpy 2.4 on x86-64, against numpy 2.6.0rc1 in WebAssembly): its frames (positions
quantised to 1 mm, the bundle's format), hydrographs and peaks must be bitwise equal.  That
holds for short runs only: the two numpys round differently in the last bit (SIMD
reductions on x86-64, none in WebAssembly), and the flow amplifies the difference until,
after about a second of simulated time, a particle's millimetre changes (at 3 s: one
particle more or fewer through the weir in its peak's 0.1 s window; where the frames part
is in results/web-live.json).  So CI runs ``T_LIVE`` s; `python -m app.timings --web-live` runs the full 3 s and
reports where the two part.
"""
from __future__ import annotations

import json
import os

import pytest

from app.web import live, page, wheel
from web_pages import open_page, wait_ready

pytestmark = pytest.mark.browser

#: the CI live run [s]: about 250 steps (10-30 s in the browser on 2 cores), inside the
#: time the browser and CPython stay bitwise equal (results/web-live.json)
T_LIVE = 0.5
SLOPE, POND = 12.5, True            # off the bundle's grid: the worker really runs
#: hang guards, not limits: Pyodide + numpy start in 4-25 s on this machine  # hang guard
LIVE_WAIT_MS = 600_000


def test_the_build_puts_the_pinned_numpy_beside_the_runtime(live_site):
    assert "live mode: numpy 2.6.0rc1" in (live_site.parent / "build.log").read_text()


@pytest.fixture(scope="module")
def cpython_run():
    """The same scene on CPython's numpy path (started before the browser waits)."""
    return page.single_run(live.run_live(SLOPE, POND, T_LIVE))


def start_live(pg, slope=SLOPE, pond=POND, t_end=T_LIVE):
    pg.fill("#live-slope", f"{slope:g}")
    pg.fill("#live-tend", f"{t_end:g}")
    if pg.is_checked("#live-pond") != pond:
        pg.click("#live-pond")
    pg.click("#live-run")


def wait_live_end(pg):
    pg.wait_for_selector('#live-status[data-state="done"], #live-status[data-state="error"],'
                         ' #live-status[data-state="unavailable"]', timeout=LIVE_WAIT_MS)
    return pg.get_attribute("#live-status", "data-state"), pg.text_content("#live-status")


def explore_still_works(pg):
    assert pg.get_attribute("#status", "data-state") == "ready"
    pg.focus("#frame")
    pg.keyboard.press("Home")
    pg.keyboard.press("ArrowRight")
    assert pg.get_attribute("#scene", "data-frame") == "1"
    assert pg.is_enabled("#live-run") and not pg.is_enabled("#live-cancel")


def test_live_run_offline_equals_cpythons_numpy_path(browser, live_server, cpython_run,
                                                      artifacts_dir):
    context, pg, rec = open_page(browser, live_server)
    try:
        start_live(pg)
        state, text = wait_live_end(pg)
        assert state == "done", text
        got = json.loads(pg.get_attribute("#live-status", "data-result"))
        ready_s = float(pg.get_attribute("#live-status", "data-ready-s"))
        # the numpy wheel came from the page's own server, beside the runtime
        wheel_urls = [u for u in rec.all if u.endswith(wheel.NUMPY_WHEEL["file"])]
        assert wheel_urls and all(u.startswith(live_server + "pyodide/") for u in wheel_urls)
        assert rec.outside == [], f"requests outside 127.0.0.1: {rec.outside}"
        assert rec.errors == []
        want = page.live_fingerprint(cpython_run)
        assert got["steps"] == want["steps"] and got["status"] == want["status"] == "ok"
        assert got["frame_sha"] == want["frame_sha"]          # every frame, bitwise
        assert got["frames_sha256"] == want["frames_sha256"]
        assert got["hydro_sha256"] == want["hydro_sha256"]
        assert got["peaks"] == want["peaks"]
        # shown like a bundle run: the readouts are the run's, the hydrographs drawn
        assert pg.text_content("#ro-run") == f"slope {SLOPE:g}\u00b0, pond on (live run)"
        assert pg.text_content("#ro-qin") == page.fmt(want["peaks"]["peak_q_in"])
        assert pg.text_content("#ro-qweir") == page.fmt(want["peaks"]["peak_q_weir"])
        assert pg.get_attribute("#frame", "max") == str(cpython_run.n_frames - 1)
        assert pg.eval_on_selector("#live-progress", "p => p.value") == 1
        assert "Live run done" in text and f"t_end {T_LIVE:g} s" in text
        with open(os.path.join(artifacts_dir, "web_live_ci.json"), "w") as fh:
            json.dump({"t_end": T_LIVE, "steps": got["steps"], "ready_s": ready_s,
                       "engine_s": got["engine_seconds"],
                       "cpython_engine_s": want["engine_seconds"]}, fh, indent=1)
        print(f"\nlive run in the browser: ready {ready_s} s, {got['steps']} steps in "
              f"{got['engine_seconds']} s; CPython {want['engine_seconds']} s")
        explore_still_works(pg)
    finally:
        context.close()


def test_live_run_can_be_cancelled_and_bad_input_leaves_the_page_working(browser,
                                                                         live_server):
    context, pg, rec = open_page(browser, live_server)
    try:
        # bad input: said at once, nothing started, the page goes on
        for field, value, name in (("#live-slope", "50", "slope_deg"),
                                   ("#live-slope", "-1", "slope_deg"),
                                   ("#live-slope", "", "slope_deg")):
            pg.fill("#live-tend", "0.5")
            pg.fill(field, value)
            pg.click("#live-run")
            assert pg.get_attribute("#live-status", "data-state") == "error"
            text = pg.text_content("#live-status")
            assert text.startswith("Cannot run:") and name in text and "[0, 45]" in text
            explore_still_works(pg)
        pg.fill("#live-slope", "12.5")
        pg.fill("#live-tend", "9")
        pg.click("#live-run")
        assert "t_end" in pg.text_content("#live-status") and "[0.01, 3]" in \
            pg.text_content("#live-status")
        # a long run, cancelled once it is stepping: the worker ends, the page goes on
        start_live(pg, t_end=3.0)
        pg.wait_for_function("() => { const s = document.getElementById('live-status');"
                             " return s.dataset.state !== 'loading' &&"
                             " (s.dataset.state !== 'running' || /step [1-9]/.test(s.textContent)); }",
                             timeout=LIVE_WAIT_MS)
        assert pg.get_attribute("#live-status", "data-state") == "running", \
            pg.text_content("#live-status")
        progress = pg.eval_on_selector("#live-progress", "p => p.value")
        assert 0 < progress < 1
        pg.click("#live-cancel")
        assert pg.get_attribute("#live-status", "data-state") == "idle"
        assert pg.text_content("#live-status") == "Live run cancelled."
        explore_still_works(pg)
        pg.wait_for_timeout(1000)       # a terminated worker posts nothing more
        assert pg.text_content("#live-status") == "Live run cancelled."
        assert rec.outside == [] and rec.errors == []
    finally:
        context.close()


WRONG_ABI = "numpy-2.6.0rc1-cp313-cp313-pyemscripten_2025_0_wasm32.whl"


@pytest.fixture(scope="module")
def notice_page(browser, live_server):
    """One context for the notice cases: site.json's numpy_wheel entry and worker.mjs are
    served as ``state`` says, and each case reloads the page (a warm boot)."""
    state = {"patch": None, "worker_404": False}
    context, pg, rec = open_page(browser, live_server, load=False)

    def site_route(route):
        resp = route.fetch()
        site = json.loads(resp.text())
        if state["patch"] is not None:
            site["numpy_wheel"] = state["patch"]
        route.fulfill(response=resp, body=json.dumps(site))

    def worker_route(route):
        if state["worker_404"]:
            route.fulfill(status=404, body="gone")
        else:
            route.continue_()
    context.route("**/site.json", site_route)
    context.route("**/worker.mjs", worker_route)
    yield pg, rec, state
    context.close()


@pytest.mark.parametrize("case", ["no wheel", "wrong abi", "not on the server",
                                  "worker does not start"])
def test_what_is_missing_is_said_and_explore_mode_stays(notice_page, live_server, case):
    """A page built without the wheel, one pointing at a wheel of another ABI, one whose
    wheel is not on its server, one whose worker cannot be loaded: each notice says what
    is missing and how to build it, and explore mode keeps working."""
    pg, rec, state = notice_page
    state["patch"] = {
        "no wheel": {"file": None, "why": "the build could not fetch numpy's wheel (pip: "
                                          "no network)"},
        "wrong abi": {"file": f"./pyodide/{WRONG_ABI}"},
        "not on the server": {"file": "./pyodide/numpy-9.9.9-cp314-cp314-"
                                      "pyemscripten_2026_0_wasm32.whl"},
    }.get(case)
    state["worker_404"] = case == "worker does not start"
    pg.goto(live_server)
    wait_ready(pg)
    start_live(pg, t_end=0.05)
    state_, text = wait_live_end(pg)
    assert state_ == "unavailable", text
    assert "Live mode is not available" in text and "explore mode" in text
    assert "python -m app.web build" in text
    want = {"no wheel": "could not fetch numpy's wheel",
            "wrong abi": "does not fit this Pyodide",
            "not on the server": "not on this server",
            "worker does not start": "worker (worker.mjs) did not start"}[case]
    assert want in text, text
    if case == "wrong abi":
        assert "needs cp314" in text and "pyemscripten_2026_0_wasm32" in text
    explore_still_works(pg)
    assert rec.outside == [] and rec.errors == []
