"""The web page's runtime: the pinned PyScript and Pyodide (`app.web.RUNTIME`), fetched
with ``npm pack NAME@VERSION`` into ``app/web/_runtime/`` (skipped when already there),
and the files the page loads copied to ``OUT/pyscript/`` and ``OUT/pyodide/``."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

from . import RUNTIME

HERE = Path(__file__).resolve().parent
DEFAULT_RUNTIME = HERE / "_runtime"
PYODIDE_FILES = ("pyodide.mjs", "pyodide.asm.mjs", "pyodide.asm.wasm", "python_stdlib.zip",
                 "pyodide-lock.json")


def log(msg):
    """A line of the build's progress (stdout)."""
    print(msg, flush=True)


def runtime_dir_name(name: str, version: str) -> str:
    return name.replace("@", "").replace("/", "-") + "-" + version


def fetch_runtime(runtime_dir=DEFAULT_RUNTIME, runtime=None) -> dict:
    """``npm pack`` + untar each pinned package unless already there; {name: package dir}."""
    runtime = RUNTIME if runtime is None else runtime
    runtime_dir = Path(runtime_dir)
    runtime_dir.mkdir(parents=True, exist_ok=True)
    out = {}
    for name, version in runtime.items():
        target = runtime_dir / runtime_dir_name(name, version)
        pkg = target / "package"
        if (pkg / "package.json").exists():
            got = json.loads((pkg / "package.json").read_text()).get("version")
            if got != version:
                raise ValueError(f"{pkg} holds {name} {got}, not the pinned {version}; "
                                 f"delete {target}")
            out[name] = pkg
            continue
        npm = shutil.which("npm")
        if npm is None:
            raise ValueError("npm is not installed: the build fetches the page's runtime with "
                             "`npm pack` (install Node.js/npm)")
        log(f"fetching {name}@{version} (npm pack)")
        tmp = Path(tempfile.mkdtemp(prefix=".fetch-", dir=runtime_dir))
        try:
            proc = subprocess.run([npm, "pack", f"{name}@{version}", "--silent"], cwd=tmp,
                                  capture_output=True, text=True, timeout=300)
            tgz = sorted(tmp.glob("*.tgz"))
            if proc.returncode != 0 or not tgz:
                raise ValueError(f"npm pack {name}@{version} failed: "
                                 f"{proc.stderr.strip() or proc.stdout.strip()}")
            with tarfile.open(tgz[0]) as tf:
                _extract(tf, tmp / "x")
            try:
                os.replace(tmp / "x", target)
            except OSError:
                if not (pkg / "package.json").exists():  # a parallel build did not win
                    raise
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        out[name] = pkg
    return out


def _extract(tf, dest):
    if sys.version_info >= (3, 12) or hasattr(tarfile, "data_filter"):
        tf.extractall(dest, filter="data")
    else:  # pragma: no cover - Python < 3.11.4
        for m in tf.getmembers():
            if m.name.startswith("/") or ".." in Path(m.name).parts:
                raise ValueError(f"unsafe path in the npm tarball: {m.name}")
        tf.extractall(dest)


def copy_runtime(pkgs: dict, out: Path):
    """The runtime files the page loads: PyScript's dist (no source maps), Pyodide's core."""
    core = pkgs["@pyscript/core"] / "dist"
    dst = out / "pyscript"
    tmp = Path(tempfile.mkdtemp(prefix=".pyscript-", dir=out))
    shutil.copytree(core, tmp / "d", ignore=shutil.ignore_patterns("*.map"))
    if dst.exists():  # swap, so that a page being served never sees half a folder
        os.replace(dst, tmp / "old")
    os.replace(tmp / "d", dst)
    shutil.rmtree(tmp, ignore_errors=True)
    dst = out / "pyodide"
    dst.mkdir(parents=True, exist_ok=True)
    for f in PYODIDE_FILES:
        src = pkgs["pyodide"] / f
        if (dst / f).exists() and (dst / f).stat().st_size == src.stat().st_size and \
                (dst / f).stat().st_mtime >= src.stat().st_mtime:
            continue
        fd, part = tempfile.mkstemp(prefix=".tmp-", dir=dst)
        os.close(fd)
        shutil.copy2(src, part)
        os.replace(part, dst / f)
