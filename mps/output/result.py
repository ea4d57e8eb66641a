"""One result format for every view: time series, snapshots and metadata.

Saved as a single ``.npz``: written to a temporary file beside the target and renamed,
so a crash never leaves half a file; `Result.load` gives back an identical object.

`OutputFolder` writes a whole folder of outputs (result, summary, figures) as one set: into
a temporary folder beside it, swapped into place at the end, so a reader never sees files
of two runs and a crash leaves the old set or the new one.
"""
from __future__ import annotations

import errno
import hashlib
import json
import os
import shutil
import stat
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


#: the names a folder written by `OutputFolder` may hold (inside the temporary folder)
OUTPUT_SUFFIXES = (".npz", ".json", ".png", ".gif")
#: the file of a set that says which files are the set's: its ``run_id`` and ``files``
MARKER = "summary.json"
#: longest file name most file systems take (ext4, xfs, btrfs, tmpfs)
NAME_MAX = 255


def folder_listing(folder: str) -> dict:
    """``{name: (size, mtime_ns, inode, is_regular_file)}`` of the entries of ``folder``
    ({} if it does not exist)."""
    out = {}
    try:
        names = os.listdir(folder)
    except FileNotFoundError:
        return out
    for n in names:
        try:
            st = os.lstat(os.path.join(folder, n))
        except FileNotFoundError:
            continue
        out[n] = (st.st_size, st.st_mtime_ns, st.st_ino, stat.S_ISREG(st.st_mode))
    return out


def owned_set(folder: str, listing: dict | None = None):
    """``(run_id, foreign)`` of an existing folder: ``run_id`` of the set of outputs it
    holds (None if empty or not a set), ``foreign`` the sorted names no run wrote.

    A folder is a run's set only through its marker: a ``summary.json`` with a ``run_id``
    and the ``files`` of the set, and exactly those files in the folder, each a regular
    file.  Anything else (a user's file beside the set, a folder, a summary of some
    other program) makes every name not in the marker's list foreign."""
    listing = folder_listing(folder) if listing is None else listing
    if not listing:
        return None, []
    files = None
    if MARKER in listing and listing[MARKER][3]:
        try:
            with open(os.path.join(folder, MARKER), encoding="utf-8") as fh:
                s = json.load(fh)
            if isinstance(s, dict) and isinstance(s.get("run_id"), str) and s["run_id"] \
                    and isinstance(s.get("files"), list) and \
                    all(isinstance(f, str) for f in s["files"]) and MARKER in s["files"]:
                files, run_id = set(s["files"]), s["run_id"]
        except (OSError, ValueError, UnicodeDecodeError):
            files = None
    if files is None:
        return None, sorted(listing)
    foreign = sorted(n for n, v in listing.items() if n not in files or not v[3])
    return (run_id if not foreign else None), foreign


def _name_max(folder: str) -> int:
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError):
        return NAME_MAX


