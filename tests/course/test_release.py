"""The student edition (`python -m lessons.release OUT`, issue 30): what it holds, that it
holds no solution, and that the lessons run in it with the stubs.

- The edition has the notebooks (outputs cleared), the stubs, the engine; not
  ``mps/course/solutions.py``, not ``tests/`` (oracles, alternatives, mutants).
- The body of every solution function -- `mps.course.solutions` (the oracle), the correct
  alternatives of ``tests/grading/alternatives`` and the grader's own dense-by-hand oracles
  in ``tests/grading/test_ex*.py`` -- is searched for in every ``.py`` file and every
  notebook code cell of the edition, normalised by ``ast.unparse`` (so that another
  indentation or comment does not hide it): none may appear, neither as the body of a
  function there nor inside a longer text.
- Every lesson runs top to bottom in the edition with the stubs, the engine imported from
  the edition (a first cell checks it, and that `mps.course.solutions` is not there), with
  the results files the edition carries (lessons 00, 06d, 08, 08b, 09 read them); lesson 02
  also runs with a student's own (correct) files in its exercises folder.  This is the
  only place the lessons are executed: a run in the repository would check nothing more
  (the edition's engine and notebooks are the repository's, minus the oracle), so
  test_notebooks.py only checks that they are stored without outputs.  All lessons share
  one edition, and its numba cache starts from the repository's (`_warm_cache`), so the
  compile is not paid again here when the repository's cache is warm.
"""
from __future__ import annotations

import ast
import json
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
from lessons import release  # noqa: E402

GRADING = ROOT / "tests" / "grading"
#: every lesson, run only here (in the edition), not a second time in the checkout
RUN_IN_EDITION = sorted(p.stem for p in (ROOT / "lessons").glob("[0-9][0-9]*_*.ipynb"))
#: a lesson's cells run for 5-60 s; 10 min per cell means something hangs, not a busy machine
CELL_TIMEOUT_S = 600   # hang guard


@pytest.fixture(scope="module")
def edition(tmp_path_factory):
    out = tmp_path_factory.mktemp("edition") / "student-edition"
    proc = subprocess.run([sys.executable, "-m", "lessons.release", str(out)], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)   # hang guard
    assert proc.returncode == 0, proc.stderr
    assert "student edition:" in proc.stdout
    assert not list(out.rglob("*.nb[ic]"))          # the edition ships no numba cache
    _warm_cache(out)
    return out


def _bodies(source: str):
    """{function name: ast.unparse of its body without the docstring} of every function
    (also nested ones) in ``source``."""
    out = {}
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and \
                    isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str):
                body = body[1:]
            if body:
                out[node.name] = "\n".join(ast.unparse(s) for s in body)
    return out


def _solution_bodies():
    """(where, body) of every solution function the edition must not hold."""
    files = [ROOT / "mps" / "course" / "solutions.py"]
    files += sorted((GRADING / "alternatives").rglob("*.py"))
    found = []
    for f in files:
        for name, body in _bodies(f.read_text()).items():
            found.append((f"{f.relative_to(ROOT)}:{name}", body))
    for f in sorted(GRADING.glob("test_ex*.py")):      # the grader's own oracles
        for name, body in _bodies(f.read_text()).items():
            if not name.startswith("test_"):
                found.append((f"{f.relative_to(ROOT)}:{name}", body))
    # a one-line body (`return x`) says nothing about who wrote it: only real code counts
    return [(w, b) for w, b in found if b.count("\n") >= 1 or len(b) >= 60]


def _edition_sources(out: Path):
    """(path, source) of every .py file and every notebook's code cells in the edition."""
    for p in sorted(out.rglob("*.py")):
        yield p, p.read_text()
    for p in sorted(out.rglob("*.ipynb")):
        for k, cell in enumerate(json.loads(p.read_text())["cells"]):
            if cell["cell_type"] == "code":
                src = "".join(cell["source"])
                src = "\n".join("" if ln.lstrip().startswith(("%", "!")) else ln
                                for ln in src.splitlines())
                yield Path(f"{p}#cell{k}"), src


def test_edition_holds_the_lessons_stubs_and_engine_and_no_grader(edition):
    names = {p.name for p in edition.iterdir()}
    assert names == {"README.md", "requirements.txt", "lessons", "mps", "benchmarks", "results"}
    lessons = sorted(p.name for p in (ROOT / "lessons").glob("*.ipynb"))
    assert sorted(p.name for p in (edition / "lessons").glob("*.ipynb")) == lessons
    for nb in (edition / "lessons").glob("*.ipynb"):
        cells = json.loads(nb.read_text())["cells"]
        assert not any(c.get("outputs") or c.get("execution_count") for c in cells
                       if c["cell_type"] == "code"), nb.name
    stubs = sorted(p.name for p in (ROOT / "lessons" / "exercises").glob("ex*.py"))
    assert sorted(p.name for p in (edition / "lessons" / "exercises").glob("ex*.py")) == stubs
    for s in stubs:    # the stubs themselves, byte for byte
        assert (edition / "lessons" / "exercises" / s).read_bytes() == \
            (ROOT / "lessons" / "exercises" / s).read_bytes()
    assert (edition / "mps" / "course" / "engine_stages.py").is_file()
    assert not (edition / "mps" / "course" / "solutions.py").exists()
    assert not list(edition.rglob("tests")) and not list(edition.rglob("alternatives"))
    assert not list(edition.rglob("mutants")) and not list(edition.rglob("mistakes.py"))
    assert sorted(p.name for p in (edition / "results").iterdir()) == \
        ["answer.json", "convergence.json", "hydrographs.json", "pond-slope.json",
         "schemes.json"]
    assert "-e ." not in (edition / "requirements.txt").read_text().split()
    assert (edition / "lessons" / "timings.json").read_bytes() == \
        (ROOT / "lessons" / "timings.json").read_bytes()      # lesson 00 prints from it


