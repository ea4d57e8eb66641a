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
"""
from __future__ import annotations

import os
import shutil
import tempfile


class StopFlag:
    """A stop request visible to every process of this machine (a file)."""

    def __init__(self):
        self.folder = tempfile.mkdtemp(prefix="mps-ensemble-stop-")
        self.path = os.path.join(self.folder, "stop")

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


def interruptible_member(spec, flag_path: str) -> dict:
    """`mps.ensemble.member.run_member` that stops at its next step once ``flag_path``
    exists, returning its partial record with status ``"interrupted"``."""
    from mps.ensemble.member import record_of, run_member
    from mps.errors import Cancelled
    try:
        return run_member(spec, cancel=lambda: os.path.exists(flag_path))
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