def check_output_folder(out, flag: str = "out") -> tuple[str, dict]:
    """Check, touching nothing, that ``out`` can take a set of outputs; ``(real path,
    listing)`` of it (`folder_listing`, {} if it does not exist yet).

    Refused (``ValueError`` naming ``flag``): an empty name, a file or device, a path
    under a file, a nearest existing parent that cannot be written, a name too long for
    the file system, and a folder holding anything but a previous set (`owned_set`),
    with the names of those files: nothing of a user's is ever replaced."""
    where = f"{flag} {out!r}" if out is not None else flag
    out = os.fspath(out) if out is not None else ""
    if not isinstance(out, str) or not out.strip():
        raise ValueError(f"{flag}: the output folder is empty: give a folder name")
    real = os.path.realpath(os.path.abspath(out))
    if os.path.exists(real) and not os.path.isdir(real):
        what = "a file" if os.path.isfile(real) else \
            "not a folder (a device or special file)"
        raise ValueError(f"{where}: the output folder is {what}; give a folder")
    up = os.path.dirname(real)
    while not os.path.exists(up):
        up = os.path.dirname(up)
    if not os.path.isdir(up):
        raise ValueError(f"{where}: the output folder lies under {up!r}, which is a file")
    if not os.access(up, os.W_OK | os.X_OK):
        raise ValueError(f"{where}: the output folder cannot be written: {up!r} is "
                         f"read-only for this user")
    limit = _name_max(up)
    long = [part for part in real.split(os.sep) if len(os.fsencode(part)) > limit]
    if long:
        raise ValueError(f"{where}: the name {long[0][:40]!r}... is "
                         f"{len(os.fsencode(long[0]))} bytes, over the file system's "
                         f"limit of {limit}")
    listing = folder_listing(real) if os.path.isdir(real) else {}
    _, foreign = owned_set(real, listing)
    if foreign:
        shown = ", ".join(repr(n) for n in foreign[:5])
        more = f" and {len(foreign) - 5} more" if len(foreign) > 5 else ""
        raise ValueError(f"{where}: the output folder holds {shown}{more}, which no run "
                         f"of this tool wrote (a run's folder holds exactly the files its "
                         f"summary.json lists); the set is replaced as a whole, so give a "
                         f"new or empty folder or a run's output folder: nothing was "
                         f"written or removed")
    return real, listing


class OutputFolder:
    """A folder of outputs written as one set.

    ``OutputFolder(out)`` checks that ``out`` can take a set (`check_output_folder`:
    a new or empty folder, or one holding exactly a previous set, nothing of anyone
    else's) and opens it: makes missing parents and the temporary folder
    ``.<name>.tmp-<pid>-<random>`` beside it (a shortened name with a hash of ``out``
    where that would pass the file system's name limit) and probes it for space.
    ``OutputFolder(out, open=False)`` only checks (nothing is created): `open` later,
    once every other check has passed.  Files are written to `path` (name) and `commit`
    checks them (none empty), gives every file one mode, flushes them to disk and swaps
    the temporary folder into place in one rename.  Of the folder it replaces, only the
    previous set's files are removed; if the folder changed during the run into anything
    but another run's whole set (a user's file put in, a file of the set edited), the
    swap is refused with ``OSError`` and nothing is replaced or removed.  `discard` (or
    an exception inside ``with``) removes the temporary folder and the parents `open`
    made; one left by a killed process is removed by the next `OutputFolder` of the same
    ``out``.
    """

    def __init__(self, out, *, open: bool = True, flag: str = "out"):
        self.given, self.flag = out, flag
        self.out, self.seen = check_output_folder(out, flag)
        self.tmp = None
        self.made = []                          # parents `open` created, outermost last
        if open:
            self.open()

    def open(self):
        """Make the parents and the temporary folder, probe for space; ValueError why
        not (nothing left behind)."""
        parent = os.path.dirname(self.out)
        try:
            up, missing = parent, []
            while not os.path.exists(up):
                missing.append(up)
                up = os.path.dirname(up)
            for d in reversed(missing):
                os.mkdir(d)
                self.made.insert(0, d)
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
            self.discard()
            raise ValueError(f"{self.flag} {self.given!r}: the output folder cannot be "
                             f"written: {e.strerror or e} ({parent})") from None
        os.chmod(self.tmp, folder_mode())       # mkdtemp makes 0700; as any other folder
        return self

    def _prefix(self):
        base = os.path.basename(self.out)
        prefix = f".{base}.tmp-"
        # pid (<= 7 digits), '-', 8 random characters and a '.old' of the swap
        room = _name_max(os.path.dirname(self.out)) - 24
        if len(os.fsencode(prefix)) <= room:
            return prefix
        tag = hashlib.sha256(os.fsencode(self.out)).hexdigest()[:12]
        keep = base
        while len(os.fsencode(f".{keep}~{tag}.tmp-")) > room:
            keep = keep[:-1]
        return f".{keep}~{tag}.tmp-"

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
        if self.tmp is None:
            raise ValueError(f"{self.flag}: the output folder is not open")
        if os.sep in name or not name.endswith(OUTPUT_SUFFIXES):
            raise ValueError(f"{name!r} is not an output file name (ends in "
                             f"{', '.join(OUTPUT_SUFFIXES)}, no folder)")
        return os.path.join(self.tmp, name)

    def replaceable(self):
        """None if the swap may replace what is at ``out`` now, else why not: the folder
        must hold what it held at the check, unchanged, or another run's whole set."""
        now = folder_listing(self.out)
        if now == self.seen:
            return None
        run_id, foreign = owned_set(self.out, now)
        if not now or (run_id is not None and not foreign and
                       run_id != _run_id_of(self.seen, self.out, now)):
            return None
        changed = sorted(set(now) ^ set(self.seen) |
                         {n for n in now if n in self.seen and now[n] != self.seen[n]})
        return (f"the output folder {self.given!r} changed during the run "
                f"({', '.join(repr(n) for n in changed[:5])}"
                f"{' and more' if len(changed) > 5 else ''}); nothing of it was replaced "
                f"or removed")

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
        why = self.replaceable()
        if why:
            raise OSError(errno.EBUSY, why)
        replace_folder(self.tmp, self.out)
        _fsync_dir(os.path.dirname(self.out))
        self.tmp, self.made = None, []
        return [os.path.join(self.out, n) for n in sorted(os.listdir(self.out))]

    def discard(self):
        if self.tmp:
            shutil.rmtree(self.tmp, ignore_errors=True)
            self.tmp = None
        for d in self.made:                     # innermost first; only if still empty
            try:
                os.rmdir(d)
            except OSError:
                break
        self.made = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.discard()
        return False


