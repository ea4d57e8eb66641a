"""The live mode's numpy wheel (app/web/wheel.py): the pin, its fetch by pip, the checks
against the page's Pyodide runtime, and the build's behaviour when it cannot be had.

The runtime is the build's own (``npm pack`` into app/web/_runtime, cached); the wheel is
fetched by pip into app/web/_runtime/wheels (cached; 5.3 MB from the package index).
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from app.web import build, wheel

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def lock():
    pkgs = build.fetch_runtime(build.DEFAULT_RUNTIME)
    return json.loads((pkgs["pyodide"] / "pyodide-lock.json").read_text())


@pytest.fixture(scope="module")
def pinned():
    """The pinned wheel, fetched by pip (or the cached copy with the pinned sha256)."""
    return wheel.fetch_wheel(build.DEFAULT_RUNTIME / "wheels")


def test_the_pinned_wheel_fits_the_pinned_runtime(lock, pinned):
    """The wheel's tags are the ABI the runtime's lock names (a Pyodide upgrade with a new
    ABI fails here first), and pip gave exactly the pinned bytes."""
    assert pinned.name == wheel.NUMPY_WHEEL["file"]
    assert wheel.sha256(pinned) == wheel.NUMPY_WHEEL["sha256"]
    tags = wheel.check_wheel(pinned, lock)
    assert tags["version"] == wheel.NUMPY_WHEEL["version"]
    need = wheel.runtime_tags(lock)
    assert (tags["python"], tags["abi"], tags["platform"]) == \
        (need["python"], need["abi"], need["platform"])
    # and it is the numpy it says: the dist-info inside names that version
    with zipfile.ZipFile(pinned) as z:
        meta = [n for n in z.namelist() if n.endswith(".dist-info/METADATA")]
        text = z.read(meta[0]).decode()
    assert f"Version: {wheel.NUMPY_WHEEL['version']}" in text


def test_the_pin_is_in_one_place_and_says_it_is_a_release_candidate():
    doc = wheel.__doc__
    assert "release candidate" in doc and "first" in doc and "stable" in doc
    src = [p for p in (ROOT / "app").rglob("*.py")
           if wheel.NUMPY_WHEEL["sha256"] in p.read_text(errors="replace")]
    assert src == [Path(wheel.__file__).resolve()]
    args = wheel.pip_download_args(dest="D")
    assert "--no-deps" in args and "--only-binary=:all:" in args
    assert f"numpy=={wheel.NUMPY_WHEEL['version']}" in args


def _fake(path: Path):
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("numpy/__init__.py", "")
    return path


@pytest.mark.parametrize("name, wrong", [
    ("numpy-2.6.0rc1-cp313-cp313-pyemscripten_2025_0_wasm32.whl", "python cp313"),
    ("numpy-2.6.0rc1-cp314-cp314-pyodide_2024_0_wasm32.whl", "platform pyodide_2024_0"),
    ("numpy-2.6.0rc1-cp314-cp314-manylinux_2_17_x86_64.whl", "platform manylinux"),
])
def test_a_wheel_of_another_abi_is_refused_saying_what_it_needs(lock, tmp_path, name, wrong):
    with pytest.raises(ValueError, match="numpy_wheel") as e:
        wheel.check_wheel(_fake(tmp_path / name), lock)
    msg = str(e.value)
    assert wrong in msg and "needs" in msg and "python -m app.web build" in msg
    assert wheel.runtime_tags(lock)["platform"] in msg


def test_other_files_are_refused(lock, tmp_path):
    with pytest.raises(ValueError, match="not a wheel"):
        wheel.check_wheel(_fake(tmp_path / "numpy.zip"), lock)
    with pytest.raises(ValueError, match="not a numpy wheel"):
        wheel.check_wheel(_fake(tmp_path / "scipy-1.0-cp314-cp314-pyemscripten_2026_0_wasm32.whl"),
                          lock)
    # the pinned name with other bytes: the hash refuses it
    with pytest.raises(ValueError, match="sha256"):
        wheel.check_wheel(_fake(tmp_path / wheel.NUMPY_WHEEL["file"]), lock)
    with pytest.raises(ValueError, match="no usable info"):
        wheel.runtime_tags({"packages": {}})


def test_when_pip_cannot_fetch_it_the_build_says_so_and_goes_on(lock, tmp_path, monkeypatch):
    """pip failing (here: a Python that cannot run pip) is no build failure: the site has
    no wheel, with the reason, and the page stays in explore mode."""
    with pytest.raises(wheel.WheelUnavailable, match="pip download numpy==2.6.0rc1"):
        wheel.fetch_wheel(tmp_path / "empty", python=shutil.which("false") or "/bin/false")
    said = []
    lock_path = tmp_path / "pyodide-lock.json"
    lock_path.write_text(json.dumps(lock))
    (tmp_path / "out" / "pyodide").mkdir(parents=True)
    stale = tmp_path / "out" / "pyodide" / wheel.NUMPY_WHEEL["file"]
    stale.write_bytes(b"old")
    orig = wheel.fetch_wheel
    monkeypatch.setattr(wheel, "fetch_wheel", lambda cache: orig(cache, python="/bin/false"))
    entry = wheel.provide(tmp_path / "out", lock_path, tmp_path / "empty", log=said.append)
    assert entry["file"] is None and "could not fetch numpy's wheel" in entry["why"]
    assert "live mode: off" in said[0] and "explore mode" in said[0]
    assert not stale.exists()           # no wheel of an earlier build is left to be loaded
    off = wheel.provide(tmp_path / "out", lock_path, tmp_path / "empty", "none",
                        log=said.append)
    assert off["file"] is None and "--numpy-wheel none" in off["why"]


def test_provide_puts_the_wheel_beside_the_runtime(lock, pinned, tmp_path):
    lock_path = tmp_path / "pyodide-lock.json"
    lock_path.write_text(json.dumps(lock))
    entry = wheel.provide(tmp_path, lock_path, pinned.parent, log=lambda m: None)
    assert entry["file"] == f"./pyodide/{pinned.name}"
    assert (tmp_path / "pyodide" / pinned.name).read_bytes() == pinned.read_bytes()
    assert entry["sha256"] == wheel.NUMPY_WHEEL["sha256"]
    with pytest.raises(ValueError, match="no such file"):
        wheel.provide(tmp_path, lock_path, pinned.parent, str(tmp_path / "nope.whl"))


def test_build_refuses_a_given_wheel_of_the_wrong_abi(tmp_path):
    """`python -m app.web build --numpy-wheel FILE` with a wheel for another Pyodide stops
    before any engine run with a one-line error naming the parameter."""
    bad = _fake(tmp_path / "numpy-2.6.0rc1-cp313-cp313-pyemscripten_2025_0_wasm32.whl")
    proc = subprocess.run([sys.executable, "-m", "app.web", "build", "--quick", "--out",
                           str(tmp_path / "out"), "--numpy-wheel", str(bad)], cwd=ROOT,
                          capture_output=True, text=True, timeout=600)      # hang guard
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "error: numpy_wheel=" in proc.stderr and "Traceback" not in proc.stderr
    assert "explore bundle" not in proc.stdout
