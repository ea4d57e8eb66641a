"""The lessons' runtime column (lessons/README.md) is measured, not typed (issue 20, item 5).

`python -m lessons.timings` runs every lesson with nbclient, writes lessons/timings.json
(seconds, when, the machine's load) and renders the README's runtime column and the note
under the table from it.  These tests run no notebook: they check that the README shows
what the file says, for every lesson.
"""
from __future__ import annotations

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _timings():
    spec = importlib.util.spec_from_file_location("lesson_timings", ROOT / "lessons" / "timings.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_readme_runtime_column_is_the_measured_one():
    T = _timings()
    text = T.README.read_text(encoding="utf-8")
    data = T.load()
    assert T.render_readme(text, data) == text, (
        "lessons/README.md's runtime column differs from lessons/timings.json: run "
        "`python -m lessons.timings` (or `--readme` to re-render only)")


def test_every_lesson_is_measured_and_in_the_table():
    T = _timings()
    ids = [T.lesson_id(p) for p in T.notebooks()]
    data = T.load()
    assert sorted(data["lessons"]) == sorted(ids), \
        f"lessons/timings.json has {sorted(data['lessons'])}, the lessons are {ids}"
    assert all(r["ok"] for r in data["lessons"].values()), data["lessons"]
    table = T.README.read_text(encoding="utf-8").split("## Per lesson", 1)[1]
    rows = [line.split("|")[1].strip() for line in table.splitlines() if line.startswith("| ")]
    assert [r for r in rows if r != "lesson"] == ids


def test_an_edited_runtime_is_put_back():
    T = _timings()
    text = T.README.read_text(encoding="utf-8")
    data = T.load()
    some = sorted(data["lessons"])[0]
    row = next(line for line in text.splitlines() if line.startswith(f"| {some} |"))
    edited = text.replace(row, row.rsplit("|", 2)[0] + "| 1 s |")
    assert edited != text and T.render_readme(edited, data) == text


def test_checks_column_counts_the_check_cells():
    """The table's `checks` column is the number of cells tagged `check` in each lesson."""
    import nbformat
    T = _timings()
    table = T.README.read_text(encoding="utf-8").split("## Per lesson", 1)[1]
    lines = [line for line in table.splitlines() if line.startswith("| ")]
    head = [c.strip() for c in lines[0].strip("|").split("|")]
    shown = {c[0]: int(c[head.index("checks")])
             for c in ([x.strip() for x in line.strip("|").split("|")] for line in lines[1:])}
    counted = {T.lesson_id(p): sum("check" in c.get("metadata", {}).get("tags", [])
                                   for c in nbformat.read(p, as_version=4).cells)
               for p in T.notebooks()}
    assert shown == counted
