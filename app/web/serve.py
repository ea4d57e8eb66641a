"""``python -m app.web serve``: the built page on http://127.0.0.1:PORT/ (standard library).

`http.server` with the MIME types the runtime needs (.mjs as JavaScript, .wasm as
application/wasm) and no caching headers beyond Last-Modified, so a reload revalidates.

It serves files and nothing else: no directory listings (404), a path that is too long,
holds a NUL or other control byte, a backslash or a ``..`` segment is answered 400
before it reaches the file system, and no request can print a traceback on the server
(an unexpected error is one log line).  Connections are served by at most
``max_threads`` threads at once; one more is answered 503 at once and closed, and a
connection idle for ``idle_timeout`` s is dropped, so idle sockets cannot pile up threads.
A connection that has not sent a whole request line and its headers within
``header_timeout`` s (counted from its start, or for a keep-alive connection from the
first byte of its next request) is dropped too, however it trickles: a client sending a
byte every few seconds cannot hold a thread.
"""
from __future__ import annotations

import argparse
import functools
import http.server
import io
import os
import sys
import threading
import time
from pathlib import Path
from urllib.parse import unquote, urlsplit

from .build import DEFAULT_OUT

TYPES = {".mjs": "text/javascript", ".js": "text/javascript", ".wasm": "application/wasm",
         ".json": "application/json", ".py": "text/plain", ".bin": "application/octet-stream",
         ".zip": "application/zip"}
#: longest request path accepted [characters]; the page's longest is under 100
MAX_PATH = 1024
#: threads serving connections at once (a class of 60 loads the page's ~40 files over a
#: few keep-alive connections each)
MAX_THREADS = 32
#: a connection that sends nothing for this long is closed [s]
IDLE_TIMEOUT = 20.0
#: the request line and headers must arrive within this long [s]
HEADER_TIMEOUT = 5.0


def bad_path(raw: str) -> str | None:
    """Why the request target ``raw`` is refused (400), or None if it may be looked up."""
    if len(raw) > MAX_PATH:
        return f"path longer than {MAX_PATH} characters"
    path = urlsplit(raw).path
    if not path.startswith("/"):
        return "path does not start with /"
    try:
        text = unquote(path, errors="strict")
    except UnicodeDecodeError:
        return "path is not UTF-8"
    if any(ord(c) < 32 or ord(c) == 127 for c in text):
        return "control character in path"
    if "\\" in text:
        return "backslash in path"
    if any(seg in ("..", ".") for seg in text.split("/")):
        return "'.' or '..' segment in path"
    return None


class Handler(http.server.SimpleHTTPRequestHandler):
    extensions_map = {**http.server.SimpleHTTPRequestHandler.extensions_map, **TYPES}
    quiet = False
    timeout = IDLE_TIMEOUT          # socket timeout: an idle keep-alive connection ends
    header_timeout = HEADER_TIMEOUT
    _served = 0
    _deadline = None

    def setup(self):
        super().setup()
        # every read of the request goes through the deadline (`_DeadlineReader`)
        self.rfile.close()
        self.rfile = io.BufferedReader(_DeadlineReader(self))

    def handle_one_request(self):
        """One request, its line and headers within `header_timeout` s (the socket's
        own timeout restarts with every byte, so a trickle would hold the thread for
        ever): past the deadline a read raises TimeoutError and the connection ends."""
        if self._served:            # keep-alive: wait idle for the next request's first byte
            try:
                if not self.rfile.peek(1):
                    self.close_connection = True
                    return
            except OSError:
                self.close_connection = True
                return
        self._served += 1
        self._deadline = time.monotonic() + self.header_timeout
        try:
            super().handle_one_request()
        finally:
            self._deadline = None

    def parse_request(self):
        ok = super().parse_request()            # the headers are read by now
        self._deadline = None
        return ok

    def log_message(self, format, *args):  # noqa: A002 - the base class's name
        if not self.quiet:
            super().log_message(format, *args)

    def send_head(self):
        why = bad_path(self.path)
        if why is not None:
            self.send_error(400, f"bad path: {why}")
            return None
        if not self._inside(self.translate_path(self.path)):
            # a symbolic link in the folder that leads out of it (other than the ones the
            # build made, `roots`): not served, as if it were not there
            self.send_error(404, "File not found")
            return None
        return super().send_head()

    #: the real folders a served file may lie in (set by `make_server`)
    roots: tuple = ()

    def _inside(self, path: str) -> bool:
        real = os.path.realpath(path)
        return any(real == r or real.startswith(r.rstrip(os.sep) + os.sep)
                   for r in self.roots)

    def list_directory(self, path):
        self.send_error(404, "no directory listings")
        return None


