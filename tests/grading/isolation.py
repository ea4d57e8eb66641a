"""The grader's side of running student code in another process (see worker.py).

- `Launcher`: starts each child as a fresh interpreter (spawned, never forked from a
  process holding the grader) in an empty working folder with a copy of the student's
  files (`copy_submission`); `classify_refusal` names what a refused attempt was after.
- `Worker`: one child process per student folder and exercise; `call` sends the inputs and
  returns the outputs, or raises `Stopped` with a verdict (``timeout``, ``crashed``,
  ``uses-engine``, ``forbidden``) when the exercise's time is up or the child died or
  broke a rule.  The wall-clock budget is per exercise: every call of that exercise's
  functions (and the child's start and the module's import) spends from it.
- `scan_folder`: the static half of engine detection, every spelling of importing the
  engine that can be read from the source (``import mps``, ``from mps... import``,
  ``__import__("mps")``, ``importlib.import_module("mps...")``), followed through the
  student's own modules that an exercise imports.  What only happens at run time (a name
  built from pieces, ``exec``) is caught by the worker's hooks.
"""
from __future__ import annotations

import ast
import io
import json
import os
import pickle
import select
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
WORKER = Path(__file__).resolve().with_name("worker.py")
FORBIDDEN_TOP = ("mps", "app", "tests")        # the same set as worker.FORBIDDEN_TOP
DEFAULT_TIMEOUT = 10.0       # s of wall-clock time per exercise
DEFAULT_MEMORY_MB = 1024     # address space of the child (numpy itself takes ~150 MB)
OUTPUT_MB = 8                # what the child may print (stdout + stderr files each)
STARTUP_GUARD = 120.0        # s for python + numpy to start in the child (hang guard)
MAX_ANSWER = 256 * 1024 * 1024   # bytes: a larger answer is not read


class Stopped(Exception):
    """The exercise is over for this student: ``status`` and a message naming the reason."""

    def __init__(self, status, message):
        super().__init__(message)
        self.status, self.message = status, message


class Opaque:
    """A returned value that is neither a number, an array nor a tuple/list of them."""

    def __init__(self, type_name, text):
        self.type_name, self.text = type_name, text

    def __repr__(self):
        return self.text


def _signal_name(num):
    try:
        return signal.Signals(num).name
    except ValueError:
        return f"signal {num}"


class Launcher:
    """Starts the process of each exercise: ``python -I -S -c <worker.py's text>`` in a
    fresh working folder holding a copy of the student's files only (see worker.py).  The
    interpreter is the real one behind ``sys.executable`` (a virtual environment's link
    would name the checkout it lives in), numpy is found through ``numpy_site``."""

    def __init__(self):
        self.source = WORKER.read_text()
        self.python = os.path.realpath(sys.executable)
        self.numpy_site = os.path.dirname(os.path.dirname(os.path.realpath(np.__file__)))
        self.env = {"PATH": "/usr/bin:/bin", "OPENBLAS_NUM_THREADS": "1",
                    "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
                    "PYTHONDONTWRITEBYTECODE": "1", "LANG": "C.UTF-8"}

    def spawn(self, work: Path, stdin, result_fd, out, err):
        env = dict(self.env, HOME=str(work), TMPDIR=str(work))
        return subprocess.Popen([self.python, "-I", "-S", "-c", self.source], cwd=work,
                                env=env, stdin=stdin, stdout=out, stderr=err,
                                pass_fds=(result_fd,), start_new_session=True)

    def close(self):
        pass


def copy_submission(folder: Path, work: Path):
    """The student's files (regular files and sub-folders; no links, no ``__pycache__``)
    copied into ``work``: the only folder the student's code sees."""
    def ignore(d, names):
        return [n for n in names if n == "__pycache__" or os.path.islink(os.path.join(d, n))]
    shutil.copytree(folder, work, ignore=ignore, symlinks=False)
    return work


