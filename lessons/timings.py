"""``python -m lessons.timings``: how long each lesson takes, top to bottom, as a table.

    python -m lessons.timings              # every lesson; writes lessons/timings.json and
                                           # the runtime column of lessons/README.md
    python -m lessons.timings 08 06a       # only these lessons (the others keep their rows)
    python -m lessons.timings --readme     # only re-render the README from timings.json
    python -m lessons.timings --cold       # lesson 00 on an empty numba cache (first run)
    python -m lessons.timings --table      # print the per-lesson table (ideas, runtime,
                                           # CPU, check cells and what each checks)

Each notebook runs with nbclient in its own folder, as `tests/course/test_release.py` runs it
(`app.timings.notebook_times` does the running and the clock).  Run it with a warm numba
cache (any earlier run of the lessons leaves one): the first run on
a fresh machine also compiles the fast path.  ``--cold`` measures that: the lessons named
(default 00) run with ``NUMBA_CACHE_DIR`` pointed at a new, empty folder, so numba compiles
every kernel as a fresh checkout does; the records go under ``"cold"`` in the results
file, and lesson 00 prints its own.

The results file records, for every lesson, the seconds, the kernel's CPU seconds (user +
system, `resource.getrusage` of the finished kernel process: what a loaded machine changes
least), whether it ran without an error, when (UTC), and the machine's core count and
1-minute load average at its start: the times of a shared machine depend on what else runs.
``--table`` prints, from that file, the README's ideas column and the notebooks' cells
tagged ``check`` (each described by its leading ``# check:`` comment, or its first assert),
the per-lesson table in markdown.  `tests/course/test_lesson_timings.py` checks that
the README's runtime column is what this module renders from the file, so no runtime in the
README is typed by hand.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import resource
import socket
import sys
import tempfile
import time
from pathlib import Path

LESSONS = Path(__file__).resolve().parent
ROOT = LESSONS.parent
RESULTS = LESSONS / "timings.json"
README = LESSONS / "README.md"
PROMISE_S = 60.0        # the course's promise: each lesson under a minute, warm cache
#: the line under the table that says how the column was measured
NOTE = re.compile(r"(<!-- timings -->)(.*?)(<!-- /timings -->)", re.S)


def lesson_id(path: Path) -> str:
    """``08_weir.ipynb`` -> ``08``; ``06a_ppe_derived.ipynb`` -> ``06a``."""
    return path.name.split("_", 1)[0]


def notebooks(ids=None) -> list[Path]:
    found = sorted(LESSONS.glob("[0-9][0-9]*_*.ipynb"))
    if not ids:
        return found
    by_id = {lesson_id(p): p for p in found}
    unknown = [i for i in ids if i not in by_id]
    if unknown:
        raise ValueError(f"lessons {unknown} are not known; the lessons are {sorted(by_id)}")
    return [by_id[i] for i in ids]


def measure(paths, log=print, on_record=None) -> dict:
    """{lesson id: record} for every notebook in ``paths``, run one after the other;
    ``on_record(id, record)`` is called as each lesson finishes."""
    sys.path.insert(0, str(ROOT))
    from app.timings import notebook_times
    out = {}
    for path in paths:
        load = os.getloadavg()[0]
        utc = time.strftime("%Y-%m-%d %H:%M", time.gmtime())
        rows = []
        cpu0 = _children_cpu()
        notebook_times(rows, [path])
        cpu = _children_cpu() - cpu0            # the kernel, reaped when the run ends
        _, seconds, _, note = rows[0]
        out[lesson_id(path)] = dict(seconds=round(float(seconds), 1), ok=not note,
                                    cpu_seconds=round(cpu, 1),
                                    note=note, utc=utc, load=round(load, 1),
                                    cores=os.cpu_count(), host=socket.gethostname())
        log(f"{lesson_id(path):4s} {float(seconds):6.1f} s  CPU {cpu:6.1f} s  load "
            f"{load:4.1f}  {note}")
        if on_record is not None:
            on_record(lesson_id(path), out[lesson_id(path)])
    return out


def _children_cpu() -> float:
    """User + system CPU seconds of this process's finished, reaped children."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def load(path=RESULTS) -> dict:
    path = Path(path)
    return json.loads(path.read_text()) if path.exists() else {"lessons": {}}


