"""The one statement of the answer, read from both pages in headless Chromium: the
dashboard after a class run and the web page for every run of its bundle show
`mps.answer.sentence`, rendered here again from the repository's results files.

Uses the helpers of tests/app/test_dashboard_browser.py (its Voila `Server`, `open_dashboard`,
`run_and_wait`) and tests/app/web_pages.py (`open_page`, `set_range`, `set_pond`); the web
page is the live build of tests/app/conftest.py (``live_site``, ``live_server``), shared with
tests/app/test_web_live_browser.py."""
from __future__ import annotations


import pytest

from app.web import page
from mps import answer as A
from test_dashboard_browser import Server, open_dashboard, run_and_wait, status
from web_pages import open_page, set_pond, set_range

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


def test_web_page_shows_the_answer_for_every_run(browser, live_site, live_server):
    base = live_server
    bundle = page.Bundle((live_site / "explore.bin").read_bytes())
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
