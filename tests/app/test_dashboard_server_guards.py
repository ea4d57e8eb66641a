"""The dashboard server's guards (issue 16, finding 6) that need a server of their own
or none: the command line's port and token flags, and a non-local address that needs the
printed token.  Split from tests/app/test_dashboard_browser.py (its `Server`), where the
guard that uses the module's server stays (another Host refused)."""
from __future__ import annotations

import re

import pytest

from dashboard_html import http_get
from test_dashboard_browser import LOAD_TIMEOUT_MS, Server

pytestmark = pytest.mark.browser


def test_serve_checks_its_port_and_token_flags(capsys):
    from app import serve
    for bad in ("-1", "0", "70000"):
        with pytest.raises(SystemExit) as e:
            serve.main(["--port", bad, "--print"])
        assert e.value.code == 2 and "--port" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        serve.main(["--max-kernels", "0", "--print"])
    assert "--max-kernels" in capsys.readouterr().err
    # localhost: no token; another address: a token unless --no-token, which warns
    assert serve.main(["--print"]) == 0
    out = capsys.readouterr()
    assert "auto_token" not in out.out and "--Voila.ip=localhost" in out.out
    assert serve.main(["--ip", "0.0.0.0", "--print"]) == 0
    assert "--Voila.auto_token=True" in capsys.readouterr().out
    assert serve.main(["--ip", "0.0.0.0", "--no-token", "--print"]) == 0
    out = capsys.readouterr()
    assert "auto_token" not in out.out and "WARNING" in out.err and "without a token" in out.err


def test_a_non_local_address_needs_the_printed_token(tmp_path):
    """--ip 127.0.0.2 (not localhost, still this machine): Voila prints a URL with a
    generated token; the page without it starts no kernel, with it the page is served."""
    s = Server(tmp_path, "--max-kernels=2", ip="127.0.0.2")
    try:
        log = s.tail(200)
        m = re.search(r"\?token=([0-9a-f]{16,})", log)
        assert m, log
        status, headers, body = http_get(s.url, f"127.0.0.2:{s.port}")
        assert status in (302, 403) and b"mps-dashboard" not in body, status
        assert s.kernels() == []
        status, _, body = http_get(s.url + f"?token={m.group(1)}", f"127.0.0.2:{s.port}",
                               timeout=LOAD_TIMEOUT_MS / 1000)
        assert status == 200 and b"jupyter-config-data" in body
    finally:
        s.stop()
