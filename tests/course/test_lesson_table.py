"""The per-lesson table (`python -m lessons.timings --table`, issue 29 item 6) is generated:
ideas from the README's column, runtime and CPU from lessons/timings.json, the check cells
and what each checks from the notebooks themselves.  No notebook is run here.
"""
from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _timings():
    spec = importlib.util.spec_from_file_location("lesson_timings_table",
                                                  ROOT / "lessons" / "timings.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _rows(text):
    """The table's cells (a ``\\|`` inside a cell is a character, not a column)."""
    return [[c.strip() for c in re.split(r"(?<!\\)\|", line.strip().strip("|"))]
            for line in text.splitlines() if line.startswith("| ")]


def test_one_row_per_lesson_with_its_check_cells_counted_from_the_notebook():
    T = _timings()
    data = T.load()
    rows = _rows(T.table(data, T.README.read_text(encoding="utf-8")))
    head, body = rows[0], rows[1:]
    assert head == ["lesson", "ideas", "runtime", "CPU", "checks", "what each check cell checks"]
    ids = [T.lesson_id(p) for p in T.notebooks()]
    assert [r[0] for r in body] == ids + ["all"]
    for r, path in zip(body, T.notebooks()):
        tagged = [c for c in json.loads(path.read_text())["cells"]
                  if "check" in c.get("metadata", {}).get("tags", [])]
        assert len(r) == len(head), r[0]
        assert int(r[4]) == len(tagged), r[0]
        assert all(f"({j + 1}) " in r[5] for j in range(len(tagged))), r[0]
        assert r[1], f"{r[0]} has no ideas in lessons/README.md's table"
        rec = data["lessons"][r[0]]
        assert r[2].startswith(f"{rec['seconds']:.0f} s")
    total = sum(data["lessons"][k]["seconds"] for k in ids)
    assert body[-1][2] == f"{total:.0f} s"


def test_a_check_is_described_by_its_comment_or_else_its_assert(tmp_path):
    T = _timings()
    nb = {"cells": [
        {"cell_type": "code", "metadata": {"tags": ["check"]},
         "source": ["# check: the mean is within 5 % of rho g H,\n", "# in bursts\n",
                    "assert abs(m - 1) < 0.05\n"]},
        {"cell_type": "code", "metadata": {"tags": ["check"]},
         "source": ["assert np.allclose(a, b)\n", "assert c\n"]},
        {"cell_type": "code", "metadata": {}, "source": ["# check: not tagged\n"]},
        {"cell_type": "code", "metadata": {"tags": ["check"]},
         "source": ["# check (CMPS): exact for a linear field\n", "assert e < 1e-12\n"]}]}
    path = tmp_path / "99_fake.ipynb"
    path.write_text(json.dumps(nb))
    assert T.checks_of(path) == ["the mean is within 5 % of rho g H, in bursts",
                                 "`np.allclose(a, b)`", "exact for a linear field"]


def test_the_cpu_time_is_the_kernels(monkeypatch):
    """measure() records the finished kernel's CPU (children's rusage), not this process's:
    a fake run whose 'kernel' used 2.5 s of CPU is recorded as 2.5 s."""
    import sys
    T = _timings()
    clock = iter([10.0, 12.5])
    monkeypatch.setattr(T, "_children_cpu", lambda: next(clock))
    fake = type(sys)("app.timings")
    fake.notebook_times = lambda rows, paths: rows.append(("x", 3.0, "s", ""))
    monkeypatch.setitem(sys.modules, "app.timings", fake)
    rec = T.measure([ROOT / "lessons" / "00_problem.ipynb"], log=lambda _: None)["00"]
    assert rec["cpu_seconds"] == 2.5 and rec["seconds"] == 3.0 and rec["ok"]
