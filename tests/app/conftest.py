"""Fixtures of the app tests: the web page built and served (the pages' request recorder
and controls: tests/app/web_pages.py).

- ``web_site`` / ``web_server``: the page as ``python -m app.web build --quick
  --numpy-wheel none`` builds it (explore mode; the live mode's failure path), served by
  ``python -m app.web serve`` on a free port.
- ``live_site`` / ``live_server``: the same build with the pinned numpy wheel for Pyodide
  (``app.web.wheel``, the default), the page of the live mode.  Its build log is
  ``live_site.parent / "build.log"``.

Both builds share the runs cached in app/web/build/cache, so the second takes seconds.
"""
from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import pytest

from helpers import free_port

ROOT = Path(__file__).resolve().parents[2]
#: hang guards, not limits: a cold --quick build computes 8 short runs    # hang guard
BUILD_TIMEOUT_S = 1800
SERVER_START_S = 300


def build_web(out: Path, *args: str) -> str:
    """``python -m app.web build --quick --out OUT`` with the shared run cache and
    ``args``; returns its output (the build must succeed)."""
    env = {**os.environ, "NUMBA_NUM_THREADS": os.environ.get("NUMBA_NUM_THREADS", "1")}
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "app.web", "build", "--quick", "--out",
                           str(out), "--cache", str(ROOT / "app/web/build/cache"), *args],
                          cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=BUILD_TIMEOUT_S)                        # hang guard
    assert proc.returncode == 0, proc.stdout + proc.stderr
    print(f"\nbuild --quick {' '.join(args)}: {time.perf_counter() - t0:.1f} s\n{proc.stdout}")
    return proc.stdout


@contextmanager
def serve_web(folder: Path):
    """``python -m app.web serve`` of ``folder`` on a free port: yields its base URL."""
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "app.web", "serve", "--port", str(port),
                             "--dir", str(folder), "--quiet"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.time() + SERVER_START_S                               # hang guard
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            break
        except OSError:
            if proc.poll() is not None or time.time() > deadline:
                proc.kill()
                pytest.fail(f"the server did not start: {proc.stdout.read()}")
            time.sleep(0.1)
    try:
        yield f"http://127.0.0.1:{port}/"
    finally:
        proc.terminate()
        proc.wait(timeout=10)


@pytest.fixture(scope="session")
def web_site(tmp_path_factory):
    """The page built without numpy's wheel (explore mode only)."""
    out = tmp_path_factory.mktemp("web") / "build"
    build_web(out, "--numpy-wheel", "none")
    return out


@pytest.fixture(scope="session")
def web_server(web_site):
    with serve_web(web_site) as url:
        yield url


@pytest.fixture(scope="session")
def live_site(tmp_path_factory):
    """The page built as by default: with the pinned numpy wheel (the live mode)."""
    out = tmp_path_factory.mktemp("web-live") / "build"
    log = build_web(out)
    (out.parent / "build.log").write_text(log)
    return out


@pytest.fixture(scope="session")
def live_server(live_site):
    with serve_web(live_site) as url:
        yield url


#: the dashboard tests' short run [s]: the surge has passed x = 4.0 m by then
T_ENGINE_RUN = 1.5


@pytest.fixture(scope="session")
def engine_run(class_run):
    """The engine's own result for what the dashboard runs by default: the class scene,
    pond on, 10 degrees, by its own step rule, t_end 1.5 s (tests/conftest.py's
    ``class_run``)."""
    return class_run(T_ENGINE_RUN)
