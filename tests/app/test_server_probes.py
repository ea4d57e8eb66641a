"""Issue 27, finding 9: the servers under slow clients and odd paths (loopback only,
every wait bounded).

* ``app.web serve``: four connections trickling a byte every 0.5 s held all four slots of
  ``max_threads=4`` for ever (everyone else got 503).  Now a connection whose request line
  and headers are not all in within ``header_timeout`` s is dropped, so a normal request
  is answered 200 while they trickle; a keep-alive connection idle between requests is
  not (the timer starts at the next request's first byte).
* the Voilà server (``python -m app.serve``): ``/%00`` and ``..``-laden static paths were
  answered 500 with a traceback in the log; now 400 or 404 and no traceback.

Against the code before this change (ead98e7): the trickle test got 503 and the Voilà
probes a 500 with a traceback.
"""
from __future__ import annotations

import http.client
import os
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import pytest

from helpers import free_port

ROOT = Path(__file__).resolve().parents[2]
HANG = 300             # hang guard of a server start on a loaded machine [s]


@pytest.fixture
def web_server(tmp_path):
    from app.web.serve import make_server
    (tmp_path / "index.html").write_text("<html>page</html>")
    (tmp_path / "explore.bin").write_bytes(b"\0" * 16)
    srv = make_server(tmp_path, port=0, quiet=True, max_threads=4, header_timeout=1.5)
    t = threading.Thread(target=srv.serve_forever, daemon=True)
    t.start()
    yield srv.server_address[1]
    srv.shutdown()
    srv.server_close()


def _trickle(port, closed_at, k, t0, stop):
    """Send 'GET / HTTP/1.1\\r\\n...' one byte every 0.5 s; note when the server closes."""
    s = socket.create_connection(("127.0.0.1", port), timeout=10)
    s.settimeout(0.5)
    data = b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: " + b"a" * 200
    try:
        for b in data:
            if stop.is_set():
                return
            try:
                s.sendall(bytes([b]))
                if s.recv(1024) == b"":
                    break
            except socket.timeout:
                continue
            except OSError:
                break
        closed_at[k] = time.monotonic() - t0
    finally:
        s.close()


def test_trickling_clients_do_not_hold_the_pool(web_server):
    port = web_server
    closed_at, stop, t0 = {}, threading.Event(), time.monotonic()
    threads = [threading.Thread(target=_trickle, args=(port, closed_at, k, t0, stop),
                                daemon=True) for k in range(4)]
    for t in threads:
        t.start()
    time.sleep(0.5)                          # all four connected and trickling
    try:
        deadline = time.monotonic() + 20     # hang guard: answered within a few seconds
        status = None
        while time.monotonic() < deadline:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/index.html",
                                            timeout=5) as r:
                    status = r.status
                    break
            except urllib.error.HTTPError as e:
                status = e.code              # 503 while the slots are held
                time.sleep(0.5)
        assert status == 200, status
        for t in threads:
            t.join(15)
        assert len(closed_at) == 4 and max(closed_at.values()) < 10, closed_at
    finally:
        stop.set()


def test_keep_alive_idle_between_requests_is_not_cut(web_server):
    c = http.client.HTTPConnection("127.0.0.1", web_server, timeout=10)
    for _ in range(2):
        c.request("GET", "/index.html")
        r = c.getresponse()
        assert r.status == 200 and r.read() == b"<html>page</html>"
        time.sleep(2.0)                      # longer than header_timeout, under idle
    c.close()


#: (path, statuses allowed): odd paths of the issue's tester and a few more
VOILA_PROBES = ["/%00", "/voila/static/%00", "/voila/static/../../../../etc/passwd",
                "/voila/static/..%2f..%2f..%2fetc%2fpasswd", "/%2e%2e/%2e%2e/etc/passwd",
                "/voila/files/..%5c..%5cetc%5cpasswd", "/voila/static/%0d%0aSet-Cookie:x=1",
                "/voila/render/%00.ipynb"]


@pytest.fixture(scope="module")
def voila(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("voila")
    port = free_port()
    log_path = tmp / "voila.log"
    env = dict(os.environ, MPS_CACHE_DIR=str(tmp / "cache"), NUMBA_NUM_THREADS="1")
    env.pop("JUPYTER_TOKEN", None)
    log = open(log_path, "w")
    proc = subprocess.Popen([sys.executable, "-m", "app.serve", f"--port={port}",
                             "--no-browser", "--runs=1"], cwd=ROOT, env=env, stdout=log,
                            stderr=subprocess.STDOUT)
    t0 = time.monotonic()
    try:
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/voila/static/voila.js",
                                            timeout=10) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            if proc.poll() is not None or time.monotonic() - t0 > HANG:
                log.flush()
                pytest.fail("voila did not start:\n" + log_path.read_text()[-3000:])
            time.sleep(0.3)
        yield port, log, log_path
    finally:
        proc.terminate()
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)
        log.close()


def _raw_get(port, path):
    """The status of a GET of ``path`` sent byte for byte as given (no client cleanup)."""
    with socket.create_connection(("127.0.0.1", port), timeout=30) as s:
        s.sendall(f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nConnection: close"
                  f"\r\n\r\n".encode("latin-1"))
        data = b""
        while b"\r\n" not in data:
            chunk = s.recv(4096)
            if not chunk:
                break
            data += chunk
    return int(data.split(b" ", 2)[1])


def test_voila_answers_odd_paths_without_a_traceback(voila):
    port, log, log_path = voila
    got = {p: _raw_get(port, p) for p in VOILA_PROBES}
    assert all(s in (400, 404) for s in got.values()), got
    time.sleep(0.5)
    log.flush()
    text = log_path.read_text()
    assert "Traceback" not in text, text[-3000:]
    # and the server still serves
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/voila/static/voila.js",
                                timeout=30) as r:
        assert r.status == 200
