"""The ensembles' benchmark rows (issue 17, "Speed"): measured, never asserted.

`benchmark_rows` runs, in one call:

1. one class run (`mps.scenes.weir.class_scene`, slope 10 deg, pond, 3 s) in this
   process after warming numba here (compile excluded): the reference wall time t1;
2. a class ensemble of K = 4 with and without the pond (8 runs) on 2 worker processes
   (`mps.ensemble.pool`), wall time T from the call to the last record (the workers'
   start and warm-up included; the fork server's one-time start, reported in its own
   row, not): parallel efficiency 8 t1 / (2 T) (target >= 85%,
   i.e. T <= 4.7 t1); also against the members' own run times (sum of their walls /
   (2 T)), which does not depend on the pond/no-pond cost difference;
3. each worker's start (process start and imports, ``start_seconds``) plus warm-up
   (numba's cache loaded, ``warm_seconds``), target <= 0.5 s, and its peak resident
   memory (``getrusage`` max RSS in the worker after its members), target <= 300 MB;
4. the same 8 runs through a local Dask cluster (2 worker processes) reached by its
   address: the cluster's start and the runs, the overhead against the process pool
   with and without the start (target <= 10%), and whether every member's digest equals
   the pool's (bitwise equal results);
5. the spread of the pool's members (peak ratio and weir peak, with and without the pond):
   the chaos a single class run carries, against which a change of the step is judged.

Every row says what the machine did while it was measured (``load``): the 1-minute load
average at the end of its phase and, with a ``probe`` (see `benchmark_rows`), whatever the
probe measures over the phase (the benchmark's: the CPUs busy on the whole machine, this
run's own worker processes included).
"""
from __future__ import annotations

import os
import time

from mps.ensemble.member import member_specs, run_member, warm, worker_facts
from mps.run import class_spec


def ping(spec):
    """A member function that runs nothing: the worker's facts (start, warm-up, memory)."""
    return dict(index=spec.index, status="ok", worker=worker_facts())


def _row(case, value, unit, target=None, meets=None, note="", load=None):
    return dict(case=case, value=value, unit=unit, target=target, meets=meets, note=note,
                load=load)


def loadavg_probe():
    """The default probe: (start, stop) callables; stop(start()) is the 1-minute load
    average at the end of a phase."""
    def start():
        return None

    def stop(_token):
        return dict(load_1min=round(os.getloadavg()[0], 2))
    return start, stop


def _workers(records):
    """{pid: facts} of the workers that ran ``records`` (largest max RSS seen)."""
    out = {}
    for r in records:
        w = r.get("worker") or {}
        pid = (w.get("host"), w.get("pid"))
        if pid not in out or w.get("maxrss_mb", 0) > out[pid].get("maxrss_mb", 0):
            out[pid] = w
    return out


def _spread(case, vals):
    import numpy as np
    v = np.asarray([x for x in vals if x is not None], dtype=float)
    if len(v) < 2:
        return None
    return _row(case, float(v.std(ddof=1)), "sd",
                note=f"mean {v.mean():.4g}, min {v.min():.4g}, max {v.max():.4g} over "
                     f"{len(v)} members (sample sd)")


