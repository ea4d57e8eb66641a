"""The linter runs as a test (CI runs the README's test command only).

ruff (pinned in requirements.txt) with the rules of pyproject.toml's ``[tool.ruff]``
(syntax errors, undefined names, unused imports and variables, redefinitions) over the
project's Python: the engine, the app, the benchmarks, the tests.  The lessons' notebooks
and the student's exercise files are left out (pyproject.toml says why).
"""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PATHS = ("mps", "app", "benchmarks", "tests")


def ruff() -> list[str]:
    """The ruff of this environment (the pinned one); a missing one fails the test: it
    is a requirement, like pytest."""
    exe = Path(sys.executable).parent / "ruff"
    if exe.exists():
        return [str(exe)]
    found = shutil.which("ruff")
    assert found, "ruff is not installed: pip install -r requirements.txt"
    return [found]


def test_ruff_finds_nothing():
    out = subprocess.run(ruff() + ["check", "--no-cache", "--output-format", "concise",
                                   *PATHS], cwd=ROOT, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr


def test_the_rules_catch_an_unused_import_and_an_undefined_name(tmp_path):
    """The configured rules do fire (the test above could not pass by checking nothing)."""
    bad = tmp_path / "bad.py"
    bad.write_text("import os\n\n\ndef f():\n    return undefined_name\n")
    out = subprocess.run(ruff() + ["check", "--no-cache", "--config",
                                   str(ROOT / "pyproject.toml"), "--output-format",
                                   "concise", str(bad)], cwd=tmp_path, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 1
    assert "F401" in out.stdout and "F821" in out.stdout
