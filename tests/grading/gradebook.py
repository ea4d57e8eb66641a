"""Points, statuses, the gradebook and the feedback files; batch grading.

An exercise's status, from its tests and what stopped it (if anything):

| status        | when                                              | points                  |
|---------------|---------------------------------------------------|-------------------------|
| `passed`      | every test passed                                 | all                     |
| `failed`      | some tests failed                                 | weight x `points_share` |
| `not-written` | the stub: every test says NotImplementedError      | 0                       |
| `missing`     | no file exNN_....py in the folder                 | 0                       |
| `timeout`     | its code ran past the wall-clock limit            | the tests passed before |
| `crashed`     | the process running it died (segfault, os._exit,  | the tests passed before |
|               | sys.exit, out of memory, too much output)         |                         |
| `uses-engine` | it imports the engine or reads its files          | 0                       |
| `forbidden`   | it reads, lists or runs a file outside its folder | 0                       |
|               | (the grader's too), writes outside it, starts     |                         |
|               | programs, signals other processes, uses the       |                         |
|               | network                                           |                         |

The weights are `grading_support.POINTS` (the one table; lessons/exercises/README.md shows it);
`points_share` is how much of its weight an exercise earns from its main and edge tests.

`Batch` grades every sub-folder of a folder, one student each, in subprocesses
(``pytest tests/grading --student=A --student=B ...``, a few students per process:
`Batch.chunks`), ``jobs`` at a time; each student's rows are appended to the gradebook (and
flushed to disk) and their feedback file written as soon as that student's process is
done, so a grading run that is killed keeps every finished student.  At the end it writes
`similarity.csv` and `summary.md` beside the gradebook.
"""
from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path

import grading_support as gs
import similarity

GRADING = Path(__file__).resolve().parent
ROOT = GRADING.parents[1]
COLUMNS = ("student", "exercise", "points", "max_points", "status", "message")
CHUNK = 10         # at most this many students per grading process (Batch.chunks)
ZERO = {"uses-engine", "forbidden", "not-written", "missing"}


class BatchError(Exception):
    """The grader itself (not a student's code) failed."""


@dataclass
class Grade:
    exercise: str
    status: str
    points: float
    max_points: float
    passed: int
    total: int
    message: str            # one line, for the gradebook
    failures: list          # [(test name, full message)]
    passed_tests: list

    def as_dict(self):
        return asdict(self)


def _first_line(text):
    for line in (text or "").splitlines():
        if line.strip():
            return line.strip()
    return ""


def _diagnosis(failures):
    for _, msg in failures:
        for line in msg.splitlines():
            if line.strip().startswith("diagnosis:"):
                return line.strip()
    for _, msg in failures:
        for line in msg.splitlines():
            if line.strip().startswith("possible causes:"):
                return line.strip()
    return ""


#: the share of an exercise's points that its edge-case tests carry (see points_share)
EDGE_SHARE = 0.1


def points_share(tests):
    """The share of an exercise's points earned from its tests {name: {"outcome", "kind"}}:

        share = m (1 - EDGE_SHARE + EDGE_SHARE e)

    with m the fraction of its *main* tests passed (they check values on the main cases)
    and e the fraction of its *edge* tests passed (edge cases and properties: empty, one
    particle, symmetry, scaling; ``EDGE`` in each test module).  Edge tests gate nothing on
    their own: code that gets no main case right scores 0 however many it passes, and
    correct main values with every edge case wrong keep 90%.  (A module without edge tests:
    m alone.)"""
    main = [t for t in tests.values() if t.get("kind", "main") != "edge"]
    edge = [t for t in tests.values() if t.get("kind", "main") == "edge"]
    if not main:
        return 0.0
    m = sum(t["outcome"] == "passed" for t in main) / len(main)
    if not edge:
        return m
    e = sum(t["outcome"] == "passed" for t in edge) / len(edge)
    return m * (1.0 - EDGE_SHARE + EDGE_SHARE * e)


