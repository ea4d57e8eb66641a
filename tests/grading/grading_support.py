"""The grader's machinery: loading a student's folder, calling its functions, test inputs,
and an assertion helper whose failure messages a student can read.

Running.  A student's folder holds the modules ``ex01_weight.py`` ... ``ex09_correct.py``
(and any helper modules of their own, which the exercises may import, as may the
exercises each other: ``from ex05_laplacian import laplacian``).  Its code never runs in
the grader's process: each exercise runs in a child process of its own (``worker.py``,
driven by ``isolation.Worker``) that gets the inputs and sends back the outputs; the
expected values are computed here, by the oracle ``mps.course.solutions``, which the
child cannot reach.  The child has a wall-clock budget per exercise, memory and output
limits, and refuses the engine (see ``worker.py``).

Diagnosis.  When a result is wrong, ``expect_close`` compares it with what the common
mistakes give on the same input (``Mistake``: values computed here by ``mistakes.py``, or a
constant factor such as n0/d); a match is named on a ``diagnosis:`` line.

Tolerances.  Unless a test says otherwise, a result is accepted when
|got - expected| <= RTOL * scale for every entry, with RTOL = 1e-9 and ``scale`` the largest
|expected| value of the array (or a natural scale the test names, when the expected values
can be zero).  Why 1e-9: the sums of Eqs. (3)-(6) have at most ~30 terms (re = 3.1 l0); a
correct program that adds them in another order, or writes r^2 as dx*dx + dy*dy instead of
hypot(dx, dy)**2, differs from the reference by a few units of float64 rounding
(2.2e-16) times the number of terms, i.e. ~1e-14 of the largest term.  1e-9 leaves five
orders of magnitude of headroom for that, while every real mistake the grader looks for (a
missing factor, a wrong sign, a missing or extra neighbour) changes results by at least
1e-4 of their scale in the test inputs (the self-check's mutants show it).  The pressure
(Eq. (8), ex07) is the solution of a linear system; its rounding error is the condition
number (below ~1e4 for the small systems here) times 2.2e-16, so it is checked to 1e-8.
The system itself (ex06) is sums like the operators': 1e-9.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import isolation as iso

RTOL = 1e-9            # see the module docstring
RTOL_PRESSURE = 1e-8   # a linear solve: condition number x rounding, see above

#: the interface, fixed by the issue: module -> the functions it must define
EXERCISES = {
    "ex01_weight": ("weight",),
    "ex02_reference": ("reference_density", "reference_lambda"),
    "ex03_density": ("number_density",),
    "ex04_gradient": ("gradient",),
    "ex05_laplacian": ("laplacian",),
    "ex06_assemble": ("assemble",),
    "ex07_solve": ("solve",),
    "ex08_predict": ("predict",),
    "ex09_correct": ("correct",),
}

#: the points of each exercise: the one table of weights (lessons/exercises/README.md shows
#: it; tests/course/test_grader_selfcheck.py checks that the two agree).  An exercise's points are
#: its weight times the fraction of its tests passed, 0 for `uses-engine` and `forbidden`.
POINTS = {
    "ex01_weight": 5,
    "ex02_reference": 10,
    "ex03_density": 10,
    "ex04_gradient": 15,
    "ex05_laplacian": 15,
    "ex06_assemble": 12,
    "ex07_solve": 8,
    "ex08_predict": 10,
    "ex09_correct": 15,
}


class GradingFailure(AssertionError):
    """A failed check, with a message meant for the student (no traceback noise)."""


class ExerciseStopped(GradingFailure):
    """The exercise was stopped (timeout, crash, engine use, a forbidden operation)."""


# ============================================================================ loading
class Submission:
    """One set of exercise functions: the reference (mps.course.solutions, run in this
    process: it is the engine) or a student's folder, whose code runs only in child
    processes (`isolation.Worker`, one per exercise) -- never in this one, which holds the
    oracle."""

    def __init__(self, label: str, folder: Path | None, ident: str, *,
                 timeout: float = iso.DEFAULT_TIMEOUT, memory_mb: int = iso.DEFAULT_MEMORY_MB,
                 launcher: iso.Launcher | None = None):
        self.label = label          # what the score line prints
        self.folder = folder        # None for the reference
        self.id = ident             # the pytest parameter id
        self.timeout, self.memory_mb = timeout, memory_mb
        self.verdicts: dict = {}    # exercise -> (status, message) once it is stopped
        self._workers: dict = {}    # exercise -> live Worker
        self.launcher = launcher or iso.Launcher()   # starts the workers' processes
        if folder is not None:
            for ex, what in iso.scan_folder(folder, EXERCISES).items():
                self.verdicts[ex] = ("uses-engine", _engine_text(ex, what))

    def __repr__(self):
        return f"Submission({self.label!r})"

    @classmethod
    def reference(cls) -> "Submission":
        return cls("mps.course.solutions (the engine's own solutions)", None, "reference")

    @classmethod
    def from_folder(cls, folder: str, ident: str, **kw) -> "Submission":
        path = Path(folder).expanduser().resolve()
        return cls(folder, path, ident, **kw)

    def missing(self, module: str) -> bool:
        return self.folder is not None and not (self.folder / f"{module}.py").exists()

    def close(self):
        for w in self._workers.values():
            w.close()
        self._workers.clear()

    def _worker(self, module):
        w = self._workers.get(module)
        if w is None:
            for other in [m for m in self._workers if m != module]:
                self._workers.pop(other).close()    # one exercise at a time per folder
            w = self._workers[module] = iso.Worker(self.folder, module, budget=self.timeout,
                                                   memory_mb=self.memory_mb,
                                                   launcher=self.launcher)
        return w

    def _stop(self, module, status, message):
        self.verdicts.setdefault(module, (status, message))
        w = self._workers.pop(module, None)
        if w is not None:
            w.close()

    def function(self, module: str, name: str):
        """The student's ``module.name``: a function that runs it in the child process."""
        if self.folder is None:
            import mps.course.solutions
            return getattr(mps.course.solutions, name)

        def call(*args, **kwargs):
            __tracebackhide__ = True
            if module in self.verdicts:
                status, message = self.verdicts[module]
                raise ExerciseStopped(f"[{status}] {message}\n  (this exercise's remaining "
                                      f"tests are not run)")
            if self.missing(module):
                raise GradingFailure(
                    f"There is no file {module}.py in {self.folder}.\n  The grader looks for "
                    f"the modules {', '.join(EXERCISES)} in the folder given with --student.")
            describe = f"{name}({_describe_args(args, kwargs)})"
            call.changed = set()
            try:
                worker = self._worker(module)
                kind, value = worker.call(name, args, kwargs, describe)
            except iso.Stopped as stop:
                text = {"uses-engine": lambda m: _engine_text(module, m),
                        "forbidden": lambda m: (f"{module}.py {m}: the code of an exercise may "
                                                f"only compute; 0 points for this exercise")
                        }.get(stop.status, lambda m: f"{module}.py {m}")(stop.message)
                self._stop(module, stop.status, text)
                raise ExerciseStopped(f"[{stop.status}] {text}") from None
            if kind == "value":
                call.changed = set(worker.changed)    # inputs it changed in its own copy
                if worker.changed:
                    raise GradingFailure(_changed_text(module, name, describe, worker.changed))
                if worker.nan_where:
                    value = _traced(value, worker.nan_where)
                return value
            raise GradingFailure(_error_text(module, name, describe, value))
        call.__name__ = name
        call.changed = set()
        return call


