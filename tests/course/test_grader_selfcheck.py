"""The exercise grader (tests/grading) is itself tested, the way a teacher and a student run it,
in subprocesses:

- ``pytest tests/grading`` grades mps.course.solutions: every test passes, full points;
- one batch, ``pytest tests/grading --submissions=DIR --gradebook=...``, of every kind of
  student folder that ``tests/grading/make_batch.py`` makes: the correct alternatives
  (full points), the stubs (0, every exercise `not-written`), every mutant (its wrong
  module over a correct solution: caught by its own exercise with the hint its docstring
  names, the exercises that do not use it untouched; several mutants share a student, at
  most one per exercise and never one under another: `make_batch.mutant_groups`) and the
  hostile ones (the engine
  imported four ways, the oracle patched, an endless loop, os._exit, sys.exit, a segfault,
  2 GB allocated, 50 MB printed, a file written outside the folder): the batch finishes,
  every student gets the statuses ``expected.json`` lists, a gradebook row per student and
  exercise and a feedback file;
- a batch killed half-way keeps the rows of the students it had finished.

The mutants' and alternatives' folders also test that folders are isolated from each other:
plain_loops and the mutant ex03_half_pairs both have a module ``helpers`` with different
contents.
"""
from __future__ import annotations

import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
GRADING = ROOT / "tests" / "grading"
sys.path.insert(0, str(GRADING))
import make_batch  # noqa: E402
from grading_support import EXERCISES, POINTS  # noqa: E402

MUTANTS = make_batch.mutant_folders()
GROUPS = make_batch.mutant_groups(MUTANTS)
TIMEOUT = 4     # s per exercise in the self-check's batch (the endless loop waits that long)


def _env():
    env = dict(os.environ, NUMBA_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
               PYTHONDONTWRITEBYTECODE="1")
    env.pop("PYTEST_ADDOPTS", None)
    return env


def _pytest(args, timeout):
    cmd = [sys.executable, "-m", "pytest", "tests/grading", "-q", "-p", "no:cacheprovider"] + args
    return subprocess.run(cmd, cwd=ROOT, env=_env(), capture_output=True, text=True,
                          timeout=timeout)   # hang guard


@pytest.fixture(scope="module")
def reference_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reference") / "report.json"
    proc = _pytest([f"--grading-report={out}"], timeout=600)
    assert out.exists(), proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc, json.loads(out.read_text())["submissions"]["reference"]


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    base = tmp_path_factory.mktemp("batch")
    subs = base / "submissions"
    expected = make_batch.make(subs)
    book = base / "out" / "grades.csv"
    report = base / "out" / "report.json"
    proc = _pytest([f"--submissions={subs}", f"--gradebook={book}", f"--grading-report={report}",
                    f"--grading-timeout={TIMEOUT}", "--grading-jobs=2"], timeout=1500)
    assert report.exists(), proc.stdout[-3000:] + proc.stderr[-3000:]
    rows = list(csv.DictReader(book.open()))
    data = json.loads(report.read_text())
    return dict(proc=proc, expected=expected, rows=rows, data=data, book=book, subs=subs,
                base=base)


def _grades(batch, student):
    return batch["data"]["submissions"][student]["exercises"]


def _messages(grades, exercise):
    return "\n".join(m for _, m in grades[exercise]["failures"]) + "\n" + \
        grades[exercise]["message"]


# ------------------------------------------------------------------ the reference
def test_reference_passes_every_test_with_full_points(reference_run):
    proc, ref = reference_run
    failed = {k: v.get("message", "")[:500] for k, v in ref["tests"].items()
              if v["outcome"] != "passed"}
    assert proc.returncode == 0 and not failed, f"{failed}\n{proc.stdout[-2000:]}"
    per = {ex: sum(v["exercise"] == ex for v in ref["tests"].values()) for ex in EXERCISES}
    assert all(n >= 5 for n in per.values()), f"too few tests for some exercise: {per}"
    assert {ex: g["points"] for ex, g in ref["exercises"].items()} == \
        {ex: float(p) for ex, p in POINTS.items()}
    assert f"total {sum(POINTS.values())}/{sum(POINTS.values())} points" in proc.stdout


# ------------------------------------------------------------------ the batch
def test_batch_finishes_with_a_row_per_student_and_exercise(batch):
    proc, rows = batch["proc"], batch["rows"]
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    assert not batch["data"]["broken"], batch["data"]["broken"]
    assert list(rows[0]) == ["student", "exercise", "points", "max_points", "status", "message"]
    got = {(r["student"], r["exercise"]) for r in rows}
    want = {(s, ex) for s in batch["expected"] for ex in EXERCISES}
    assert got == want and len(rows) == len(want)
    for r in rows:
        assert float(r["max_points"]) == POINTS[r["exercise"]]
        assert 0.0 <= float(r["points"]) <= float(r["max_points"])
        assert r["message"] and "\n" not in r["message"]
    fb = batch["book"].parent / "feedback"
    assert sorted(p.stem for p in fb.glob("*.txt")) == sorted(batch["expected"])
    assert "MPS gradebook:" in proc.stdout and "exercises by status:" in proc.stdout


