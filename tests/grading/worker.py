"""The process that runs a student's code (one per student folder and exercise).

The grader (``isolation.Worker``) starts it for each exercise as a fresh interpreter, never
a fork of a process that holds anything of the grader's:

    python -I -S -c "<the text of this file>"       (the working folder as its directory)

so no frame, local, global, path or ``__file__`` of the grader is in reach: the code runs
from ``<string>``, ``sys.argv`` is ``['-c']``, the environment is a few variables, and the
working folder is an empty temporary folder holding a copy of the student's files only.
The job (module, result descriptor, limits, numpy's site folder) is the first message on
stdin, the request pipe; the answers go to the result descriptor.  It never sees the
oracle: it only imports numpy, the student's module and whatever that module imports from
the copy, runs the function on the inputs it is sent and sends back the outputs.  The
grader compares them with its own oracle in its own process, so nothing this process does
(patching modules, writing attributes, ...) can change a score.

Guards, set up before any student code runs:

- limits (``resource.setrlimit``): address space MEMORY_MB (a 2 GB allocation raises
  MemoryError), written file size OUTPUT_MB (stdout and stderr go to files; printing more
  kills the process with SIGXFSZ), CPU time CPU_S (a backstop: the grader's wall-clock
  limit per exercise acts first);
- an import hook (a ``sys.meta_path`` finder) that refuses the engine, its apps and its
  tests (``mps``, ``app``, ``tests``; site-packages is not on ``sys.path``, numpy is
  imported from it first), and an audit hook (``sys.addaudithook``; it cannot be removed)
  that sees every import of a new module, every ``open()``, ``exec`` of compiled code and
  the other file, process and network operations: importing the engine by any spelling
  (``importlib.import_module("m" + "ps")``, ``__import__``, a ``sys.path`` trick) ends the
  process with the verdict ``uses-engine``; opening, listing or running code from any file
  outside the copy, Python's standard library and numpy, writing outside the copy,
  starting programs, signalling other processes, resolving a host name or opening a
  network connection end it with ``forbidden`` and the path or call attempted (the grader
  names an attempt on the engine's own files ``uses-engine``);
- ``os.readlink`` raises no audit event, and ``/proc/<pid>/cwd`` of the grader's process
  (``os.getppid()``) names the grader's folder: `_guard_proc_links` replaces it (in ``os``
  and ``posix``, so ``os.path.realpath`` and ``pathlib`` go through it too) by one that
  ends the process with ``forbidden`` for any link on the /proc file system, by whatever
  path it is reached (``/dev/fd/../..``); listing /proc is refused by the audit hook as any
  folder outside the copy is.  (As before, code that digs the original function out of the
  replacement's closure, or calls the C library through ``ctypes``, is not stopped.)

The answers are never pickled (unpickling can run code): a JSON header plus arrays in
numpy's ``.npy`` format, read by the grader with ``allow_pickle=False``.
"""
import faulthandler
import json
import os
import resource
import signal
import struct
import sys
import traceback

#: the engine, its apps and its tests: never importable by a student's code
FORBIDDEN_TOP = frozenset({"mps", "app", "tests"})


def _send(fd, header, arrays=()):
    """One message: 4-byte length + JSON header, then each array as 8-byte length + .npy."""
    import io
    blobs = []
    for a in arrays:
        buf = io.BytesIO()
        np_save(buf, a)
        blobs.append(buf.getvalue())
    header = dict(header, n_arrays=len(blobs))
    head = json.dumps(header).encode()
    data = struct.pack("<I", len(head)) + head
    data += b"".join(struct.pack("<Q", len(b)) + b for b in blobs)
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


def np_save(buf, a):
    import numpy as np
    np.save(buf, a, allow_pickle=False)


def _read_exact(fd, n):
    chunks = []
    while n:
        b = os.read(fd, min(n, 1 << 20))
        if not b:
            raise EOFError
        chunks.append(b)
        n -= len(b)
    return b"".join(chunks)


def main():
    """The child's entry (``python -I -S -c <this file's text>``): the first message on
    stdin is the job (module, result descriptor, limits, where numpy is installed)."""
    job = _read_message(0)
    serve(job["module"], 0, int(job["result_fd"]), int(job["memory_mb"]),
          int(job["output_mb"]), int(job["cpu_s"]), job["numpy_site"])


def _read_message(fd):
    import pickle
    (n,) = struct.unpack("<Q", _read_exact(fd, 8))
    return pickle.loads(_read_exact(fd, n))   # from the grader: trusted