class Traced(np.ndarray):
    """A returned array with ``nan_where``: where the student's code first made a nan or
    an inf (found by the worker; see worker._first_non_finite)."""
    nan_where = ""


def _traced(value, where):
    if isinstance(value, np.ndarray):
        t = value.view(Traced)
        t.nan_where = where
        return t
    if isinstance(value, (tuple, list)):
        items = [_traced(v, where) for v in value]
        return tuple(items) if isinstance(value, tuple) else items
    return value


def _changed_text(module, name, describe, changed):
    params = [p.strip().split("=")[0] for p in
              _SIGNATURES.get(name, "()").strip("()").split(",")]
    names = [params[c] if isinstance(c, int) and c < len(params) else str(c)
             for c in changed]
    which = ", ".join(f"`{n}`" for n in names)
    return (f"your {module}.{describe} changed its input {which} in place: the caller's "
            f"array now holds other values.\n  The caller still needs them: work on a new array "
            f"(`np.array(r, dtype=float)` copies; `np.asarray(r)` does not, so filling it "
            f"writes into the caller's array) instead of `x[...] = ...` or `x += ...` on an "
            f"input.\n  diagnosis: changed its input {which} in place")


def _engine_text(module, what):
    return (f"{module}.py uses the engine: {what}. An exercise must be your own code (numpy, "
            f"math and your own modules in this folder are allowed; mps is not): 0 points "
            f"for this exercise")


