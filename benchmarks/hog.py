"""Threads under load (``python -m mps bench --hog``): the class scene serial, on 2 threads
with every step threaded (``guard=False``), and on 2 threads under the backend's guard
(`mps.fast.thread_guard`, the default), while a deliberate CPU hog (a busy-loop
subprocess) holds a core; then the same three runs without the hog (the speedup the
guard must not kill).  Each row reports the ratios threaded / serial (issue 21's target
for the guarded run beside the hog: at most 1.3), the CPUs other processes kept busy
meanwhile (`benchmarks.timing.machine_load`; the hog itself counts as one), the load
average, numba's threading layer, the OpenMP wait policy and what the guard did.

Each OpenMP wait policy of `POLICIES` runs in a child process of its own (libgomp reads
the policy once): the engine's short spin (`mps.fast.threaded.prefer_short_wait`), the
passive wait it used before, and libgomp's default spin-wait, the cause of the collapse.  Measured on this 2-vCPU VM
(one parallel region of two halves of a loop, 2,000 calls; serial: the same loop on one
thread), load ~8: 65 us serial; on two threads 1.3-1.8 ms spinning and 11-13 ms beside
the hog, against 0.10-0.11 and 0.20-0.26 ms with passive threads (numba's workqueue
layer 0.28-0.35 and 0.71-0.73 ms).  Load ~5.6: 38 us serial; spinning 3.4 ms, beside
the hog 12.3 ms; GOMP_SPINCOUNT=10000 0.86 / 1.48 ms; passive 0.051 / 0.101 ms.  A step
is some 100 such regions.
"""
from __future__ import annotations

import os
import subprocess
import sys
import time

from mps.fast.threaded import SPIN_COUNT

HOG_CODE = "while True:\n    pass\n"
#: simulated time of the hog rows [s] (short: a threaded run that collapses takes ~10x)
HOG_T_END = 0.5


def start_hog():
    """A busy-loop subprocess (its own interpreter); stop it with `stop_hog`."""
    return subprocess.Popen([sys.executable, "-c", HOG_CODE])


def stop_hog(proc):
    proc.kill()
    proc.wait(timeout=30)                                  # hang guard


def _timed_run(t_end, threads, guard):
    """One run of the class scene; (wall seconds, status, the guard's report or None)."""
    from mps.scenes.weir import class_scene
    from mps.fast import NumbaBackend
    from mps.physics.step import Constants
    from benchmarks.timing import TimedBackend
    from mps.driver.simulate import run
    from mps.errors import SimulationUnstable
    scene = class_scene()
    P = scene.params
    inner = NumbaBackend(scene, P, Constants.of(P), threads=threads, guard=guard)
    t0 = time.perf_counter()
    try:
        res = run(scene, t_end, backend=TimedBackend(inner), snapshot_interval=t_end)
    except SimulationUnstable as e:
        res = e.result
    wall = time.perf_counter() - t0
    report = inner.guard.report() if inner.guard is not None else None
    return wall, res.meta["status"], report


def wait_policy(env):
    """The OpenMP wait policy ``env`` asks libgomp for, in words: ``OMP_WAIT_POLICY`` if
    set, else the spin count of ``GOMP_SPINCOUNT``, else libgomp's default."""
    if "OMP_WAIT_POLICY" in env:
        return env["OMP_WAIT_POLICY"]
    if "GOMP_SPINCOUNT" in env:
        return f"spin {env['GOMP_SPINCOUNT']}"
    return "(libgomp default)"


def _one_row(case, t_end, threads, rounds, log):
    """``rounds`` rounds of the serial, threaded and guarded runs in turns (the machine
    drifts: each round's ratios are taken within the round, the row gives their median
    and the median wall of each kind)."""
    import statistics
    from benchmarks.timing import cpu_sample, machine_load
    from mps.fast.threaded import layer_name
    kinds = (("serial", 1, False), ("threaded", threads, False), ("guarded", threads, True))
    walls, guards = {k: [] for k, _, _ in kinds}, []
    c0, l0 = cpu_sample(), os.getloadavg()[0]
    for r in range(rounds):
        for label, th, g in kinds:
            wall, status, rep = _timed_run(t_end, th, g)
            walls[label].append(wall)
            if rep is not None:
                guards.append(rep["summary"])
            log(f"  hog    {case}, round {r + 1}, {label} ({th} thread(s)): {wall:.2f} s "
                f"({status})")
    load = machine_load(c0, cpu_sample())
    med = {k: statistics.median(v) for k, v in walls.items()}
    ratio = lambda k: statistics.median(a / b for a, b in zip(walls[k], walls["serial"]))
    return dict(case=case, t_end=t_end, threads=threads, rounds=rounds,
                serial_wall_s=med["serial"], threaded_wall_s=med["threaded"],
                guarded_wall_s=med["guarded"], ratio=ratio("threaded"),
                guarded_ratio=ratio("guarded"), walls=walls,
                others_cpus=load["others_cpus"], steal_cpus=load["steal_cpus"],
                loadavg_before=l0, loadavg_after=os.getloadavg()[0],
                threading_layer=layer_name(),
                omp_wait_policy=wait_policy(os.environ),
                guard=guards[-1] if guards else "", guards=guards)