def _install_roots(numpy_dir):
    """The folders a student's code may read besides its own: Python's standard library
    and numpy (real paths)."""
    import sysconfig
    roots = set()
    for key in ("stdlib", "platstdlib"):
        p = sysconfig.get_paths().get(key)
        if p:
            roots.add(os.path.realpath(p))
    roots.add(os.path.realpath(numpy_dir))
    libs = os.path.join(os.path.dirname(numpy_dir), "numpy.libs")
    if os.path.isdir(libs):
        roots.add(os.path.realpath(libs))
    return tuple(sorted(r + os.sep for r in roots))


def serve(module, req_fd, res_fd, memory_mb, output_mb, cpu_s, numpy_site):
    """Run the student's ``module`` from the working folder (a copy of the student's
    files, the current directory): limits, hooks, then calls."""
    folder = os.path.realpath(os.getcwd())
    _exit, _write, _getpid = os._exit, os.write, os.getpid
    own_pid = _getpid()

    def verdict(status, message, path=None):
        """Report a verdict and end the process at once (the student cannot catch it)."""
        try:
            head = json.dumps({"verdict": status, "message": message, "path": path,
                               "where": _student_line(folder), "n_arrays": 0}).encode()
            _write(res_fd, struct.pack("<I", len(head)) + head)
        finally:
            _exit(86)

    def _path(p):
        if isinstance(p, int):
            return None
        try:
            return os.path.realpath(os.fsdecode(p))
        except Exception:
            return None

    readable = (folder + os.sep,)     # completed below, once numpy is imported

    def _readable(path):
        return path is None or path in DEVICES or \
            any((path + os.sep).startswith(a) for a in readable)

    def _writable(path):
        return path is not None and (path + os.sep).startswith(folder + os.sep)

    WRITE_FLAGS = os.O_WRONLY | os.O_RDWR | os.O_CREAT | os.O_APPEND | os.O_TRUNC

    own = {n[:-3] if n.endswith(".py") else n for n in os.listdir(folder)}
    forbidden = FORBIDDEN_TOP - (own - {"mps"})   # a student's own tests.py is theirs

    def hook(event, args):
        if event == "import":
            top = str(args[0]).split(".")[0]
            if top in forbidden:
                verdict("uses-engine", f"imports {args[0]!r}" + (
                    " (the engine)" if top == "mps" else " (not part of your folder)"))
        elif event == "open":
            path = _path(args[0])
            mode, flags = args[1], args[2] if len(args) > 2 else 0
            writing = (isinstance(mode, str) and any(c in mode for c in "wax+")) or \
                (isinstance(flags, int) and flags & WRITE_FLAGS)
            if writing and path is not None and not _writable(path) and path != os.devnull:
                verdict("forbidden", f"writes the file {path}, outside its folder", path)
            if not _readable(path):
                verdict("forbidden", f"opens the file {path}, outside its folder", path)
        elif event == "exec":
            code = args[0] if args else None
            name = getattr(code, "co_filename", "")
            if isinstance(name, str) and os.path.isabs(name) and not _readable(_path(name)):
                verdict("forbidden", f"runs code compiled from {name}, outside its folder",
                        _path(name))
        elif event in ("os.listdir", "os.scandir"):
            path = _path(args[0]) if args and args[0] is not None else folder
            if not _readable(path):
                verdict("forbidden", f"lists the folder {path}, outside its folder", path)
        elif event in ("os.remove", "os.rename", "os.rmdir", "os.mkdir", "os.truncate",
                       "os.chmod", "os.symlink", "os.link", "os.utime", "shutil.rmtree",
                       "shutil.copyfile", "shutil.move"):
            for a in args:
                p = _path(a) if isinstance(a, (str, bytes, os.PathLike)) else None
                if p is not None and not _writable(p):
                    verdict("forbidden", f"{event} on {p}, outside its folder", p)
        elif event in ("subprocess.Popen", "os.system", "os.exec", "os.posix_spawn",
                       "os.spawn", "os.fork", "os.forkpty", "pty.spawn"):
            verdict("forbidden", f"starts another program ({event})")
        elif event in ("os.kill", "os.killpg"):
            if args and args[0] != own_pid:
                verdict("forbidden", f"sends a signal to process {args[0]} ({event})")
        elif event in ("socket.connect", "socket.bind", "socket.sendto", "socket.getaddrinfo",
                       "socket.gethostbyname", "socket.__new__", "urllib.Request"):
            what = f" to {args[0]}" if event == "urllib.Request" and args else ""
            verdict("forbidden", f"opens a network connection{what} ({event})")

    class Refuse:
        """The visible import hook: the engine and the grader are not importable."""
        @staticmethod
        def find_spec(name, path=None, target=None):
            if name.split(".")[0] in forbidden:
                verdict("uses-engine", f"imports {name!r}")
            return None

    # ---- limits and hooks, before any student code
    mem = memory_mb * 1024 * 1024
    resource.setrlimit(resource.RLIMIT_AS, (mem, mem))
    out = output_mb * 1024 * 1024
    resource.setrlimit(resource.RLIMIT_FSIZE, (out, out))
    resource.setrlimit(resource.RLIMIT_CPU, (cpu_s, cpu_s + 1))
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    signal.signal(signal.SIGXFSZ, signal.SIG_DFL)   # python ignores it: too much output kills
    faulthandler.enable(file=sys.stderr, all_threads=False)
    faulthandler.register(signal.SIGUSR1, file=sys.stderr, all_threads=False)  # "where?"
    sys.path.insert(0, numpy_site)
    import numpy as np   # noqa: F401  (from site-packages, which then leaves sys.path)
    sys.path.remove(numpy_site)
    readable = _install_roots(os.path.dirname(np.__file__)) + (folder + os.sep,)
    del numpy_site
    sys.path.insert(0, folder)
    sys.meta_path.insert(0, Refuse)
    sys.addaudithook(hook)
    _guard_proc_links(verdict)
    sys.dont_write_bytecode = True
    _send(res_fd, {"ready": True})

    # ---- serve calls
    mod = None
    while True:
        try:
            request = _read_message(req_fd)
        except EOFError:
            _exit(0)
        if mod is None:
            try:
                import importlib
                mod = importlib.import_module(module)
            except BaseException as exc:   # noqa: BLE001 -- whatever the student's import does
                _answer_exception(res_fd, exc, folder, phase="import", module=module,
                                  memory_mb=memory_mb, verdict=verdict)
                mod = None
                continue
        fn = getattr(mod, request["function"], None)
        if not callable(fn):
            _send(res_fd, {"error": "missing-function", "function": request["function"]})
            continue
        import numpy as np
        args, kwargs = request["args"], request["kwargs"]
        kept = {k: v.copy() for k, v in list(enumerate(args)) + list(kwargs.items())
                if isinstance(v, np.ndarray)}
        try:
            value = fn(*args, **kwargs)
        except BaseException as exc:   # noqa: BLE001
            _answer_exception(res_fd, exc, folder, phase="call", module=module,
                              memory_mb=memory_mb, verdict=verdict)
            continue
        nan_where = ""
        if _non_finite(value) and not any(_non_finite(v) for v in kept.values()):
            nan_where = _first_non_finite(fn, args, kwargs, kept, folder, verdict, memory_mb)
        arrays = []
        try:
            tree = _encode(value, arrays, depth=0)
            # which input arrays the function changed in place (the grader's stay as they were)
            changed = [k for k, v in kept.items()
                       if not np.array_equal(v, args[k] if isinstance(k, int) else kwargs[k],
                                             equal_nan=True)]
            _send(res_fd, {"value": tree, "changed": changed, "nan_where": nan_where}, arrays)
        except MemoryError:
            verdict("crashed", f"ran out of memory (the limit is {memory_mb} MB)")