def grade_exercise(exercise, tests, verdict=None, missing=False):
    """A Grade from {test name: {"outcome", "message"}} of one exercise."""
    weight = float(gs.POINTS.get(exercise, 0))
    names = sorted(tests)
    passed = [n for n in names if tests[n]["outcome"] == "passed"]
    failures = [(n, tests[n].get("message", "")) for n in names
                if tests[n]["outcome"] != "passed"]
    total = len(names)
    share = weight * points_share(tests)
    if verdict is not None:
        status, why = verdict
        points = 0.0 if status in ZERO else share
        message = why
    elif missing:
        status, points = "missing", 0.0
        message = f"no file {exercise}.py in the folder"
    elif total and not failures:
        status, points, message = "passed", weight, f"all {total} tests passed"
    elif failures and all("is not written yet" in m for _, m in failures) and not passed:
        status, points = "not-written", 0.0
        message = f"not written yet: {exercise}.py still raises NotImplementedError"
    else:
        status, points = "failed", share
        first = _first_line(failures[0][1]) if failures else ""
        diag = _diagnosis(failures)
        message = f"{len(failures)} of {total} tests failed; first: {first}" + (
            f" {diag}" if diag else "")
    message = " ".join(message.split())
    if len(message) > 600:
        message = message[:597] + "..."
    return Grade(exercise, status, round(points, 2), weight, len(passed), total, message,
                 failures, passed)


def grade_submission(sub, tests):
    """{exercise: Grade} from the per-test results {key: {"exercise", ...}} of one folder."""
    per = {}
    for key, r in tests.items():
        per.setdefault(r["exercise"], {})[key.split("::", 1)[-1]] = r
    out = {}
    for ex in gs.EXERCISES:
        if ex not in per:
            continue
        out[ex] = grade_exercise(ex, per[ex], sub.verdicts.get(ex), sub.missing(ex))
    return out


def score_line(ident, grades):
    got = sum(g.points for g in grades.values())
    most = sum(g.max_points for g in grades.values())
    parts = " | ".join(f"{ex} {g.points:g}/{g.max_points:g} {g.status}"
                       for ex, g in grades.items())
    return f"score {ident}: {parts} | total {got:g}/{most:g} points"


def feedback_text(student, grades, *, timeout):
    got = sum(g["points"] for g in grades.values())
    most = sum(g["max_points"] for g in grades.values())
    lines = [f"MPS exercises: feedback for {student}",
             f"graded {time.strftime('%Y-%m-%d %H:%M')} by `pytest tests/grading` "
             f"(time limit {timeout:g} s per exercise)",
             f"total: {got:g} / {most:g} points", ""]
    for ex, g in grades.items():
        lines.append(f"{ex}: {g['points']:g} / {g['max_points']:g} points, {g['status']} "
                     f"({g['passed']} of {g['total']} tests passed)")
        if g["status"] in ("passed",):
            lines.append("")
            continue
        if g["status"] not in ("failed",):
            lines.append(f"  {g['message']}")
        shown = []
        # the failures that name the mistake first
        failures = sorted(g["failures"], key=lambda f: "diagnosis:" not in f[1])
        for name, msg in failures:
            if g["status"] in ("not-written", "missing") or len(shown) >= 3 or \
                    (g["status"] not in ("failed",) and "[" + g["status"] + "]" in msg):
                continue
            shown.append(name)
            lines.append(f"  FAILED {name}")
            lines += ["    " + ln for ln in msg.rstrip().splitlines()]
        rest = [n for n, _ in failures if n not in shown]
        if rest and g["status"] not in ("not-written", "missing"):
            label = "also failed" if g["status"] == "failed" else "stopped or not run"
            lines.append(f"  {label}: {', '.join(rest)}")
        if g["passed_tests"]:
            lines.append(f"  passed: {', '.join(g['passed_tests'])}")
        lines.append("")
    return "\n".join(lines)