class _DeadlineReader(io.RawIOBase):
    """The connection's reads, each with the socket timeout cut to what is left of the
    handler's deadline (no deadline: the idle timeout)."""

    def __init__(self, handler):
        self.handler = handler

    def readable(self):
        return True

    def readinto(self, buf):
        h = self.handler
        sock = h.connection
        if h._deadline is None:
            sock.settimeout(h.timeout)
        else:
            left = h._deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"request line and headers not in within "
                                   f"{h.header_timeout:g} s")
            sock.settimeout(min(left, h.timeout) if h.timeout else left)
        return sock.recv_into(buf)


class BoundedServer(http.server.ThreadingHTTPServer):
    """A ThreadingHTTPServer with at most ``max_threads`` connection threads."""

    daemon_threads = True

    def __init__(self, address, handler, max_threads=MAX_THREADS):
        if not isinstance(max_threads, int) or max_threads < 1:
            raise ValueError(f"max_threads={max_threads!r} must be a whole number >= 1")
        self.max_threads = max_threads
        self._slots = threading.BoundedSemaphore(max_threads)
        super().__init__(address, handler)

    def process_request(self, request, client_address):
        if not self._slots.acquire(blocking=False):
            try:
                request.sendall(b"HTTP/1.0 503 Service Unavailable\r\nContent-Length: 0\r\n"
                                b"Connection: close\r\nRetry-After: 5\r\n\r\n")
            except OSError:
                pass
            self.shutdown_request(request)
            return
        super().process_request(request, client_address)

    def process_request_thread(self, request, client_address):
        try:
            super().process_request_thread(request, client_address)
        finally:
            self._slots.release()

    def handle_error(self, request, client_address):
        """One line instead of the base class's traceback."""
        e = sys.exc_info()[1]
        if isinstance(e, (ConnectionError, TimeoutError)):
            return
        print(f"app.web serve: request from {client_address[0]} failed: "
              f"{type(e).__name__}: {e}", file=sys.stderr)


def served_roots(folder) -> tuple:
    """The real folders files are served from: ``folder`` itself and the targets of the
    links the build makes in it on purpose (``pyodide-full``, a local Pyodide distribution
    linked rather than copied, `app.web.pagefiles`).  Any other link that leads out of the
    folder is not followed (a link to /etc/passwd dropped into the folder stays unserved)."""
    folder = Path(folder)
    roots = [os.path.realpath(folder)]
    full = folder / "pyodide-full"
    if full.is_symlink() and full.is_dir():
        roots.append(os.path.realpath(full))
    return tuple(roots)


def make_server(folder=DEFAULT_OUT, port: int = 8000, quiet: bool = False,
                max_threads: int = MAX_THREADS, idle_timeout: float = IDLE_TIMEOUT,
                header_timeout: float = HEADER_TIMEOUT):
    """A `BoundedServer` for ``folder`` on 127.0.0.1:``port`` (0: any free port)."""
    folder = Path(folder)
    if not (folder / "index.html").exists() or not (folder / "explore.bin").exists():
        raise ValueError(f"{folder} holds no built page: run `python -m app.web build` first")
    if not isinstance(port, int) or isinstance(port, bool) or not 0 <= port <= 65535:
        raise ValueError(f"port={port!r} must be a whole number in [0, 65535]")
    if not (isinstance(idle_timeout, (int, float)) and 0 < idle_timeout <= 3600):
        raise ValueError(f"idle_timeout={idle_timeout!r} must be in (0, 3600] seconds")
    if not (isinstance(header_timeout, (int, float)) and 0 < header_timeout <= 3600):
        raise ValueError(f"header_timeout={header_timeout!r} must be in (0, 3600] seconds")
    cls = type("QuietHandler" if quiet else "Handler", (Handler,),
               {"quiet": quiet, "timeout": float(idle_timeout),
                "header_timeout": float(header_timeout), "roots": served_roots(folder)})
    handler = functools.partial(cls, directory=os.fspath(folder))
    return BoundedServer(("127.0.0.1", port), handler, max_threads)


def add_serve_args(p: argparse.ArgumentParser):
    p.add_argument("--port", type=int, default=8000, help="port on 127.0.0.1 (default 8000)")
    p.add_argument("--dir", default=str(DEFAULT_OUT), help="the built page (default app/web/build)")
    p.add_argument("--quiet", action="store_true", help="no request log")
    p.add_argument("--max-threads", type=int, default=MAX_THREADS,
                   help=f"connections served at once (default {MAX_THREADS}); more get 503")


def serve_from_args(args) -> int:
    srv = make_server(args.dir, args.port, args.quiet, args.max_threads)
    host, port = srv.server_address[:2]
    print(f"serving {args.dir} at http://{host}:{port}/  (Ctrl-C stops)", flush=True)
    try:
        srv.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        srv.server_close()
    return 0
