"""Work-precision benchmark: what each second of computing buys in accuracy.

``python -m mps bench [--quick|--full] [--out DIR] [--threads K] [--peers] [--courant]
[--hog] [--ensemble] [--speedup]`` (`benchmarks.cli`) runs a grid of cases
(`benchmarks.cases`), or with ``--peers`` the peer beside this engine (`benchmarks.peers`:
SPlisHSPlasH's DFSPH on Martin & Moyce), with ``--courant`` the time-step sweep
(`benchmarks.courant`), with ``--ensemble`` the class ensembles' rows
(`benchmarks.ensemble_rows`) and with ``--speedup`` the class scene against its frozen stepping
(`benchmarks.speedup`); ``--full`` runs the last two after its grid,
and writes ``bench.json`` (every run), ``bench.md`` (the table), ``work_precision.png``
(log error against log wall time, one marker per run, the Pareto front drawn) and
``scaling.png`` (time per step against particle count with the fitted exponent).

Cases and error measures
- still tank (`hydrostatic_tank`): time-mean and temporal spread of the bottom-probe
  pressure error against rho g (H - y) (`mps.validation.hydrostatic_errors`, second half
  of the run), and the drift of the free surface (mean height of the initially top row of
  fluid particles, end minus start) in l0;
- Martin & Moyce dam break: RMS relative front error against Table 2, after the
  experimenters' clock alignment and raw (`mps.validation.front_errors`);
- the weir scene: peak discharge at 4.0 m and 6.02 m and their ratio
  (`mps.driver.hydrograph.peaks`, smoothed count form); the error of each is taken against the
  finest run of the same grid (named in the table), plus the volume closure of the reach
  between the sections: (V_in - V_out - storage change) / V_in with the paper's velocity
  form of the discharge (the count form closes exactly by construction).

Axes: an l0 ladder per case, backend (numpy, numba), pressure-solver tolerance, the PPE
source ('textbook', 'mixed'), and the weir's "model only what a scene needs" switches
(idle_walls, x_end = 7.0 m, adaptive_dt and its largest step dt).

Baselines measured in the same run: a textbook mode (`benchmarks.timing.TextbookBackend`:
all-pairs neighbour search by `mps.physics.neighbors.brute_force_pairs` and a dense direct
solve, as the textbook program does)
at small sizes, and numpy against numba at every size of the speed and scaling sections
(with ``--full`` also at every size of the tank, dam-break and weir ladders), and the
two interleaved step by step on the class scene (`interleaved`).  Every run is serial
except the target runs repeated on ``--threads K`` threads (default 2 where the machine
has 2 CPUs or more; 1: none), which are marked so.

With ``--full`` the scaling ladder runs three rounds and its exponent takes each size's
fastest run, as the targets take the best of three repeated runs: this VM's speed drifts
by up to 1.7x between phases, and noise only ever adds time.

Timing: ``wall`` is the whole `mps.driver.simulate.run` (gauges and checks included);
``engine`` is the time spent inside the backend's ``step`` only (`benchmarks.timing.TimedBackend`
wraps the backend the run is given; nothing in the engine is patched).  The one-time numba
compile is excluded from both and reported separately (the first run of a process).
Peak memory is measured in a separate short run with `tracemalloc` (numpy allocations,
including the recorded result; numba's own work arrays are allocated outside Python's
allocator and are not counted) so that tracing does not disturb the timings.

Each run also records what the rest of the machine did meanwhile (Linux, `/proc/stat`):
``others_cpus``, the CPUs busy with anything but this process (the machine's busy time
minus the process's own CPU time, over the run's wall time), and ``steal_cpus``, the time
the hypervisor gave this guest's CPUs to someone else.  A slow run beside a busy machine
is then told apart from a slow engine.
"""
from __future__ import annotations

import os
import platform
import time

from mps.driver.simulate import numba_available

from benchmarks.cases import GRIDS, run_grid
from benchmarks.report import render


