"""The class dashboard under JupyterHub (app/hub/jupyterhub_config.py), on one machine.

The hub runs on loopback with the repository's config, the pure-Python
configurable-http-proxy, a dummy authenticator (one shared password) and the spawner that
runs every user's server as the hub's own user.  ``HUB_USERS`` users log in in headless
Chromium, each in a fresh browser context, all at once; each must get the dashboard as
their default app (``/user/NAME/voila/render/dashboard.ipynb``) behind the hub's login,
press Run and read a ratio equal to the engine's own run of the same scene; no request
leaves the machine; a closed tab frees its kernel; a user not logged in gets the hub's
login page, not the dashboard.

CI logs in 3 users (each one a Jupyter server, a kernel and a browser page on the 2-core
machine); ``MPS_HUB_TEST_USERS=10`` runs the issue's 10 (measured for the README,
written to ``<artifacts>/hub-figures.json``).
"""
from __future__ import annotations

import json
import os
import secrets
import subprocess
import time
import urllib.request
from pathlib import Path

import pytest

from app.hub import hub_command
from helpers import free_port
from test_dashboard_browser import (Requests, engine_peaks_async, readout, slope_readout,
                                    status, _children)

pytestmark = pytest.mark.browser

ROOT = Path(__file__).resolve().parents[2]
HUB_USERS = int(os.environ.get("MPS_HUB_TEST_USERS", "3"))
#: hang guards, not speed limits (a user's server starts in 10-40 s, the dashboard's cell
#: then runs; on the loaded 2-core machine 10 at once took minutes)  # hang guard
START_S = 900
RUN_S = 900
FIGURES = {}


class Hub:
    def __init__(self, tmp):
        self.state = tmp / "state"
        self.password = secrets.token_urlsafe(12)
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}/"
        cmd, env = hub_command(self.state, port=self.port, api_port=free_port(),
                               proxy_api_port=free_port(), auth="dummy",
                               password=self.password, spawner="simple", runs=1,
                               cache=tmp / "cache")
        env["NUMBA_NUM_THREADS"] = "1"
        self.state.mkdir(parents=True, exist_ok=True)
        self.log_path = tmp / "hub.log"
        self.log = open(self.log_path, "w")
        self.proc = subprocess.Popen(cmd, cwd=self.state, env=env, stdout=self.log,
                                     stderr=subprocess.STDOUT)
        t0 = time.perf_counter()
        while not self.answers():
            if self.proc.poll() is not None:
                raise RuntimeError(f"the hub exited ({self.proc.returncode}):\n{self.tail()}")
            if time.perf_counter() - t0 > 300:                           # hang guard
                raise RuntimeError("the hub did not answer within 300 s:\n" + self.tail())
            time.sleep(0.3)
        FIGURES["hub_start_s"] = round(time.perf_counter() - t0, 2)

    def answers(self):
        try:
            with urllib.request.urlopen(self.url + "hub/login", timeout=10) as r:
                return r.status == 200
        except OSError:
            return False

    def kernels(self):
        """Kernel processes of the users' servers (the hub's grandchildren)."""
        out = []
        for server in _children(self.proc.pid):
            for k in _children(server):
                try:
                    cmd = Path(f"/proc/{k}/cmdline").read_bytes()
                except OSError:
                    continue
                if b"ipykernel" in cmd:
                    out.append(k)
        return out

    def tail(self, n=40):
        self.log.flush()
        return "\n".join(self.log_path.read_text().splitlines()[-n:])

    def stop(self):
        self.proc.terminate()          # the hub stops its users' servers (cleanup_servers)
        try:
            self.proc.wait(60)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(10)
        self.log.close()


@pytest.fixture(scope="module")
def hub(tmp_path_factory):
    h = Hub(tmp_path_factory.mktemp("hub"))
    yield h
    h.stop()


@pytest.fixture(scope="module", autouse=True)
def write_figures(artifacts_dir):
    yield
    path = Path(artifacts_dir) / "hub-figures.json"
    path.write_text(json.dumps(FIGURES, indent=2))
    print(f"\nhub figures ({path}):\n{json.dumps(FIGURES, indent=2)}")