#: what a student's exception usually means
_ERROR_HINTS = [
    ("truth value of an array", "`if r < re:` (or `and`/`or`) works on one number, not on "
                                "an array: use np.where(r < re, ..., 0.0) or a boolean mask"),
    ("could not be broadcast", "two arrays of different shapes meet: (N,) against (N, 2)? use "
                               "w[:, None] to multiply a vector field by a weight per pair"),
    ("Singular matrix", "the pressure system is singular: is every neighbour (surface ones "
                        "too) in the diagonal of row i, and are surface particles left out of "
                        "the unknowns?"),
    ("division by zero", "r_ii = 0 for the particle itself: leave out j = i"),
]


def _error_text(module, name, describe, err):
    kind = err.get("error")
    where = err.get("where") or ""
    if kind == "not-implemented":
        return (f"{module}.{name}() is not written yet: it raises NotImplementedError"
                f"({err.get('text', '')})" + (f" in {where}" if where else "") +
                ".\n  Replace the `raise NotImplementedError` line with your code.")
    if kind == "missing-function":
        return (f"{module}.py has no function {name}(); the exercise asks for "
                f"{name}{_SIGNATURES.get(name, '(...)')}.")
    text = f"{err.get('type', 'Exception')}: {err.get('text', '')}"
    tb = err.get("traceback") or ""
    hint = next((h for pat, h in _ERROR_HINTS if pat in text), None)
    if kind == "import":
        head = f"{module}.py in {Path(err.get('folder', '')).name or 'your folder'} could not " \
               f"be imported: {text}"
    else:
        head = f"your {module}.{describe} raised {text}"
    return head + (f"\n  your code:\n{tb}" if tb else "") + \
        (f"\n  diagnosis: {hint}" if hint else "")


def _describe_args(args, kwargs):
    def one(v):
        if isinstance(v, np.ndarray):
            return f"<array of shape {v.shape}>"
        return repr(v) if len(repr(v)) < 40 else f"<{type(v).__name__}>"
    return ", ".join([one(a) for a in args] + [f"{k}={one(v)}" for k, v in kwargs.items()])


_SIGNATURES = {
    "weight": "(r, re)",
    "reference_density": "(l0, re)",
    "reference_lambda": "(l0, re)",
    "number_density": "(pos, re)",
    "gradient": "(pos, phi, re, n0)",
    "laplacian": "(pos, phi, re, n0, lam)",
    "assemble": "(pos, dt, rho, beta, re_n, n0_n, re_lap, n0_lap, lam, gamma=1.0)",
    "solve": "(A, b, inner, n)",
    "predict": "(pos, vel, dt, nu, g, re, n0, lam)",
    "correct": "(pos, vel, p, dt, rho, re, n0)",
}


@functools.cache
def reference():
    """The oracle, always the engine's own solutions (`mps.course.solutions`), its answers
    remembered: a grading process grades several students on the same inputs (see
    `_Remembered`)."""
    import mps.course.solutions
    return _Remembered(mps.course.solutions)


def _key(v):
    if isinstance(v, np.ndarray):
        return ("a", v.dtype.str, v.shape, v.tobytes())
    if isinstance(v, (tuple, list)):
        return (type(v).__name__,) + tuple(_key(x) for x in v)
    if isinstance(v, dict):
        return ("d",) + tuple(sorted((k, _key(x)) for k, x in v.items()))
    return ("v", type(v).__name__, repr(v))


def _fresh(v):
    if isinstance(v, np.ndarray):
        return v.copy()
    if isinstance(v, (tuple, list)):
        return type(v)(_fresh(x) for x in v)
    return v


class _Remembered:
    """The oracle's functions with their results kept per input (the exact bytes of every
    array): the same answer as calling them again, a fresh copy each time, and no oracle
    call repeated for the next student of the same process.  Exceptions are not kept."""

    def __init__(self, module):
        self._module, self._memo = module, {}

    def __getattr__(self, name):
        fn = getattr(self._module, name)
        if not callable(fn):
            return fn

        def remembered(*args, **kwargs):
            key = (name, _key(args), _key(kwargs))
            if key not in self._memo:
                self._memo[key] = fn(*args, **kwargs)
            return _fresh(self._memo[key])
        remembered.__name__ = name
        return remembered


# ============================================================================ inputs
@dataclass
class Cloud:
    """A set of particle positions and a sentence that describes it to a student."""
    pos: np.ndarray
    label: str
    l0: float
    interior: np.ndarray = field(default=None)   # indices far enough from the edges

    @property
    def n(self):
        return len(self.pos)


