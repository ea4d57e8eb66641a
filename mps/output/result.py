"""One result format for every view: time series, snapshots and metadata.

Saved as a single ``.npz``: written to a temporary file beside the target and renamed,
so a crash never leaves half a file; `Result.load` gives back an identical object.

`OutputFolder` writes a whole folder of outputs (result, summary, figures) as one set: into
a temporary folder beside it, swapped into place at the end, so a reader never sees files
of two runs and a crash leaves the old set or the new one.
"""
from __future__ import annotations

import errno
import json
import os
import shutil
import tempfile
import uuid
from dataclasses import dataclass, field

import numpy as np

from mps.output.atomic import file_mode, write_atomic


@dataclass
class Result:
    """What a run produced.

    ``series``: arrays of equal length, one entry per recorded instant (key ``t``), from the
    step diagnostics and the gauges.  ``snapshots``: ``t`` (F,), ``pos`` (F, N, 2),
    ``vel`` (F, N, 2), ``p`` (F, N), ``kind`` (F, N).  ``static``: per-particle arrays that do
    not change (``group``).  ``extra``: any other arrays (e.g. hydrograph windows).
    ``meta``: JSON-able facts (scene, params, counts, timings, status, message).
    """
    meta: dict = field(default_factory=dict)
    series: dict = field(default_factory=dict)
    snapshots: dict = field(default_factory=dict)
    static: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.meta.get("status") == "ok"

    def save(self, path) -> str:
        path = os.fspath(path)
        arrays = {"meta": np.array(json.dumps(self.meta, default=jsonable))}
        for prefix, d in (("series", self.series), ("snap", self.snapshots),
                          ("static", self.static), ("extra", self.extra)):
            for k, v in d.items():
                arrays[f"{prefix}/{k}"] = np.asarray(v)
        # mkstemp makes 0600; the result gets the mode of any other new file
        return write_atomic(path, lambda fh: np.savez_compressed(fh, **arrays),
                            prefix=".result-", suffix=".npz", mode=file_mode())

    @classmethod
    def load(cls, path) -> "Result":
        out = cls()
        with np.load(path, allow_pickle=False) as z:
            out.meta = json.loads(str(z["meta"]))
            parts = {"series": out.series, "snap": out.snapshots, "static": out.static,
                     "extra": out.extra}
            for key in z.files:
                if key == "meta":
                    continue
                prefix, name = key.split("/", 1)
                parts[prefix][name] = z[key]
        return out


def jsonable(o):
    """``json.dump(default=...)`` for numpy scalars and arrays (and tuples)."""
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, tuple):
        return list(o)
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")


def folder_mode() -> int:
    """The mode a new folder gets from ``mkdir`` (0777 less the umask: 0755 under 022)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o777 & ~mask


def new_run_id() -> str:
    """An identifier for one run's set of outputs (random, 32 hex digits)."""
    return uuid.uuid4().hex


#: the names a folder written by `OutputFolder` may hold: a folder with anything else in
#: it is somebody's, not a previous set, and is never replaced
OUTPUT_SUFFIXES = (".npz", ".json", ".png", ".gif")


