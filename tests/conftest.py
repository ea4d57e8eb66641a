"""Shared test fixtures.

Browser tests use Playwright's sync API driving the Debian Chromium at /usr/bin/chromium
(Playwright cannot download its own browser here).  In CI (CI=true) a missing browser is
an error, never a skip: `.ci/run` installs it.
"""
from __future__ import annotations

import os
import shutil
import tempfile

import pytest

CHROMIUM = os.environ.get("MPS_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync",
                 "--disable-dev-shm-usage"]


from helpers import free_port  # noqa: E402,F401  (test files import it from helpers)


@pytest.fixture(scope="session")
def browser():
    """A headless Chromium (Playwright Browser) for the whole session."""
    if not os.path.exists(CHROMIUM):
        msg = f"Chromium not found at {CHROMIUM}: apt-get install chromium (.ci/run does)"
        if os.environ.get("CI"):
            pytest.fail(msg)
        pytest.skip(msg)
    from playwright.sync_api import sync_playwright
    profile = tempfile.mkdtemp(prefix="mps-chromium-")
    with sync_playwright() as pw:
        # Playwright gives every context a fresh profile; ``profile`` is only its scratch
        b = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS,
                               env={**os.environ, "HOME": profile})
        yield b
        b.close()
    shutil.rmtree(profile, ignore_errors=True)


@pytest.fixture(scope="session")
def artifacts_dir():
    """Folder for test artifacts (screenshots): $MPS_ARTIFACTS or ./test-artifacts."""
    d = os.environ.get("MPS_ARTIFACTS", os.path.join(os.getcwd(), "test-artifacts"))
    os.makedirs(d, exist_ok=True)
    return d


#: the frame interval of the shared class-scene runs [s]: the dashboard's
#: (`app.dashboard.SNAPSHOT_INTERVAL`), so a shared run is what a dashboard click computes
CLASS_RUN_FRAMES = 0.05


@pytest.fixture(scope="session")
def class_run():
    """``class_run(t_end)``: one short run of the class scene as every view starts on it
    (`mps.scenes.weir.class_scene`, 10 degrees, pond on; numba when installed, frames every
    `CLASS_RUN_FRAMES` s), computed once per session for each ``t_end`` [s].  The Result
    is shared between tests: read it, never change it."""
    from mps.driver.simulate import numba_available, run
    from mps.scenes.weir import class_scene
    backend = "numba" if numba_available() else "numpy"
    runs = {}

    def get(t_end):
        if t_end not in runs:
            runs[t_end] = run(class_scene(10.0, True), t_end, backend=backend,
                              snapshot_interval=CLASS_RUN_FRAMES)
        return runs[t_end]
    return get
