"""Readers of the dashboard's HTML and HTTP for its tests (tests/app/test_dashboard*.py)."""
from __future__ import annotations

import base64
import http.client
import re
from urllib.parse import urlparse


def data_value(html_text, cls):
    """The ``data-value`` of the element of class ``cls`` (None when it says None)."""
    m = re.search(rf"class='{cls}' data-value='([^']*)'", html_text)
    assert m, f"{cls} not in {html_text!r}"
    return None if m.group(1) == "None" else float(m.group(1))


def link(html_text, cls):
    """(file name, MIME type, bytes) of the download link of class ``cls``."""
    m = re.search(rf'class="{cls}" download="([^"]+)" href="data:([^;]+);base64,([^"]+)"',
                  html_text)
    assert m, f"no {cls} link in {html_text[:300]!r}"
    return m.group(1), m.group(2), base64.b64decode(m.group(3))


def http_get(url, host=None, timeout=60):
    """(status, headers, body) of a GET with an optional Host header (no redirects)."""
    u = urlparse(url)
    c = http.client.HTTPConnection(u.hostname, u.port, timeout=timeout)
    c.putrequest("GET", (u.path or "/") + (f"?{u.query}" if u.query else ""),
                 skip_host=host is not None)
    if host is not None:
        c.putheader("Host", host)
    c.endheaders()
    r = c.getresponse()
    body = r.read()
    c.close()
    return r.status, dict(r.getheaders()), body
