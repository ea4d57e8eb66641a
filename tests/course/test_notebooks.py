"""The lessons are stored without outputs; the notebook runner's poll.

Every lesson runs top to bottom in the student edition, with the stubs
(`tests/course/test_release.py`), the kernel's working directory the notebook's own folder,
as when a student opens it in Jupyter; it is not run a second time here in the repository
(that run checked nothing the edition's does not: same engine and notebooks, minus the
oracle).  The dashboard's notebook runs in tests/app/test_dashboard.py.  How long each
lesson takes is not a test (a loaded machine is slower than a quiet one):
`python -m lessons.timings` measures and prints it (and writes the lessons' README column,
lessons/timings.json), `python -m app.timings` with the pages.
"""
from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LESSONS = sorted((ROOT / "lessons").glob("[0-9][0-9]*_*.ipynb"))


@pytest.mark.parametrize("path", LESSONS, ids=[p.name for p in LESSONS])
def test_lesson_is_stored_without_outputs(path):
    import nbformat
    nb = nbformat.read(path, as_version=4)
    assert not any(c.get("outputs") or c.get("execution_count") for c in nb.cells
                   if c.cell_type == "code"), f"{path.name} is committed with outputs; clear them"


def test_every_lesson_runs_in_the_edition():
    """The run of every lesson is test_release.py's: its list is all of them."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("test_release_list",
                                                  Path(__file__).with_name("test_release.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.RUN_IN_EDITION == [p.stem for p in LESSONS]


def test_there_are_lessons():
    assert len(LESSONS) >= 10, f"expected lessons 00-09, found {[p.name for p in LESSONS]}"


def test_sliced_wait_returns_a_late_message_and_still_times_out():
    """The runner's poll in slices (app.nbrun): a message that a first poll misses is
    returned by a later slice, well before the timeout; no message at all still ends in
    Empty at the timeout (the hang guard is kept)."""
    import asyncio
    import time
    from queue import Empty
    from app import nbrun

    polls = []

    async def missed_once(timeout=None):          # the wake-up of the first poll is lost
        polls.append(timeout)
        if len(polls) == 1:
            raise Empty
        return {"msg": "reply"}

    async def silent(timeout=None):
        await asyncio.sleep(timeout)
        raise Empty

    assert asyncio.run(nbrun._sliced(missed_once)(timeout=600)) == {"msg": "reply"}
    assert len(polls) == 2 and all(p <= nbrun.SLICE_S for p in polls)
    t0 = time.monotonic()
    with pytest.raises(Empty):
        asyncio.run(nbrun._sliced(silent)(timeout=1.2))
    assert time.monotonic() - t0 >= 1.2             # not before the timeout