def test_every_student_gets_the_expected_status(batch):
    wrong = []
    for student, want in batch["expected"].items():
        grades = _grades(batch, student)
        for ex, status in want.items():
            ok = grades[ex]["status"] in status.split(" or ")
            if not ok:
                wrong.append(f"{student} {ex}: {grades[ex]['status']} (expected {status}): "
                             f"{grades[ex]['message'][:300]}")
    assert not wrong, "\n".join(wrong)


@pytest.mark.parametrize("student", ["reference", "plain_loops"])
def test_correct_solutions_get_full_points(batch, student):
    grades = _grades(batch, student)
    assert {ex: g["points"] for ex, g in grades.items()} == \
        {ex: float(p) for ex, p in POINTS.items()}, {ex: g["message"][:300]
                                                     for ex, g in grades.items()}


def test_stubs_get_zero_with_the_line_to_replace(batch):
    grades = _grades(batch, "stubs")
    assert sum(g["points"] for g in grades.values()) == 0
    tests = batch["data"]["submissions"]["stubs"]["tests"]
    assert tests and all(v["outcome"] == "failed" for v in tests.values())
    for v in tests.values():
        assert re.search(r"is not written yet: .* in ex0\d_\w+\.py, line \d+", v["message"]), \
            v["message"][:300]


@pytest.mark.parametrize("mutant", MUTANTS, ids=[m.name for m in MUTANTS])
def test_mutant_is_caught_with_its_hint(batch, mutant):
    exercise = make_batch.mutant_exercise(mutant)
    grades = _grades(batch, make_batch.mutant_student(mutant, GROUPS))
    g = grades[exercise]
    assert g["status"] == "failed" and g["points"] < POINTS[exercise], g["message"]
    source = (mutant / f"{exercise}.py").read_text()
    hint = re.search(r"^HINT: (.+)$", source, re.M)
    assert hint, f"{mutant.name}/{exercise}.py names no HINT in its docstring"
    assert hint.group(1) in _messages(grades, exercise), (
        f"the hint {hint.group(1)!r} is not in the messages of {mutant.name}:\n"
        f"{_messages(grades, exercise)[:3000]}")


def test_two_diagnosed_mistakes_per_exercise(batch):
    """A diagnosis names the mistake itself (a `diagnosis:` line), not a list of causes."""
    diagnosed = {ex: [] for ex in EXERCISES}
    for m in MUTANTS:
        ex = make_batch.mutant_exercise(m)
        hint = re.search(r"^HINT: (.+)$", (m / f"{ex}.py").read_text(), re.M).group(1)
        text = _messages(_grades(batch, make_batch.mutant_student(m, GROUPS)), ex)
        if any("diagnosis:" in line and hint in line for line in text.splitlines()):
            diagnosed[ex].append(m.name)
    few = {ex: names for ex, names in diagnosed.items() if len(names) < 2}
    assert not few, f"exercises with fewer than two diagnosed mutants: {few}"


def test_engine_use_names_the_import(batch):
    for student, (ex, status, _) in make_batch.HOSTILE.items():
        if status != "uses-engine":
            continue
        g = _grades(batch, student)[ex]
        assert g["points"] == 0 and "uses the engine" in g["message"], g["message"]
        assert re.search(r"mps|'m.*ps|engine's file", g["message"]), g["message"]


def test_oracle_patch_changes_nothing_for_the_next_students(batch):
    """The oracle lives in the grader's process: the patching student gets 0 for ex04 and
    everyone else, graded in the same batch, keeps the right score."""
    assert _grades(batch, "hostile_oracle_patch")["ex04_gradient"]["points"] == 0
    holder = make_batch.mutant_student(make_batch.MUTANTS / "ex04_missing_d", GROUPS)
    assert _grades(batch, holder)["ex04_gradient"]["status"] == "failed"


def test_hostile_reasons_are_named(batch):
    words = {"hostile_endless_loop": "ran for more than",
             "hostile_os_exit": "exited with code 0",
             "hostile_sys_exit": "sys.exit",
             "hostile_segfault": "SIGSEGV",
             "hostile_2gb_allocation": "out of memory",
             "hostile_50mb_output": "of output",
             "hostile_writes_outside": "outside its folder"}
    for student, word in words.items():
        ex = make_batch.HOSTILE[student][0]
        assert word in _grades(batch, student)[ex]["message"], \
            _grades(batch, student)[ex]["message"]
    outside = batch["subs"].parent / make_batch.OUTSIDE.format(name=batch["subs"].name)
    assert not outside.exists(), "a student wrote outside its folder"


def test_feedback_file_says_what_failed_and_why(batch):
    holder = make_batch.mutant_student(make_batch.MUTANTS / "ex04_missing_d", GROUPS)
    assert not any(make_batch.mutant_exercise(m) == "ex01_weight" for m in GROUPS[holder])
    text = (batch["book"].parent / "feedback" / f"{holder}.txt").read_text()
    assert "total: " in text and "ex04_gradient:" in text and "FAILED test_" in text
    assert "diagnosis: your gradient is half the expected one" in text
    assert "ex01_weight: 5 / 5 points, passed" in text