def benchmark_rows(count=4, workers=2, t_end=3.0, seed=0, dask=True, probe=None):
    """The rows (list of dicts: case, value, unit, target, meets, note, load).

    ``probe``: a pair of callables (start, stop) with ``stop(start())`` a dict of what the
    machine did over a phase (default `loadavg_probe`: the 1-minute load average)."""
    from mps.ensemble import execute
    start, stop = probe if probe is not None else loadavg_probe()
    specs = []
    for tag, pond in (("pond", True), ("no_pond", False)):
        specs += member_specs(class_spec(10.0, pond, count=count, t_end=t_end, seed=seed,
                                         backend="numba"), tag=tag)
    n = len(specs)
    load_before = os.getloadavg()[0]
    t = time.perf_counter()
    warm()
    compile_s = time.perf_counter() - t
    tok = start()
    t = time.perf_counter()
    single = run_member(specs[0])
    t1 = time.perf_counter() - t
    load_single = stop(tok)

    tok = start()
    t = time.perf_counter()
    execute(specs[:1], workers=1, fn=ping)
    t_server = time.perf_counter() - t
    load_server = stop(tok)
    tok = start()
    t = time.perf_counter()
    recs = execute(specs, workers=workers)
    t_pool = time.perf_counter() - t
    load_pool = stop(tok)
    ok = [r for r in recs if r.get("status") == "ok"]
    eff = n * t1 / (workers * t_pool)
    eff_members = sum(r["wall_seconds"] for r in ok) / (workers * t_pool)
    rows = [
        _row("single class run in this process (after warm-up)", t1, "s",
             note=f"numba warm-up here {compile_s:.2f} s (excluded); run "
                  f"{single['wall_seconds']:.2f} s inside the time loop; "
                  f"{single['steps']} steps", load=load_single),
        _row("worker pool's first use in a process: fork server start (imports, numba "
             "warm-up) and one worker", t_server, "s",
             note="once per process; not in the ensemble's time below", load=load_server),
        _row(f"class ensemble K={count} with and without the pond ({n} runs) on {workers} "
             f"worker processes", t_pool, "s",
             target=n * t1 / (workers * 0.85), meets=t_pool <= n * t1 / (workers * 0.85),
             note=f"{t_pool / t1:.2f} x one run; {len(ok)}/{n} members ok", load=load_pool),
        _row("parallel efficiency (n t1 / (workers T))", eff, "fraction", target=0.85,
             meets=eff >= 0.85,
             note=f"against the members' own run times: {eff_members:.3f}", load=load_pool),
    ]
    for tag, label in (("pond", "with the pond"), ("no_pond", "without the pond")):
        mine = [r for r in ok if r.get("tag") == tag]
        for key, what in (("peak_ratio", "peak ratio"), ("peak_q_weir", "weir peak [m^2/s]")):
            row = _spread(f"spread of the members {label}: {what}", [r.get(key) for r in mine])
            if row is not None:
                row.update(load=load_pool, key=key, tag=tag)
                rows.append(row)
    ws = _workers(recs)
    for k, w in enumerate(ws.values()):
        begun = (w.get("start_seconds") or 0.0) + (w.get("warm_seconds") or 0.0)
        rows.append(_row(f"worker {k + 1}: start + cache load", begun, "s", target=0.5,
                         meets=begun <= 0.5,
                         note=f"start {w.get('start_seconds') or 0:.3f} s, warm-up "
                              f"{w.get('warm_seconds') or 0:.3f} s", load=load_pool))
        rows.append(_row(f"worker {k + 1}: peak memory (max RSS)", w["maxrss_mb"], "MB",
                         target=300.0, meets=w["maxrss_mb"] <= 300.0, load=load_pool))
    if dask:
        from mps.ensemble.dask_run import local_cluster
        tok = start()
        t = time.perf_counter()
        cluster = local_cluster(workers)
        t_cluster = time.perf_counter() - t
        load_cluster = stop(tok)
        try:
            tok = start()
            t = time.perf_counter()
            drecs = execute(specs, scheduler=cluster.scheduler_address)
            t_run = time.perf_counter() - t
            load_dask = stop(tok)
        finally:
            cluster.close()
        t_dask = t_cluster + t_run
        same = all(a.get("digest") == b.get("digest") and a.get("status") == "ok"
                   for a, b in zip(recs, drecs))
        over = t_dask / t_pool - 1.0
        busy = sum(r.get("wall_seconds") or 0.0 for r in drecs) / (workers * t_run)
        rows.append(_row(f"local Dask cluster start ({workers} worker processes)",
                         t_cluster, "s", load=load_cluster))
        rows.append(_row(f"the same {n} runs on that cluster", t_run, "s",
                         note=f"members' own run times / ({workers} x this): {busy:.3f}",
                         load=load_dask))
        rows.append(_row("Dask overhead against the process pool (cluster start included)",
                         over, "fraction", target=0.10, meets=over <= 0.10,
                         note=f"without the cluster start {t_run / t_pool - 1.0:.3f}; "
                              f"results bitwise equal to the pool's: {same}",
                         load=load_dask))
        for k, w in enumerate(_workers(drecs).values()):
            rows.append(_row(f"Dask worker {k + 1}: peak memory (max RSS)", w["maxrss_mb"],
                             "MB", target=300.0, meets=w["maxrss_mb"] <= 300.0,
                             note=f"warm-up {w.get('warm_seconds') or 0:.3f} s",
                             load=load_dask))
    rows.append(_row("machine", os.cpu_count(), "CPUs",
                     note=f"1-min load average before {load_before:.2f}, after "
                          f"{os.getloadavg()[0]:.2f}",
                     load=dict(load_1min=round(os.getloadavg()[0], 2))))
    return rows


def fmt_load(load) -> str:
    """A row's ``load`` as text: ``load 5.2, busy 1.9 CPUs`` (what is known; ``others``:
    the CPUs busy with anything but this process, where no busy count is given)."""
    if not load:
        return ""
    parts = []
    if load.get("load_1min") is not None:
        parts.append(f"load {load['load_1min']:.2f}")
    if load.get("busy_cpus") is not None:
        parts.append(f"busy {load['busy_cpus']:.2f} CPUs")
    elif load.get("others_cpus") is not None:
        parts.append(f"others {load['others_cpus']:.2f} CPUs")
    if load.get("steal_cpus"):
        parts.append(f"steal {load['steal_cpus']:.2f}")
    return ", ".join(parts)


def markdown(rows) -> str:
    """The rows as a Markdown table."""
    out = ["| case | value | unit | target | meets | machine at the time | note |",
           "|---|---|---|---|---|---|---|"]
    for r in rows:
        v = r["value"]
        v = f"{v:.3f}" if isinstance(v, float) else str(v)
        tgt = "" if r["target"] is None else f"{r['target']:.3g}"
        meets = "" if r["meets"] is None else ("yes" if r["meets"] else "no")
        out.append(f"| {r['case']} | {v} | {r['unit']} | {tgt} | {meets} | "
                   f"{fmt_load(r.get('load'))} | {r['note']} |")
    return "\n".join(out) + "\n"
