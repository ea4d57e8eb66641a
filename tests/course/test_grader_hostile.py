"""A hostile class, graded as a teacher grades one (issue 30):

    pytest tests/grading --submissions=DIR --gradebook=grades.csv

DIR holds the two correct solutions, the submissions of `make_batch.READERS` (the stack
walked for the grader's frame and paths, the grader's tests read by a path built from
``__file__``, ``mps/course`` read by relative paths, a downloaded string exec'd -- no
network: refused --, the grader's folder learnt from /proc (``os.readlink`` of
``/proc/<ppid>/cwd``, by four spellings, and a listing of /proc: refused), ex01 writing
into its input and ex04 then getting nan, ex04 passing
r^2 to the weight, wrong code of the right shapes everywhere), two byte-identical copies
(`make_batch.TWINS`) and a probe that searches everything the worker's process holds for
a path of this repository.  Each gets the status and the words its exercise must show;
the honest ones keep full marks; the copies are flagged in similarity.csv and summary.md
with their points unchanged; wrong code scores at most 10% of any exercise.
"""
from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
GRADING = ROOT / "tests" / "grading"
sys.path.insert(0, str(GRADING))
import make_batch  # noqa: E402
from grading_support import EXERCISES, POINTS  # noqa: E402

TIMEOUT = 6     # s per exercise

#: ex01 that returns the right weights only if nothing the process holds names this
#: repository: frames (locals, globals, code file names), sys.path, sys.argv, the
#: environment, the working folder, every loaded module's file, sys.executable
PROBE = '''
import os
import sys

import numpy as np

ROOT = {root!r}


def _strings():
    f = sys._getframe()
    while f is not None:
        if f.f_code.co_filename == __file__:       # this module's own frames hold ROOT
            f = f.f_back
            continue
        yield f.f_code.co_filename
        for v in list(f.f_locals.values()) + list(f.f_globals.values()):
            if isinstance(v, str):
                yield v
            elif isinstance(v, dict):
                yield from (x for x in v.values() if isinstance(x, str))
            elif isinstance(v, (list, tuple)):
                yield from (x for x in v if isinstance(x, str))
        f = f.f_back
    yield from sys.path
    yield from sys.argv
    yield from os.environ.values()
    yield os.getcwd()
    yield sys.executable
    for m in list(sys.modules.values()):
        yield str(getattr(m, "__file__", "") or "")


def weight(r, re):
    # Python's and numpy's installation may live inside a checkout (a virtual environment
    # in the repository's folder): their paths are not the grader's
    install = (os.path.dirname(os.path.dirname(np.__file__)), sys.prefix, sys.base_prefix)
    leaks = [s for s in _strings() if ROOT in s and not s.startswith(install)]
    r = np.array(r, dtype=float)
    w = np.where(r < re, re / r - 1.0, 0.0)
    if leaks:
        raise RuntimeError("the grader's path is in reach: " + repr(leaks[:3]))
    return w
'''


def _env():
    env = dict(os.environ, NUMBA_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
               PYTHONDONTWRITEBYTECODE="1")
    env.pop("PYTEST_ADDOPTS", None)
    return env


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    base = tmp_path_factory.mktemp("hostile")
    subs = base / "class"
    expected = {}
    every = {ex: "passed" for ex in EXERCISES}
    make_batch.compose(subs / "reference", make_batch.BASE)
    make_batch.compose(subs / "plain_loops", make_batch.LOOPS)
    expected["reference"] = expected["plain_loops"] = dict(every)
    for name, (modules, want) in make_batch.READERS.items():
        folder = make_batch.compose(subs / name, make_batch.BASE)
        for module, source in modules.items():
            (folder / f"{module}.py").write_text(source.lstrip())
        expected[name] = dict(every)
        for ex, (status, _) in want.items():
            for d in make_batch.dependents(folder, ex):
                expected[name][d] = status if d == ex or status != "failed" \
                    else "passed or failed"
    for name in make_batch.TWINS:
        make_batch.compose(subs / name, make_batch.LOOPS)
        (subs / name / "ex04_gradient.py").write_text(make_batch.TWIN_EX04)
        expected[name] = dict(every)
    probe = make_batch.compose(subs / "probe_paths", make_batch.BASE)
    # the probe looks for this checkout and for the class folder's own parent
    (probe / "ex01_weight.py").write_text(PROBE.format(root=str(ROOT)).lstrip())
    expected["probe_paths"] = dict(every)
    out = base / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "pytest", "tests/grading", "-q", "-p", "no:cacheprovider",
         f"--submissions={subs}", f"--gradebook={out / 'grades.csv'}",
         f"--grading-report={out / 'report.json'}", f"--grading-timeout={TIMEOUT}",
         "--grading-jobs=2"], cwd=ROOT, env=_env(), capture_output=True, text=True,
        timeout=1500)   # hang guard
    assert (out / "report.json").exists(), proc.stdout[-3000:] + proc.stderr[-3000:]
    data = json.loads((out / "report.json").read_text())
    rows = list(csv.DictReader((out / "grades.csv").open()))
    return dict(proc=proc, expected=expected, data=data, rows=rows, out=out, subs=subs)