class OutputFolder:
    """A folder of outputs written as one set.

    ``OutputFolder(out)`` checks at once that ``out`` can be written (it is a folder or
    can be made one, not a file, not under a file, not a device, its parent writable, and
    if it exists it holds only outputs of an earlier set) and makes the temporary folder
    ``.<name>.tmp-<pid>-<random>`` beside it; ``ValueError`` says why not.  Files are
    written to `path` (name) and `commit` checks them (none empty), gives every file one
    mode, flushes them to disk and swaps the temporary folder into place in one rename:
    the old set is replaced as a whole.  `discard` (or an exception inside ``with``)
    removes the temporary folder; one left by a killed process is removed by the next
    `OutputFolder` of the same ``out``.
    """

    def __init__(self, out):
        out = os.fspath(out) if out is not None else ""
        if not str(out).strip():
            raise ValueError("the output folder is empty: give a folder name")
        self.out = os.path.realpath(os.path.abspath(out))
        if os.path.exists(self.out) and not os.path.isdir(self.out):
            what = "a file" if os.path.isfile(self.out) else "not a folder (a device or " \
                                                              "special file)"
            raise ValueError(f"the output folder {out!r} is {what}")
        parent = os.path.dirname(self.out)
        up = parent
        while not os.path.exists(up):
            up = os.path.dirname(up)
        if not os.path.isdir(up):
            raise ValueError(f"the output folder {out!r} lies under {up!r}, which is a file")
        if os.path.isdir(self.out):
            foreign = sorted(n for n in os.listdir(self.out)
                             if not (n.endswith(OUTPUT_SUFFIXES) and
                                     os.path.isfile(os.path.join(self.out, n))))
            if foreign:
                raise ValueError(f"the output folder {out!r} holds {foreign[0]!r} (and "
                                 f"{len(foreign) - 1} more), which no run writes; it is "
                                 f"replaced as a whole, so give a new or empty folder or a "
                                 f"run's output folder")
        try:
            os.makedirs(parent, exist_ok=True)
            self._sweep(parent)
            self.tmp = tempfile.mkdtemp(prefix=self._prefix() + f"{os.getpid()}-",
                                        dir=parent)
            probe = os.path.join(self.tmp, ".probe")
            with open(probe, "wb") as fh:       # a full disk shows here, before any work
                fh.write(b"\0" * 4096)
                fh.flush()
                os.fsync(fh.fileno())
            os.unlink(probe)
        except OSError as e:
            if getattr(self, "tmp", None):
                shutil.rmtree(self.tmp, ignore_errors=True)
            raise ValueError(f"the output folder {out!r} cannot be written: "
                             f"{e.strerror or e} ({parent})") from None
        os.chmod(self.tmp, folder_mode())       # mkdtemp makes 0700; as any other folder

    def _prefix(self):
        return f".{os.path.basename(self.out)}.tmp-"

    def _sweep(self, parent):
        """Remove temporary folders of this ``out`` whose process is gone."""
        prefix = self._prefix()
        for name in os.listdir(parent):
            if not name.startswith(prefix):
                continue
            try:
                pid = int(name[len(prefix):].split("-", 1)[0])
            except ValueError:
                continue
            if not _process_alive(pid):
                shutil.rmtree(os.path.join(parent, name), ignore_errors=True)

    def path(self, name: str) -> str:
        """Where to write the file ``name`` of the set (inside the temporary folder)."""
        if os.sep in name or not name.endswith(OUTPUT_SUFFIXES):
            raise ValueError(f"{name!r} is not an output file name (ends in "
                             f"{', '.join(OUTPUT_SUFFIXES)}, no folder)")
        return os.path.join(self.tmp, name)

    def commit(self) -> list[str]:
        """Check, flush and swap the set into place; return the files' final paths."""
        names = sorted(os.listdir(self.tmp))
        mode = file_mode()
        for n in names:
            p = os.path.join(self.tmp, n)
            if not n.endswith(OUTPUT_SUFFIXES):
                os.unlink(p)                    # a stray temporary file of a writer
                continue
            if os.path.getsize(p) == 0:
                raise OSError(errno.EIO, f"{n} came out empty (0 bytes)")
            os.chmod(p, mode)
            with open(p, "rb") as fh:
                os.fsync(fh.fileno())
        _fsync_dir(self.tmp)
        replace_folder(self.tmp, self.out)
        _fsync_dir(os.path.dirname(self.out))
        self.tmp = None
        return [os.path.join(self.out, n) for n in sorted(os.listdir(self.out))]

    def discard(self):
        if self.tmp:
            shutil.rmtree(self.tmp, ignore_errors=True)
            self.tmp = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.discard()
        return False


def replace_folder(new: str, target: str) -> None:
    """Put folder ``new`` at ``target`` in one step, replacing what was there as a whole.

    If ``target`` does not exist, a rename.  If it does, an atomic exchange of the two
    (Linux ``renameat2(RENAME_EXCHANGE)``) and the old set, now at ``new``, is removed;
    where that call does not exist, the old folder is renamed aside first (for an instant
    ``target`` is missing, but never mixed).  Concurrent writers of one target each put
    their whole set in place; the last one stays.
    """
    for _ in range(100):
        try:
            os.rename(new, target)          # no target (or an empty one): done
            return
        except OSError as e:
            if e.errno not in (errno.EEXIST, errno.ENOTEMPTY):
                raise
        if _exchange(new, target):
            shutil.rmtree(new, ignore_errors=True)
            return
        aside = f"{new}.old"
        try:
            os.rename(target, aside)
        except FileNotFoundError:
            continue                        # another writer moved it: try again
        try:
            os.rename(new, target)
        except OSError:
            os.rename(aside, target)
            raise
        shutil.rmtree(aside, ignore_errors=True)
        return
    raise OSError(errno.EBUSY, f"could not put {new} in place at {target}")


def _exchange(a: str, b: str) -> bool:
    """Swap two paths atomically (Linux renameat2 RENAME_EXCHANGE); False if unsupported."""
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (ImportError, OSError, AttributeError):
        return False
    AT_FDCWD, RENAME_EXCHANGE = -100, 2
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                   ctypes.c_uint]
    if fn(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.ENOENT):
        return False                        # unsupported here, or the target just went
    raise OSError(err, os.strerror(err), b)


def _fsync_dir(path):
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _process_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
