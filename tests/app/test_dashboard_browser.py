"""The Voila dashboard in a real browser (headless Chromium through Playwright).

One Voila server (``python -m app.serve``, the README's command) on a free port with an
empty results cache for the whole module; every request every page makes is recorded and
must go to the local server only.  Timings and the 10-session memory figures are printed
and written to ``<artifacts>/dashboard-figures.json``; screenshots go to the artifacts dir.

The engine is deterministic, so the peak readout must equal, exactly, the peaks of the
engine's own run with the same parameters (computed here in a separate process with the
same NUMBA_NUM_THREADS as the kernels).
"""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path
from urllib.parse import urlparse

import pytest
from playwright.sync_api import TimeoutError as PlaywrightTimeout

from dashboard_html import http_get
from helpers import free_port

pytestmark = pytest.mark.browser

ROOT = Path(__file__).resolve().parents[2]
LOCAL_HOSTS = {"127.0.0.1", "localhost", "::1", "[::1]"}
FIGURES = {}

# hang guards, not speed limits: the machine is shared (a class-scene run is ~10-15 s on
# one core, a page loads in 5-40 s); `python -m app.timings --dashboard` measures  # hang guard
LOAD_TIMEOUT_MS = 300_000
RUN_TIMEOUT_S = 600.0
# a closed tab's kernel is shut down by the page itself (app.voila_app makes Voila's unload
# shutdown work); the idle cull of kernels with no page connected is only a backstop, at
# app.serve's default of 10 min.  Not shorter: a kernel has no page connected while its
# page loads, which on the loaded 2-core machine took minutes (a 45 s cull, used before,
# killed 4 of 10 kernels of pages still loading).
CULL_S = 600
#: a page of the 10-session test that shows no widgets after this long is reloaded once
STUCK_MS = 120_000


# --- the server --------------------------------------------------------------------------

def _rss_kib(pid):
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def _children(pid):
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as fh:
                stat = fh.read()
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == pid:
            out.append(int(d))
    return out


