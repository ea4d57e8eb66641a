"""The web page's own files: the page (`PAGE_FILES`), ``live.zip`` (the engine's numpy
path and the page's numpy helpers, for the live mode's web worker) and the live mode's
Pyodide and numpy (`resolve_pyodide_url`, `live_numpy`)."""
from __future__ import annotations

import os
import shutil
import zipfile
from pathlib import Path

from mps.output.atomic import write_atomic

from .runtime import log

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
PAGE_FILES = ("index.html", "main.py", "page.py", "canvas.py", "pyscript.json", "worker.mjs",
              "style.css")
#: engine parts the browser does not get: the numba fast path and matplotlib's plotting
LIVE_EXCLUDE = ("mps/fast", "mps/output/plotting.py")


def write_live_zip(out: Path):
    """``out/live.zip``: mps (numpy path) + app/web/{__init__,page,bundle,live}.py."""
    def write(fh):
        with zipfile.ZipFile(fh, "w", zipfile.ZIP_DEFLATED) as z:
            for f in sorted((ROOT / "mps").rglob("*.py")):
                rel = f.relative_to(ROOT).as_posix()
                if any(rel == x or rel.startswith(x + "/") for x in LIVE_EXCLUDE) or \
                        needs_native(f):
                    continue
                z.write(f, str(f.relative_to(ROOT)))
            z.writestr("app/__init__.py", "")
            for name in ("__init__.py", "page.py", "bundle.py", "live.py"):
                z.write(HERE / name, f"app/web/{name}")
    return Path(write_atomic(out / "live.zip", write, mode=0o644))


def needs_native(path: Path) -> bool:
    """True when a module imports numba or matplotlib at its top level (the browser has
    neither); the numpy path never imports such a module."""
    import ast
    try:
        tree = ast.parse(path.read_text(encoding="utf-8"))
    except (SyntaxError, UnicodeDecodeError):
        return True
    for node in tree.body:
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        if any(n.split(".")[0] in ("numba", "matplotlib") for n in names):
            return True
    return False


def resolve_pyodide_url(value, out: Path) -> str:
    """The live mode's Pyodide: None -> the page's own runtime (no numpy: the notice);
    an http(s) URL as given; a local folder holding a full distribution is linked as
    ``out/pyodide-full/``."""
    if value is None:
        return "./pyodide/"
    if value.startswith(("http://", "https://")) or value.startswith("./"):
        return value if value.endswith("/") else value + "/"
    src = Path(value).expanduser()
    if not (src / "pyodide.mjs").exists() or not (src / "pyodide-lock.json").exists():
        raise ValueError(f"--pyodide-url={value!r}: a local folder must hold a Pyodide "
                         f"distribution (pyodide.mjs, pyodide-lock.json and the wheels)")
    dst = out / "pyodide-full"
    if dst.is_symlink() or dst.is_file():
        dst.unlink()
    elif dst.exists():
        shutil.rmtree(dst)
    # a link, not a copy: a full distribution is hundreds of MB (copy with `cp -rL` to deploy)
    os.symlink(src.resolve(), dst, target_is_directory=True)
    return "./pyodide-full/"


def live_numpy(out: Path, pkgs: dict, pyodide_url, numpy_wheel, runtime_dir) -> dict:
    """The live mode's numpy (`app.web.wheel`): the pinned wheel beside the runtime,
    unless a full distribution (``--pyodide-url``) brings its own."""
    from . import wheel
    if pyodide_url is not None and numpy_wheel is None:
        return {"file": None, "why": "numpy comes from the --pyodide-url distribution"}
    return wheel.provide(out, pkgs["pyodide"] / "pyodide-lock.json",
                         Path(runtime_dir) / "wheels", numpy_wheel, log=log)