def test_no_solution_body_anywhere_in_the_edition(edition):
    bodies = _solution_bodies()
    assert len(bodies) >= 30, [w for w, _ in bodies]      # the search really has something
    in_edition = {}
    texts = []
    for path, src in _edition_sources(edition):
        try:
            tree_text = ast.unparse(ast.parse(src))
        except SyntaxError:
            tree_text = src
        texts.append((path, tree_text))
        for name, body in _bodies(tree_text).items():
            in_edition.setdefault(body, []).append(f"{path}:{name}")
    leaks = [f"{where} is in {in_edition[body]}" for where, body in bodies if body in in_edition]
    leaks += [f"{where} is inside {path}" for where, body in bodies for path, text in texts
              if body in text]
    assert not leaks, "\n".join(leaks)


def test_the_search_finds_a_solution_that_is_there(tmp_path):
    """The search of the previous test fails when a solution is copied in: a vectorised
    alternative pasted into a stub, reindented and with its names kept."""
    src = (GRADING / "alternatives" / "vectorised" / "ex04_gradient.py").read_text()
    pasted = "import numpy as np\n\nif True:\n" + textwrap.indent(src, "    ")
    bodies = dict(_solution_bodies())
    body = bodies["tests/grading/alternatives/vectorised/ex04_gradient.py:gradient"]
    assert body in _bodies(ast.unparse(ast.parse(pasted))).values()


def test_release_refuses_a_folder_that_is_not_empty(tmp_path):
    (tmp_path / "x.txt").write_text("mine")
    with pytest.raises(ValueError, match=r"^out=.* is not empty"):
        release.release(tmp_path)
    with pytest.raises(ValueError, match=r"^out=.* inside the repository"):
        release.release(ROOT / "lessons" / "out")
    assert (tmp_path / "x.txt").read_text() == "mine"


def _run_notebook(path: Path, edition: Path):
    import nbformat
    from app.nbrun import NotebookRunner
    nb = nbformat.read(path, as_version=4)
    # the engine must come from the edition, never from the repository
    nb.cells.insert(0, nbformat.v4.new_code_cell(
        "import mps, pathlib\n"
        f"assert pathlib.Path(mps.__file__).resolve().is_relative_to({str(edition)!r}), "
        "mps.__file__\n"
        "import importlib.util\n"
        "assert importlib.util.find_spec('mps.course.solutions') is None"))
    client = NotebookRunner(nb, timeout=CELL_TIMEOUT_S, kernel_name="python3",
                            resources={"metadata": {"path": str(path.parent)}})
    client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors, f"{path.name}: {errors[0].get('ename')}: {errors[0].get('evalue')}"
    return nb


def _warm_cache(edition: Path) -> int:
    """Copy the repository's numba cache files (``mps/**/__pycache__/*.nbi, *.nbc``) to the
    same places in ``edition``; returns how many.  numba keys an entry by the source file's
    size and modification time and the function's bytecode, not by its folder, and the
    release copies the sources with their times, so a warm repository gives a warm
    edition; a stale or missing entry is compiled afresh, as in any checkout.  (The edition
    itself ships no cache: the release leaves these files out.)"""
    n = 0
    for f in (ROOT / "mps").rglob("__pycache__/*.nb[ic]"):
        dst = edition / f.relative_to(ROOT)
        if dst.parent.parent.is_dir():
            dst.parent.mkdir(exist_ok=True)
            shutil.copy2(f, dst)
            n += 1
    return n


@pytest.fixture
def edition_path(edition, monkeypatch):
    """The kernel imports from the edition (as a student starts Jupyter in it), with numba's
    cache beside the edition's own sources (in-tree, as a student's)."""
    monkeypatch.setenv("PYTHONPATH", str(edition))
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    return edition


@pytest.mark.parametrize("lesson", RUN_IN_EDITION)
def test_lesson_runs_in_the_edition_with_the_stubs(edition_path, lesson):
    _run_notebook(edition_path / "lessons" / f"{lesson}.ipynb", edition_path)


def test_lesson_runs_in_the_edition_with_a_students_files(edition_path, tmp_path):
    """Lesson 02 with a student's own (correct) exercises: its check cell compares them."""
    work = tmp_path / "lessons"
    shutil.copytree(edition_path / "lessons", work)
    for p in (GRADING / "alternatives" / "plain_loops").glob("*.py"):
        shutil.copy(p, work / "exercises" / p.name)
    nb = _run_notebook(work / "02_weight.ipynb", edition_path)
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                   for o in c.get("outputs", []))
    assert "yours" in text and "DIFFERENT" not in text and "is still the stub" not in text
