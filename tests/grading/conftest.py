"""The exercise grader's pytest plumbing.

    pytest tests/grading --student=lessons/exercises     grade a student's folder
    pytest tests/grading                                 grade mps.course.solutions (the engine)
    pytest tests/grading --student=A --student=B ...     grade several folders in one run
    pytest tests/grading --submissions=DIR --gradebook=grades.csv [--grading-jobs=N]
                                                         grade every sub-folder of DIR, one
                                                         student each, N at a time
    ... --grading-timeout=S      wall-clock limit per exercise and student (default 10 s)
    ... --grading-memory=MB      memory limit of the process running a student's code
    ... --grading-report=out.json                        also write every outcome as JSON

The options are declared here.  pytest reads ``pytest_addoption`` from this file when it
is an *initial* conftest (``pytest tests/grading ...``, or a path inside it); when the
whole suite runs (``pytest tests``) this file is found later, during collection, the
options take their defaults and the grader grades the reference -- so ``--student`` must
be given together with the path ``tests/grading``.

Every test takes the fixture ``sub`` (the Submission being graded); with several
``--student`` folders the tests are parametrized over them.  At the end a line per
exercise (status, points, tests passed) is printed for every graded submission.

With ``--submissions`` the tests are not run in this process: one item, ``batch``, runs
``pytest tests/grading --student=DIR/<a> --student=DIR/<b> ...`` for each group of
students in a subprocess (gradebook.Batch), appends the students' rows to the gradebook
and writes their feedback files as soon as that group is done.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

import gradebook
import grading_support as gs
import isolation as iso

_SUBS = pytest.StashKey()
_RESULTS = pytest.StashKey()
_ITEMS = pytest.StashKey()
_BATCH = pytest.StashKey()
_ZYGOTE = pytest.StashKey()
_CONFIG = {}   # the running Config, for the report hook (which is only given the report)


def pytest_addoption(parser):
    group = parser.getgroup("mps-grading", "MPS exercise grader (tests/grading)")
    options = [("--student", dict(action="append", default=None, metavar="FOLDER",
                                  help="folder holding ex01_weight.py ... ex09_correct.py to "
                                       "grade (repeat to grade several); default: "
                                       "mps.course.solutions")),
               ("--submissions", dict(default=None, metavar="DIR",
                                      help="grade every sub-folder of DIR (one student each, "
                                           "each in its own process) into --gradebook")),
               ("--gradebook", dict(default=None, metavar="CSV",
                                    help="with --submissions: the gradebook to write (rows "
                                         "student, exercise, points, max_points, status, "
                                         "message); feedback files go to feedback/ beside it "
                                         "(default: grades.csv)")),
               ("--grading-timeout", dict(default=iso.DEFAULT_TIMEOUT, type=float, metavar="S",
                                          help="wall-clock seconds per exercise and student "
                                               f"(default {iso.DEFAULT_TIMEOUT:g})")),
               ("--grading-jobs", dict(default=None, type=int, metavar="N",
                                       help="with --submissions: students graded at once "
                                            "(default: the number of CPUs)")),
               ("--grading-memory", dict(default=iso.DEFAULT_MEMORY_MB, type=int,
                                         metavar="MB",
                                         help="address-space limit of the process running a "
                                              f"student's code (default "
                                              f"{iso.DEFAULT_MEMORY_MB} MB)")),
               ("--grading-report", dict(default=None, metavar="PATH",
                                         help="write every test outcome of every graded "
                                              "folder to PATH (JSON)"))]
    for name, kw in options:
        try:
            group.addoption(name, **kw)
        except ValueError:   # already declared by a root conftest that forwards to us
            pass


def _opt(config, name, default=None):
    return config.getoption(name, default=default)


def pytest_configure(config):
    _CONFIG["config"] = config
    timeout = float(_opt(config, "grading_timeout", iso.DEFAULT_TIMEOUT))
    memory = int(_opt(config, "grading_memory", iso.DEFAULT_MEMORY_MB))
    if not timeout > 0:
        raise pytest.UsageError(f"--grading-timeout={timeout:g}: must be > 0 seconds")
    if memory < 256:
        raise pytest.UsageError(f"--grading-memory={memory}: must be at least 256 MB "
                                f"(numpy alone needs ~150 MB)")
    batch = _opt(config, "submissions")
    config.stash[_BATCH] = None
    if batch:
        if _opt(config, "student"):
            raise pytest.UsageError("give either --submissions or --student, not both")
        if not os.path.isdir(batch):
            raise pytest.UsageError(f"--submissions={batch}: no such folder (give the folder "
                                    f"that holds one sub-folder per student)")
        jobs = _opt(config, "grading_jobs") or os.cpu_count() or 1
        if jobs < 1:
            raise pytest.UsageError(f"--grading-jobs={jobs}: must be >= 1")
        config.stash[_BATCH] = gradebook.Batch(
            Path(batch), Path(_opt(config, "gradebook") or "grades.csv"), jobs=jobs,
            timeout=timeout, memory_mb=memory, report=_opt(config, "grading_report"))
        config.stash[_SUBS] = []
        config.stash[_RESULTS] = {}
        config.stash[_ITEMS] = {}
        return
    folders = _opt(config, "student") or []
    for f in folders:
        if not os.path.isdir(f):
            raise pytest.UsageError(
                f"--student={f}: no such folder (give the folder that holds "
                f"ex01_weight.py ... ex09_correct.py, e.g. --student=lessons/exercises)")
    launcher = config.stash[_ZYGOTE] = iso.Launcher() if folders else None
    subs = []
    seen = set()
    for f in folders:
        ident = os.path.basename(os.path.normpath(f)) or "student"
        base, k = ident, 2
        while ident in seen:
            ident, k = f"{base}{k}", k + 1
        seen.add(ident)
        subs.append(gs.Submission.from_folder(f, ident, timeout=timeout, memory_mb=memory,
                                              launcher=launcher))
    config.stash[_SUBS] = subs or [gs.Submission.reference()]
    config.stash[_RESULTS] = {}
    config.stash[_ITEMS] = {}


def pytest_unconfigure(config):
    for sub in config.stash.get(_SUBS, []):
        sub.close()
    if config.stash.get(_ZYGOTE, None) is not None:
        config.stash[_ZYGOTE].close()


def pytest_generate_tests(metafunc):
    subs = metafunc.config.stash[_SUBS]
    if "sub" in metafunc.fixturenames and len(subs) > 1:
        metafunc.parametrize("sub", subs, ids=[f"student={s.id}" for s in subs])


@pytest.fixture
def sub(request):
    """The submission being graded (when only one is)."""
    return request.config.stash[_SUBS][0]


def _exercise(item):
    return getattr(item.module, "EXERCISE", item.module.__name__.replace("test_", ""))


def _key(item, sub):
    """The test's name without the student parameter (the same for every folder)."""
    name = item.nodeid.split("::", 1)[-1]
    if name.endswith("]"):
        head, _, params = name[:-1].partition("[")
        params = params.replace(f"student={sub.id}", "\0")
        params = params.replace("\0-", "").replace("-\0", "").replace("\0", "")
        name = f"{head}[{params}]" if params else head
    return f"{item.module.__name__}::{name}"


