"""The dashboard's results cache: one `.npz` per run, keyed by everything that fixes it.

The key is a SHA-256 over a JSON description of the run (scene name and geometry info,
every field of `Params`, ``t_end``, the snapshot interval, the backend), the scene's
initial particle arrays (so a change to a scene builder's switches changes the key even
if no parameter name changed) and a fingerprint of the engine's source files (so a fixed
or faster engine never serves an old answer).  The engine is deterministic, so an entry
is exactly what a fresh run would return.

Folder: ``$MPS_CACHE_DIR`` or ``app/cache/`` (git-ignored).  Entries are written by
`mps.output.result.Result.save` (temporary file + rename), so readers never see half a file.

Nothing in the folder is trusted (a lecturer may copy, truncate or edit files):

* every entry carries its key, its description and a digest (`entry_digest`: SHA-256 of
  every array's name, dtype, shape and bytes and of the metadata, the ensemble statistics
  included) in ``meta['cache_entry']``; a read checks all three against what was asked
  for and what the file holds, checks every array the dashboard draws (there, of the
  right shape and dtype, finite, particle kinds among the known codes) and recomputes an
  ensemble's statistics from its members (`check_entry`).  An entry that fails (or cannot be read at all) is moved aside into
  ``rejected/`` with a line in the log (`logging`, logger ``app.cache``), never served and
  never fatal: the run is computed again; so is an entry whose drawing fails
  (`ResultCache.shown`);
* ``rates.json`` (the measured speed behind the run-time estimate) keeps only finite rates
  in `RATE_RANGE`; a bad file or value is ignored and the file rewritten;
* a lock whose holder is gone, or that is older than 3 x the run's own estimate, is broken.

Several dashboard sessions (one kernel process each) asking for the same run at once
share one computation: the first takes an exclusive lock on ``<key>.lock`` (and writes
its pid, start time and estimate into it) and writes its progress to
``<key>.progress.json``; the others wait for the entry and show that progress.
"""
from __future__ import annotations

import errno
import fcntl
import hashlib
import json
import logging
import math
import os
import time
import uuid
from dataclasses import replace
from pathlib import Path

import numpy as np

from mps.errors import Cancelled
from mps.output.atomic import file_mode, write_atomic
from mps.output.result import Result

log = logging.getLogger("app.cache")

HERE = Path(__file__).resolve().parent
DEFAULT_DIR = HERE / "cache"
ENGINE_DIR = HERE.parent / "mps"
#: 2: entries carry their key and description; 3: and their digest (older entries are not
#: looked up)
KEY_VERSION = 3
#: seconds per particle-step a measured rate may have: the numba path runs ~1e-6 s on the
#: development machine and the numpy path ~1e-5 s; three decades either side
RATE_RANGE = (1e-9, 1e-2)
#: the longest run time an estimate states [s] (the paper's scene is ~15 s)
ESTIMATE_MAX_S = 6 * 3600.0
#: a lock is broken when older than STALE_FACTOR x the run's estimate, and never before
#: `ResultCache.min_stale_s` (a loaded machine runs slower than any estimate)
STALE_FACTOR = 3.0
MIN_STALE_S = 120.0
#: the arrays an entry must have for the dashboard to draw it
REQUIRED = {"extra": ("q_t", "q_sections", "q_count", "q_count_smooth", "q_velocity_smooth"),
            "snapshots": ("t", "pos", "kind"), "static": ("group",)}

class BadEntry(ValueError):
    """A cache entry that must not be served (the reason is the message)."""


def cache_dir() -> Path:
    d = os.environ.get("MPS_CACHE_DIR")
    return Path(d) if d else DEFAULT_DIR


def engine_fingerprint() -> str:
    """The engine's source hash (`mps.output.provenance.engine_hash`: every engine file,
    not the command line, the plots or the course): a changed engine misses the cache."""
    from mps.output.provenance import engine_hash
    return engine_hash()