def cell(rec) -> str:
    """A runtime cell of the README table."""
    if rec is None:
        return "not measured"
    if not rec["ok"]:
        return f"failed ({rec['note']})"
    return f"{rec['seconds']:.0f} s"


def note_line(data) -> str:
    recs = list(data["lessons"].values())
    if not recs:
        return " not measured yet: run `python -m lessons.timings` "
    days = sorted({r["utc"] for r in recs})
    loads = [r["load"] for r in recs]
    cores = sorted({r["cores"] for r in recs})
    over = sorted(k for k, r in data["lessons"].items() if r["ok"] and r["seconds"] > PROMISE_S)
    total = sum(r["seconds"] for r in recs if r["ok"])
    cpus = [r.get("cpu_seconds") for r in recs]
    cpu_text = (f" (the kernels' CPU time {sum(cpus):.0f} s)" if None not in cpus else "")
    cold = data.get("cold") or {}
    cold_text = ("; on an empty numba cache (`--cold`, a fresh machine's first run): " + ", ".join(
        f"{k} {r['seconds']:.0f} s"
        + (f", CPU {r['cpu_seconds']:.0f} s" if r.get("cpu_seconds") is not None else "")
        + f" ({r['utc']} UTC, load {r['load']:.0f})"
        for k, r in sorted(cold.items()) if r.get("ok"))) if cold else ""
    # above one job per core, other jobs were sharing the machine
    busy = (" (a shared machine: other jobs were running)"
            if max(loads) > max(cores) else " (a quiet machine)")
    return (f" measured by `python -m lessons.timings` (lessons/timings.json), {days[0]} to "
            f"{days[-1]} UTC, on {'/'.join(map(str, cores))} cores at a 1-minute load "
            f"average of {min(loads):.0f}–{max(loads):.0f} at the start of a lesson"
            f"{busy}; over {PROMISE_S:.0f} s: "
            f"{', '.join(over) if over else 'none'}; all lessons {total:.0f} s"
            f"{cpu_text}{cold_text}. ")


def render_readme(text: str, data: dict) -> str:
    """``text`` with the runtime column of the per-lesson table and the measurement note
    filled in from ``data``; every other cell is left as it is."""
    lines = text.split("\n")
    col = None
    for k, line in enumerate(lines):
        cells = [c.strip() for c in line.strip().strip("|").split("|")] \
            if line.startswith("|") else None
        if cells is None:
            col = None
            continue
        if "runtime" in cells:
            col = cells.index("runtime")
            continue
        if col is None or set(cells[0]) <= set("-: "):
            continue
        lesson = cells[0].strip("[]").split("]")[0]
        cells[col] = cell(data["lessons"].get(lesson))
        lines[k] = "| " + " | ".join(cells) + " |"
    text = "\n".join(lines)
    return NOTE.sub(lambda m: m.group(1) + note_line(data) + m.group(3), text)


def checks_of(path: Path) -> list[str]:
    """What each cell tagged ``check`` of the notebook checks: its leading comment lines
    (``# check: ...``, the word "check:" dropped), or, without one, its first assert."""
    import ast
    out = []
    for c in json.loads(Path(path).read_text())["cells"]:
        if "check" not in c.get("metadata", {}).get("tags", []):
            continue
        lines = "".join(c["source"]).splitlines()
        said = []
        for line in lines:
            if not line.lstrip().startswith("#"):
                break
            said.append(line.lstrip()[1:].strip())
        text = " ".join(said)
        text = re.sub(r"^check( \([^)]*\))?:\s*", "", text)
        if not text:
            first = next((n for n in ast.walk(ast.parse("\n".join(lines)))
                          if isinstance(n, ast.Assert)), None)
            text = f"`{ast.unparse(first.test)}`" if first is not None else "(no assert)"
        out.append(text)
    return out


def ideas_of(text: str) -> dict:
    """{lesson id: its ideas} from the README's per-lesson table."""
    rows = [[c.strip() for c in line.strip().strip("|").split("|")]
            for line in text.split("## Per lesson", 1)[-1].splitlines() if line.startswith("| ")]
    if not rows:
        return {}
    col = next((k for k, c in enumerate(rows[0]) if c.startswith("ideas")), None)
    return {} if col is None else {r[0]: r[col] for r in rows[1:] if len(r) > col}


