"""Members on worker processes of this machine.

One single-process `concurrent.futures.ProcessPoolExecutor` per worker slot, each given
one member at a time.  Why not one executor of N processes: when one of its processes
dies, every pending future of the pool fails with ``BrokenProcessPool``, and the member
that died cannot be told from its neighbours.  With one executor per slot the member that
was running there is the one charged; its slot gets a fresh process.

Processes start with the 'forkserver' method where the platform has it ('spawn'
elsewhere): never a plain fork of a parent that may have numba's threads running.  The
fork server (one per parent process, started at the first pool) preloads numpy, numba
and the engine and loads the compiled kernels once (`mps.ensemble.forkserver_warm`), so
a worker forked from it starts with them; each worker then runs its warm-up once
(`member.worker_init`), which finds everything loaded.  If a fork server was already
running without this preload, workers are only slower to start, never different.

A member whose worker dies is run again once; a second death reports it failed
(``status='failed'``) and the others are kept.  A member that raises is reported failed
at once (the same spec would raise again).
"""
from __future__ import annotations

import multiprocessing as mp
import time
import traceback
from collections import deque
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from mps.ensemble.member import worker_init

#: a member is run at most this many times when its worker dies
ATTEMPTS = 2
PRELOAD = ["numpy", "numba", "mps.ensemble.member", "mps.driver.simulate", "mps.fast.core",
           "mps.scenes.weir", "mps.driver.hydrograph", "mps.ensemble.forkserver_warm"]


def context():
    """The multiprocessing context of the workers: forkserver (preloaded) or spawn."""
    if "forkserver" in mp.get_all_start_methods():
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(PRELOAD)
        return ctx
    return mp.get_context("spawn")


def start_fork_server(quiet: bool = False) -> None:
    """Start this process's fork server now (where the platform has one).  ``quiet``:
    with SIGINT and SIGTERM ignored, which the server (busy with its preload for seconds)
    and every worker it forks inherit: a terminal's Ctrl-C reaches the whole process
    group, and it is the parent that decides (`mps.ensemble.interrupt`).  The parent's
    own handlers are back at once; a signal to it meanwhile is held (blocked, so not
    discarded) for the few milliseconds of the start and then handled as usual.  A
    server already running is left as it is."""
    import multiprocessing.forkserver
    import signal
    import threading
    if context().get_start_method() != "forkserver":
        return
    sigs = (signal.SIGINT, signal.SIGTERM)
    old = {s: signal.getsignal(s) for s in sigs}
    if not (quiet and threading.current_thread() is threading.main_thread()) or \
            any(h is None for h in old.values()):
        multiprocessing.forkserver.ensure_running()
        return
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    try:
        for s in sigs:
            signal.signal(s, signal.SIG_IGN)
        multiprocessing.forkserver.ensure_running()
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


def failed_record(spec, message, attempts):
    return dict(index=spec.index, seed=spec.seed, jitter=spec.jitter, tag=spec.tag,
                status="failed", message=message, attempts=attempts)


def run_pool(specs, fn, workers: int, on_result=None, backend="numba", stopped=None):
    """Run ``fn(spec)`` for every spec on ``workers`` processes; return the records in the
    order of ``specs``.  ``on_result(spec, record)`` is called as each member finishes
    (failed ones included), in the parent process.  ``stopped()`` true (a stop request,
    `mps.ensemble.interrupt`): no member is started any more (each is recorded
    interrupted), none is retried, and the workers ignore SIGINT/SIGTERM (the members
    stop through ``fn``'s own cancel)."""
    from mps.ensemble.interrupt import not_started_record
    ctx = context()
    start_fork_server(quiet=stopped is not None)
    specs = list(specs)
    todo = deque(range(len(specs)))
    tries = [0] * len(specs)
    out = [None] * len(specs)
    slots = [None] * max(1, min(workers, len(specs)))
    running = {}                                   # future -> (slot, spec number)

    def executor(s):
        if slots[s] is None:
            slots[s] = ProcessPoolExecutor(1, mp_context=ctx, initializer=worker_init,
                                           initargs=(time.time(), backend,
                                                     stopped is not None))
        return slots[s]

    def land(k, rec):
        out[k] = rec
        if on_result is not None:
            on_result(specs[k], rec)

    try:
        while todo or running:
            while todo and stopped is not None and stopped():
                k = todo.popleft()
                land(k, not_started_record(specs[k]))
            if not (todo or running):
                break
            busy = {s for s, _ in running.values()}
            for s in range(len(slots)):
                if s not in busy and todo:
                    k = todo.popleft()
                    tries[k] += 1
                    running[executor(s).submit(fn, specs[k])] = (s, k)
            done, _ = wait(list(running), return_when=FIRST_COMPLETED)
            for fut in done:
                s, k = running.pop(fut)
                try:
                    rec = fut.result()
                except BrokenProcessPool:
                    slots[s].shutdown(wait=True)
                    slots[s] = None
                    if stopped is not None and stopped():
                        land(k, dict(failed_record(specs[k], "its worker process ended "
                                                   "after the stop request", tries[k]),
                                     status="interrupted"))
                    elif tries[k] < ATTEMPTS:
                        todo.appendleft(k)
                    else:
                        land(k, failed_record(specs[k], f"its worker process died "
                                              f"{tries[k]} times", tries[k]))
                except Exception as e:         # the member itself raised: no retry
                    land(k, failed_record(specs[k], "".join(
                        traceback.format_exception_only(type(e), e)).strip(), tries[k]))
                else:
                    rec = dict(rec, attempts=tries[k])
                    land(k, rec)
    finally:
        for ex in slots:
            if ex is not None:
                ex.shutdown(wait=not running, cancel_futures=True)
    return out
