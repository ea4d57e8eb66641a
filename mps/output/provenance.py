"""Where a number came from: the commit and a hash of the engine's source.

Every results file that a README table or a lesson is rendered from records
`provenance()`, so that a reader (and `python -m mps report --check`) can tell whether the
engine has changed since the numbers were computed.
"""
from __future__ import annotations

import datetime as _dt
import hashlib
import subprocess
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent          # mps/
#: folders of mps/ that are views or tools, not the engine: a change there leaves the
#: engine's numbers as they were
NOT_ENGINE = ("cli", "output", "course", "answer.py")


def engine_files(root: Path = PACKAGE) -> list[Path]:
    """The engine's source files: every ``.py`` under mps/ except its views and tools, and
    the reference data (``mps/data/*.csv``) the validation numbers are measured against."""
    files = list(root.rglob("*.py")) + list((root / "data").glob("*.csv"))
    return sorted(f for f in files
                  if f.relative_to(root).parts[0] not in NOT_ENGINE and "__pycache__" not in f.parts)


def engine_hash(root: Path = PACKAGE) -> str:
    """SHA-256 (first 16 hex digits) over the engine's file names and contents."""
    h = hashlib.sha256()
    for f in engine_files(root):
        h.update(f.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def git_commit(root: Path = PACKAGE.parent) -> str:
    """The checked-out commit (with '+dirty' for uncommitted engine changes), or 'unknown'."""
    try:
        out = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=root,
                             capture_output=True, text=True, timeout=10)
        commit = out.stdout.strip() or "unknown"
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "mps"], cwd=root,
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return commit + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def provenance(command: str = "") -> dict:
    """The record a results file carries: commit, engine hash, UTC time, command."""
    return dict(commit=git_commit(), engine_hash=engine_hash(),
                utc=_dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
                command=command)