def _run_id_of(seen: dict, folder: str, now: dict):
    """The run id the folder had at the check (None if it held no set): a set whose
    marker is unchanged since then is the same set."""
    if MARKER in seen and MARKER in now and seen[MARKER] == now[MARKER]:
        return owned_set(folder, now)[0]
    return None


def replace_folder(new: str, target: str) -> None:
    """Put folder ``new`` at ``target`` in one step, replacing what was there as a whole.

    If ``target`` does not exist, a rename.  If it does, an atomic exchange of the two
    (Linux ``renameat2(RENAME_EXCHANGE)``) and the old set, now at ``new``, is removed;
    where that call does not exist, the old folder is renamed aside first (for an instant
    ``target`` is missing, but never mixed).  Concurrent writers of one target each put
    their whole set in place; the last one stays.  The folder swapped out is removed only
    if it is a set of outputs (`owned_set`): one that took a user's file at the last
    instant is put back and ``OSError`` raised.
    """
    for _ in range(100):
        try:
            os.rename(new, target)          # no target (or an empty one): done
            return
        except OSError as e:
            if e.errno not in (errno.EEXIST, errno.ENOTEMPTY):
                raise
        if _exchange(new, target):
            if not _remove_old_set(new):
                _exchange(new, target)      # something not of a set came in: put it back
                raise OSError(errno.EBUSY, f"{target} took files of no run during the "
                                           f"swap; nothing of it was removed")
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
        if not _remove_old_set(aside):
            raise OSError(errno.EBUSY, f"{target} took files of no run during the swap; "
                                       f"they are kept in {aside}")
        return
    raise OSError(errno.EBUSY, f"could not put {new} in place at {target}")


def _remove_old_set(folder: str) -> bool:
    """Remove ``folder`` (a replaced set, swapped out) if it is empty or a set of
    outputs, nothing else; True if removed."""
    run_id, foreign = owned_set(folder)
    if foreign:
        return False
    shutil.rmtree(folder, ignore_errors=True)
    return True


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
