"""The Voilà server that `app.serve` starts: Voilà 0.5 with three guards added.

``python -m app.voila_app NOTEBOOK --template=mps ...`` takes every option of ``voila``
and adds:

* **a Host header check** (`MpsVoila.allowed_hosts`): a request whose ``Host`` is neither
  a loopback address nor in the list is refused with 403 before any handler runs, so a
  page on another site that rebinds its DNS name to this machine cannot load the
  dashboard or talk to its kernels.  Voilà's standalone server sets jupyter_server's
  ``allow_remote_access`` to True and so checks no Host at all; jupyter_server's own
  check (``ServerApp.allow_remote_access`` / ``local_hostnames``) accepts only loopback
  IP addresses, which would refuse students who type this machine's LAN address;
* **a cap on live kernels** (`CappedKernelManager.max_kernels`): a page asked for when
  that many kernels are running or starting gets the "class is full" page (503) and
  starts nothing;
* **the page-unload shutdown works**: Voilà's page sends its kernel's shutdown with the
  ``_xsrf`` cookie, but the standalone server never set that cookie, so every shutdown
  was refused (403 "_xsrf argument missing", voila-dashboards/voila#1458) and a closed
  tab's kernel lived until the idle cull.  `MpsVoilaHandler` sets the cookie with the
  page, so a closed tab frees its slot at once (the cull stays as a backstop);
* **odd paths answered 400** (`bad_path`): a request whose path holds a NUL or another
  control byte, a backslash or a ``..`` segment (raw or percent-encoded) is refused
  before any handler sees it (Voilà's static handler answered ``/%00`` with a 500 and a
  traceback in the log).
"""
from __future__ import annotations

import html
import ipaddress
import re
import sys
from urllib.parse import unquote

import tornado.log
import tornado.web
from tornado.routing import Matcher, Rule
from traitlets import Integer, List, Unicode

from jupyter_server.services.kernels.kernelmanager import AsyncMappingKernelManager
from voila.app import Voila
from voila.tornado.handler import TornadoVoilaHandler

FULL_MESSAGE = "The class is full, try in a minute."


class ClassFull(tornado.web.HTTPError):
    def __init__(self, running: int):
        super().__init__(503, f"{running} kernels running: the class is full",
                         reason="Class full")


class CappedKernelManager(AsyncMappingKernelManager):
    """A kernel manager that starts no kernel while `max_kernels` are running or starting."""

    max_kernels = Integer(0, config=True,
                          help="most kernels alive at once (0: no limit)")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._starting = 0

    def live(self) -> int:
        """Kernels running or being started."""
        return len(self.list_kernel_ids()) + self._starting

    async def start_kernel(self, *args, kernel_id=None, **kwargs):
        new = kernel_id is None or kernel_id not in self
        if new and self.max_kernels and self.live() >= self.max_kernels:
            self.log.warning("class full: %d of %d kernels alive, a page was refused",
                             self.live(), self.max_kernels)
            raise ClassFull(self.live())
        self._starting += new
        try:
            return await super().start_kernel(*args, kernel_id=kernel_id, **kwargs)
        finally:
            self._starting -= new


class MpsVoilaHandler(TornadoVoilaHandler):
    """The notebook page: sets the ``_xsrf`` cookie the page's unload shutdown needs, and
    answers "class is full" as a small page of its own."""

    async def get(self, path=None):
        self.xsrf_token          # noqa: B018 - reading it sets the _xsrf cookie
        await super().get(path)

    def write_error(self, status_code, **kwargs):
        exc = kwargs.get("exc_info", (None, None))[1]
        if not isinstance(exc, ClassFull):
            return super().write_error(status_code, **kwargs)
        self.set_header("Content-Type", "text/html; charset=utf-8")
        self.set_header("Retry-After", "60")
        self.finish(CLASS_FULL_PAGE.format(message=html.escape(FULL_MESSAGE),
                                           url=html.escape(self.request.uri)))


CLASS_FULL_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>Class full</title></head>
<body style="font-family:sans-serif;max-width:40em;margin:4em auto">
<h2 class="mps-class-full">{message}</h2>
<p>Every seat of this dashboard server is taken. A seat frees as soon as another
student closes their tab. <a href="{url}">Try again</a>.</p>
</body></html>
"""


def host_of(header: str) -> str:
    """The host part of a Host header ("[::1]:8866" -> "::1"), lower case."""
    m = re.match(r"^(\[[^\]]*\]|[^:]*)(:\d*)?$", header.strip())
    host = m.group(1) if m else header
    return host.strip("[]").lower()


def host_allowed(header: str, allowed) -> bool:
    host = host_of(header or "")
    if not host:
        return False
    try:
        if ipaddress.ip_address(host).is_loopback:
            return True
    except ValueError:
        pass
    return host in {a.lower() for a in allowed}


class _BadHost(Matcher):
    def __init__(self, allowed):
        self.allowed = list(allowed)

    def match(self, request):
        return None if host_allowed(request.host, self.allowed) else {}


class HostRefused(tornado.web.RequestHandler):
    def prepare(self):
        tornado.log.app_log.warning(
            "refused a request with Host %r: not in the allow list (add a name this "
            "machine is reached by with `python -m app.serve --allow-host NAME`)",
            self.request.host)
        self.set_status(403)
        self.set_header("Content-Type", "text/plain; charset=utf-8")
        self.finish("403: this server does not answer to that Host name\n")


def bad_path(path: str) -> str | None:
    """Why the request path ``path`` (undecoded) is refused with 400, or None."""
    try:
        text = unquote(path or "/", errors="strict")
    except UnicodeDecodeError:
        return "path is not UTF-8"
    if any(ord(c) < 32 or ord(c) == 127 for c in text):
        return "control character in path"
    if "\\" in text:
        return "backslash in path"
    if ".." in text.split("/"):
        return "'..' segment in path"
    return None


class _BadPath(Matcher):
    def match(self, request):
        return {} if bad_path(request.path) is not None else None


class PathRefused(tornado.web.RequestHandler):
    def prepare(self):
        tornado.log.app_log.warning("refused a request for %r: %s", self.request.path[:200],
                                    bad_path(self.request.path))
        self.set_status(400)
        self.set_header("Content-Type", "text/plain; charset=utf-8")
        self.finish("400: bad path\n")


class MpsVoila(Voila):
    name = "mps-voila"
    allowed_hosts = List(Unicode(), config=True,
                         help="Host names and addresses this server answers to, besides "
                              "loopback addresses")

    def init_handlers(self):
        return [(pattern, MpsVoilaHandler if h is TornadoVoilaHandler else h, *rest)
                for pattern, h, *rest in super().init_handlers()]

    def listen(self):
        # first rule of the application: a request for a Host not allowed goes nowhere else
        self.app.default_router.rules.insert(0, Rule(_BadHost(self.allowed_hosts),
                                                     HostRefused))
        self.app.default_router.rules.insert(1, Rule(_BadPath(), PathRefused))
        self.log.info("answering to Host: loopback addresses and %s",
                      ", ".join(self.allowed_hosts) or "nothing else")
        super().listen()


def main(argv=None):
    MpsVoila.launch_instance(argv)


if __name__ == "__main__":
    # run the classes of the importable module, not of __main__: the kernel manager is
    # named by its import path in the config, and both must see one ClassFull
    from app.voila_app import main as _main
    sys.exit(_main())
