"""One atomic write: a temporary file beside the target, then renamed over it.

A crash, a full disk or an interrupt leaves either the old file or the new one, never half
of one (the rename is atomic on one file system), and no temporary file behind.  Every
file the engine writes whole (a result's ``.npz``, a sweep member's JSON) goes through
`write_atomic`.
"""
from __future__ import annotations

import os
import tempfile


def file_mode() -> int:
    """The mode a new file gets from ``open`` (0666 less the umask: 0644 under umask 022)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def write_atomic(path, data, *, text: bool = False, prefix: str = ".tmp-", suffix: str = "",
                 mode: int | None = None) -> str:
    """Write ``data`` to ``path`` atomically and return ``path``.

    ``data``: bytes (or str with ``text=True``), or a function of the open file that writes
    it (``lambda fh: json.dump(obj, fh)``).  The folder is made if missing.  ``mode``: the
    file's permission bits (default: mkstemp's 0600; `file_mode()`: as ``open`` makes it)."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=suffix, dir=folder)
    try:
        with os.fdopen(fd, "w" if text else "wb", **({"encoding": "utf-8"} if text else {})) \
                as fh:
            if callable(data):
                data(fh)
            else:
                fh.write(data)
        if mode is not None:
            os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path