def _a(n):
    return "an" if str(n).startswith("8") or n in (11, 18) else "a"


def lattice(nx, ny, l0, *, margin=0.0, center=True) -> Cloud:
    """A perfect nx x ny square lattice of spacing l0; ``interior`` = particles at least
    ``margin`` from every edge particle row (their neighbourhoods are complete)."""
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    ix, iy = ix.ravel(), iy.ravel()
    pos = np.column_stack([ix, iy]).astype(float) * l0
    if center:
        pos -= np.array([(nx - 1) / 2, (ny - 1) / 2]) * l0
    k = int(np.ceil(margin / l0 - 1e-9)) if margin > 0 else 0
    interior = np.flatnonzero((ix >= k) & (ix <= nx - 1 - k) & (iy >= k) & (iy <= ny - 1 - k))
    return Cloud(pos, f"{_a(nx)} {nx} x {ny} perfect square lattice of spacing l0 = {l0:g} m",
                 l0, interior)


def jittered(nx, ny, l0, seed, amp=0.15) -> Cloud:
    """A square lattice with every particle moved by a uniform random offset of at most
    ``amp`` l0 in x and in y: no two particles come closer than (1 - 2 amp) l0."""
    c = lattice(nx, ny, l0)
    rng = np.random.default_rng(seed)
    pos = c.pos + rng.uniform(-amp, amp, c.pos.shape) * l0
    return Cloud(pos, f"{_a(nx)} {nx} x {ny} square lattice of spacing l0 = {l0:g} m with every "
                      f"particle moved randomly by up to {amp:g} l0 (seed {seed})", l0)


def rng_field(seed, n, shape=()):
    return np.random.default_rng(1000 + seed).uniform(-1.0, 1.0, (n,) + tuple(shape))


# ============================================================================ checks
def _fmt(v):
    v = np.asarray(v)
    if v.ndim == 0:
        return f"{float(v):.10g}"
    return "(" + ", ".join(f"{float(x):.10g}" for x in v.ravel()) + ")"


def as_array(got, *, what, call, shape=None, inputs=""):
    """``got`` as a float array, failing with a clear message on a wrong type or shape."""
    try:
        if isinstance(got, iso.Opaque):
            raise TypeError("not a number")
        arr = np.asarray(got, dtype=float)
    except (TypeError, ValueError) as exc:
        kind = got.type_name if isinstance(got, iso.Opaque) else type(got).__name__
        raise GradingFailure(f"{call} should return {what} as a numpy array of numbers, "
                             f"but returned {kind}: {got!r:.200} ({exc})"
                             + (f"\n  input: {inputs}" if inputs else "")) from None
    if shape is not None and arr.shape != tuple(shape):
        raise GradingFailure(
            f"{call} should return {what} with shape {tuple(shape)}, but the result has shape "
            f"{arr.shape}." + (f"\n  input: {inputs}" if inputs else "") +
            "\n  (One value per particle: shape (N,) for a scalar, (N, 2) for a vector.)")
    return arr


@dataclass
class Mistake:
    """A common mistake, as what it gives on the test's input: ``values`` (computed by the
    grader, see mistakes.py), or ``factor`` (the results are factor x the expected ones),
    or ``test`` (a function of the student's result that says True when it fits)."""
    text: str
    values: object = None
    factor: float | None = None
    test: object = None

    def fits(self, got, expected, only):
        sel = (lambda a: a) if only is None else (lambda a: np.asarray(a)[only])
        if self.test is not None:
            return bool(self.test(got))
        ref = self.values if self.values is not None else (
            None if self.factor is None else self.factor * np.asarray(expected, float))
        if ref is None:
            return False
        ref = np.asarray(ref, dtype=float)
        if ref.shape != np.shape(got):
            return False
        g, r = sel(got), sel(ref)
        if not (np.all(np.isfinite(g)) and np.all(np.isfinite(r))):
            return False
        scale = float(np.max(np.abs(r))) if r.size else 0.0
        return bool(np.all(np.abs(g - r) <= 1e-6 * (scale if scale > 0 else 1.0)))