def login(context, hub, user):
    pg = context.new_page()
    pg.set_default_timeout(START_S * 1000)
    pg.goto(hub.url + "hub/login")
    pg.fill("#username_input", user)
    pg.fill("#password_input", hub.password)
    pg.click("#login_submit", no_wait_after=True)
    return pg


def test_a_user_not_logged_in_gets_the_login_page_not_the_dashboard(browser, hub):
    context = browser.new_context()
    try:
        pg = context.new_page()
        pg.goto(hub.url + "user/mallory/voila/render/dashboard.ipynb")
        assert "/hub/login" in pg.url
        assert pg.locator("#login_submit").count() == 1
        assert pg.locator("button.mps-run").count() == 0
        # a wrong password is refused
        pg.fill("#username_input", "mallory")
        pg.fill("#password_input", hub.password + "x")
        pg.click("#login_submit")
        pg.wait_for_selector("text=Invalid username or password", timeout=60_000)
        assert "/hub/login" in pg.url and pg.locator("button.mps-run").count() == 0
    finally:
        context.close()


def test_users_log_in_at_once_and_each_runs_the_dashboard(browser, hub):
    slope, pond = 10.0, True
    engine = engine_peaks_async(slope, pond)
    users = [f"student{k:02d}" for k in range(HUB_USERS)]
    contexts = [browser.new_context(viewport={"width": 1100, "height": 1300})
                for _ in users]
    reqs = [Requests(c) for c in contexts]
    baseline = set(hub.kernels())
    try:
        t0 = time.perf_counter()
        pages = [login(c, hub, u) for c, u in zip(contexts, users)]
        ready = []
        for u, pg in zip(users, pages):
            pg.wait_for_selector("button.mps-run", timeout=START_S * 1000)
            pg.wait_for_selector(".mps-slope .noUi-handle")
            ready.append(time.perf_counter() - t0)
            assert pg.url == f"{hub.url}user/{u}/voila/render/dashboard.ipynb", pg.url
        FIGURES["users"] = HUB_USERS
        FIGURES["dashboards_ready_s"] = [round(s, 1) for s in ready]
        # every user presses Run on the default scene (10 degrees, pond on)
        t1 = time.perf_counter()
        for pg in pages:
            assert slope_readout(pg) == slope
            assert pg.locator(".mps-pond input[type=checkbox]").is_checked() is pond
            pg.locator("button.mps-run").click()
        done = []
        for pg in pages:
            deadline = time.perf_counter() + RUN_S
            while True:
                cls = pg.get_attribute(".mps-status", "class") or ""
                if any(k in cls for k in ("mps-done", "mps-failed", "mps-cancelled")):
                    break
                assert time.perf_counter() < deadline, status(pg)
                pg.wait_for_timeout(200)
            assert "mps-done" in cls, status(pg)
            done.append(time.perf_counter() - t1)
        FIGURES["runs_done_s"] = [round(s, 1) for s in done]
        want = engine()
        for pg in pages:
            shown = readout(pg)
            assert shown["peak_ratio"] is not None
            assert shown == {k: want[k] for k in shown}, (shown, want)
        outside = [u for r in reqs for u in r.outside()]
        assert outside == [], f"requests outside this machine: {outside[:5]}"
        ours = set(hub.kernels()) - baseline
        FIGURES["kernels_while_open"] = len(ours)
        assert len(ours) == HUB_USERS
        # closing the tabs frees their kernels (Voila's page-unload shutdown; under the
        # hub's jupyter_server the _xsrf cookie is set, so it is not refused)
        t2 = time.perf_counter()
        for pg in pages:
            pg.close(run_before_unload=True)
        while ours & set(hub.kernels()) and time.perf_counter() - t2 < 120:  # hang guard
            time.sleep(0.5)
        left = ours & set(hub.kernels())
        FIGURES["kernels_gone_after_close_s"] = round(time.perf_counter() - t2, 1)
        assert not left, f"{len(left)} kernels still running after their tabs closed"
    finally:
        for c in contexts:
            c.close()
