"""The student edition: what a teacher hands out (as nbgrader's release step).

    python -m lessons.release OUT [--force]

writes into the folder OUT (which must not exist yet, or be empty; ``--force`` replaces
it):

- ``lessons/``: every notebook with its outputs cleared, the lessons' README, the lessons'
  measured runtimes ``lessons/timings.json`` (lesson 00 prints the cold first-run time from
  it), and ``lessons/exercises/`` with the exercise stubs (they raise NotImplementedError)
  and their README;
- ``mps/``: the engine, which the lessons use, *without* ``mps/course/solutions.py`` (the
  grader's oracle); where a lesson needs a solved stage it uses the engine's own function
  (`mps.course.engine_stages`);
- ``benchmarks/schemes.py`` (lesson 06d uses it) and the results the lessons read,
  ``results/convergence.json``, ``results/pond-slope.json``, ``results/answer.json``,
  ``results/hydrographs.json`` and ``results/schemes.json`` (simulation outputs: they hold
  no exercise's answer);
- ``requirements.txt`` and a README saying what the folder is.

Not written: ``tests/`` (the grader: its oracles, ``alternatives/`` -- correct solutions --,
``mutants/``, ``mistakes.py``), ``mps/course/solutions.py``, the other results, the
dashboard (``app/``).  The teacher keeps the repository (the grader); the folder OUT goes to
the students.  ``tests/course/test_release.py`` builds an edition, runs every lesson in it
with the stubs, and searches it for the body of every solution function.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LESSONS = ROOT / "lessons"

#: what the student edition holds besides the lessons: (source, destination) relative paths
FILES = [("benchmarks/__init__.py", "benchmarks/__init__.py"),
         ("benchmarks/schemes.py", "benchmarks/schemes.py"),
         ("results/convergence.json", "results/convergence.json"),
         ("results/pond-slope.json", "results/pond-slope.json"),
         # the one answer (lessons 00, 08, 08b, 09: mps.answer) and lesson 08b's hydrographs
         ("results/answer.json", "results/answer.json"),
         ("results/hydrographs.json", "results/hydrographs.json"),
         ("results/schemes.json", "results/schemes.json"),
         # the runtimes lesson 00 prints (python -m lessons.timings; no exercise's answer)
         ("lessons/timings.json", "lessons/timings.json")]
#: never in the edition (relative to the repository): the grader's oracle
WITHHELD = ("mps/course/solutions.py",)
#: requirement lines the students do not need (the grader's, the dashboard's browser tests)
NOT_FOR_STUDENTS = ("-e ", "pytest", "playwright", "voila")

README = """# MPS by the weir: the student edition

The lessons (`lessons/`, open them with `jupyter lab lessons/`) and the exercises
(`lessons/exercises/`, nine stubs that raise `NotImplementedError` until you write them),
with the engine they use (`mps/`). Install what they need with
`pip install -r requirements.txt`, and start Jupyter from this folder with it on the path
(`PYTHONPATH=. jupyter lab lessons/`).

Each lesson ends with its exercise and a cell that compares your function with the
engine's own (`mps.course.engine_stages`); until you have written a stage, a lesson that
needs it uses the engine's function and says so. Hand in your `lessons/exercises/` folder
(the nine `exNN_*.py` files and any helper modules of your own): your teacher grades it.

Made by `python -m lessons.release` from the course's repository.
"""


def clear_outputs(path: Path) -> dict:
    """The notebook at ``path`` with every code cell's outputs and execution count cleared."""
    nb = json.loads(path.read_text())
    for cell in nb.get("cells", []):
        if cell.get("cell_type") == "code":
            cell["outputs"] = []
            cell["execution_count"] = None
    return nb


def _copy(src: Path, dst: Path):
    dst.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy2(src, dst)


def _ignore(directory, names):
    return [n for n in names if n == "__pycache__" or n.endswith((".pyc", ".nbi", ".nbc"))]


def release(out, *, force=False) -> list:
    """Write the student edition into ``out``; returns the files written (relative)."""
    out = Path(out).expanduser().resolve()
    if out == ROOT or ROOT in out.parents and out.parts[len(ROOT.parts)] in (
            "mps", "lessons", "tests", "app", "benchmarks", "results"):
        raise ValueError(f"out={str(out)!r} is inside the repository's own folders; give a "
                         f"folder outside them (e.g. ../student-edition)")
    if out.exists() and not out.is_dir():
        raise ValueError(f"out={str(out)!r} is a file; give a folder (new or empty)")
    if out.exists() and any(out.iterdir()):
        if not force:
            raise ValueError(f"out={str(out)!r} is not empty; give a new or empty folder, or "
                             f"--force to replace it")
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    # the engine, without the oracle
    shutil.copytree(ROOT / "mps", out / "mps", ignore=_ignore)
    for rel in WITHHELD:
        (out / rel).unlink(missing_ok=True)
    # the lessons: notebooks cleared, the README, the stubs
    (out / "lessons").mkdir()
    for nb in sorted(LESSONS.glob("*.ipynb")):
        (out / "lessons" / nb.name).write_text(
            json.dumps(clear_outputs(nb), indent=1, ensure_ascii=False) + "\n")
    _copy(LESSONS / "README.md", out / "lessons" / "README.md")
    for p in sorted((LESSONS / "exercises").iterdir()):
        if p.is_file() and (p.suffix == ".py" or p.name == "README.md"):
            _copy(p, out / "lessons" / "exercises" / p.name)
    for src, dst in FILES:
        _copy(ROOT / src, out / dst)
    reqs = [line for line in (ROOT / "requirements.txt").read_text().splitlines()
            if not line.strip().startswith(NOT_FOR_STUDENTS)]
    (out / "requirements.txt").write_text("\n".join(reqs) + "\n")
    (out / "README.md").write_text(README)
    return sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m lessons.release",
                                 description="Write the student edition (the lessons, the "
                                             "exercise stubs and the engine; no solutions).")
    ap.add_argument("out", help="the folder to write (new or empty)")
    ap.add_argument("--force", action="store_true", help="replace OUT if it is not empty")
    args = ap.parse_args(argv)
    try:
        files = release(args.out, force=args.force)
    except ValueError as exc:
        ap.error(str(exc))
    print(f"student edition: {len(files)} files in {Path(args.out).resolve()} (hand this "
          f"folder to the students; the grader stays in the repository)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
