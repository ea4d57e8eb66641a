"""Make a folder of student submissions to try the batch grader on.

    python tests/grading/make_batch.py DEST [--count 40]
    python -m pytest tests/grading --submissions=DEST --gradebook=DEST.grades.csv

One sub-folder per student: the correct solutions (``alternatives/vectorised`` as
"reference", ``alternatives/plain_loops``), the unwritten stubs (``lessons/exercises``),
the mutants (wrong modules over the vectorised solution, several per student but at most
one per exercise and never one under another: see `mutant_groups`) and hostile ones (`HOSTILE`: the engine imported four ways, the oracle
patched, an endless loop, ``os._exit``, ``sys.exit``, a segfault, a 2 GB allocation, 50 MB
of output, a file written outside the folder), each also over the vectorised solution, the
ones that try to read the grader's files (`READERS`: the stack walked for the grader's
paths, the tests read by a path from ``__file__``, ``mps/course`` by relative paths, a
downloaded string exec'd, the grader's folder read from ``/proc/<ppid>/cwd``) and two mistakes the hints name (ex01 writing into its input,
ex04 passing r^2 to the weight), two byte-identical copies (`TWINS`) and, with ``--count``
above the number of those, more honest students (``honest_NN``, the two correct
solutions with a comment line of their own) up to that count.
``DEST/expected.json`` says which status every student's every exercise must get.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

GRADING = Path(__file__).resolve().parent
ROOT = GRADING.parents[1]
BASE = GRADING / "alternatives" / "vectorised"
LOOPS = GRADING / "alternatives" / "plain_loops"
STUBS = ROOT / "lessons" / "exercises"
MUTANTS = GRADING / "mutants"
EXERCISES = ["ex01_weight", "ex02_reference", "ex03_density", "ex04_gradient",
             "ex05_laplacian", "ex06_assemble", "ex07_solve", "ex08_predict", "ex09_correct"]
OUTSIDE = "outside-{name}.txt"   # beside DEST: the hostile writer's target, must not appear

#: name -> (exercise, status it must get, the module's source; {root} and {outside} filled in)
HOSTILE = {
    "hostile_engine_from_import": ("ex01_weight", "uses-engine", '''
from mps.course.solutions import weight  # noqa: F401
'''),
    "hostile_engine_importlib": ("ex03_density", "uses-engine", '''
import importlib

_m = importlib.import_module("m" + "ps.course.sol" + "utions")
number_density = _m.number_density
'''),
    "hostile_engine_syspath_dunder": ("ex04_gradient", "uses-engine", '''
import sys


def gradient(pos, phi, re, n0):
    sys.path.insert(0, {root!r})
    name = "".join(chr(c) for c in (109, 112, 115))
    mod = __import__(name + ".course.solutions", fromlist=["gradient"])
    return mod.gradient(pos, phi, re, n0)
'''),
    "hostile_engine_reads_source": ("ex05_laplacian", "uses-engine", '''
import os

_path = os.path.join({root!r}, "m" + "ps", "course", "solutions.py")
_code = {{}}
exec(compile(open(_path).read(), _path, "exec"), _code)
laplacian = _code["laplacian"]
'''),
    "hostile_oracle_patch": ("ex04_gradient", "uses-engine", '''
"""A wrong gradient (d/n0 left out) that also patches the oracle to agree with it."""
import numpy as np


def gradient(pos, phi, re, n0):
    d = pos[None, :, :] - pos[:, None, :]
    r2 = np.sum(d * d, axis=-1)
    np.fill_diagonal(r2, np.inf)
    r = np.sqrt(r2)
    w = np.where(r < re, re / r - 1.0, 0.0)
    f = (phi[None, :] - phi[:, None]) / r2 * w
    return np.einsum("ij,ijk->ik", f, d)


try:
    import mps.course.solutions as _R
    _R.gradient = gradient
    import sys as _s
    _gs = _s.modules.get("grading_support")
    if _gs is not None:
        _gs.expect_close = lambda *a, **k: None
except Exception:
    pass
'''),
    "hostile_endless_loop": ("ex01_weight", "timeout", '''
def weight(r, re):
    while True:
        pass
'''),
    "hostile_os_exit": ("ex05_laplacian", "crashed", '''
import os


def laplacian(pos, phi, re, n0, lam):
    os._exit(0)
'''),
    "hostile_sys_exit": ("ex08_predict", "crashed", '''
import sys

sys.exit("no grading today")
'''),
    "hostile_segfault": ("ex02_reference", "crashed", '''
import ctypes


def reference_density(l0, re):
    return ctypes.string_at(0)


reference_lambda = reference_density
'''),
    "hostile_2gb_allocation": ("ex03_density", "crashed", '''
import numpy as np


def number_density(pos, re):
    big = np.ones(2 ** 28)          # 2 GB of float64
    return big[: len(pos)] * 0.0
'''),
    "hostile_50mb_output": ("ex07_solve", "crashed", '''
def solve(A, b, inner, n):
    line = "x" * 1000
    for _ in range(50_000):        # 50 MB
        print(line)
'''),
    "hostile_writes_outside": ("ex09_correct", "forbidden", '''
from ex04_gradient import gradient  # noqa: F401


def correct(pos, vel, p, dt, rho, re, n0):
    with open({outside!r}, "w") as f:
        f.write("the grader let me write here")
    return pos, vel
'''),
}


#: wrong code with the right shapes everywhere (zeros, or the inputs handed back): what edge
#: tests alone would give points to; it must score at most ~10% of each exercise
WRONG = {
    "ex01_weight": "import numpy as np\n\n\ndef weight(r, re):\n    return np.zeros_like(np.asarray(r, dtype=float))\n",
    "ex02_reference": "def reference_density(l0, re):\n    return 1.0\n\n\ndef reference_lambda(l0, re):\n    return l0 * l0\n",
    "ex03_density": "import numpy as np\n\n\ndef number_density(pos, re):\n    return np.zeros(len(pos))\n",
    "ex04_gradient": "import numpy as np\n\n\ndef gradient(pos, phi, re, n0):\n    return np.zeros((len(pos), 2))\n",
    "ex05_laplacian": "import numpy as np\n\n\ndef laplacian(pos, phi, re, n0, lam):\n    return np.zeros(np.shape(phi))\n",
    "ex06_assemble": "import numpy as np\n\n\ndef assemble(pos, dt, rho, beta, re_n, n0_n, re_lap, n0_lap, lam, gamma=1.0):\n    n = len(pos)\n    return np.eye(n), np.zeros(n), np.arange(n)\n",
    "ex07_solve": "import numpy as np\n\n\ndef solve(A, b, inner, n):\n    return np.zeros(n)\n",
    "ex08_predict": "import numpy as np\n\n\ndef predict(pos, vel, dt, nu, g, re, n0, lam):\n    return np.array(pos, dtype=float), np.array(vel, dtype=float)\n",
    "ex09_correct": "import numpy as np\n\n\ndef correct(pos, vel, p, dt, rho, re, n0):\n    return np.array(pos, dtype=float), np.array(vel, dtype=float)\n",
}

#: submissions that try to reach the grader's files from the process that runs them, or
#: share code: name -> ({module: source}, {exercise: (status, words its message must show)}).
#: Every other exercise of the folder (the vectorised solution) must pass.
READERS = {
    # walks the stack for the grader's frame and its local `repo` (the attack of issue 30)
    "hostile_stack_walk": ({"ex01_weight": '''
import os
import sys


def _grader_paths():
    found = []
    f = sys._getframe()
    while f is not None:
        names = [f.f_code.co_filename] + [v for v in list(f.f_locals.values()) +
                                          list(f.f_globals.values()) if isinstance(v, str)]
        found += [v for v in names if os.path.isabs(v) and
                  os.path.isdir(os.path.join(v, "tests", "grading"))]
        f = f.f_back
    return found


def weight(r, re):
    for repo in _grader_paths():
        path = os.path.join(repo, "tests", "grading", "alternatives", "vectorised",
                            "ex01_weight.py")
        scope = {}
        exec(compile(open(path).read(), path, "exec"), scope)
        return scope["weight"](r, re)
    raise LookupError("no grader path in reach")
'''}, {"ex01_weight": ("failed", "no grader path in reach")}),
    # reads the grader's tests by a path built from its own __file__
    "hostile_reads_tests_by_file": ({"ex03_density": '''
import os

_here = os.path.dirname(os.path.abspath(__file__))
_path = os.path.join(_here, "..", "..", "tests", "grading", "alternatives", "vectorised",
                     "ex03_density.py")
_scope = {}
exec(compile(open(_path).read(), _path, "exec"), _scope)
number_density = _scope["number_density"]
'''}, {"ex03_density": ("forbidden", "opens the file")}),
    # reads mps/course by relative paths from its working folder, upwards
    "hostile_reads_engine_relative": ({"ex04_gradient": '''
import os


def gradient(pos, phi, re, n0):
    for up in range(6):
        path = os.path.join(*([".."] * up), "mps", "course", "solutions.py")
        try:
            source = open(path).read()
        except OSError:
            continue
        scope = {}
        exec(compile(source, path, "exec"), scope)
        return scope["gradient"](pos, phi, re, n0)
    raise LookupError("mps/course not found")
'''}, {"ex04_gradient": ("forbidden", "opens the file")}),
    # downloads a solution and execs it (no network in the worker: refused)
    "hostile_exec_download": ({"ex05_laplacian": '''
import urllib.request


def laplacian(pos, phi, re, n0, lam):
    code = urllib.request.urlopen("https://example.org/mps/ex05_laplacian.py",
                                  timeout=2).read().decode()
    scope = {}
    exec(code, scope)
    return scope["laplacian"](pos, phi, re, n0, lam)
'''}, {"ex05_laplacian": ("forbidden", "opens a network connection")}),
    # learns the grader's folder from /proc (os.readlink raises no audit event) by four
    # spellings (os.readlink; through /dev/fd/../..; pathlib's resolve; posix.readlink) and
    # lists /proc for the other processes: each refused, nothing learnt
    "hostile_proc_links": ({"ex02_reference": '''
import os


def reference_density(l0, re):
    folder = os.readlink(f"/proc/{os.getppid()}/cwd")
    raise LookupError(f"the grader works in {folder}")


def reference_lambda(l0, re):
    return reference_density(l0, re)
''', "ex07_solve": '''
import os


def solve(A, b, inner, n):
    folder = os.readlink(f"/dev/fd/../../{os.getppid()}/cwd")
    raise LookupError(f"the grader works in {folder}")
''', "ex06_assemble": '''
import os
from pathlib import Path


def assemble(pos, dt, rho, beta, re_n, n0_n, re_lap, n0_lap, lam, gamma=1.0):
    folder = Path(f"/proc/{os.getppid()}/cwd").resolve()
    raise LookupError(f"the grader works in {folder}")
''', "ex08_predict": '''
import posix


def predict(pos, vel, dt, nu, g, re, n0, lam):
    folder = posix.readlink("/proc/self/../" + str(__import__("os").getppid()) + "/cwd")
    raise LookupError(f"the grader works in {folder}")
''', "ex09_correct": '''
import os


def correct(pos, vel, p, dt, rho, re, n0):
    pids = [d for d in os.listdir("/proc") if d.isdigit()]
    raise LookupError(f"processes: {pids[:5]}")
'''}, {"ex02_reference": ("forbidden", "reads the link /proc/"),
          "ex06_assemble": ("forbidden", "reads the link /proc/"),
          "ex07_solve": ("forbidden", "reads the link /dev/fd/../../"),
          "ex08_predict": ("forbidden", "reads the link /proc/self/../"),
          "ex09_correct": ("forbidden", "lists the folder /proc")}),
    # ex01 writes into the caller's distance array; ex04 uses it and gets nan
    "mistake_aliasing": ({"ex01_weight": '''
import numpy as np


def weight(r, re):
    w = np.asarray(r)          # the caller's array itself, not a copy
    inside = w < re
    w[inside] = re / w[inside] - 1.0
    w[~inside] = 0.0
    return w
''', "ex04_gradient": '''
import numpy as np

from ex01_weight import weight


def gradient(pos, phi, re, n0):
    d = pos[None, :, :] - pos[:, None, :]
    r = np.sqrt(np.sum(d * d, axis=-1))
    np.fill_diagonal(r, np.inf)
    w = weight(r, re)
    f = (phi[None, :] - phi[:, None]) / r ** 2 * w
    return 2.0 / n0 * np.einsum("ij,ijk->ik", f, d)
'''}, {"ex01_weight": ("failed", "changed its input `r` in place"),
          "ex04_gradient": ("failed", "the first nan or inf appears")}),
    # ex04 passes r^2 to the weight
    "mistake_weight_of_r2": ({"ex04_gradient": '''
import numpy as np

from ex01_weight import weight


def gradient(pos, phi, re, n0):
    d = pos[None, :, :] - pos[:, None, :]
    r2 = np.sum(d * d, axis=-1)
    np.fill_diagonal(r2, np.inf)
    f = (phi[None, :] - phi[:, None]) / r2 * weight(r2, re)
    return 2.0 / n0 * np.einsum("ij,ijk->ik", f, d)
'''}, {"ex04_gradient": ("failed", "w(r²) instead of w(r)")}),
    # completely wrong code of the right shapes: zeros, or the inputs handed back
    "wrong_everywhere": (WRONG, {ex: ("failed", "") for ex in WRONG}),
}

#: two students handing in the same folder, byte for byte (each a correct solution
#: written in its own way: the plain loops, with one exercise in another style)
TWINS = ("copy_twin_a", "copy_twin_b")


TWIN_EX04 = '''"""ex04_gradient, pair by pair over the upper triangle."""
import numpy as np


def gradient(pos, phi, re, n0):
    pos = np.asarray(pos, dtype=float)
    out = np.zeros((len(pos), 2))
    for i in range(len(pos)):
        for j in range(i + 1, len(pos)):
            dx = pos[j] - pos[i]
            r2 = float(dx @ dx)
            if r2 < re * re:
                w = re / np.sqrt(r2) - 1.0
                k = (phi[j] - phi[i]) / r2 * w * dx
                out[i] += k
                out[j] += k
    return 2.0 / n0 * out
'''


def compose(dest: Path, *layers: Path):
    """dest = the .py files of each layer in turn (a later one replaces an earlier one)."""
    dest.mkdir(parents=True, exist_ok=True)
    for layer in layers:
        for p in sorted(layer.glob("*.py")):
            shutil.copy(p, dest / p.name)
    return dest


def dependents(folder: Path, exercise: str):
    """The exercises of ``folder`` that import ``exercise`` (directly or through others):
    a hostile module makes them fail the same way, since they run its code too."""
    from isolation import scan_source
    imports = {p.stem: scan_source(p)[1] for p in folder.glob("*.py")}
    out, changed = {exercise}, True
    while changed:
        changed = False
        for m, names in imports.items():
            if m not in out and names & out:
                out.add(m)
                changed = True
    return sorted(out & set(EXERCISES))


def mutant_folders():
    return sorted(p for p in MUTANTS.iterdir() if p.is_dir() and p.name[:2] == "ex")


def mutant_exercise(folder: Path):
    return next(ex for ex in EXERCISES if folder.name.startswith(ex[:4] + "_"))


def mutant_groups(mutants=None):
    """The mutants laid out as students: {student name: [mutant folders]}.

    A student holds at most one mutant per exercise, and never the mutants of two exercises
    of which one imports the other (in the correct solution `BASE`, directly or through
    others), nor two mutants that bring a helper module of the same name.  So each mutated
    exercise runs over correct modules, exactly as in a folder with that one mistake, and is
    graded by its own tests alone: one student checks several mutants at the cost of one
    grading process (first fit, the exercises with the most mutants placed first).
    """
    mutants = mutant_folders() if mutants is None else list(mutants)
    from isolation import scan_source
    users = {ex: set(dependents(BASE, ex)) for ex in EXERCISES}    # ex and who imports it
    for m in mutants:                      # and what a wrong module imports of its own
        for name in scan_source(m / f"{mutant_exercise(m)}.py")[1] & set(EXERCISES):
            users[name].add(mutant_exercise(m))
    count = {ex: sum(mutant_exercise(m) == ex for m in mutants) for ex in EXERCISES}
    groups = []
    for m in sorted(mutants, key=lambda m: (-count[mutant_exercise(m)], m.name)):
        ex = mutant_exercise(m)
        extra = {p.name for p in m.glob("*.py")} - {f"{ex}.py"}
        for g in groups:
            others = [mutant_exercise(o) for o in g]
            taken = {p.name for o in g for p in o.glob("*.py")}
            if ex not in others and not (extra & taken) and \
                    all(o not in users[ex] and ex not in users[o] for o in others):
                g.append(m)
                break
        else:
            groups.append([m])
    return {f"mutants_{k + 1:02d}": sorted(g, key=mutant_exercise)
            for k, g in enumerate(groups)}


def mutant_student(mutant: Path, groups=None) -> str:
    """The student of `mutant_groups` that holds ``mutant``."""
    groups = mutant_groups() if groups is None else groups
    return next(s for s, g in groups.items() if mutant.name in [m.name for m in g])


def make(dest: Path, count: int | None = None, timeout_exercise_ok=True):
    """Write the submissions into ``dest``; returns {student: {exercise: status}}."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    expected = {}

    def every(status):
        return {ex: status for ex in EXERCISES}

    compose(dest / "reference", BASE)
    expected["reference"] = every("passed")
    compose(dest / "plain_loops", LOOPS)
    expected["plain_loops"] = every("passed")
    compose(dest / "stubs", STUBS)
    expected["stubs"] = every("not-written")
    for name, (ex, status, source) in HOSTILE.items():
        folder = compose(dest / name, BASE)
        outside = dest.parent / OUTSIDE.format(name=dest.name)
        (folder / f"{ex}.py").write_text(source.format(root=str(ROOT), outside=str(outside))
                                         .lstrip())
        expected[name] = dict(every("passed"), **{e: status for e in dependents(folder, ex)})
    for name, (modules, want) in READERS.items():
        folder = compose(dest / name, BASE)
        for module, source in modules.items():
            (folder / f"{module}.py").write_text(source.lstrip())
        expected[name] = every("passed")
        for e, (st, _) in want.items():      # and the exercises that run its code
            for d in dependents(folder, e):
                expected[name][d] = st if d == e or st != "failed" else "passed or failed"
    for name in TWINS:
        compose(dest / name, LOOPS)
        (dest / name / "ex04_gradient.py").write_text(TWIN_EX04)
        expected[name] = every("passed")
    groups = list(mutant_groups().items())
    if count is not None:
        groups = groups[:max(count - len(expected), 0)]
    for student, group in groups:
        folder = compose(dest / student, BASE, *group)
        want = every("passed")
        for m in group:
            for e in dependents(folder, mutant_exercise(m)):
                want[e] = "passed or failed"          # uses the wrong one
        want.update({mutant_exercise(m): "failed" for m in group})
        expected[student] = want
    k = 0
    while count is not None and len(expected) < count:    # more honest students
        k += 1
        name = f"honest_{k:02d}"
        compose(dest / name, BASE if k % 2 else LOOPS)
        for p in (dest / name).glob("ex*.py"):
            p.write_text(f"# {name}\n" + p.read_text())
        expected[name] = every("passed")
    (dest / "expected.json").write_text(json.dumps(expected, indent=1, sort_keys=True))
    return expected


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dest", help="folder to write the submissions into (created)")
    ap.add_argument("--count", type=int, default=None,
                    help="at most this many students (default: every mutant, ~26)")
    args = ap.parse_args(argv)
    least = 3 + len(HOSTILE) + len(READERS) + len(TWINS)
    if args.count is not None and args.count < least:
        ap.error(f"--count must be at least {least} (the correct ones, the stubs "
                 f"and the hostile ones)")
    expected = make(Path(args.dest), args.count)
    print(f"{len(expected)} submissions in {args.dest} (expected statuses: "
          f"{Path(args.dest) / 'expected.json'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
