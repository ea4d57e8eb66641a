"""``python -m lessons.timings``: how long each lesson takes, top to bottom, as a table.

    python -m lessons.timings              # every lesson; writes lessons/timings.json and
                                           # the runtime column of lessons/README.md
    python -m lessons.timings 08 06a       # only these lessons (the others keep their rows)
    python -m lessons.timings --readme     # only re-render the README from timings.json
    python -m lessons.timings --cold       # lesson 00 on an empty numba cache (first run)

Each notebook runs with nbclient in its own folder, as `tests/course/test_notebooks.py` runs it
(`app.timings.notebook_times` does the running and the clock).  Run it with a warm numba
cache (any earlier run of the lessons or `python -m mps warm` leaves one): the first run on
a fresh machine also compiles the fast path.  ``--cold`` measures that: the lessons named
(default 00) run with ``NUMBA_CACHE_DIR`` pointed at a new, empty folder, so numba compiles
every kernel as a fresh checkout does; the records go under ``"cold"`` in the results
file, and lesson 00 prints its own.

The results file records, for every lesson, the seconds, whether it ran without an error,
when (UTC), and the machine's core count and 1-minute load average at its start: the times
of a shared machine depend on what else runs.  `tests/course/test_lesson_timings.py` checks that
the README's runtime column is what this module renders from the file, so no runtime in the
README is typed by hand.
"""
from __future__ import annotations

import argparse
import json
import os
import re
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
        notebook_times(rows, [path])
        _, seconds, _, note = rows[0]
        out[lesson_id(path)] = dict(seconds=round(float(seconds), 1), ok=not note,
                                    note=note, utc=utc, load=round(load, 1),
                                    cores=os.cpu_count(), host=socket.gethostname())
        log(f"{lesson_id(path):4s} {float(seconds):6.1f} s  load {load:4.1f}  {note}")
        if on_record is not None:
            on_record(lesson_id(path), out[lesson_id(path)])
    return out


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
    cold = data.get("cold") or {}
    cold_text = ("; on an empty numba cache (`--cold`, a fresh machine's first run): " + ", ".join(
        f"{k} {r['seconds']:.0f} s ({r['utc']} UTC, load {r['load']:.0f})"
        for k, r in sorted(cold.items()) if r.get("ok"))) if cold else ""
    return (f" measured by `python -m lessons.timings` (lessons/timings.json), {days[0]} to "
            f"{days[-1]} UTC, on {'/'.join(map(str, cores))} cores at a 1-minute load "
            f"average of {min(loads):.0f}–{max(loads):.0f} at the start of a lesson (a shared "
            f"machine: other jobs were running); over {PROMISE_S:.0f} s: "
            f"{', '.join(over) if over else 'none'}{cold_text}. ")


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
    a = ap.parse_args(argv)
    data = load()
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
    print(f"\n{'lesson':6s} {'seconds':>8s}  load  UTC")
    for k in sorted(data["lessons"]):
        r = data["lessons"][k]
        print(f"{k:6s} {r['seconds']:8.1f}  {r['load']:4.1f}  {r['utc']}"
              + ("" if r["ok"] else f"  {r['note']}"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