def describe(scene, t_end: float, snapshot_interval: float, backend: str,
             ensemble: dict | None = None, view: str | None = None) -> dict:
    """The JSON-able description of a run that the key is computed from; ``ensemble``
    (count, seed, jitter of an ensemble of that scene, `mps.ensemble`) when it is one;
    ``view``: what else a face's entries depend on (the web build: its bundle format and
    engine hash, `app.web.explore.engine_hash`; the dashboard: None)."""
    d = dict(version=KEY_VERSION, scene=scene.name, info=scene.info,
             params=scene.params.to_dict(), counts=scene.counts(), t_end=float(t_end),
             snapshot_interval=float(snapshot_interval), backend=backend,
             engine=engine_fingerprint())
    if ensemble is not None:
        d["ensemble"] = dict(ensemble)
    if view is not None:
        d["view"] = str(view)
    return d


def run_key(scene, t_end: float, snapshot_interval: float, backend: str,
            ensemble: dict | None = None, view: str | None = None) -> str:
    h = hashlib.sha256()
    h.update(_canonical(describe(scene, t_end, snapshot_interval, backend,
                                 ensemble, view)).encode())
    for a in (scene.pos, scene.vel, scene.kind, scene.group):
        a = np.ascontiguousarray(a)
        h.update(str((a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())
    return h.hexdigest()[:32]


def _canonical(d) -> str:
    return json.dumps(d, sort_keys=True, default=_jsonable)


def _jsonable(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, (np.ndarray, tuple)):
        return list(o)
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")


def _write_json(path: Path, data) -> None:
    write_atomic(path, lambda fh: json.dump(data, fh, default=_jsonable), text=True,
                 suffix=".json")


def record_key(description: dict) -> str:
    """The key of a run record (a member's JSON record, `mps.ensemble.member.run_member`):
    SHA-256 (32 hex digits) of its description (e.g. the member's run spec and the engine
    hash)."""
    return hashlib.sha256(_canonical(description).encode()).hexdigest()[:32]


def record_digest(record: dict) -> str:
    """SHA-256 of a record's canonical JSON: what a stored record carries, so an edited
    number is seen."""
    return hashlib.sha256(_canonical(record).encode()).hexdigest()


def _check_tag(tag, key: str, description: dict | None) -> dict:
    """An entry's ``cache_entry`` tag, or `BadEntry`: it names ``key`` and, if given,
    ``description`` (a `Result` entry and a record entry alike)."""
    if not isinstance(tag, dict):
        raise BadEntry("it carries no key (not written by this cache)")
    if tag.get("key") != key:
        raise BadEntry(f"it was stored under key {tag.get('key')!r} (copied or renamed)")
    if description is not None and \
            _canonical(tag.get("description")) != _canonical(description):
        raise BadEntry("its parameters are not the ones asked for")
    return tag


def check_record(data, key: str, description: dict | None = None) -> dict:
    """The record of a stored record entry, or `BadEntry`: it must carry ``key``, the
    ``description`` asked for, a digest that matches, and a status of 'ok' or 'unstable'
    (a finished run: the engine is deterministic; anything else is run again)."""
    tag = _check_tag(data.get("cache_entry") if isinstance(data, dict) else None, key,
                     description)
    record = data.get("record")
    if not isinstance(record, dict) or tag.get("digest") != record_digest(record):
        raise BadEntry("its record does not match its digest (edited or replaced)")
    if record.get("status") not in ("ok", "unstable"):
        raise BadEntry(f"its status is {record.get('status')!r}, not a finished run")
    return record


def check_entry(result: Result, key: str, description: dict | None = None) -> None:
    """Raise `BadEntry` unless ``result`` is a finished run stored under ``key`` (and of
    ``description``, if given) with every array of `REQUIRED`, shapes consistent and
    hydrograph values finite."""
    meta = result.meta if isinstance(result.meta, dict) else {}
    tag = _check_tag(meta.get("cache_entry"), key, description)
    if meta.get("status") != "ok":
        raise BadEntry(f"its status is {meta.get('status')!r}, not 'ok'")
    if not isinstance(tag.get("digest"), str):
        raise BadEntry("it carries no digest of its arrays (not written by this cache)")
    if tag["digest"] != entry_digest(result):
        raise BadEntry("its arrays or statistics do not match its digest (edited or "
                       "replaced)")
    parts = {"extra": result.extra, "snapshots": result.snapshots, "static": result.static}
    for part, names in REQUIRED.items():
        for name in names:
            if name not in parts[part]:
                raise BadEntry(f"the array {part}/{name} is missing")
    ex, snap = result.extra, result.snapshots
    n_sec, n_t = np.shape(ex["q_sections"])[:1], np.shape(ex["q_t"])
    if len(n_sec) != 1 or len(n_t) != 1 or n_t[0] == 0:
        raise BadEntry("q_sections or q_t is not a non-empty list")
    for name in ("q_count", "q_count_smooth", "q_velocity_smooth"):
        a = np.asarray(ex[name])
        if a.shape != (n_sec[0], n_t[0]):
            raise BadEntry(f"{name} has shape {a.shape}, not {(n_sec[0], n_t[0])}")
    for name in ("q_t", "q_sections", "q_count", "q_count_smooth", "q_velocity_smooth"):
        a = np.asarray(ex[name])
        if a.dtype.kind not in "fiu" or not np.all(np.isfinite(a)):
            raise BadEntry(f"{name} holds non-numbers")
    n_frames = len(np.asarray(snap["t"]))
    if n_frames == 0 or len(snap["pos"]) != n_frames or len(snap["kind"]) != n_frames:
        raise BadEntry("the snapshots' t, pos and kind differ in length")
    if np.shape(snap["pos"])[1:2] != np.shape(result.static["group"])[:1]:
        raise BadEntry("the snapshots and the particle groups differ in particle count")
    _check_snapshots(snap, result.static, n_frames)
    if "ensemble" in meta or (description or {}).get("ensemble") is not None:
        _check_ensemble(meta.get("ensemble"), ex, n_sec[0], n_t[0])


def entry_digest(result: Result) -> str:
    """SHA-256 over every array of ``result`` (part, name, dtype, shape, bytes, in name
    order) and its metadata as JSON (sorted keys, ``cache_entry`` left out): what an entry
    stores, so that a swapped, replaced or edited array or statistic is seen."""
    h = hashlib.sha256()
    meta = {k: v for k, v in (result.meta or {}).items() if k != "cache_entry"}
    h.update(_canonical(json.loads(json.dumps(meta, default=_jsonable))).encode())
    for part, arrays in (("series", result.series), ("snap", result.snapshots),
                         ("static", result.static), ("extra", result.extra)):
        for name in sorted(arrays):
            a = np.ascontiguousarray(np.asarray(arrays[name]))
            h.update(f"\0{part}/{name}\0{a.dtype.str}\0{a.shape}\0".encode())
            h.update(a.tobytes())
    return h.hexdigest()


def _check_snapshots(snap, static, n_frames: int) -> None:
    """The frames the animation draws: t finite and increasing, pos (F, N, 2) finite
    floats, kind (F, N) integers among the known codes, group (N,) integers."""
    from mps.physics.kinds import KIND_NAMES
    t, pos, kind = (np.asarray(snap[k]) for k in ("t", "pos", "kind"))
    group = np.asarray(static["group"])
    if t.dtype.kind not in "fiu" or t.ndim != 1 or not np.all(np.isfinite(t)) or \
            np.any(np.diff(t) < 0):
        raise BadEntry("the snapshot times are not finite increasing numbers")
    if pos.dtype.kind != "f" or pos.ndim != 3 or pos.shape[2] != 2 or \
            not np.all(np.isfinite(pos)):
        raise BadEntry(f"the snapshot positions are not finite (frames, particles, 2) "
                       f"numbers (dtype {pos.dtype}, shape {pos.shape})")
    if kind.dtype.kind not in "iu" or kind.shape != pos.shape[:2]:
        raise BadEntry(f"the particle kinds are not integers of shape {pos.shape[:2]}")
    bad = np.setdiff1d(np.unique(kind), list(KIND_NAMES))
    if bad.size:
        raise BadEntry(f"the particle kinds hold {bad[:3].tolist()}, not a known kind "
                       f"({sorted(KIND_NAMES)})")
    if group.dtype.kind not in "iu" or group.ndim != 1:
        raise BadEntry("the particle groups are not integers, one per particle")
    for name in ("vel", "p"):
        if name in snap:
            a = np.asarray(snap[name])
            if a.dtype.kind != "f" or a.shape[:2] != pos.shape[:2] or \
                    not np.all(np.isfinite(a)):
                raise BadEntry(f"the snapshot array {name} is not finite numbers of the "
                               f"frames' shape")


def _check_ensemble(ens, ex, n_sec: int, n_t: int) -> None:
    """An ensemble entry: its statistics block (`mps.ensemble.ensemble_stats`) and the
    finished members' hydrographs ``ensemble_q`` (members x sections x windows) agree."""
    if not isinstance(ens, dict) or not isinstance(ens.get("members"), list) or \
            ens.get("count") != len(ens["members"]):
        raise BadEntry("its ensemble block is missing or does not list its members")
    if not all(isinstance(m, dict) for m in ens["members"]):
        raise BadEntry("its ensemble block lists a member that is not a record")
    finished = sum(m.get("status") == "ok" for m in ens["members"])
    if ens.get("finished") != finished:
        raise BadEntry("its ensemble block miscounts its finished members")
    from mps.ensemble.member import PEAK_KEYS
    from mps.ensemble.stats import summarise
    for m in ens["members"]:
        if m.get("status") == "ok" and not all(
                m.get(k) is None or (isinstance(m.get(k), (int, float)) and
                                     not isinstance(m.get(k), bool) and math.isfinite(m[k]))
                for k in PEAK_KEYS):
            raise BadEntry(f"member {m.get('index')!r} finished with peaks that are not "
                           f"finite numbers")
    try:
        again = summarise(ens["members"])
    except Exception as e:
        raise BadEntry(f"its members' statistics cannot be recomputed ({e})") from None
    for k, d in again.items():
        stored = ens.get(k)
        if not isinstance(stored, dict) or any(not _same(stored.get(f), v)
                                               for f, v in d.items()):
            raise BadEntry(f"its {k} statistics are not those of its members "
                           f"(stored {stored!r}, recomputed {d!r})")
    if finished:
        for name in ("ensemble_q", "ensemble_t"):
            if name not in ex:
                raise BadEntry(f"the array extra/{name} is missing")
        q, t = np.asarray(ex["ensemble_q"]), np.asarray(ex["ensemble_t"])
        if q.shape != (finished, n_sec, n_t) or t.shape != (n_t,):
            raise BadEntry(f"ensemble_q has shape {q.shape}, not {(finished, n_sec, n_t)}")
        if q.dtype.kind not in "fiu" or not np.all(np.isfinite(q)) or \
                not np.all(np.isfinite(t)):
            raise BadEntry("ensemble_q or ensemble_t holds non-numbers")


def _same(a, b) -> bool:
    """Two JSON numbers (or Nones) equal to round-off (1e-12 relative)."""
    if a is None or b is None:
        return a is None and b is None
    if isinstance(a, bool) or isinstance(b, bool) or \
            not isinstance(a, (int, float)) or not isinstance(b, (int, float)):
        return False
    if not (math.isfinite(a) and math.isfinite(b)):
        return False
    return abs(a - b) <= 1e-12 * max(1.0, abs(a), abs(b))


def clean_rates(data) -> dict:
    """The valid part of a ``rates.json``: names to finite rates in `RATE_RANGE`."""
    if not isinstance(data, dict):
        return {}
    lo, hi = RATE_RANGE
    return {k: float(v) for k, v in data.items()
            if isinstance(k, str) and isinstance(v, (int, float)) and not isinstance(v, bool)
            and math.isfinite(v) and lo <= v <= hi}


def clip_seconds(s) -> float:
    """An estimated or remaining time made sane: NaN/inf/negative -> 0, at most
    `ESTIMATE_MAX_S`."""
    try:
        s = float(s)
    except (TypeError, ValueError):
        return 0.0
    if math.isnan(s) or s < 0:
        return 0.0
    return min(s, ESTIMATE_MAX_S)


def _pid_alive(pid) -> bool:
    if not isinstance(pid, int) or isinstance(pid, bool) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:          # somebody else's process: it exists
        return True
    return True


class ResultCache:
    """Results on disk under ``folder`` (default `cache_dir()`).

    ``min_stale_s``: a held lock is never judged stale younger than this (tests lower it).
    """

    def __init__(self, folder=None, min_stale_s: float = MIN_STALE_S):
        self.folder = Path(folder) if folder is not None else cache_dir()
        self.min_stale_s = float(min_stale_s)
        #: key -> (mtime_ns, size) of the entry last checked good (saves a reload)
        self._checked = {}

    def path(self, key: str) -> Path:
        return self.folder / f"{key}.npz"

    def record_path(self, key: str) -> Path:
        return self.folder / f"{key}.record.json"

    def has(self, key: str, description: dict | None = None) -> bool:
        """Whether a good entry for ``key`` is there (a bad one is moved aside)."""
        p = self.path(key)
        try:
            st = p.stat()
        except OSError:
            return False
        if self._checked.get(key) == (st.st_mtime_ns, st.st_size, _digest(description)):
            return True
        return self.get(key, description) is not None

    def get(self, key: str, description: dict | None = None):
        """The cached `Result`, or None.  An entry that cannot be read or fails
        `check_entry` is moved aside (`reject`) and None returned."""
        p = self.path(key)
        try:
            st = p.stat()
        except OSError:
            return None
        try:
            if not p.is_file():
                raise BadEntry("it is not a regular file")
            result = Result.load(p)
            check_entry(result, key, description)
        except BadEntry as e:
            self.reject(key, str(e))
            return None
        except Exception as e:     # unreadable: truncated, garbage, empty, wrong layout
            self.reject(key, f"it cannot be read ({type(e).__name__}: {e})")
            return None
        self._checked[key] = (st.st_mtime_ns, st.st_size, _digest(description))
        return result

    def reject(self, key: str, why: str) -> Path | None:
        """Move entry ``key`` (and its description) into ``rejected/``; log why."""
        self._checked.pop(key, None)
        aside = self.folder / "rejected"
        stamp = time.strftime("%Y%m%dT%H%M%S") + f"-{uuid.uuid4().hex[:6]}"
        moved = None
        try:
            aside.mkdir(parents=True, exist_ok=True)
            for p in (self.path(key), self.folder / f"{key}.json", self.record_path(key)):
                if p.exists() or p.is_symlink():
                    dest = aside / f"{p.stem}.{stamp}{p.suffix}"
                    os.replace(p, dest)
                    moved = moved or dest
        except OSError as e:
            log.warning("cache entry %s is bad (%s) and could not be moved aside: %s",
                        key, why, e)
            return None
        log.warning("cache entry %s moved aside to %s: %s", key, moved, why)
        return moved

    def put(self, key: str, result: Result, description: dict | None = None) -> Path:
        self.folder.mkdir(parents=True, exist_ok=True)
        if description is not None:
            _write_json(self.folder / f"{key}.json", description)
        tagged = replace(result, meta={**result.meta, "cache_entry": dict(
            key=key, description=json.loads(_canonical(description)),
            digest=entry_digest(result))})
        return Path(tagged.save(self.path(key)))

    # --- run records (JSON): an ensemble member's peaks and hydrograph ---------------
    def get_record(self, key: str, description: dict | None = None):
        """The stored record of ``key`` (`put_record`), or None; one that cannot be read
        or fails `check_record` is moved aside (`reject`) and None returned."""
        p = self.record_path(key)
        if not (p.exists() or p.is_symlink()):
            return None
        try:
            if not p.is_file():
                raise BadEntry("it is not a regular file")
            return check_record(json.loads(p.read_text()), key, description)
        except BadEntry as e:
            self.reject(key, str(e))
        except Exception as e:     # unreadable: truncated, garbage, not JSON
            self.reject(key, f"it cannot be read ({type(e).__name__}: {e})")
        return None

    def put_record(self, key: str, record: dict, description: dict | None = None) -> Path:
        """Store a finished run's record (JSON) under ``key`` with its description and
        digest (`check_record` reads them back)."""
        record = json.loads(_canonical(record))
        entry = dict(cache_entry=dict(key=key, description=json.loads(_canonical(description)),
                                      digest=record_digest(record)), record=record)
        return Path(write_atomic(self.record_path(key), json.dumps(entry), text=True,
                                 suffix=".json", mode=file_mode()))

    def shown(self, result, draw):
        """``draw()`` (a view of ``result``); if it raises, the cache entry ``result``
        came from is moved aside (the next ask computes the run again) and the error
        raised on.  A result that is not an entry of this cache is only drawn."""
        try:
            return draw()
        except Exception as e:
            tag = result.meta.get("cache_entry") if isinstance(result.meta, dict) else None
            key = tag.get("key") if isinstance(tag, dict) else None
            if isinstance(key, str) and self.path(key).exists():
                self.reject(key, f"drawing it failed ({type(e).__name__}: {e})")
            raise

    def entries(self):
        """Descriptions of the cached runs: list of (key, description dict or None)."""
        if not self.folder.is_dir():
            return []
        out = []
        for p in sorted(self.folder.glob("*.npz")):
            meta = self.folder / f"{p.stem}.json"
            try:
                d = json.loads(meta.read_text()) if meta.is_file() else None
            except (OSError, ValueError):
                d = None
            out.append((p.stem, d if isinstance(d, dict) else None))
        return out

    # --- measured speed, for the dashboard's run-time estimate ---------------------
    def rates(self) -> dict:
        """Measured seconds per particle-step by name; a bad file or value is dropped
        (and the file rewritten with what is good)."""
        path = self.folder / "rates.json"
        try:
            text = path.read_text()
        except OSError:
            return {}
        try:
            data = json.loads(text)
        except ValueError:
            data = None
        good = clean_rates(data)
        if not isinstance(data, dict) or len(good) != len(data):
            log.warning("%s held bad rates (%.80r); kept %s and rewrote it", path, text, good)
            try:
                _write_json(path, good)
            except OSError as e:
                log.warning("could not rewrite %s: %s", path, e)
        return good

    def record_rate(self, name: str, seconds_per_particle_step: float) -> None:
        """Store a measured rate (one outside `RATE_RANGE` is not stored)."""
        r = clean_rates({name: seconds_per_particle_step})
        if not r:
            log.warning("rate %r for %s is outside %s s per particle-step; not stored",
                        seconds_per_particle_step, name, RATE_RANGE)
            return
        self.folder.mkdir(parents=True, exist_ok=True)
        _write_json(self.folder / "rates.json", {**self.rates(), **r})

    # --- one computation per key across processes ---------------------------------
    def _lock_state(self, lock_path: Path):
        """(inode, owner dict or None, age of the lock file [s]) of a held lock."""
        try:
            st = lock_path.stat()
            text = lock_path.read_text()
        except OSError:
            return None, None, 0.0
        try:
            owner = json.loads(text) if text.strip() else None
        except ValueError:
            owner = None
        return st.st_ino, owner if isinstance(owner, dict) else None, \
            time.time() - st.st_mtime

    def stale_reason(self, owner, age: float) -> str | None:
        """Why a held lock is stale, or None: its process is gone, or it is older than
        `STALE_FACTOR` x its run's estimate (and `min_stale_s`)."""
        if owner is None:        # held, and nothing written: judge by the file's age
            return f"it names no holder and is {age:.0f} s old" \
                if age > max(self.min_stale_s, 10 * MIN_STALE_S) else None
        if owner.get("host") == os.uname().nodename and not _pid_alive(owner.get("pid")):
            return f"its process {owner.get('pid')!r} is gone"
        started = owner.get("started")
        est = clip_seconds(owner.get("estimate_s"))
        if isinstance(started, (int, float)) and math.isfinite(started):
            held = time.time() - started
            limit = max(self.min_stale_s, STALE_FACTOR * est)
            if held > limit:
                return (f"it has been held {held:.0f} s, more than {STALE_FACTOR:g} x the "
                        f"run's estimate of {est:.0f} s")
        return None

    def _break(self, key: str, lock_path: Path, inode, why: str) -> None:
        """Unlink a stale lock file (if it is still the one judged stale): the next
        attempt locks a fresh file; the stuck holder keeps its lock on the old one."""
        with open(self.folder / f"{key}.break", "a") as guard:
            fcntl.flock(guard, fcntl.LOCK_EX)
            try:
                if lock_path.stat().st_ino == inode:
                    lock_path.unlink()
                    log.warning("lock of cache entry %s broken: %s", key, why)
            except OSError:
                pass
            finally:
                fcntl.flock(guard, fcntl.LOCK_UN)

    def get_or_compute(self, key, compute, *, description=None, progress=None, cancel=None,
                       poll=0.25, estimate_s=None):
        """``(result, how)`` with ``how`` one of 'cache', 'computed', 'shared'.

        ``compute(progress, cancel)`` must return a `Result` (or raise).  While another
        process holds this key's lock, wait for its entry, passing its progress
        (``progress(t, t_end, step, wall)``) on; ``cancel()`` true stops the wait with
        `mps.errors.Cancelled` (the other computation goes on).  A lock that is stale
        (`stale_reason`; ``estimate_s`` is this run's expected time) is broken and the
        run computed here.  Only results whose status is 'ok' are stored.
        """
        hit = self.get(key, description)
        if hit is not None:
            return hit, "cache"
        self.folder.mkdir(parents=True, exist_ok=True)
        lock_path = self.folder / f"{key}.lock"
        prog_path = self.folder / f"{key}.progress.json"
        waited = False
        while True:
            fh = open(lock_path, "a+")
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as e:
                fh.close()
                if e.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                    raise
                waited = True
                if cancel is not None and cancel():
                    raise Cancelled("stopped waiting for the shared run")
                inode, owner, age = self._lock_state(lock_path)
                why = self.stale_reason(owner, age) if inode is not None else None
                if why is not None:
                    self._break(key, lock_path, inode, why)
                    continue
                if progress is not None:
                    p = _read_progress(prog_path, owner)
                    if p is not None:
                        progress(*p)
                time.sleep(poll)
                hit = self.get(key, description)
                if hit is not None:
                    return hit, "shared"
                continue
            # the file may have been removed or broken between open and flock
            try:
                same = os.fstat(fh.fileno()).st_ino == lock_path.stat().st_ino
            except OSError:
                same = False
            if not same:
                fcntl.flock(fh, fcntl.LOCK_UN)
                fh.close()
                continue
            finally_token = uuid.uuid4().hex
            try:
                fh.seek(0)
                fh.truncate()
                fh.write(json.dumps(dict(pid=os.getpid(), host=os.uname().nodename,
                                         started=time.time(), token=finally_token,
                                         estimate_s=clip_seconds(estimate_s or 0.0))))
                fh.flush()
                hit = self.get(key, description)          # finished while we took the lock
                if hit is not None:
                    return hit, "shared" if waited else "cache"

                def report(t, t_end, step, wall):
                    try:
                        _write_json(prog_path, dict(t=t, t_end=t_end, step=step, wall=wall,
                                                    token=finally_token))
                    except OSError:
                        pass
                    if progress is not None:
                        progress(t, t_end, step, wall)

                result = compute(report, cancel)
                if result.ok:
                    self.put(key, result, description)
                return result, "computed"
            finally:
                _remove_own(prog_path, finally_token)
                _remove_own(lock_path, finally_token, inode=os.fstat(fh.fileno()).st_ino)
                fcntl.flock(fh, fcntl.LOCK_UN)
                fh.close()


def _digest(description) -> str | None:
    return None if description is None else hashlib.sha256(
        _canonical(description).encode()).hexdigest()


def _read_progress(prog_path: Path, owner):
    """(t, t_end, step, wall) from the holder's progress file if it is sane, else None."""
    try:
        p = json.loads(prog_path.read_text())
        if owner is not None and p.get("token") != owner.get("token"):
            return None
        t, t_end, step, wall = (float(p["t"]), float(p["t_end"]), int(p["step"]),
                                float(p["wall"]))
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    if not all(math.isfinite(x) for x in (t, t_end, wall)) or t_end <= 0 or wall < 0:
        return None
    return min(max(t, 0.0), t_end), t_end, max(step, 0), wall


def _remove_own(path: Path, token: str, inode=None) -> None:
    """Remove ``path`` if it is still ours: the progress file with our token, the lock file
    with our inode (a lock that was broken and re-made belongs to someone else)."""
    try:
        if inode is not None:
            if path.stat().st_ino == inode:
                path.unlink()
            return
        if json.loads(path.read_text()).get("token") == token:
            path.unlink()
    except (OSError, ValueError, AttributeError):
        pass