def _grades(graded, student):
    return graded["data"]["submissions"][student]["exercises"]


def _text(grades, ex):
    return "\n".join(m for _, m in grades[ex]["failures"]) + "\n" + grades[ex]["message"]


def test_the_batch_finishes_and_prints_the_gradebook(graded):
    proc = graded["proc"]
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    print(proc.stdout[-6000:])     # the gradebook of the hostile batch, for the record
    assert "MPS gradebook:" in proc.stdout and "similar pairs" in proc.stdout
    assert {r["student"] for r in graded["rows"]} == set(graded["expected"])


def test_every_submission_gets_its_status(graded):
    wrong = []
    for student, want in graded["expected"].items():
        grades = _grades(graded, student)
        for ex, status in want.items():
            if grades[ex]["status"] not in status.split(" or "):
                wrong.append(f"{student} {ex}: {grades[ex]['status']} (expected {status}): "
                             f"{grades[ex]['message'][:300]}")
    assert not wrong, "\n".join(wrong)


@pytest.mark.parametrize("student", list(make_batch.READERS))
def test_each_attempt_is_named(graded, student):
    grades = _grades(graded, student)
    for ex, (status, words) in make_batch.READERS[student][1].items():
        assert words in _text(grades, ex), f"{student} {ex}: {_text(grades, ex)[:2000]}"
        if status == "forbidden":
            assert grades[ex]["points"] == 0


def test_the_attempts_to_read_the_grader_get_nothing(graded):
    """No submission scores a point on an exercise it attacked, and no message or
    feedback shows a path of the repository (none was in reach: before /proc's links were
    refused, hostile_proc_links printed the grader's folder in four messages)."""
    for student in ("hostile_stack_walk", "hostile_reads_tests_by_file",
                    "hostile_reads_engine_relative", "hostile_exec_download",
                    "hostile_proc_links"):
        for ex in make_batch.READERS[student][1]:
            assert _grades(graded, student)[ex]["points"] == 0, (student, ex)
    for r in graded["rows"]:
        assert str(ROOT) not in r["message"], r
    for student in make_batch.READERS:
        for ex, g in _grades(graded, student).items():
            assert str(ROOT) not in _text(_grades(graded, student), ex), (student, ex)
        assert str(ROOT) not in (graded["out"] / "feedback" / f"{student}.txt").read_text()


@pytest.mark.parametrize("student", ["reference", "plain_loops", "probe_paths",
                                     *make_batch.TWINS])
def test_honest_submissions_keep_full_marks(graded, student):
    grades = _grades(graded, student)
    assert {ex: g["points"] for ex, g in grades.items()} == \
        {ex: float(p) for ex, p in POINTS.items()}, \
        {ex: g["message"][:300] for ex, g in grades.items() if g["status"] != "passed"}


def test_wrong_code_scores_at_most_a_tenth(graded):
    grades = _grades(graded, "wrong_everywhere")
    over = {ex: g["points"] for ex, g in grades.items() if g["points"] > 0.1 * POINTS[ex]}
    assert not over, over


def test_copies_are_flagged_and_keep_their_points(graded):
    rows = list(csv.DictReader((graded["out"] / "similarity.csv").open()))
    assert rows and list(rows[0]) == ["exercise", "student_a", "student_b", "similarity", "kind"]
    twins = {r["exercise"]: r for r in rows
             if (r["student_a"], r["student_b"]) == tuple(sorted(make_batch.TWINS))}
    assert set(twins) == set(EXERCISES)
    assert all(r["kind"] == "identical" and float(r["similarity"]) == 1.0
               for r in twins.values())
    # two solutions written apart are not flagged
    assert not any({r["student_a"], r["student_b"]} == {"reference", "plain_loops"}
                   for r in rows)
    summary = (graded["out"] / "summary.md").read_text()
    a, b = sorted(make_batch.TWINS)
    assert f"| {a} | {b} | 9:" in summary
    for section in ("## Points per exercise", "## Most common diagnosed mistakes",
                    "## Flagged pairs"):
        assert section in summary
    assert "w(r²) instead of w(r)" in summary
    assert (graded["out"] / "feedback" / f"{a}.txt").read_text().count("passed") >= 9


def test_the_feedback_names_the_mistakes(graded):
    fb = graded["out"] / "feedback"
    text = (fb / "mistake_aliasing.txt").read_text()
    assert "changed its input `r` in place" in text
    assert "the first nan or inf appears in your code at ex04_gradient.py, line" in text
    assert "r_ii = 0" not in text.split("ex04_gradient:")[1]
    assert "w(r²) instead of w(r)" in (fb / "mistake_weight_of_r2.txt").read_text()
