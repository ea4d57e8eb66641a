"""Ensembles that stop like single runs: at the members' next step, keeping what they did.

The command line's SIGINT/SIGTERM handler (`mps.cli.run.StopRequest`) sets a `StopFlag`:
a file in a temporary folder whose existence every member checks before each step (its
``cancel``, as `mps.driver.simulate.run` asks it), so members on worker processes stop
at their next step wherever they run on this machine.  A stopped member returns its
partial record (`interruptible_member`: status ``"interrupted"``, the hydrograph up to
where it stopped, no peaks); members not started yet are recorded as interrupted
without running (`mps.ensemble.pool.run_pool`'s ``stopped``).  The workers of such an
ensemble ignore SIGINT and SIGTERM themselves (``worker_init(..., quiet_signals=True)``):
a terminal's Ctrl-C reaches the whole process group, and it is the parent that decides,
so a worker's KeyboardInterrupt never throws the finished members away.

On a Dask cluster (`mps.ensemble.dask_run`) the same: workers on this machine see the
file; workers elsewhere cannot, so the parent also sets a Dask `distributed.Event` named
`StopFlag.event` once it sees the stop, and a member on a Dask worker asks the cluster for
it at most every `EVENT_POLL` seconds of wall time (a step stays a step, not a network
round trip).  Members not started when the stop came are recorded as such at once
(`not_started_record`), on the pool and on Dask alike.
"""
from __future__ import annotations

import os
import shutil
import tempfile
import time

#: how often a member on a Dask worker asks the cluster for the stop event [s]
EVENT_POLL = 0.5


class StopFlag:
    """A stop request visible to every process of this machine (a file)."""

    def __init__(self):
        self.folder = tempfile.mkdtemp(prefix="mps-ensemble-stop-")
        self.path = os.path.join(self.folder, "stop")
        #: the name of the Dask event that tells members on other machines
        self.event = f"mps-ensemble-stop-{os.path.basename(self.folder)}"

    def set(self) -> None:
        try:
            with open(self.path, "a"):
                pass
        except OSError:
            pass

    def is_set(self) -> bool:
        return os.path.exists(self.path)

    def close(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


class StopSeen:
    """A member's ``cancel()``: True once the file ``flag_path`` exists or (on a Dask
    worker, ``event`` given) the Dask event ``event`` is set, asked at most every
    `EVENT_POLL` seconds; it stays True once seen."""

    def __init__(self, flag_path: str, event=None, poll: float = EVENT_POLL):
        self.flag_path, self.event, self.poll = flag_path, event, poll
        self.seen = False
        self._next = 0.0

    def _event_set(self) -> bool:
        now = time.monotonic()
        if self.event is None or now < self._next:
            return False
        self._next = now + self.poll
        try:
            from distributed import Event, get_worker
            get_worker()                          # only inside a Dask task
            return bool(Event(self.event).is_set())
        except Exception:                         # not on a Dask worker, or no answer
            return False

    def __call__(self) -> bool:
        if not self.seen:
            self.seen = os.path.exists(self.flag_path) or self._event_set()
        return self.seen


def interruptible_member(spec, flag_path: str, event=None, max_steps=None) -> dict:
    """`mps.ensemble.member.run_member` that stops at its next step once ``flag_path``
    exists (or the Dask event ``event`` is set: `StopSeen`), returning its partial record
    with status ``"interrupted"``; a member the stop came before does not start.
    ``max_steps`` goes to `run_member` (the adaptive step's running budget)."""
    from mps.ensemble.member import record_of, run_member
    from mps.errors import Cancelled
    stop = StopSeen(flag_path, event)
    if stop():
        return not_started_record(spec)
    try:
        return run_member(spec, cancel=stop, max_steps=max_steps)
    except Cancelled as e:
        r = e.result
        t = r.meta.get("t_reached", 0.0) if r is not None else 0.0
        return record_of(spec, r, "interrupted",
                         f"interrupted at t={t:.4f} s of {spec.t_end:g} s")


def not_started_record(spec) -> dict:
    """The record of a member the stop came before."""
    from mps.ensemble.member import PEAK_KEYS
    rec = dict(index=spec.index, seed=spec.seed, jitter=spec.jitter, tag=spec.tag,
               status="interrupted", message="interrupted before it started")
    rec.update({k: None for k in PEAK_KEYS})
    return rec
