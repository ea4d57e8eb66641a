"""Members on a Dask cluster (`dask.distributed` futures).  Imported only when asked for:
dask is needed for ``scheduler=...`` and nothing else.

``address`` is a scheduler's ``tcp://HOST:PORT`` or ``"local"``: a `LocalCluster` of
worker *processes* on 127.0.0.1 (one thread each: a member is one serial run) made for
this call and closed after it.  Each worker warms numba's cache once when it joins
(`mps.ensemble.dask_plugin.WarmPlugin`, also on a worker that replaces a dead one).
An address that refuses a TCP connection, or does not accept one within
`CONNECT_TIMEOUT`, is refused before dask is imported.

A worker that dies mid-member: the member is submitted once more; a second loss reports
it failed (``status='failed'``) and the others are kept.  On the local cluster the
scheduler's own retries are switched off (``distributed.scheduler.allowed-failures`` = 0)
so that "once more" is exact; a remote scheduler applies its own setting (Dask's default
3) before it gives up on a member, and then this module tries once more.
A member that raises is reported failed at once (the same spec would raise again).

A stop request (``stopped()`` true: the command line's SIGINT/SIGTERM,
`mps.ensemble.interrupt`): the parent, which looks every `STOP_POLL` seconds, sets the
Dask event ``stop_event`` (the members' ``fn`` watches it, and a file on this machine, and
stops at its next step), retries no member and keeps every record that lands.  The
workers of `local_cluster` ignore SIGINT and SIGTERM (`WarmPlugin`, ``quiet_signals``): a
terminal's Ctrl-C reaches the whole process group, and it is the parent that decides.
"""
from __future__ import annotations

import re
import socket
import time
import traceback

from mps.ensemble.pool import ATTEMPTS, failed_record

#: how long to wait for a scheduler to answer before refusing its address [s]
CONNECT_TIMEOUT = 4.0
#: how often the parent looks for a stop request while members run [s]
STOP_POLL = 0.25
ADDRESS = re.compile(r"^tcp://[^\s:/]+:\d{1,5}$")


def check_address(address):
    """``"local"`` or ``tcp://HOST:PORT``; anything else is a ValueError naming it."""
    if address == "local" or (isinstance(address, str) and ADDRESS.match(address)
                              and 0 < int(address.rsplit(":", 1)[1]) < 65536):
        return address
    raise ValueError(f"scheduler={address!r} must be 'local' (a Dask cluster on this "
                     f"machine) or a scheduler address tcp://HOST:PORT")


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise ValueError("scheduler=... needs dask.distributed, which is not installed: "
                         "pip install 'dask[distributed]' (see requirements.txt)") from None
    return distributed


def local_cluster(workers=2, quiet=False):
    """A `LocalCluster` of ``workers`` processes on 127.0.0.1, one thread each, no
    dashboard, and no retries by the scheduler (this module retries a member once).

    Where the platform has it, its workers are forked from the process pool's fork
    server (`mps.ensemble.pool.context`: numba's kernels already loaded) instead of
    spawned; a worker the nanny restarts later is spawned as Dask does by default.
    ``quiet``: the fork server starts with SIGINT/SIGTERM blocked
    (`mps.ensemble.pool.start_fork_server`)."""
    distributed = _import_distributed()
    import dask
    from mps.ensemble.pool import context, start_fork_server
    conf = {"distributed.scheduler.allowed-failures": 0}
    if context().get_start_method() == "forkserver":
        start_fork_server(quiet)                       # with the pool's preload
        conf["distributed.worker.multiprocessing-method"] = "forkserver"
    with dask.config.set(conf):
        return distributed.LocalCluster(n_workers=workers, threads_per_worker=1,
                                        processes=True, host="127.0.0.1",
                                        dashboard_address=None)


def connect(address, workers=None, quiet=False):
    """(client, cluster or None) for ``address``; an unreachable scheduler is refused
    within `CONNECT_TIMEOUT` seconds with a ValueError naming the address."""
    check_address(address)
    if address != "local":
        host, port = address[len("tcp://"):].rsplit(":", 1)
        try:
            socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT).close()
        except OSError as e:
            raise ValueError(f"scheduler={address!r} is not reachable ({e}); start a Dask "
                             f"scheduler there or give another address tcp://HOST:PORT") \
                from None
    distributed = _import_distributed()
    if address == "local":
        cluster = local_cluster(workers or 2, quiet=quiet)
        return distributed.Client(cluster), cluster
    try:
        client = distributed.Client(address, timeout=f"{CONNECT_TIMEOUT}s")
    except (OSError, TimeoutError) as e:
        raise ValueError(f"scheduler={address!r} did not answer within "
                         f"{CONNECT_TIMEOUT:g} s ({type(e).__name__}); start a Dask "
                         f"scheduler there or give another address tcp://HOST:PORT") from None
    return client, None


def run_dask(specs, fn, address, workers=None, on_result=None, backend="numba",
             stopped=None, stop_event=None):
    """Run ``fn(spec)`` for every spec on the cluster at ``address``; records in the
    order of ``specs`` (as `mps.ensemble.pool.run_pool`).  ``stopped()`` true: the Dask
    event named ``stop_event`` is set for the members, none is retried (module
    docstring)."""
    distributed = _import_distributed()
    from distributed.scheduler import KilledWorker
    specs = list(specs)
    out = [None] * len(specs)
    tries = [0] * len(specs)
    client, cluster = connect(address, workers, quiet=stopped is not None)
    told = False
    try:
        from mps.ensemble.dask_plugin import WarmPlugin
        client.register_plugin(WarmPlugin(backend, quiet_signals=stopped is not None))
        stamp = f"{time.time_ns():x}"

        def submit(k):
            tries[k] += 1
            return client.submit(fn, specs[k], pure=False,
                                 key=f"mps-{stamp}-{specs[k].key}-try{tries[k]}")

        futures = {submit(k): k for k in range(len(specs))}
        while futures:
            if stopped is not None and not told and stopped():
                told = True
                if stop_event is not None:
                    distributed.Event(stop_event, client=client).set()
            try:
                done = distributed.wait(list(futures), timeout=STOP_POLL,
                                        return_when="FIRST_COMPLETED").done
            except TimeoutError:
                continue
            for fut in done:
                k = futures.pop(fut)
                try:
                    rec = fut.result()
                except KilledWorker:
                    if told or (stopped is not None and stopped()):
                        rec = dict(failed_record(specs[k], "its worker ended after the "
                                                 "stop request", tries[k]),
                                   status="interrupted")
                    elif tries[k] < ATTEMPTS:
                        futures[submit(k)] = k
                        continue
                    else:
                        rec = failed_record(specs[k], f"its worker died {tries[k]} times",
                                            tries[k])
                except Exception as e:             # the member itself raised: no retry
                    rec = failed_record(specs[k], "".join(
                        traceback.format_exception_only(type(e), e)).strip(), tries[k])
                else:
                    rec = dict(rec, attempts=tries[k])
                out[k] = rec
                if on_result is not None:
                    on_result(specs[k], rec)
                fut.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return out
