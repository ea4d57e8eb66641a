"""``python -m app.web serve``: the built page on http://127.0.0.1:PORT/ (standard library).

`http.server` with the MIME types the runtime needs (.mjs as JavaScript, .wasm as
application/wasm) and no caching headers beyond Last-Modified, so a reload revalidates.
"""
from __future__ import annotations

import argparse
import functools
import http.server
import os
from pathlib import Path

from .build import DEFAULT_OUT

TYPES = {".mjs": "text/javascript", ".js": "text/javascript", ".wasm": "application/wasm",
         ".json": "application/json", ".py": "text/plain", ".bin": "application/octet-stream",
         ".zip": "application/zip"}


class Handler(http.server.SimpleHTTPRequestHandler):
    extensions_map = {**http.server.SimpleHTTPRequestHandler.extensions_map, **TYPES}
    quiet = False

    def log_message(self, format, *args):  # noqa: A002 - the base class's name
        if not self.quiet:
            super().log_message(format, *args)


def make_server(folder=DEFAULT_OUT, port: int = 8000, quiet: bool = False):
    """A ThreadingHTTPServer for ``folder`` on 127.0.0.1:``port`` (0: any free port)."""
    folder = Path(folder)
    if not (folder / "index.html").exists() or not (folder / "explore.bin").exists():
        raise ValueError(f"{folder} holds no built page: run `python -m app.web build` first")
    if not isinstance(port, int) or not 0 <= port <= 65535:
        raise ValueError(f"port={port!r} must be a whole number in [0, 65535]")
    handler = functools.partial(type("QuietHandler" if quiet else "Handler", (Handler,),
                                     {"quiet": quiet}), directory=os.fspath(folder))
    return http.server.ThreadingHTTPServer(("127.0.0.1", port), handler)


def add_serve_args(p: argparse.ArgumentParser):
    p.add_argument("--port", type=int, default=8000, help="port on 127.0.0.1 (default 8000)")
    p.add_argument("--dir", default=str(DEFAULT_OUT), help="the built page (default app/web/build)")
    p.add_argument("--quiet", action="store_true", help="no request log")


def serve_from_args(args) -> int:
    srv = make_server(args.dir, args.port, args.quiet)
    host, port = srv.server_address[:2]
    print(f"serving {args.dir} at http://{host}:{port}/  (Ctrl-C stops)", flush=True)
    try:
        srv.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        srv.server_close()
    return 0