class Server:
    def __init__(self, tmp, *args, ip="127.0.0.1", cull_s=CULL_S):
        self.cache = tmp / "cache"
        self.port = free_port()
        self.url = f"http://{ip}:{self.port}/"
        self.log_path = tmp / "voila.log"
        env = dict(os.environ, MPS_CACHE_DIR=str(self.cache), NUMBA_NUM_THREADS="1")
        env.pop("JUPYTER_TOKEN", None)
        self.log = open(self.log_path, "w")
        self.proc = subprocess.Popen(
            # --runs=1: single runs per click (the default is an ensemble of 4 on worker
            # processes, whose views tests/app/test_dashboard.py covers); the 10-session test
            # then stays at 5 distinct runs and the readout equals the engine's one run
            [sys.executable, "-m", "app.serve", f"--port={self.port}", "--no-browser",
             f"--cull-idle={cull_s}", "--runs=1", *args] + ([] if ip == "127.0.0.1" else [f"--ip={ip}"]),
            cwd=ROOT, env=env, stdout=self.log, stderr=subprocess.STDOUT)
        t0 = time.perf_counter()
        while not self.answers():
            if self.proc.poll() is not None:
                raise RuntimeError(f"voila exited ({self.proc.returncode}):\n" + self.tail())
            if time.perf_counter() - t0 > 300:                          # hang guard
                raise RuntimeError("voila did not answer within 300 s:\n" + self.tail())
            time.sleep(0.3)
        FIGURES["server_start_s"] = round(time.perf_counter() - t0, 2)

    def answers(self):
        try:
            with urllib.request.urlopen(self.url + "voila/static/voila.js", timeout=10) as r:
                return r.status == 200
        except OSError:
            return False

    def kernels(self):
        return _children(self.proc.pid)

    def tail(self, n=40):
        self.log.flush()
        return "\n".join(self.log_path.read_text().splitlines()[-n:])

    def stop(self):
        self.proc.terminate()
        try:
            self.proc.wait(30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(10)
        self.log.close()


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    s = Server(tmp_path_factory.mktemp("dashboard"))
    yield s
    s.stop()


@pytest.fixture(scope="module", autouse=True)
def write_figures(artifacts_dir):
    yield
    path = Path(artifacts_dir) / "dashboard-figures.json"
    path.write_text(json.dumps(FIGURES, indent=2))
    print(f"\ndashboard figures ({path}):\n{json.dumps(FIGURES, indent=2)}")


# --- page helpers ------------------------------------------------------------------------

class Requests:
    """Every URL a context's pages request or open a websocket to."""

    def __init__(self, context):
        self.urls = []
        context.on("request", lambda r: self.urls.append(r.url))
        context.on("page", self._page)

    def _page(self, page):
        page.on("websocket", lambda ws: self.urls.append(ws.url))

    def outside(self):
        bad = []
        for u in self.urls:
            if u.startswith("data:"):
                continue
            p = urlparse(u[5:] if u.startswith("blob:") else u)
            if p.hostname not in LOCAL_HOSTS:
                bad.append(u)
        return bad


def open_dashboard(context, server):
    page = context.new_page()
    page.set_default_timeout(LOAD_TIMEOUT_MS)
    t0 = time.perf_counter()
    page.goto(server.url, wait_until="commit")
    page.wait_for_selector(".mps-run button, button.mps-run")
    page.wait_for_selector(".mps-slope .noUi-handle")
    return page, time.perf_counter() - t0


def status(page):
    return page.inner_text(".mps-status")


def status_class(page):
    return page.get_attribute(".mps-status", "class")


def move_slope(page, steps):
    handle = page.locator(".mps-slope .noUi-handle")
    handle.focus()
    for _ in range(abs(steps)):
        handle.press("ArrowRight" if steps > 0 else "ArrowLeft")


def slope_readout(page):
    return float(page.locator(".mps-slope .widget-readout").inner_text())


def click_run(page):
    page.locator("button.mps-run").click()


def run_number(page):
    return int(page.get_attribute(".mps-status", "data-run"))


def wait_finished(page, number=None, timeout=RUN_TIMEOUT_S, seen=None):
    """Wait until run ``number`` (default: the latest) is done / failed / cancelled;
    returns (status class, seconds waited).  ``seen`` collects the status lines."""
    t0 = time.perf_counter()
    while True:
        # class, run number and text in one read: the status widget is replaced as a
        # whole, and separate reads could pair the last run's class with the new number
        cls, now, text = page.eval_on_selector(
            ".mps-status", "e => [e.className, parseInt(e.dataset.run), e.textContent]")
        if seen is not None:
            seen.append(text)
        if (number is None or now == number) and \
                any(k in cls for k in ("mps-done", "mps-failed", "mps-cancelled")):
            return cls, time.perf_counter() - t0
        if time.perf_counter() - t0 > timeout:
            raise AssertionError(f"run did not finish in {timeout} s: {status(page)!r}")
        page.wait_for_timeout(100)


def run_and_wait(page, seen=None):
    """Click Run and wait for that run to end: (status class, seconds from the click)."""
    number = run_number(page) + 1
    t0 = time.perf_counter()
    click_run(page)
    cls, _ = wait_finished(page, number, seen=seen)
    return cls, time.perf_counter() - t0


def readout(page):
    out = {}
    for key, cls in (("peak_q_in", "mps-peak-in"), ("peak_q_weir", "mps-peak-weir"),
                     ("peak_ratio", "mps-peak-ratio")):
        v = page.get_attribute(f".{cls}", "data-value")
        out[key] = None if v == "None" else float(v)
    return out


def overlay_rows(page):
    return page.locator(".mps-overlay-row").count()


# --- the engine's own answer -------------------------------------------------------------

ENGINE_SCRIPT = r"""
import json, sys
from mps.driver.simulate import run
from mps.driver.hydrograph import peaks
slope, pond, t_end = float(sys.argv[1]), sys.argv[2] == "1", float(sys.argv[3])
from app.dashboard import RunSpec             # what the dashboard runs: class_scene()
r = run(RunSpec(slope_deg=slope, pond=pond).scene(), t_end, backend="auto")
print(json.dumps(peaks(r.extra)["smooth"]))
"""


def engine_peaks_async(slope, pond, t_end=3.0):
    """Start the engine in another process; returns a function giving its peaks."""
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    p = subprocess.Popen([sys.executable, "-c", ENGINE_SCRIPT, str(slope), "1" if pond else "0",
                          str(t_end)], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)

    def result():
        out, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
        return json.loads(out.strip().splitlines()[-1])
    return result


# --- the tests ---------------------------------------------------------------------------

def test_class_run_matches_the_engine_overlay_and_downloads(browser, server, artifacts_dir,
                                                             tmp_path):
    engine = engine_peaks_async(11.0, False)          # what the dashboard must show
    context = browser.new_context(viewport={"width": 1100, "height": 1500},
                                  accept_downloads=True)
    reqs = Requests(context)
    page, load_s = open_dashboard(context, server)
    FIGURES["page_load_s"] = round(load_s, 2)
    assert "expected run time" in page.inner_text(".mps-estimate")

    # pond off, slope 10 -> 11 degrees
    page.locator(".mps-pond input[type=checkbox]").click()
    move_slope(page, +1)
    assert slope_readout(page) == 11.0
    assert page.locator(".mps-pond input[type=checkbox]").is_checked() is False

    seen = []
    cls, fresh_s = run_and_wait(page, seen)
    assert "mps-done" in cls, status(page) + page.inner_text(".mps-message")
    assert "computed" in status(page)
    FIGURES["first_hydrograph_fresh_s"] = round(fresh_s, 2)
    # the progress line showed simulated time and time left while it ran
    running = [s for s in seen if s.startswith("running")]
    assert running and re.search(r"t = [\d.]+ s of 3\.00 s simulated", running[-1])
    assert page.locator(".mps-progress .progress-bar, .mps-progress .widget-progress").count()
    assert page.get_attribute(".mps-hydrograph", "src")
    shown = readout(page)
    want = engine()
    assert shown == {k: want[k] for k in shown}, (shown, want)

    # a second run, pond on: the overlay holds both
    page.locator(".mps-pond input[type=checkbox]").click()
    cls, fresh2_s = run_and_wait(page)
    assert "mps-done" in cls
    FIGURES["second_run_fresh_s"] = round(fresh2_s, 2)
    assert overlay_rows(page) == 2
    text = page.inner_text(".mps-overlay")
    assert "no pond, 11°" in text and "pond, 11°" in text
    page.screenshot(path=os.path.join(artifacts_dir, "dashboard.png"), full_page=True)

    # the first one again: the cache answers at once
    page.locator(".mps-pond input[type=checkbox]").click()
    page.wait_for_function("() => document.querySelector('.mps-estimate')"
                           ".textContent.includes('in the cache')")
    cls, cached_s = run_and_wait(page)
    assert "mps-done" in cls and "from the cache" in status(page)
    FIGURES["first_hydrograph_cached_s"] = round(cached_s, 2)
    assert readout(page) == {k: want[k] for k in shown}
    assert overlay_rows(page) == 2                 # the same run is not listed twice

    # downloads: the hydrograph as CSV, the figure as PNG
    with page.expect_download() as dl:
        page.locator("a.mps-download-csv").click()
    path = tmp_path / dl.value.suggested_filename
    dl.value.save_as(path)
    lines = path.read_text().splitlines()
    assert lines[0].startswith('"t [s]"') and len(lines) > 100
    assert dl.value.suggested_filename == "hydrograph_class_slope11_nopond.csv"
    with page.expect_download() as dl:
        page.locator("a.mps-download-png").click()
    path = tmp_path / dl.value.suggested_filename
    dl.value.save_as(path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    # the animation plays: the frame picture changes
    before = page.get_attribute(".mps-frame", "src")
    page.locator(".mps-play button").first.click()
    page.wait_for_function("(b) => document.querySelector('.mps-frame').src !== b", arg=before,
                           timeout=15_000)

    # Clear keeps only the latest run
    page.locator("button.mps-clear").click()
    page.wait_for_function("() => document.querySelectorAll('.mps-overlay-row').length == 1")
    assert reqs.outside() == [], reqs.outside()
    FIGURES["requests_first_page"] = len(reqs.urls)
    context.close()


def test_cancel_and_an_unstable_run_leave_the_page_usable(browser, server, artifacts_dir):
    context = browser.new_context(viewport={"width": 1100, "height": 1400})
    reqs = Requests(context)
    page, _ = open_dashboard(context, server)
    # the paper's resolution takes a while: cancel it once it is going
    from app.dashboard import RESOLUTIONS, RunSpec
    page.locator(".mps-resolution select").select_option(label=RESOLUTIONS["paper"].label)
    n_paper = RunSpec(resolution="paper").scene().n
    page.wait_for_function("(n) => document.querySelector('.mps-estimate')"
                           ".textContent.includes(n + ' particles')", arg=n_paper)
    number = run_number(page) + 1
    click_run(page)
    page.wait_for_function("() => document.querySelector('.mps-status')"
                           ".textContent.startsWith('running: t =')", timeout=60_000)
    # the page stays responsive while the engine runs: a slope change comes back with a
    # new estimate (a round trip through the kernel) within a few seconds
    before = page.inner_text(".mps-estimate")
    t0 = time.perf_counter()
    move_slope(page, +1)
    page.wait_for_function("(b) => document.querySelector('.mps-estimate').textContent !== b",
                           arg=before, timeout=120_000)                   # hang guard
    FIGURES["ui_round_trip_during_run_s"] = round(time.perf_counter() - t0, 2)
    assert status(page).startswith("running")
    t0 = time.perf_counter()
    page.locator("button.mps-cancel").click()
    cls, _ = wait_finished(page, number, timeout=120)                     # hang guard
    FIGURES["cancel_response_s"] = round(time.perf_counter() - t0, 2)
    assert "mps-cancelled" in cls
    assert page.locator("button.mps-run").is_enabled()

    # a fixed, too large time step: the engine stops the run; the page says why
    page.locator(".mps-resolution select").select_option(label=RESOLUTIONS["class"].label)
    page.locator(".mps-advanced .jupyter-widget-Collapse-header, .mps-advanced "
                 ".lm-AccordionPanel-title, .mps-advanced .p-Accordion-title").first.click()
    page.locator(".mps-adaptive input[type=checkbox]").uncheck()
    page.locator(".mps-dt select").select_option(label="0.01 s")
    cls, _ = run_and_wait(page)
    assert "mps-failed" in cls
    message = page.inner_text(".mps-message")
    assert "unstable" in message and "Courant" in message
    page.screenshot(path=os.path.join(artifacts_dir, "dashboard-unstable.png"), full_page=True)
    # the kernel is alive and the controls work: the estimate follows the slope
    before = page.inner_text(".mps-estimate")
    page.locator(".mps-adaptive input[type=checkbox]").check()
    page.wait_for_function("(b) => document.querySelector('.mps-estimate').textContent !== b",
                           arg=before)
    assert page.locator("button.mps-run").is_enabled()
    assert server.proc.poll() is None
    assert reqs.outside() == [], reqs.outside()
    context.close()


def test_ten_sessions_at_once(browser, server, artifacts_dir):
    """10 browser sessions run the class scene at once (pond on, slopes 5..9 degrees, two
    sessions per slope: 5 distinct fresh runs computed at the same time, each shared by
    two sessions through the cache's lock).  All finish, the server stays up, memory of
    the server and its kernels stays bounded, and closing the pages frees the kernels."""
    n = 10
    baseline_kernels = set(server.kernels())     # earlier tests' tabs, maybe not culled yet
    samples = []
    stop = threading.Event()

    def sample():
        while not stop.is_set():
            kids = server.kernels()
            rss = {k: _rss_kib(k) for k in kids}
            samples.append((time.perf_counter(), _rss_kib(server.proc.pid),
                            {k: v for k, v in rss.items() if v}))
            stop.wait(0.5)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    contexts, pages, reqs, consoles = [], [], [], []
    t0 = time.perf_counter()
    try:
        for _ in range(n):
            c = browser.new_context(viewport={"width": 1000, "height": 1200})
            reqs.append(Requests(c))
            contexts.append(c)
            p = c.new_page()
            log = []
            consoles.append(log)
            p.on("console", lambda m, log=log: log.append(f"{m.type}: {m.text[:300]}"))
            p.on("pageerror", lambda e, log=log: log.append(f"pageerror: {e}"))
            p.set_default_timeout(LOAD_TIMEOUT_MS * 2)
            p.goto(server.url, wait_until="commit")
            pages.append(p)
        reloads = 0
        for i, p in enumerate(pages):
            try:
                p.wait_for_selector(".mps-slope .noUi-handle", timeout=STUCK_MS)
            except PlaywrightTimeout:
                # seen about once in three full runs on the loaded 2-core machine: all
                # kernels connected, one page never drew its widgets.  Keep the evidence,
                # then do what a student would: reload (once).  Counted in the figures.
                p.screenshot(path=os.path.join(artifacts_dir, f"dashboard-stuck-{i}.png"))
                Path(artifacts_dir, f"dashboard-stuck-{i}.log").write_text(
                    "\n".join(consoles[i]))
                reloads += 1
                p.reload(wait_until="commit")
                p.wait_for_selector(".mps-slope .noUi-handle", timeout=STUCK_MS)
        FIGURES["ten_sessions_reloads"] = reloads
        FIGURES["ten_sessions_all_loaded_s"] = round(time.perf_counter() - t0, 1)
        slopes = [5 + (i % 5) for i in range(n)]
        for p, s in zip(pages, slopes):
            move_slope(p, s - 10)
            assert slope_readout(p) == s
        t_run = time.perf_counter()
        numbers = [run_number(p) + 1 for p in pages]
        for p in pages:
            click_run(p)
        results = []
        for p, k in zip(pages, numbers):
            cls, _ = wait_finished(p, k, timeout=RUN_TIMEOUT_S * 2)
            results.append((cls, status(p), readout(p) if "mps-done" in cls else None))
        FIGURES["ten_sessions_all_runs_s"] = round(time.perf_counter() - t_run, 1)
    finally:
        stop.set()
        sampler.join(5)
    assert all("mps-done" in cls for cls, _, _ in results), [s for _, s, _ in results]
    how = [("shared" if "another session" in s else "computed" if "(computed" in s
            else "cache" if "from the cache" in s else s) for _, s, _ in results]
    FIGURES["ten_sessions_how"] = {k: how.count(k) for k in set(how)}
    # sessions with the same parameters show the same numbers
    for s in set(slopes):
        same = [r for (_, _, r), sl in zip(results, slopes) if sl == s]
        assert all(r == same[0] for r in same), same
    assert server.proc.poll() is None and server.answers()

    peak_server = max(s[1] or 0 for s in samples) / 1024
    peak_kernel = max((max(s[2].values()) if s[2] else 0) for s in samples) / 1024
    peak_total = max((s[1] or 0) + sum(s[2].values()) for s in samples) / 1024
    most_kernels = max(len(s[2]) for s in samples)
    FIGURES.update(ten_sessions_peak_server_rss_mb=round(peak_server),
                   ten_sessions_peak_kernel_rss_mb=round(peak_kernel),
                   ten_sessions_peak_total_rss_mb=round(peak_total),
                   ten_sessions_most_kernels=most_kernels)
    pages[0].screenshot(path=os.path.join(artifacts_dir, "dashboard-session0.png"),
                        full_page=True)
    for r in reqs:
        assert r.outside() == [], r.outside()
    # a closed tab's kernel goes away at once (the page's unload shutdown; the idle cull
    # would take CULL_S = 10 min): memory does not pile up over a lecture
    t_close = time.time()
    for p in pages:
        p.close(run_before_unload=True)
    for c in contexts:
        c.close()
    ours = set().union(*(s[2].keys() for s in samples)) - baseline_kernels
    deadline = t_close + 120                                              # hang guard
    while ours & set(server.kernels()) and time.time() < deadline:
        time.sleep(0.5)
    left = len(ours & set(server.kernels()))
    FIGURES["kernels_after_close"] = left
    FIGURES["kernels_gone_after_close_s"] = round(time.time() - t_close, 1)
    after = _rss_kib(server.proc.pid) / 1024
    FIGURES["server_rss_after_close_mb"] = round(after)
    # bounds: one kernel (numpy, numba, matplotlib, ipywidgets, a result of ~1200 particles
    # x 61 frames) measured ~200-300 MB; 700 MB would mean results or figures pile up.
    # The server holds no results at all.
    assert most_kernels >= n and len(ours) >= n
    assert reloads <= 1, f"{reloads} of {n} pages had to be reloaded"
    assert peak_kernel < 700, FIGURES
    assert peak_server < 700, FIGURES
    assert left == 0, f"{left} of the sessions' kernels still running after the pages closed"


# --- the server's guards (issue 16, finding 6) --------------------------------------------

def test_requests_for_another_host_are_refused(server):
    """DNS rebinding: a page of evil.example whose name now points here sends
    ``Host: evil.example``; nothing is served to it, no kernel is started."""
    before = len(server.kernels())
    for path in ("", "voila/static/voila.js", "api/kernels", "voila/api/shutdown/x"):
        for host in ("evil.example", f"evil.example:{server.port}",
                     f"localhost.evil.example:{server.port}", "127.0.0.1.evil.example"):
            status, _, body = http_get(server.url + path, host)
            assert status == 403, (path, host, status)
            assert b"mps-dashboard" not in body
    for host in (f"localhost:{server.port}", f"127.0.0.1:{server.port}"):
        assert http_get(server.url + "voila/static/voila.js", host)[0] == 200
    assert len(server.kernels()) == before
    assert "refused a request with Host 'evil.example'" in server.tail(200)


#: the class-full test: 60 pages against 12 kernels.  Memory: 12 kernels x ~250 MB (the
#: peak measured per kernel) = 3 GB, the server ~0.1 GB, Chromium ~0.1 GB per dashboard
#: page and ~30 MB per class-full page (1.2 + 1.5 GB): about 6 GB of the machine's 23 GiB,
#: so the real cap of 12 is used, not a smaller stand-in
PAGES, CAP = 60, 12


def test_sixty_pages_against_a_cap_of_twelve(browser, tmp_path, artifacts_dir):
    """60 tabs open at once against --max-kernels 12: 12 get the dashboard, 48 get "the
    class is full" and start no kernel; closing 3 dashboards frees 3 seats at once (the
    page-unload shutdown; the idle cull is set to 10 min, longer than the test waits), and
    a new tab then gets a working dashboard."""
    s = Server(tmp_path, f"--max-kernels={CAP}", cull_s=600)
    # one context per tab, as 60 students' browsers (one context would queue the page
    # loads behind Chromium's 6 connections per host)
    contexts = []
    try:
        pages = []
        for _ in range(PAGES):
            contexts.append(browser.new_context(viewport={"width": 1000, "height": 900}))
            p = contexts[-1].new_page()
            p.set_default_timeout(LOAD_TIMEOUT_MS)
            p.goto(s.url, wait_until="commit")
            pages.append(p)
        kinds = []
        for p in pages:
            p.wait_for_selector(".mps-class-full, .mps-slope .noUi-handle",
                                timeout=LOAD_TIMEOUT_MS * 2)
            kinds.append("full" if p.locator(".mps-class-full").count() else "dashboard")
        most = len(s.kernels())
        FIGURES["class_full_pages"] = kinds.count("full")
        FIGURES["class_full_kernels"] = most
        assert kinds.count("dashboard") == CAP and kinds.count("full") == PAGES - CAP, kinds
        assert most == CAP
        full = [p for p, k in zip(pages, kinds) if k == "full"]
        assert "the class is full, try in a minute" in full[0].inner_text("body").lower()
        pages[kinds.index("full")].screenshot(
            path=os.path.join(artifacts_dir, "dashboard-class-full.png"))
        for p in full:
            p.close()
        dash = [p for p, k in zip(pages, kinds) if k == "dashboard"]
        for p in dash[:3]:
            p.close(run_before_unload=True)
        deadline = time.time() + 120                                   # hang guard
        while len(s.kernels()) > CAP - 3 and time.time() < deadline:
            time.sleep(0.5)
        assert len(s.kernels()) == CAP - 3, "closing a tab did not free its kernel"
        contexts.append(browser.new_context(viewport={"width": 1000, "height": 900}))
        p = contexts[-1].new_page()
        p.set_default_timeout(LOAD_TIMEOUT_MS)
        p.goto(s.url, wait_until="commit")
        p.wait_for_selector(".mps-class-full, .mps-slope .noUi-handle")
        assert p.locator(".mps-class-full").count() == 0
        assert "expected run time" in p.inner_text(".mps-estimate")
        assert "class full" in s.tail(400)
    finally:
        for c in contexts:
            c.close()
        s.stop()
