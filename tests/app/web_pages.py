"""Helpers of the web page's browser tests (tests/app/test_web_browser.py,
test_web_live_browser.py, test_answer_browser.py): the request recorder and the page's
controls.  The built and served pages are fixtures of tests/app/conftest.py."""
from __future__ import annotations

#: boot of Pyodide + PyScript from the local runtime: 5-8 s measured in headless Chromium
#: on this 2-core machine; a generous bound so a loaded CI machine does not fail it
BOOT_TIMEOUT_MS = 90_000


class Recorder:
    """Records every request of a context; aborts (and keeps) those not on the server.

    ``all``: every URL requested; ``outside``: those aborted (not on ``base``, not a
    ``data:`` URL); ``errors``: the page errors (`open_page` hooks them)."""

    def __init__(self, context, base):
        self.base, self.all, self.outside, self.errors = base, [], [], []
        context.on("request", lambda r: self.all.append(r.url))
        context.route("**/*", self._route)

    def _route(self, route):
        url = route.request.url
        if url.startswith(self.base) or url.startswith("data:"):
            route.continue_()
        else:
            self.outside.append(url)
            route.abort()


def wait_ready(pg):
    pg.wait_for_selector('#status[data-state="ready"], #status[data-state="error"]',
                         timeout=BOOT_TIMEOUT_MS)
    assert pg.get_attribute("#status", "data-state") == "ready", pg.text_content("#status")


def open_page(browser, base, load=True):
    """(context, page, rec): a fresh context (1280 x 900) whose every request ``rec``
    records (anything off ``base`` aborted), its page; with ``load``, the page loaded from
    ``base`` and ready.  The caller closes the context."""
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    rec = Recorder(context, base)
    pg = context.new_page()
    pg.on("pageerror", lambda e: rec.errors.append(str(e)))
    if load:
        pg.goto(base)
        wait_ready(pg)
    return context, pg, rec


def set_range(pg, selector, index):
    """Move a range input to ``index`` with the keyboard (Home, then ArrowRight)."""
    pg.focus(selector)
    pg.keyboard.press("Home")
    for _ in range(index):
        pg.keyboard.press("ArrowRight")


def set_pond(pg, on):
    if pg.is_checked("#pond") != on:
        pg.click("#pond")