def table(data: dict, readme_text: str) -> str:
    """The per-lesson table (markdown): ideas, runtime (wall, and the load at its start),
    the kernel's CPU time, the check cells and what each checks; a total row; the cold
    first run below it."""
    ideas = ideas_of(readme_text)
    head = ["lesson", "ideas", "runtime", "CPU", "checks", "what each check cell checks"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    wall = cpu = 0.0
    for path in notebooks():
        k = lesson_id(path)
        rec = data["lessons"].get(k)
        checks = checks_of(path)
        run = cell(rec) + (f" (load {rec['load']:.0f})" if rec and rec["ok"] else "")
        c = rec.get("cpu_seconds") if rec else None
        wall += rec["seconds"] if rec and rec["ok"] else 0.0
        cpu += c or 0.0
        what = "; ".join(f"({j + 1}) {t}" for j, t in enumerate(checks)).replace("|", "\\|")
        lines.append(f"| {k} | {ideas.get(k, '')} | {run} | "
                     f"{'—' if c is None else f'{c:.0f} s'} | {len(checks)} | {what} |")
    lines.append(f"| all | | {wall:.0f} s | {cpu:.0f} s | | |")
    cold = data.get("cold") or {}
    for k, r in sorted(cold.items()):
        c = r.get("cpu_seconds")
        lines.append("")
        lines.append(f"Lesson {k} on an empty numba cache (`--cold`): {r['seconds']:.0f} s"
                     + (f", CPU {c:.0f} s" if c is not None else "")
                     + f" ({r['utc']} UTC, load {r['load']:.0f}).")
    return "\n".join(lines)


def save(data, path=RESULTS):
    Path(path).write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m lessons.timings",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("lessons", nargs="*", metavar="ID", help="lesson ids (00, 06a, ...)")
    ap.add_argument("--readme", action="store_true",
                    help="only re-render lessons/README.md from lessons/timings.json")
    ap.add_argument("--cold", action="store_true",
                    help="run the lessons (default: 00) on an empty numba cache, as on a fresh "
                         "machine; kept under 'cold' in lessons/timings.json")
    ap.add_argument("--table", action="store_true",
                    help="only print the per-lesson table (ideas, runtime, CPU, check cells and "
                         "what each checks) from lessons/timings.json and the notebooks")
    a = ap.parse_args(argv)
    data = load()
    if a.table:
        print(table(data, README.read_text(encoding="utf-8")))
        return 0
    if a.cold and not a.readme:
        try:
            paths = notebooks(a.lessons or ["00"])
        except ValueError as e:
            ap.error(str(e))

        def keep_cold(lesson, rec):
            data.setdefault("cold", {})[lesson] = dict(rec, numba_cache="empty")
            save(data)
        old = os.environ.get("NUMBA_CACHE_DIR")
        with tempfile.TemporaryDirectory(prefix="mps-cold-numba-") as folder:
            os.environ["NUMBA_CACHE_DIR"] = folder       # the kernels inherit it
            try:
                measure(paths, log=lambda line: print(line, flush=True), on_record=keep_cold)
            finally:
                if old is None:
                    os.environ.pop("NUMBA_CACHE_DIR", None)
                else:
                    os.environ["NUMBA_CACHE_DIR"] = old
    elif not a.readme:
        try:
            paths = notebooks(a.lessons)
        except ValueError as e:
            ap.error(str(e))
        data["command"] = "python -m lessons.timings"

        def keep(lesson, rec):          # saved as each lesson ends: a stopped run keeps them
            data["lessons"][lesson] = rec
            save(data)
        measure(paths, log=lambda line: print(line, flush=True), on_record=keep)
    README.write_text(render_readme(README.read_text(), data))
    print(f"\n{'lesson':6s} {'seconds':>8s} {'CPU s':>7s}  load  UTC")
    for k in sorted(data["lessons"]):
        r = data["lessons"][k]
        c = r.get("cpu_seconds")
        print(f"{k:6s} {r['seconds']:8.1f} {'' if c is None else f'{c:7.1f}':>7s}  "
              f"{r['load']:4.1f}  {r['utc']}" + ("" if r["ok"] else f"  {r['note']}"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