class BatchItem(pytest.Item):
    """Grades every student of --submissions (see gradebook.Batch)."""

    def runtest(self):
        batch = self.config.stash[_BATCH]
        batch.run()
        broken = batch.broken()
        if broken:
            raise gradebook.BatchError("the grader itself failed for: " + "; ".join(broken))

    def repr_failure(self, excinfo):
        if excinfo.errisinstance(gradebook.BatchError):
            return str(excinfo.value)
        return super().repr_failure(excinfo)

    def reportinfo(self):
        return self.path, None, "batch grading"


def pytest_collection_modifyitems(session, config, items):
    if config.stash[_BATCH] is not None:
        items[:] = [BatchItem.from_parent(session, name="batch")]
        return
    subs = config.stash[_SUBS]
    table = config.stash[_ITEMS]
    for item in items:
        if "sub" not in getattr(item, "fixturenames", ()):
            continue
        sub = item.callspec.params["sub"] if hasattr(item, "callspec") and \
            "sub" in item.callspec.params else subs[0]
        key = _key(item, sub)
        edge = getattr(item.module, "EDGE", ())
        kind = "edge" if getattr(item, "originalname", item.name) in edge or \
            key.split("::", 1)[-1] in edge else "main"
        table[item.nodeid] = (sub, _exercise(item), key, kind)
        item.repr_failure = _short_failure(item)


