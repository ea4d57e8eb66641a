"""The page's server serves only files inside its folder: a symbolic link in the folder that
leads out of it (say to /etc/passwd, or a secret beside the folder) is answered 404, as if
absent; the link the build makes on purpose (``pyodide-full`` to a local Pyodide
distribution, `app.web.pagefiles`) is still followed.  Before, SimpleHTTPRequestHandler
followed any link (a probe got /etc/passwd)."""
from __future__ import annotations

import os
import threading
import urllib.error
import urllib.request

import pytest


@pytest.fixture
def site(tmp_path):
    from app.web.serve import make_server
    out = tmp_path / "site"
    out.mkdir()
    (out / "index.html").write_text("<html>page</html>")
    (out / "explore.bin").write_bytes(b"\0" * 16)
    secret = tmp_path / "secret.txt"
    secret.write_text("not for the web")
    os.symlink(secret, out / "leak.txt")
    (tmp_path / "private").mkdir()
    (tmp_path / "private" / "key.txt").write_text("key")
    os.symlink(tmp_path / "private", out / "leakdir", target_is_directory=True)
    dist = tmp_path / "pyodide-dist"
    dist.mkdir()
    (dist / "pyodide.mjs").write_text("// runtime")
    os.symlink(dist, out / "pyodide-full", target_is_directory=True)
    srv = make_server(out, port=0, quiet=True, max_threads=4)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    yield srv.server_address[1]
    srv.shutdown()
    srv.server_close()


def _get(port, path):
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=60) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, b""


def test_a_file_in_the_folder_is_served(site):
    assert _get(site, "/index.html") == (200, b"<html>page</html>")


@pytest.mark.parametrize("path", ["/leak.txt", "/leakdir/key.txt"])
def test_a_link_out_of_the_folder_is_not_followed(site, path):
    status, body = _get(site, path)
    assert status == 404 and b"not for the web" not in body and b"key" != body


def test_the_builds_own_pyodide_link_is_followed(site):
    assert _get(site, "/pyodide-full/pyodide.mjs") == (200, b"// runtime")