def classify_refusal(status, message, path):
    """A refused file operation named for the teacher: an attempt on the engine's own
    files is ``uses-engine``, on the grader's ``forbidden`` with the file named."""
    if not path:
        return status, message
    p = Path(path)
    for top, what in (("mps", "the engine's file"), ("tests", "the grader's file"),
                      ("lessons", "the course's file")):
        base = ROOT / top
        if p == base or base in p.parents:
            rel = p.relative_to(ROOT)
            if top == "mps":
                return "uses-engine", f"tries to read {what} {rel}"
            return "forbidden", f"{message.split(',')[0].replace(str(p), str(rel))} " \
                                f"({what}): only its own files, Python and numpy may be read"
    return status, message + ": only its own files, Python and numpy may be read" \
        if "outside its folder" in message and \
        message.startswith(("opens", "lists", "runs", "reads the link")) \
        else message


class Worker:
    def __init__(self, folder: Path, module: str, *, budget: float, memory_mb: int,
                 launcher: Launcher):
        self.folder, self.module = Path(folder).resolve(), module
        self.budget, self.memory_mb = float(budget), int(memory_mb)
        self.launcher = launcher
        self.left = self.budget
        self.scratch = tempfile.TemporaryDirectory(prefix="grade-")
        self.work = Path(self.scratch.name) / "work"
        self.proc = None
        self.code = None         # how the child ended, once it has
        self.changed = []        # input arrays (position or name) the last call changed
        self.nan_where = ""      # where the last call's first nan/inf appeared, if known
        self._describe = None

    @property
    def pid(self):
        return None if self.proc is None else self.proc.pid

    # -- process
    def _start(self):
        copy_submission(self.folder, self.work)
        req_r, self._req_w = os.pipe()
        self._res_r, res_w = os.pipe()
        s = Path(self.scratch.name)
        self._out = open(s / "stdout.txt", "wb")
        self._err = open(s / "stderr.txt", "wb")
        try:
            self.proc = self.launcher.spawn(self.work, req_r, res_w, self._out, self._err)
        finally:
            os.close(req_r)
            os.close(res_w)
        job = {"module": self.module, "result_fd": res_w, "memory_mb": self.memory_mb,
               "output_mb": OUTPUT_MB, "cpu_s": int(self.budget) + 10,
               "numpy_site": self.launcher.numpy_site}
        data = pickle.dumps(job, protocol=pickle.HIGHEST_PROTOCOL)
        # the start is not the student's time: wait for "ready" apart (hang guard)
        t0, self.left = time.monotonic(), STARTUP_GUARD
        try:
            self._write(struct.pack("<Q", len(data)) + data, t0)
            header, _ = self._read_message(t0)
        except (Stopped, EOFError, BrokenPipeError):
            header = {}
        finally:
            self.left = self.budget
        if not header.get("ready"):
            self._kill()
            raise Stopped("crashed", "the process for your code did not start (grader error)")

    def _exit_code(self, timeout):
        try:
            code = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None
        return code

    def _alive(self):
        return self.proc is not None and self.code is None and self.proc.poll() is None

    def close(self):
        if self.proc is not None:
            for fd in (self._req_w, self._res_r):
                try:
                    os.close(fd)
                except OSError:
                    pass
            if self.code is None:
                # closing the request pipe ends a healthy child; a stuck one is killed
                self.code = self._exit_code(2.0)
                if self.code is None:
                    self._kill()
            self._out.close()
            self._err.close()
            self.proc = None
        self.scratch.cleanup()

    def _kill(self):
        if self.proc is None or self.code is not None:
            return
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        self.code = self._exit_code(10.0)   # hang guard

    # -- one call
    def call(self, function, args, kwargs, describe):
        """('value', v) or ('error', header dict); raises Stopped."""
        if self.left <= 0:
            raise Stopped("timeout", self._timeout_text(describe))
        self._describe = None
        if self.proc is None:
            self._start()
        self._describe = describe
        t0 = time.monotonic()
        try:
            data = pickle.dumps({"function": function, "args": args, "kwargs": kwargs},
                                protocol=pickle.HIGHEST_PROTOCOL)
            try:
                self._write(struct.pack("<Q", len(data)) + data, t0)
                header, arrays = self._read_message(t0)
            except (BrokenPipeError, EOFError):
                raise Stopped("crashed", self._death_text(describe)) from None
        finally:
            self.left -= time.monotonic() - t0
        if "verdict" in header:
            self._kill()
            where = str(header.get("where") or "")[:200]
            status = header["verdict"]    # only the worker's own verdicts are believed
            status = status if status in ("uses-engine", "forbidden", "crashed") else "crashed"
            path = header.get("path")
            status, message = classify_refusal(status, str(header.get('message', ''))[:500],
                                               path if isinstance(path, str) else None)
            raise Stopped(status, message + (f" ({where})" if where else ""))
        if "value" in header:
            self.changed = [c for c in header.get("changed", []) if isinstance(c, (int, str))]
            self.nan_where = str(header.get("nan_where") or "")[:300]
            return "value", _decode(header["value"], arrays)
        return "error", header

    def _remaining(self, t0):
        return self.left - (time.monotonic() - t0)

    def _write(self, data, t0):
        view = memoryview(data)
        while view:
            rem = self._remaining(t0)
            if rem <= 0:
                self._kill()
                raise Stopped("timeout", self._timeout_text(self._describe))
            _, w, _ = select.select([], [self._req_w], [], rem)
            if w:
                view = view[os.write(self._req_w, view[:1 << 16]):]

    def _read_exact(self, n, t0):
        chunks, got = [], 0
        while got < n:
            rem = self._remaining(t0)
            if rem <= 0:
                self._timeout_kill()
                raise Stopped("timeout", self._timeout_text(self._describe))
            r, _, _ = select.select([self._res_r], [], [], rem)
            if not r:
                continue
            b = os.read(self._res_r, min(n - got, 1 << 20))
            if not b:
                raise EOFError
            chunks.append(b)
            got += len(b)
        return b"".join(chunks)

    def _read_message(self, t0):
        (n,) = struct.unpack("<I", self._read_exact(4, t0))
        if n > 1 << 24:
            raise Stopped("crashed", "sent back a malformed answer")
        try:
            header = json.loads(self._read_exact(n, t0).decode())
        except (ValueError, UnicodeDecodeError, RecursionError):
            raise Stopped("crashed", "sent back a malformed answer") from None
        if not isinstance(header, dict):
            raise Stopped("crashed", "sent back a malformed answer")
        arrays = []
        for _ in range(int(header.get("n_arrays", 0))):
            (m,) = struct.unpack("<Q", self._read_exact(8, t0))
            if m > MAX_ANSWER:
                self._kill()
                raise Stopped("crashed", f"returned more than {MAX_ANSWER >> 20} MB of data")
            try:
                arrays.append(np.load(io.BytesIO(self._read_exact(m, t0)), allow_pickle=False))
            except ValueError:
                raise Stopped("crashed", "sent back an array that is not plain numbers") \
                    from None
        return header, arrays

    # -- words
    def _timeout_text(self, describe):
        during = f" (during {describe})" if describe else ""
        where = getattr(self, "_where", "")
        return (f"ran for more than {self.budget:g} s, the time limit per exercise{during}"
                + (f"; it was at {where}" if where else "") +
                ": an endless loop, or a very slow one? The grader's inputs have at most ~120 "
                "particles")

    def _student_frame(self):
        """'file.py, line N' of the innermost frame of the student's code in what
        faulthandler wrote to the child's stderr (on a crash, or on SIGUSR1)."""
        self._err.flush()
        err = (Path(self.scratch.name) / "stderr.txt").read_bytes()[-8000:].decode(
            errors="replace")
        blocks = err.split("most recent call first")
        for line in (blocks[-1] if len(blocks) > 1 else err).splitlines():
            line = line.strip()
            if line.startswith('File "') and str(self.work) in line:
                name = line.split('"')[1]
                return f"{Path(name).name}, line {line.rsplit('line', 1)[-1].split()[0]}"
        return ""

    def _timeout_kill(self):
        """Ask the child where it is (faulthandler on SIGUSR1), then kill it."""
        if self._alive():
            try:
                os.kill(self.pid, signal.SIGUSR1)
                time.sleep(0.3)
            except ProcessLookupError:
                pass
            self._where = self._student_frame()
        self._kill()

    def _death_text(self, describe):
        if self.code is None:
            self.code = self._exit_code(5.0)   # hang guard
        if self.code is None:
            self._kill()
        code = self.code
        where = self._student_frame()
        if code is not None and code < 0:
            sig = _signal_name(-code)
            why = {"SIGSEGV": "a segmentation fault (SIGSEGV): memory it may not touch",
                   "SIGXFSZ": f"it printed more than {OUTPUT_MB} MB of output (SIGXFSZ)",
                   "SIGXCPU": "it used up its CPU time (SIGXCPU)",
                   "SIGKILL": "it was killed (SIGKILL; out of memory?)",
                   "SIGABRT": "it aborted (SIGABRT)"}.get(sig, f"it was killed by {sig}")
        else:
            why = f"it exited with code {code} (os._exit?)"
        during = f" during {describe}" if describe else ""
        return f"crashed: the process running it ended{during}: {why}" + (
            f" ({where})" if where else "")


