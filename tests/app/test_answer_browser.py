"""The one statement of the answer, read from both pages in headless Chromium: the
dashboard after a class run and the web page for every run of its bundle show
`mps.answer.sentence`, rendered here again from the repository's results files.

Uses the helpers of tests/app/test_dashboard_browser.py (its Voila `Server`, `open_dashboard`,
`run_and_wait`) and tests/app/test_web_browser.py (`open_page`, `set_range`, `set_pond`, the
--quick build), with fixtures of its own names so both files can run in one session."""
from __future__ import annotations

import os
import socket
import subprocess
import sys
import time

import pytest

from app.web import page
from helpers import free_port
from mps import answer as A
from test_dashboard_browser import Server, open_dashboard, run_and_wait, status
from test_web_browser import ROOT, open_page, set_pond, set_range

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def answer_dashboard(tmp_path_factory):
    s = Server(tmp_path_factory.mktemp("answer-dashboard"))
    yield s
    s.stop()


def test_dashboard_shows_the_answer_beside_the_class_run(browser, answer_dashboard):
    context = browser.new_context(viewport={"width": 1100, "height": 1500})
    try:
        pg, _ = open_dashboard(context, answer_dashboard)
        cls, _ = run_and_wait(pg)           # the page's default: the class scene, 10°, pond
        assert "mps-done" in cls, status(pg) + pg.inner_text(".mps-message")
        assert pg.get_attribute(".mps-answer", "data-class-run") == "1"
        mean = float(pg.get_attribute(".mps-readout .mps-peak-ratio", "data-value"))
        sd = pg.get_attribute(".mps-readout .mps-peak-ratio", "data-sd")
        runs = {k: int(pg.get_attribute(".mps-readout .mps-runs", f"data-{k}")) for k in ("count", "finished")}
        mine = dict(runs, peak_ratio={"mean": mean, "sd": None if sd == "None" else float(sd)})
        assert pg.inner_text(".mps-answer").strip() == A.sentence(A.load(), mine)
    finally:
        context.close()


@pytest.fixture(scope="module")
def answer_site(tmp_path_factory):
    out = tmp_path_factory.mktemp("answer-web") / "build"
    env = {**os.environ, "NUMBA_NUM_THREADS": os.environ.get("NUMBA_NUM_THREADS", "1")}
    proc = subprocess.run([sys.executable, "-m", "app.web", "build", "--quick", "--out",
                           str(out), "--cache", str(ROOT / "app/web/build/cache")],
                          cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=1800)                                   # hang guard
    assert proc.returncode == 0, proc.stdout + proc.stderr
    port = free_port()
    srv = subprocess.Popen([sys.executable, "-m", "app.web", "serve", "--port", str(port),
                            "--dir", str(out), "--quiet"], cwd=ROOT,
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.time() + 300                                          # hang guard
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            break
        except OSError:
            if srv.poll() is not None or time.time() > deadline:
                srv.kill()
                pytest.fail(f"the server did not start: {srv.stdout.read()}")
            time.sleep(0.1)
    yield out, f"http://127.0.0.1:{port}/"
    srv.terminate()
    srv.wait(timeout=10)


def test_web_page_shows_the_answer_for_every_run(browser, answer_site):
    out, base = answer_site
    bundle = page.Bundle((out / "explore.bin").read_bytes())
    a = A.load()
    context, pg, rec = open_page(browser, base)
    try:
        for i, slope in enumerate(bundle.slopes):
            for pond in (True, False):
                set_range(pg, "#slope", i)
                set_pond(pg, pond)
                run = bundle.get(slope, pond)
                mine = run.ensemble if (slope == 10.0 and pond) else None
                assert pg.text_content("#ro-answer") == A.sentence(a, mine)
        assert rec.errors == [] and rec.outside == []
    finally:
        context.close()