def bench(mode="quick", out="bench-out", threads=None, backends=("numba", "numpy"),
          peers=False, courant=False, install_peer=True, hog=False, ensemble=False,
          speedup=False, ensemble_kw=None, speedup_kw=None, command=None):
    """Run the benchmark of ``mode`` and write its files to ``out``; returns the report.

    ``threads``: the thread count of the extra target runs on threads (None: 2 where the
    machine has 2 CPUs or more, else 1 = none); every other run is serial.
    ``peers`` (`benchmarks.peers`) and ``courant`` (`benchmarks.courant`) run those
    sections instead of the grid: the peer beside this engine on Martin & Moyce, and the
    Courant sweep; bench.json gains ``peers`` and ``courant``; ``hog`` (`benchmarks.hog`)
    adds the threaded-beside-a-CPU-hog row (``hog``); ``ensemble`` the class ensemble's
    rows (``ensemble``: `benchmarks.ensemble_rows.benchmark_rows`, K = 4 with and without the
    pond on 2 workers, through the pool and a local Dask cluster, each row with the
    machine's load over its phase) and ``speedup`` the class scene against its frozen
    stepping of issue 21's filing, with the levers (``class_speedup``:
    `benchmarks.speedup`).  ``mode`` 'full' without a section runs both after the grid;
    ``ensemble_kw`` / ``speedup_kw`` pass keywords to them (tests: a tiny K, a stand-in
    runner).  ``command``: the command line, recorded in bench.json (``report --adopt``
    names it in the provenance)."""
    if mode not in GRIDS:
        raise ValueError(f"mode={mode!r} is not known; mode must be one of {', '.join(GRIDS)}")
    os.makedirs(out, exist_ok=True)
    if not numba_available():
        backends = tuple(b for b in backends if b != "numba")
    nthreads = None
    if threads is None:
        threads = 2 if (os.cpu_count() or 1) >= 2 else 1
    if "numba" in backends:
        import numba
        from mps.fast.threaded import prefer_short_wait
        prefer_short_wait()            # before numba starts its threads: a short spin, then sleep
        nthreads = numba.get_num_threads()
        threads = min(threads, numba.config.NUMBA_NUM_THREADS)
    load0 = _load()
    t0 = time.perf_counter()
    extra = {}
    sections = peers or courant or hog or ensemble or speedup
    if mode == "full" and not sections:      # the full benchmark has every row
        ensemble = speedup = True
    if sections:
        from benchmarks.cases import log
        from benchmarks.timing import warm
        runs, inter = [], []
        compile_s = warm("numba" if "numba" in backends else "numpy")
        cmode = "quick" if mode == "quick" else "default"
        if courant:
            from benchmarks.courant import sweep
            extra["courant"] = sweep(cmode, backend=backends[0], log=log)
        if peers:
            from benchmarks.peers import run_peers
            best = None
            for d in extra.get("courant", {}).get("largest", []):
                if d["case"] == "mm" and d["scheme"] == "textbook":
                    best = d.get("largest_target") or d.get("largest_accurate")
            if best is None:           # no sweep in this run: the committed sweep's
                from benchmarks.peers import adopted_courant
                best = adopted_courant()
            extra["peers"] = run_peers(out, courant=best, install=install_peer, log=log,
                                       repeats=PEER_REPEATS)
        if hog:
            from benchmarks.hog import hog_rows
            extra["hog"] = hog_rows(threads=max(2, threads), log=log)
    else:
        runs, compile_s, inter = run_grid(mode, backends, threads=threads)
    if ensemble:
        extra["ensemble"] = ensemble_rows(**(ensemble_kw or {}))
    if speedup:
        from benchmarks.speedup import class_speedup
        extra["class_speedup"] = class_speedup(ensemble=extra.get("ensemble"),
                                               **(speedup_kw or {}))
    report = dict(mode=mode, machine=dict(
        when=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), cpus=os.cpu_count(),
        numba_threads=nthreads, target_threads=threads, python=platform.python_version(),
        load_before=round(load0, 2), load_after=round(_load(), 2),
        peak_rss_mb=_maxrss_mb()), compile_seconds=compile_s,
        total_seconds=time.perf_counter() - t0, runs=runs, interleaved=inter, **extra)
    if command:
        report["command"] = command
    return render(report, out)


#: rounds of ``--peers`` (this engine and the peer interleaved; each row takes each side's
#: fastest run): one run each moved the ratio by 10-20 % between sessions on this VM
PEER_REPEATS = 3