def _decode(tree, arrays, depth=0):
    t = tree.get("t") if isinstance(tree, dict) else None
    if t == "array":
        return arrays[int(tree["i"])]
    if t == "number":
        return float(tree["v"])
    if t in ("tuple", "list") and depth < 4:
        items = [_decode(x, arrays, depth + 1) for x in tree.get("items", [])]
        return tuple(items) if t == "tuple" else items
    if t == "none":
        return None
    if t == "other":
        return Opaque(str(tree.get("type"))[:60], str(tree.get("repr"))[:200])
    return Opaque("unknown", "<unreadable>")


# ============================================================================ static scan
_IMPORT_CALLS = {"__import__", "import_module", "find_spec", "spec_from_file_location",
                 "run_module", "run_path", "load_source", "find_loader"}


def _forbidden_name(text, forbidden):
    """A module name of the engine ("mps.course") or a path into its folder."""
    if not isinstance(text, str):
        return False
    t = text.replace("\\", "/")
    return t.split("/")[0].split(".")[0] in forbidden or "/mps/" in t


def scan_source(path: Path, own=frozenset()):
    """[(line, what)] for every readable way this file imports the engine, and
    the names of the modules it imports (to follow the student's own ones).  ``own``: the
    student's module names (a student's own ``tests.py`` is not the engine's tests)."""
    forbidden = set(FORBIDDEN_TOP) - (set(own) - {"mps"})   # "mps" is never theirs
    try:
        tree = ast.parse(path.read_text(errors="replace"), filename=str(path))
    except SyntaxError:
        return [], set()
    found, imported = [], set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                imported.add(a.name.split(".")[0])
                if a.name.split(".")[0] in forbidden:
                    found.append((node.lineno, f"import {a.name}"))
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            imported.add(node.module.split(".")[0])
            if node.module.split(".")[0] in forbidden:
                names = ", ".join(a.name for a in node.names)
                found.append((node.lineno, f"from {node.module} import {names}"))
        elif isinstance(node, ast.Call):
            f = node.func
            name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) \
                else None
            if name in _IMPORT_CALLS:
                for arg in node.args[:2]:
                    if isinstance(arg, ast.Constant) and _forbidden_name(arg.value, forbidden):
                        found.append((node.lineno, f"{name}({arg.value!r})"))
    return found, imported


def scan_folder(folder: Path, exercises):
    """{exercise module: 'file.py line N: `what`'} for each exercise whose file, or one of
    the student's own modules it imports (directly or not), imports the engine."""
    local = {p.stem: p for p in folder.glob("*.py")}
    own = set(local) | {p.name for p in folder.iterdir() if p.is_dir()}
    scans = {name: scan_source(p, own) for name, p in local.items()}
    out = {}
    for ex in exercises:
        if ex not in local:
            continue
        todo, seen = [ex], set()
        while todo:
            m = todo.pop()
            if m in seen or m not in scans:
                continue
            seen.add(m)
            found, imported = scans[m]
            if found:
                line, what = found[0]
                out[ex] = f"{m}.py line {line}: `{what}`"
                break
            todo.extend(sorted(imported & set(local)))
    return out