#: the OpenMP wait policies compared, each in a process of its own (libgomp reads it once,
#: when numba starts its threads): the engine's (`mps.fast.threaded.prefer_short_wait`),
#: the passive wait it used before (issue 21 to 26) and libgomp's default spin-wait,
#: spelled out as its default spin count
POLICIES = {"short": {"GOMP_SPINCOUNT": str(SPIN_COUNT)},
            "passive": {"OMP_WAIT_POLICY": "PASSIVE"},
            "spin": {"GOMP_SPINCOUNT": "300000"}}
#: rounds of each policy's runs (the spin policy's unguarded threaded run collapses, ~30x)
ROUNDS = {"short": 3, "passive": 3, "spin": 1}


def policy_rows(t_end=HOG_T_END, threads=2, rounds=1, log=print):
    """In this process (its wait policy as it is): the serial, threaded and guarded runs
    of the class scene beside one hog, then without it; two rows (dicts: case, t_end,
    threads, serial_wall_s, threaded_wall_s, guarded_wall_s, ratio (threaded / serial),
    guarded_ratio, others_cpus, steal_cpus, loadavg_before, loadavg_after,
    threading_layer, omp_wait_policy, guard)."""
    from benchmarks.timing import warm
    warm("numba")
    # compile (or load) the threaded step first, outside the timing and without the hog
    _timed_run(0.01, threads, False)
    hog = start_hog()
    try:
        time.sleep(0.5)
        rows = [_one_row(f"class scene {t_end:g} s beside a CPU hog", t_end, threads,
                         rounds, log)]
    finally:
        stop_hog(hog)
    time.sleep(0.5)
    rows.append(_one_row(f"class scene {t_end:g} s, no hog", t_end, threads, rounds, log))
    return rows


def hog_rows(t_end=HOG_T_END, threads=2, log=print, policies=tuple(POLICIES)):
    """`policy_rows` once per OpenMP wait policy of ``policies`` (`POLICIES`), each in a
    child process with that policy in its environment; the rows of all, each with its
    ``policy``.  A child that fails gives a row with ``error`` instead."""
    import json
    rows = []
    for name in policies:
        env = {k: v for k, v in os.environ.items()
               if k not in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT")}
        env.update(POLICIES[name])
        log(f"  hog    wait policy {name}: {POLICIES[name]}")
        p = subprocess.run([sys.executable, "-m", "benchmarks.hog", str(t_end), str(threads),
                            str(ROUNDS[name])],
                           capture_output=True, text=True, env=env,
                           timeout=3600)                  # hang guard
        for line in p.stdout.splitlines():
            if line.startswith("ROW "):
                rows.append(dict(json.loads(line[4:]), policy=name))
            elif line.strip():
                log(line)
        if p.returncode != 0:
            rows.append(dict(case=f"wait policy {name}", policy=name,
                             error=(p.stderr.strip().splitlines() or ["?"])[-1]))
    return rows


def markdown(rows):
    lines = ["## Threads beside a CPU hog (a busy-loop subprocess holds a core)", "",
             "Guarded: the backend times its steps and steps serially while threads lose "
             "(`mps.fast.thread_guard`). Other CPUs: the mean number of CPUs other "
             "processes kept busy during the row's runs (the hog counts as one).", "",
             "Wait: the OpenMP wait policy (short, spin 3000: the engine's, a waiting thread "
             "spins briefly, then sleeps; passive: it sleeps at once, the engine's before "
             "issue 26; spin 300000: libgomp's default). Walls: the median of the rounds; ratios: the median of "
             "each round's ratio (runs of a round in turns). Guard: what it did in the last "
             "guarded run.", "",
             "| case | threads | serial [s] | threaded [s] | guarded [s] | threaded / "
             "serial | guarded / serial (target <= 1.3 beside the hog) | other CPUs | "
             "load avg | layer, wait | guard |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['case']} | - | - | - | - | - | - | - | - | - | "
                         f"failed: {r['error']} |")
            continue
        others = "?" if r.get("others_cpus") is None else f"{r['others_cpus']:.2f}"
        g = r.get("guarded_wall_s")
        gw, gr = ("-", "-") if g is None else (f"{g:.2f}", f"{r['guarded_ratio']:.2f}")
        lines.append(
            f"| {r['case']} | {r['threads']} | {r['serial_wall_s']:.2f} | "
            f"{r['threaded_wall_s']:.2f} | {gw} | {r['ratio']:.2f} | {gr} | {others} | "
            f"{r.get('loadavg_before', float('nan')):.1f} | "
            f"{r.get('threading_layer', '?')}, {r.get('policy', '?')} | "
            f"{r.get('guard', '')} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":          # the child of `hog_rows`: python -m benchmarks.hog T K R
    import json
    for row in policy_rows(float(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]),
                           log=lambda m: print(m, flush=True)):
        print("ROW " + json.dumps(row), flush=True)