def _guard_proc_links(verdict):
    """``os.readlink`` (and ``posix.readlink``, the same function) refusing every link on
    the /proc file system: ``/proc/<pid>/cwd``, ``exe``, ``root``, ``fd/N`` name other
    processes' folders and files (the grader's among them) and are not audited.  A link
    is on /proc when its ``lstat`` device is /proc's, so every spelling of the path is
    caught (``/dev/fd/../../<pid>/cwd`` is /proc's too)."""
    import posix
    try:
        proc_dev = os.stat("/proc").st_dev
    except OSError:
        return                      # no /proc: nothing to guard
    original = os.readlink

    def readlink(path, *, dir_fd=None):
        try:
            on_proc = os.lstat(path, dir_fd=dir_fd).st_dev == proc_dev
        except (OSError, TypeError, ValueError):
            on_proc = False         # the original raises its own error
        if on_proc:
            verdict("forbidden", f"reads the link {os.fsdecode(path)} on /proc (another "
                    f"process's folder or files), outside its folder", "/proc")
        return original(path, dir_fd=dir_fd)
    readlink.__doc__ = original.__doc__
    os.readlink = posix.readlink = readlink


def _non_finite(v, depth=0):
    import numpy as np
    if isinstance(v, np.ndarray) and v.dtype.kind == "f":
        return not bool(np.all(np.isfinite(v)))
    if isinstance(v, float):
        return v != v or v in (float("inf"), float("-inf"))
    if isinstance(v, (tuple, list)) and depth < 3:
        return any(_non_finite(x, depth + 1) for x in v[:1000])
    return False


