"""Every notebook runs top to bottom (lessons and the dashboard's entry).

The kernel's working directory is the notebook's own folder, as when a student opens it
in Jupyter.  How long each lesson takes is not a test (a loaded machine is slower than a
quiet one): `python -m lessons.timings` measures and prints it (and writes the lessons'
README column, lessons/timings.json), `python -m app.timings` with the pages.  The only
limit here is a hang guard.
"""
from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LESSONS = sorted((ROOT / "lessons").glob("[0-9][0-9]*_*.ipynb"))
#: a lesson's cells run for 5-60 s on the development machine; 10 min per cell means
#: something hangs, not that the machine is busy  # hang guard
CELL_TIMEOUT_S = 600


@pytest.mark.parametrize("path", LESSONS, ids=[p.name for p in LESSONS])
def test_lesson_runs(path):
    import nbformat
    from app.nbrun import NotebookRunner
    nb = nbformat.read(path, as_version=4)
    assert not any(c.get("outputs") for c in nb.cells if c.cell_type == "code"), \
        f"{path.name} is committed with outputs; clear them"
    client = NotebookRunner(nb, timeout=CELL_TIMEOUT_S, kernel_name="python3",  # hang guard
                            resources={"metadata": {"path": str(path.parent)}})
    client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors, f"{path.name}: {errors[0].get('ename')}: {errors[0].get('evalue')}"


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