def main(args):
    """Entry of ``python -m mps bench``."""
    mode = "full" if getattr(args, "full", False) else (
        "quick" if getattr(args, "quick", False) else "default")
    if getattr(args, "quick", False) and getattr(args, "full", False):
        raise ValueError("--quick and --full exclude each other; give at most one")
    out = args.out or "bench-out"
    if getattr(args, "schemes", None) is not None:
        return schemes_main(args, out)
    threads = getattr(args, "threads", None)
    if threads is not None and (threads < 1 or threads > 64):
        raise ValueError(f"threads={threads} is out of range; threads must be in [1, 64]")
    rep = bench(mode, out, threads=threads, peers=getattr(args, "peers", False),
                courant=getattr(args, "courant", False), hog=getattr(args, "hog", False),
                ensemble=getattr(args, "ensemble", False),
                speedup=getattr(args, "speedup", False), command=_command(args))
    print(open(os.path.join(out, "bench.md"), encoding="utf-8").read())
    for p in ["bench.json", "bench.md"]:
        print(os.path.join(out, p))
    for p in rep["plots"]:
        print(p)
    return 0


def _command(args):
    """The ``python -m mps bench`` command line of ``args`` (without --out)."""
    flags = [f"--{k}" for k in ("quick", "full", "peers", "courant", "hog", "ensemble",
                                "speedup") if getattr(args, k, False)]
    if getattr(args, "threads", None) is not None:
        flags.append(f"--threads {args.threads}")
    return " ".join(["python -m mps bench"] + flags)


def ensemble_rows(count=4, workers=2, t_end=3.0, seed=0, dask=True, rows_fn=None):
    """The ensemble rows of `benchmarks.ensemble_rows.benchmark_rows` with the machine's load
    over each phase (`benchmarks.timing.phase_probe`); ``dask`` only where
    dask.distributed is installed (else a row says it is not)."""
    from benchmarks.cases import log
    from benchmarks.timing import phase_probe
    if rows_fn is None:
        from benchmarks.ensemble_rows import benchmark_rows as rows_fn
    if dask:
        try:
            import distributed  # noqa: F401
        except ImportError:
            dask = False
    log(f"  ensemble K={count} with and without the pond on {workers} workers"
        f"{' and a local Dask cluster' if dask else ''}")
    rows = rows_fn(count=count, workers=workers, t_end=t_end, seed=seed, dask=dask,
                   probe=phase_probe())
    if not dask:
        rows.append(dict(case="Dask overhead against the process pool", value=None,
                         unit="fraction", target=0.10, meets=None, load=None,
                         note="not measured: dask.distributed is not installed"))
    return rows

def schemes_main(args, out):
    """``python -m mps bench --schemes [NAME ...] [--l0 L ...] [--members K] [--workers N]``:
    the scheme table (`benchmarks.schemes.scheme_table`) into OUT/schemes.json (written
    after every scheme) and OUT/schemes.md; `python -m mps report --adopt schemes
    OUT/schemes.json` makes it the README's."""
    import sys
    from benchmarks.schemes import TABLE_SCHEMES, scheme_table, table_markdown
    from mps.ensemble.member import check_count, check_workers
    names = args.schemes or list(TABLE_SCHEMES)
    unknown = [n for n in names if n not in TABLE_SCHEMES]
    if unknown:
        raise ValueError(f"--schemes {' '.join(unknown)}: not known; schemes are "
                         f"{', '.join(TABLE_SCHEMES)}")
    l0s = args.l0 or [0.02]
    for l0 in l0s:
        if not (0.005 <= l0 <= 0.1):
            raise ValueError(f"--l0 {l0:g} is out of range; --l0 must be in [0.005, 0.1] m")
    count = args.members if args.members is not None else 4
    check_count(count, name="--members")
    if args.workers is not None:
        check_workers(args.workers, name="--workers")
    os.makedirs(out, exist_ok=True)
    cmd = ("python -m mps bench --schemes " + " ".join(args.schemes or []) +
           f" --l0 {' '.join(f'{x:g}' for x in l0s)} --members {count}" +
           (f" --workers {args.workers}" if args.workers else "") +
           (" --weir-only" if getattr(args, "weir_only", False) else "")).replace("  ", " ")
    path = os.path.join(out, "schemes.json")
    data = scheme_table(names, l0s=l0s, count=count, workers=args.workers, out=path,
                        command=cmd, log=lambda m: print(m, file=sys.stderr, flush=True),
                        validations=not getattr(args, "weir_only", False))
    md = table_markdown(data)
    with open(os.path.join(out, "schemes.md"), "w", encoding="utf-8") as f:
        f.write(md)
    print(md)
    print(path)
    return 0


def _load():
    try:
        return os.getloadavg()[0]
    except OSError:  # pragma: no cover
        return float("nan")


def _maxrss_mb():
    try:
        import resource
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    except Exception:  # pragma: no cover - not on every platform
        return None

