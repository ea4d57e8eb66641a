"""Every lesson checks its own prose (issue 20, item 1).

A claim the text makes about a number or a trend (``the error halves with dt``, ``the ratio is above 1``)
is printed by a cell and asserted by a short *check cell*: a code cell tagged ``check`` in its
metadata (``"metadata": {"tags": ["check"]}``).  ``tests/course/test_release.py`` runs the lessons, so a change
of the engine that makes a sentence wrong fails CI there; this file states the structure: every lesson
has check cells, and every check cell really checks (it asserts something, and stays short enough to read).
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LESSONS = sorted((ROOT / "lessons").glob("[0-9][0-9]*_*.ipynb"))
MAX_LINES = 25          # a check is a few asserts a student can read at a glance


def _check_cells(path):
    import nbformat
    nb = nbformat.read(path, as_version=4)
    return [c for c in nb.cells if "check" in c.get("metadata", {}).get("tags", [])], nb


@pytest.mark.parametrize("path", LESSONS, ids=[p.name for p in LESSONS])
def test_lesson_has_check_cells(path):
    checks, _ = _check_cells(path)
    assert checks, f"{path.name} has no cell tagged 'check'"


@pytest.mark.parametrize("path", LESSONS, ids=[p.name for p in LESSONS])
def test_check_cells_assert(path):
    checks, _ = _check_cells(path)
    for cell in checks:
        assert cell.cell_type == "code", f"{path.name}: a markdown cell is tagged 'check'"
        src = cell.source
        # IPython magics are not Python; a check cell has none
        tree = ast.parse(src)
        asserts = [n for n in ast.walk(tree) if isinstance(n, ast.Assert)]
        assert asserts, f"{path.name}: check cell without an assert:\n{src}"
        assert len(src.splitlines()) <= MAX_LINES, \
            f"{path.name}: check cell of {len(src.splitlines())} lines (at most {MAX_LINES}):\n{src}"


def test_a_check_cell_without_assert_is_caught(tmp_path):
    # the structure test itself can fail: a check cell that only prints is refused
    import nbformat
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell("print('looks fine')", metadata={"tags": ["check"]})]
    path = tmp_path / "99_fake.ipynb"
    nbformat.write(nb, path)
    with pytest.raises(AssertionError, match="without an assert"):
        test_check_cells_assert(path)