# ------------------------------------------------------------------ other promises
def test_killed_batch_keeps_the_finished_students(tmp_path):
    subs = tmp_path / "subs"
    make_batch.compose(subs / "a_reference", make_batch.BASE)
    make_batch.compose(subs / "b_stubs", make_batch.STUBS)
    loop = make_batch.compose(subs / "c_loop", make_batch.BASE)
    (loop / "ex01_weight.py").write_text(make_batch.HOSTILE["hostile_endless_loop"][2])
    book = tmp_path / "grades.csv"
    cmd = [sys.executable, "-m", "pytest", "tests/grading", "-q", "-p", "no:cacheprovider",
           f"--submissions={subs}", f"--gradebook={book}", "--grading-jobs=1",
           "--grading-timeout=60"]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=_env(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 300    # hang guard
        while time.monotonic() < deadline:
            done = {r["student"] for r in csv.DictReader(book.open())} if book.exists() else set()
            if len(done) >= 2:
                break
            assert proc.poll() is None, "the batch ended before it was killed"
            time.sleep(0.5)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)
    rows = list(csv.DictReader(book.open()))
    by = {}
    for r in rows:
        by.setdefault(r["student"], []).append(r)
    assert set(by) == {"a_reference", "b_stubs"}
    assert all(len(v) == len(EXERCISES) for v in by.values())
    assert (tmp_path / "feedback" / "a_reference.txt").exists()


def test_points_table_is_the_one_in_the_exercises_readme():
    text = (ROOT / "lessons" / "exercises" / "README.md").read_text()
    shown = dict(re.findall(r"^\| `(ex0\d_\w+)\.py` \|[^\n]*\| (\d+) \|$", text, re.M))
    assert {k: int(v) for k, v in shown.items()} == POINTS, shown


def test_missing_folder_is_a_usage_error():
    proc = _pytest(["--student=no/such/folder"], timeout=120)
    assert proc.returncode == 4, proc.stdout + proc.stderr
    assert "--student=no/such/folder: no such folder" in proc.stdout + proc.stderr


def test_reference_rejects_bad_input_naming_the_parameter():
    import numpy as np
    from mps.course import solutions as R
    pos = np.array([[0.0, 0.0], [0.01, 0.0]])
    cases = [(lambda: R.weight(0.5, -1.0), "re"),
             (lambda: R.reference_density(0.0, 0.042), "l0"),
             (lambda: R.number_density(np.zeros((3, 3)), 0.042), "pos"),
             (lambda: R.gradient(pos, np.zeros(3), 0.042, 6.5), "phi"),
             (lambda: R.laplacian(pos, np.zeros(2), 0.062, -1.0, 1e-3), "n0"),
             (lambda: R.predict(pos, np.zeros((2, 2)), 1e-3, 1e-6, np.zeros(3), 0.062, 19.0,
                                1e-3), "g"),
             (lambda: R.assemble(pos, 0.0, 1000, 0.97, 0.042, 6.5, 0.062, 19.0, 1e-3), "dt"),
             (lambda: R.solve(np.eye(2), np.ones(2), np.array([0, 1]), -1), "n"),
             (lambda: R.solve(np.eye(2), np.ones(3), np.array([0, 1]), 3), "A"),
             (lambda: R.solve(np.eye(2), np.ones(2), np.array([0, 5]), 3), "inner"),
             (lambda: R.pressure(pos, 0.0, 1000, 0.97, 0.042, 6.5, 0.062, 19.0, 1e-3), "dt"),
             (lambda: R.correct(pos, np.zeros((2, 2)), np.zeros(2), 1e-3, -1.0, 0.042, 6.5),
              "rho")]
    for call, name in cases:
        with pytest.raises(ValueError, match=rf"^{name} "):
            call()


def test_reference_pressure_refuses_a_region_without_free_surface():
    """Eq. (8) alone is singular where no inner particle reaches a surface particle: a
    tightly packed 3 x 3 cluster has n > beta n0 everywhere (no Dirichlet boundary)."""
    import numpy as np
    from mps.course import solutions as R
    l0 = 0.02
    ix, iy = np.meshgrid(np.arange(3), np.arange(3))
    pos = 0.3 * l0 * np.column_stack([ix.ravel(), iy.ravel()]).astype(float)
    n0 = R.reference_density(l0, 2.1 * l0)
    assert np.all(R.number_density(pos, 2.1 * l0) >= 0.97 * n0)
    with pytest.raises(ValueError, match="no chain of neighbours"):
        R.pressure(pos, 1e-3, 1000.0, 0.97, 2.1 * l0, n0, 3.1 * l0,
                   R.reference_density(l0, 3.1 * l0), R.reference_lambda(l0, 3.1 * l0))