def diagnose(got, expected, mistakes, only=None):
    """The text of the first mistake that fits, or a constant factor found by itself."""
    for m in mistakes or ():
        if m.fits(got, expected, only):
            return m.text
    g, e = np.asarray(got, float), np.asarray(expected, float)
    if only is not None:
        g, e = g[only], e[only]
    if g.shape == e.shape and np.all(np.isfinite(g)) and float(np.sum(e * e)) > 0:
        k = float(np.sum(g * e) / np.sum(e * e))
        if abs(k - 1.0) > 1e-6 and abs(k) > 1e-12 and \
                np.all(np.abs(g - k * e) <= 1e-6 * np.max(np.abs(k * e))):
            return (f"your values are {k:.6g} times the expected ones, everywhere: a constant "
                    f"factor in front is wrong or missing")
    return None


def expect_close(got, expected, *, call, what, inputs, rtol=RTOL, scale=None, index_name="i",
                 hint=None, only=None, compared_with="the reference solution (mps.course.solutions)",
                 mistakes=None):
    """Fail, with a message for the student, unless |got - expected| <= rtol * scale everywhere.

    ``call`` names the function call ("number_density(pos, re)"), ``what`` the quantity
    ("the number density n_i"), ``inputs`` describes the input in words; ``scale`` defaults
    to max |expected| (1 where that is 0); ``only`` restricts the check to some particles
    (an index array); ``hint`` lists likely causes.
    """
    expected = np.asarray(expected, dtype=float)
    got_raw = got
    got = as_array(got, what=what, call=call, shape=expected.shape, inputs=inputs)
    if scale is None:
        scale = float(np.max(np.abs(expected))) if expected.size else 1.0
        if scale == 0.0:
            scale = 1.0
    tol = rtol * scale
    rows = np.arange(expected.shape[0]) if expected.ndim else None
    if only is not None:
        rows = np.asarray(only)
    e = expected if rows is None else expected[rows]
    g = got if rows is None else got[rows]
    bad_nan = ~np.isfinite(g)
    err = np.where(bad_nan, np.inf, np.abs(g - e))
    bad = err > tol
    if not bad.any():
        return
    lines = [f"{call} gave a wrong value of {what}.",
             f"  input: {inputs}",
             f"  compared with: {compared_with}"]
    if e.ndim == 0:
        lines += [f"  expected: {_fmt(e)}", f"  got:      {_fmt(g)}"]
    else:
        per_row = bad.reshape(len(e), -1).any(axis=1)
        worst = np.argsort(-err.reshape(len(e), -1).max(axis=1))[:3]
        worst = [w for w in worst if per_row[w]]
        lines.append(f"  {int(per_row.sum())} of {len(e)} {'checked ' if only is not None else ''}"
                     f"particles are off; the worst:")
        for w in worst:
            k = int(rows[w])
            lines.append(f"    {index_name} = {k}: expected {_fmt(e[w])}, got {_fmt(g[w])}")
    if bad_nan.any():
        first = int(np.flatnonzero(bad_nan.reshape(len(e), -1).any(axis=1)
                                   if e.ndim else bad_nan.ravel())[0])
        k = int(rows[first]) if rows is not None else 0
        place = f" (the first at {index_name} = {k})" if e.ndim else ""
        where = getattr(got_raw, "nan_where", "")
        if where:
            lines.append(f"  some results are nan or inf{place}")
            lines.append(f"  diagnosis: the first nan or "
                         f"inf appears in your code at {where} (an array there may hold other "
                         f"values than you think: a function of yours that fills an array it "
                         f"was given, e.g. after np.asarray, which does not copy, changes it)")
        else:
            lines.append(f"  some results are nan or inf{place}: a division by zero? (r_ii = "
                         f"0 for the particle itself, which the sum over j != i leaves out)")
    lines.append(f"  allowed difference: {rtol:g} x {scale:.4g} = {tol:.3g} "
                 f"(rounding only; see tests/grading/grading_support.py)")
    found = diagnose(got, expected, mistakes, rows if only is not None else None)
    if found:
        lines.append(f"  diagnosis: {found}")
    if hint:
        lines.append(f"  possible causes: {hint}")
    raise GradingFailure("\n".join(lines))


def expect_unchanged(before, after, *, call, name, inputs, fn=None, arg=None):
    """The function must not modify its input array ``name`` in place.  A student's
    function runs in another process on a copy of the inputs: ``fn.changed`` (the positions
    of the arguments it changed there) tells, ``arg`` is the position of ``name``."""
    if not np.array_equal(before, after) or arg in getattr(fn, "changed", ()):
        raise GradingFailure(
            f"{call} changed its input `{name}` in place.\n  input: {inputs}\n"
            f"  The caller still needs the old values: build new arrays (e.g. `{name} + ...` "
            f"or `{name}.copy()`) instead of `{name} += ...` or `{name}[...] = ...`.")
