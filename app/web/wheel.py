"""numpy for the live mode: the one pinned Pyodide wheel, fetched by pip at build time.

The npm ``pyodide`` package (the page's runtime) ships no wheels.  PyPI serves a numpy
wheel built for Pyodide's ABI; `NUMPY_WHEEL` pins it by version and sha256, here and
nowhere else.  ``python -m app.web build`` runs `fetch_wheel` (``pip download`` with the
platform, Python and ABI of the pinned runtime), checks the hash and the tags against the
runtime's ``pyodide-lock.json`` (`check_wheel`) and copies the wheel beside the vendored
Pyodide (``OUT/pyodide/``), so that the worker loads it from the page's own server.

**A release candidate.**  numpy 2.6.0rc1 is the first numpy on PyPI with a
``pyemscripten_2026_0_wasm32`` wheel (the ABI of Pyodide 314).  To move to the first
stable release that ships one: run the ``pip download`` line of `pip_download_args` with
the new version, put its version, file name and ``sha256sum`` into `NUMPY_WHEEL`, and run
``tests/app/test_web_live_browser.py`` (the live run's peaks against CPython's numpy path).
A Pyodide upgrade with a new ABI needs a wheel of that ABI: `check_wheel` refuses the old
one and says so.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

#: the live mode's numpy: a release candidate (see the module's docstring)
NUMPY_WHEEL = {
    "name": "numpy",
    "version": "2.6.0rc1",
    "file": "numpy-2.6.0rc1-cp314-cp314-pyemscripten_2026_0_wasm32.whl",
    "sha256": "e716de8a724cf127b8a0accf200d13cc1f985021dfa99894085ea60c16755da8",
    "python": "3.14",
    "abi": "cp314",
    "platform": "pyemscripten_2026_0_wasm32",
}
#: how long pip may take to fetch it [s] (5.3 MB; a hang guard)
PIP_TIMEOUT = 300


class WheelUnavailable(Exception):
    """The wheel could not be had; the message says why and what to do."""


def pip_download_args(pin=None, dest=".") -> list:
    """The ``pip download`` arguments that fetch the pinned wheel and nothing else."""
    pin = pin or NUMPY_WHEEL
    return ["download", "--no-deps", "--only-binary=:all:", "--platform", pin["platform"],
            "--python-version", pin["python"], "--implementation", "cp", "--abi", pin["abi"],
            f"{pin['name']}=={pin['version']}", "--dest", str(dest), "--quiet"]


def sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def wheel_tags(file_name: str) -> dict:
    """name, version, python, abi, platform of a wheel file name (PEP 427)."""
    base = os.path.basename(file_name)
    if not base.endswith(".whl"):
        raise ValueError(f"numpy_wheel={base!r} is not a wheel (.whl) file")
    parts = base[:-4].split("-")
    if len(parts) not in (5, 6):
        raise ValueError(f"numpy_wheel={base!r} is not a wheel file name "
                         f"(name-version-python-abi-platform.whl)")
    name, version, python, abi, platform = parts[0], parts[1], *parts[-3:]
    return {"name": name, "version": version, "python": python, "abi": abi,
            "platform": platform}


def runtime_tags(lock: dict) -> dict:
    """The python, abi and platform tags a wheel needs for the Pyodide of ``lock``
    (its ``pyodide-lock.json``: info.python 3.14.2, abi_version 2026_0, arch wasm32)."""
    info = lock.get("info") or {}
    try:
        major, minor = str(info["python"]).split(".")[:2]
        tag = f"cp{major}{minor}"
        return {"python": tag, "abi": tag,
                "platform": f"pyemscripten_{info['abi_version']}_{info.get('arch', 'wasm32')}",
                "pyodide_python": str(info["python"])}
    except (KeyError, ValueError) as e:
        raise ValueError(f"pyodide-lock.json has no usable info block ({e}): the runtime "
                         f"is damaged; delete app/web/_runtime and rebuild") from None


def check_wheel(path, lock: dict, pin=None) -> dict:
    """Refuse a wheel that is not numpy, does not fit the runtime's ABI, or (when its
    file name is the pinned one) does not have the pinned sha256.  Returns its tags."""
    pin = pin or NUMPY_WHEEL
    tags = wheel_tags(str(path))
    need = runtime_tags(lock)
    if tags["name"].lower() != "numpy":
        raise ValueError(f"numpy_wheel={os.path.basename(str(path))!r} is not a numpy wheel")
    wrong = [f"{k} {tags[k]} (needs {need[k]})" for k in ("python", "abi", "platform")
             if tags[k] != need[k] and not (k == "python" and need[k] in tags[k].split("."))]
    if wrong:
        raise ValueError(f"numpy_wheel={os.path.basename(str(path))!r} does not fit this "
                         f"Pyodide (Python {need['pyodide_python']}): wrong "
                         f"{', '.join(wrong)}; build with the pinned wheel "
                         f"(`python -m app.web build`, app/web/wheel.py)")
    if os.path.basename(str(path)) == pin["file"]:
        got = sha256(path)
        if got != pin["sha256"]:
            raise ValueError(f"{pin['file']}: sha256 {got} is not the pinned "
                             f"{pin['sha256']} (app/web/wheel.py)")
    return tags


def fetch_wheel(cache_dir, pin=None, python=sys.executable) -> Path:
    """The pinned wheel in ``cache_dir`` (fetched by ``pip download`` unless a copy with
    the pinned sha256 is there).  Raises WheelUnavailable saying why."""
    pin = pin or NUMPY_WHEEL
    cache_dir = Path(cache_dir)
    target = cache_dir / pin["file"]
    if target.exists() and sha256(target) == pin["sha256"]:
        return target
    cache_dir.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".pip-", dir=cache_dir))
    try:
        try:
            proc = subprocess.run([python, "-m", "pip", *pip_download_args(pin, tmp)],
                                  capture_output=True, text=True, timeout=PIP_TIMEOUT)
        except (OSError, subprocess.TimeoutExpired) as e:
            raise WheelUnavailable(f"pip download {pin['name']}=={pin['version']} did not "
                                   f"run: {e}") from None
        got = tmp / pin["file"]
        if proc.returncode != 0 or not got.exists():
            err = (proc.stderr.strip() or proc.stdout.strip()).splitlines()
            raise WheelUnavailable(f"pip download {pin['name']}=={pin['version']} "
                                   f"({pin['platform']}) failed: "
                                   f"{err[-1] if err else 'no wheel'}")
        digest = sha256(got)
        if digest != pin["sha256"]:
            raise WheelUnavailable(f"{pin['file']} from pip has sha256 {digest}, not the "
                                   f"pinned {pin['sha256']}: refused")
        os.replace(got, target)
        return target
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def install_wheel(wheel, out: Path, lock_path: Path, pin=None) -> dict:
    """Check ``wheel`` against the runtime's lock and copy it to ``out/pyodide/``; the
    site.json entry the worker reads (``numpy_wheel``)."""
    lock = json.loads(Path(lock_path).read_text())
    wheel = Path(wheel)
    if not wheel.is_file():
        raise ValueError(f"numpy_wheel={str(wheel)!r}: no such file")
    tags = check_wheel(wheel, lock, pin)
    dst = Path(out) / "pyodide" / wheel.name
    dst.parent.mkdir(parents=True, exist_ok=True)
    for old in dst.parent.glob("numpy-*.whl"):  # one numpy beside the runtime
        if old.name != wheel.name:
            old.unlink()
    fd, part = tempfile.mkstemp(prefix=".tmp-", dir=dst.parent)
    os.close(fd)
    shutil.copyfile(wheel, part)
    os.chmod(part, 0o644)
    os.replace(part, dst)
    return {"file": f"./pyodide/{wheel.name}", "version": tags["version"],
            "sha256": sha256(dst), "bytes": dst.stat().st_size}


def provide(out: Path, lock_path: Path, cache_dir, numpy_wheel=None, log=print) -> dict:
    """The build's step for the live mode's numpy: the ``numpy_wheel`` entry of site.json.

    ``numpy_wheel`` None: the pinned wheel, fetched by pip (cached in ``cache_dir``);
    ``"none"``: no live mode; a path: that wheel file (checked like the pinned one; a bad
    one is a ValueError).  When pip cannot fetch it the build says so and goes on: the
    entry is ``{"file": None, "why": ...}`` and the page stays in explore mode."""
    for old in (Path(out) / "pyodide").glob("numpy-*.whl"):
        old.unlink()                    # rebuilt below, or gone when the live mode is off
    if numpy_wheel is not None and str(numpy_wheel).lower() == "none":
        log("live mode: off (--numpy-wheel none); the page stays in explore mode")
        return {"file": None, "why": "the page was built with --numpy-wheel none"}
    if numpy_wheel is None:
        try:
            wheel = fetch_wheel(cache_dir)
        except WheelUnavailable as e:
            log(f"live mode: off, the numpy wheel could not be had: {e}. The page stays in "
                f"explore mode; rebuild where pip reaches PyPI, or give --numpy-wheel FILE "
                f"or --pyodide-url")
            return {"file": None, "why": f"the build could not fetch numpy's wheel ({e})"}
    else:
        wheel = Path(numpy_wheel).expanduser()
    entry = install_wheel(wheel, out, lock_path)
    log(f"live mode: numpy {entry['version']} ({entry['bytes'] / 1e6:.1f} MB, sha256 "
        f"{entry['sha256'][:12]}...) beside the runtime in {Path(out) / 'pyodide'}")
    return entry