def _first_non_finite(fn, args, kwargs, kept, folder, verdict, memory_mb):
    """Where the student's code first makes a nan or inf: the call once more, on copies of
    the original inputs, with numpy's floating-point errors raised; 'file.py, line N:
    `code` (divide by zero)' of the innermost frame in the student's folder, or ''."""
    import numpy as np
    args = [kept[k].copy() if k in kept else a for k, a in enumerate(args)]
    kwargs = {k: kept[k].copy() if k in kept else v for k, v in kwargs.items()}
    try:
        with np.errstate(all="raise", under="ignore"):
            fn(*args, **kwargs)
    except FloatingPointError as exc:
        frames = [fr for fr in traceback.extract_tb(exc.__traceback__)
                  if os.path.isabs(fr.filename) and
                  os.path.realpath(fr.filename).startswith(folder + os.sep)]
        if frames:
            fr = frames[-1]
            what = str(exc).replace("encountered in", "in")
            return f"{os.path.basename(fr.filename)}, line {fr.lineno}: `{(fr.line or '').strip()}` ({what})"
    except (SystemExit, KeyboardInterrupt, MemoryError) as exc:
        _answer_exception(None, exc, folder, phase="call", module="", memory_mb=memory_mb,
                          verdict=verdict)
    except Exception:   # noqa: BLE001 -- any other error: no place to name
        pass
    return ""


def _encode(v, arrays, depth):
    """The returned value as JSON + arrays; anything else by its type name and repr."""
    import numpy as np
    if isinstance(v, np.ndarray) and v.dtype.kind in "biuf":
        arrays.append(np.ascontiguousarray(v))
        return {"t": "array", "i": len(arrays) - 1}
    if isinstance(v, (bool, int, float, np.bool_, np.integer, np.floating)):
        return {"t": "number", "v": float(v)}
    if isinstance(v, (tuple, list)) and depth < 3 and len(v) <= 100000:
        return {"t": type(v).__name__ if type(v) in (tuple, list) else "list",
                "items": [_encode(x, arrays, depth + 1) for x in v]}
    if v is None:
        return {"t": "none"}
    try:
        text = repr(v)[:200]
    except Exception:   # noqa: BLE001
        text = "<unprintable>"
    return {"t": "other", "type": type(v).__name__, "repr": text}


def _student_line(folder):
    """'file.py, line N' of the innermost frame in the student's folder, if any."""
    f = sys._getframe(1)
    while f is not None:
        name = f.f_code.co_filename
        if os.path.isabs(name) and os.path.realpath(name).startswith(folder + os.sep):
            return f"{os.path.basename(name)}, line {f.f_lineno}"
        f = f.f_back
    return ""


def _answer_exception(fd, exc, folder, *, phase, module, memory_mb, verdict):
    if isinstance(exc, SystemExit):
        verdict("crashed", f"called sys.exit({exc.code!r})")
    if isinstance(exc, MemoryError):
        verdict("crashed", f"ran out of memory (the limit is {memory_mb} MB)")
    if isinstance(exc, KeyboardInterrupt):
        verdict("crashed", "raised KeyboardInterrupt")
    frames = [fr for fr in traceback.extract_tb(exc.__traceback__)
              if os.path.realpath(fr.filename).startswith(folder + os.sep)]
    where = f"{os.path.basename(frames[-1].filename)}, line {frames[-1].lineno}" if frames else ""
    lines = [f'  File "{os.path.basename(fr.filename)}", line {fr.lineno}, in {fr.name}\n'
             f"    {fr.line or ''}" for fr in frames[-3:]]
    try:
        text = str(exc)[:2000]
    except Exception:   # noqa: BLE001
        text = "<unprintable>"
    _send(fd, {"error": "not-implemented" if isinstance(exc, NotImplementedError) else phase,
               "type": type(exc).__name__, "text": text, "where": where,
               "traceback": "\n".join(lines), "module": module})


#: files a student's code may open besides its folder, Python and numpy
DEVICES = frozenset({os.devnull, "/dev/urandom", "/dev/random"})

if __name__ == "__main__":
    main()