def _short_failure(item):
    """``item.repr_failure`` for the grader's own failures: the message alone, never a
    traceback through the grader's code (which pytest would build by parsing every source
    file on the way: most of the grading time of a failing student)."""
    full = item.repr_failure

    def repr_failure(excinfo, *args, **kwargs):
        if excinfo.errisinstance(gs.GradingFailure):
            doc = (getattr(item.function, "__doc__", None) or "").strip().split("\n\n")[0]
            doc = " ".join(doc.split())
            about = f"\n  (this test: {doc})" if doc else ""
            return f"{excinfo.value}{about}"
        return full(excinfo, *args, **kwargs)
    return repr_failure


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item, call):
    """A failed check of the grader is shown as its message alone, without a traceback
    through the grader's own code (a student's error comes as text with their own lines)."""
    report = yield
    if report.failed and call.excinfo is not None and \
            call.excinfo.errisinstance(gs.GradingFailure) and \
            not isinstance(report.longrepr, str):
        report.longrepr = _short_failure(item)(call.excinfo)
    return report


def pytest_runtest_logreport(report):
    config = _CONFIG.get("config")
    if config is None or _ITEMS not in config.stash:
        return
    entry = config.stash[_ITEMS].get(report.nodeid)
    if entry is None:
        return
    sub, exercise, key, kind = entry
    results = config.stash[_RESULTS]
    slot = results.setdefault(sub.id, {}).setdefault(key, {"exercise": exercise, "kind": kind,
                                                            "outcome": "passed"})
    if report.failed:
        if slot["outcome"] != "failed":
            slot["outcome"] = "failed"
            text = report.longreprtext or ""
            slot["message"] = text[-3000:]
    elif report.skipped and report.when in ("setup", "call"):
        slot["outcome"] = "skipped"


def _graded(config):
    """{submission id: {exercise: gradebook.Grade}} of this run."""
    return {sub.id: gradebook.grade_submission(sub, config.stash[_RESULTS].get(sub.id, {}))
            for sub in config.stash[_SUBS]}


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    tr = terminalreporter
    batch = config.stash.get(_BATCH, None)
    if batch is not None:
        for line in batch.summary_lines():
            tr.write_line(line)
        return
    if _SUBS not in config.stash or not config.stash[_RESULTS]:
        return
    graded = _graded(config)
    for sub in config.stash[_SUBS]:
        per = graded.get(sub.id, {})
        if not per:
            continue
        tr.section(f"MPS exercises: {sub.label}", sep="=")
        for ex, g in per.items():
            tr.write_line(f"  {ex:<16} {g.status:<12} {g.points:>5g}/{g.max_points:<3g} points  "
                          f"{g.passed:>3}/{g.total:<3} tests passed")
        tr.write_line(gradebook.score_line(sub.id, per))


def pytest_sessionfinish(session, exitstatus):
    config = session.config
    path = config.getoption("grading_report", default=None)
    if not path or _SUBS not in config.stash or config.stash.get(_BATCH, None) is not None:
        return
    subs = config.stash[_SUBS]
    graded = _graded(config)
    data = {"submissions": {s.id: {"label": s.label,
                                   "folder": str(s.folder) if s.folder else None,
                                   "tests": config.stash[_RESULTS].get(s.id, {}),
                                   "exercises": {ex: g.as_dict()
                                                 for ex, g in graded[s.id].items()}}
                            for s in subs}}
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(data, f, indent=1, sort_keys=True)
    os.replace(tmp, path)