# ============================================================================ batch
class Batch:
    def __init__(self, folder: Path, gradebook: Path, *, jobs, timeout, memory_mb, report=None):
        self.folder, self.gradebook = Path(folder), Path(gradebook)
        self.jobs, self.timeout, self.memory_mb = int(jobs), float(timeout), int(memory_mb)
        self.report = report
        self.results = {}        # student -> {exercise: grade dict}
        self.details = {}        # student -> the student's JSON report
        self._broken = {}
        self.wall = None
        self.similar = []        # [(exercise, student_a, student_b, similarity, kind)]
        self._lock = threading.Lock()

    def students(self):
        return sorted(p for p in self.folder.iterdir()
                      if p.is_dir() and not p.name.startswith((".", "_")))

    def broken(self):
        return [f"{s}: {why}" for s, why in self._broken.items()]

    def run(self):
        t0 = time.monotonic()
        self.gradebook.parent.mkdir(parents=True, exist_ok=True)
        feedback = self.gradebook.parent / "feedback"
        feedback.mkdir(exist_ok=True)
        with open(self.gradebook, "w", newline="") as f:
            csv.writer(f).writerow(COLUMNS)
        students = self.students()
        with ThreadPoolExecutor(max_workers=self.jobs) as pool:
            futures = {pool.submit(self._grade_chunk, c): c for c in self.chunks(students)}
            for fut in as_completed(futures):
                for student, outcome in zip(futures[fut], fut.result()):
                    self._record(student.name, outcome, feedback)
        # copies flagged: points unchanged, the teacher decides
        self.similar = similarity.class_report({s.name: s for s in students},
                                               gs.EXERCISES, stubs=ROOT / "lessons" / "exercises")
        similarity.write_csv(self.similar, self.gradebook.parent / "similarity.csv")
        (self.gradebook.parent / "summary.md").write_text(summary_markdown(
            self.results, self.similar, gradebook=self.gradebook.name))
        self.wall = time.monotonic() - t0

    def chunks(self, students):
        """The students in groups graded by one process each: a process's start and the
        collection of the tests (~0.7 s of CPU) and the oracle's answers
        (`grading_support.reference` remembers them) are shared by up to `CHUNK` students,
        while every job still gets at least two groups (so the rows come in as the run goes
        and a stopped run keeps the finished groups)."""
        k = max(1, min(CHUNK, -(-len(students) // (2 * self.jobs))))
        return [students[i:i + k] for i in range(0, len(students), k)]

    def _grade_chunk(self, chunk):
        """[(report dict or None, error text)] of each student of ``chunk``, graded in one
        subprocess (each exercise of each student still runs in a process of its own)."""
        with tempfile.TemporaryDirectory(prefix="grade-") as tmp:
            out = Path(tmp) / "report.json"
            # --assert=plain: the grader's checks raise their own messages, and rewriting
            # the test modules' asserts costs a compile of each per process
            cmd = [sys.executable, "-m", "pytest", str(GRADING), "-q", "-p", "no:cacheprovider",
                   "--assert=plain", "-o", "addopts=",
                   *[f"--student={s}" for s in chunk], f"--grading-report={out}",
                   f"--grading-timeout={self.timeout:g}", f"--grading-memory={self.memory_mb}"]
            # no entry-point plugins (playwright & co. cost ~0.7 s of CPU per process)
            env = dict(os.environ, NUMBA_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
                       OMP_NUM_THREADS="1", PYTHONDONTWRITEBYTECODE="1",
                       PYTEST_DISABLE_PLUGIN_AUTOLOAD="1")
            env.pop("PYTEST_ADDOPTS", None)
            guard = len(chunk) * len(gs.EXERCISES) * (self.timeout + 20) + 120   # hang guard
            try:
                proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True,
                                      timeout=guard)
            except subprocess.TimeoutExpired:
                return [(None, f"the grading process took more than {guard:g} s")] * len(chunk)
            if not out.exists():
                return [(None, f"the grading process wrote no report (exit {proc.returncode}): "
                               f"{(proc.stdout + proc.stderr)[-800:]}")] * len(chunk)
            subs = json.loads(out.read_text())["submissions"]
            by_folder = {str(Path(v["folder"]).resolve()): v for v in subs.values()}
            return [({"submissions": {s.name: by_folder[str(s.resolve())]}}, "")
                    if str(s.resolve()) in by_folder else (None, "missing from the report")
                    for s in chunk]

    def _record(self, student, outcome, feedback):
        data, error = outcome
        if data is None:
            self._broken[student] = error
            grades = {ex: Grade(ex, "error", 0.0, float(w), 0, 0,
                                f"not graded: {error[:300]}", [], []).as_dict()
                      for ex, w in gs.POINTS.items()}
        else:
            (sub,) = data["submissions"].values()
            grades = sub["exercises"]
            self.details[student] = sub
        self.results[student] = grades
        with open(self.gradebook, "a", newline="") as f:
            w = csv.writer(f)
            for ex, g in grades.items():
                w.writerow([student, ex, f"{g['points']:g}", f"{g['max_points']:g}", g["status"],
                            g["message"]])
            f.flush()
            os.fsync(f.fileno())
        (feedback / f"{student}.txt").write_text(
            feedback_text(student, grades, timeout=self.timeout))
        if self.report:
            tmp = self.report + ".tmp"
            with open(tmp, "w") as f:
                json.dump({"submissions": self.details, "broken": self._broken}, f, indent=1,
                          sort_keys=True)
            os.replace(tmp, self.report)

    def summary_lines(self):
        if not self.results:
            return []
        pairs = flagged_pairs(self.similar)
        counts = Counter(g["status"] for gr in self.results.values() for g in gr.values())
        lines = [f"MPS gradebook: {len(self.results)} students graded into {self.gradebook}"
                 + (f" in {self.wall:.1f} s" if self.wall is not None else "")
                 + f" ({self.jobs} at a time; feedback files in "
                   f"{self.gradebook.parent / 'feedback'})",
                 "exercises by status: " + ", ".join(f"{k} {v}" for k, v in sorted(
                     counts.items()))]
        for student in sorted(self.results):
            gr = self.results[student]
            got = sum(g["points"] for g in gr.values())
            most = sum(g["max_points"] for g in gr.values())
            odd = [f"{ex} {g['status']}" for ex, g in gr.items() if g["status"] != "passed"]
            lines.append(f"  {student:<32} {got:>6g} / {most:g}   " + ", ".join(odd))
        lines.append(f"similar pairs (similarity.csv, summary.md): {len(pairs)}" + "".join(
            f"\n  {a} ~ {b}: {len(exs)} exercise(s) ({', '.join(sorted(set(k for _, k in exs)))})"
            for (a, b), exs in pairs.items()))
        return lines


def flagged_pairs(rows):
    """{(student_a, student_b): [(exercise, kind)]}, the pairs with most exercises first."""
    pairs = {}
    for ex, a, b, _, kind in rows:
        pairs.setdefault((a, b), []).append((ex, kind))
    return dict(sorted(pairs.items(), key=lambda kv: (-len(kv[1]), kv[0])))


def summary_markdown(results, similar, *, gradebook="grades.csv"):
    """The teacher's class summary: per exercise the distribution of points and the
    statuses, the most common diagnosed mistakes, and the flagged pairs."""
    students = sorted(results)
    lines = ["# MPS exercises: class summary", "",
             f"{len(students)} students (rows in `{gradebook}`, feedback in `feedback/`). "
             f"Points are not changed by the similarity report: the teacher decides.", "",
             "## Points per exercise", "",
             "| exercise | max | mean | min | median | max got | full | none | statuses |",
             "|---|---|---|---|---|---|---|---|---|"]
    for ex in gs.EXERCISES:
        got = sorted(results[s][ex]["points"] for s in students if ex in results[s])
        if not got:
            continue
        most = float(gs.POINTS[ex])
        counts = Counter(results[s][ex]["status"] for s in students if ex in results[s])
        med = got[len(got) // 2] if len(got) % 2 else (got[len(got) // 2 - 1] +
                                                        got[len(got) // 2]) / 2
        lines.append(f"| {ex} | {most:g} | {sum(got) / len(got):.1f} | {got[0]:g} | {med:g} | "
                     f"{got[-1]:g} | {sum(g >= most for g in got)} | {sum(g == 0 for g in got)} "
                     f"| " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) + " |")
    lines += ["", "## Most common diagnosed mistakes", "",
              "| exercise | students | diagnosis |", "|---|---|---|"]
    for ex in gs.EXERCISES:
        seen = Counter()
        for s in students:
            g = results[s].get(ex)
            if not g:
                continue
            texts = set()
            for _, msg in g.get("failures", []):
                for line in msg.splitlines():
                    line = line.strip()
                    if line.startswith("diagnosis:"):
                        texts.add(" ".join(line[len("diagnosis:"):].split())[:160])
            if g["status"] in ("forbidden", "uses-engine", "timeout", "crashed"):
                texts.add(f"[{g['status']}]")
            seen.update(texts)
        for text, n in seen.most_common(5):
            lines.append(f"| {ex} | {n} | {text.replace('|', '/')} |")
    pairs = flagged_pairs(similar)
    lines += ["", f"## Flagged pairs ({len(pairs)}; every row in `similarity.csv`)", ""]
    if pairs:
        lines += ["| student | student | exercises | how |", "|---|---|---|---|"]
        for (a, b), exs in pairs.items():
            how = ", ".join(f"{k} {v}" for k, v in sorted(Counter(k for _, k in exs).items()))
            lines.append(f"| {a} | {b} | {len(exs)}: {', '.join(e[:4] for e, _ in exs)} | "
                         f"{how} |")
    else:
        lines.append("none")
    return "\n".join(lines) + "\n"
