"""One run of `benchmarks.speed26` in its own interpreter (``python benchmarks/speed_run.py
SPEC_JSON``), so that the engine it imports is the one on its ``PYTHONPATH``: today's
tree, or the tree of the frozen commit (`benchmarks.speed26.frozen_tree`) put first.

Uses only the engine's public API (scenes, `mps.driver.simulate.run`, `NumbaBackend`,
`mps.ensemble`) as it was at the frozen commit, and prints one JSON line: the record.
"""
from __future__ import annotations

import json
import os
import sys
import time


class Timed:
    """A backend wrapper adding up wall and CPU time inside ``step`` (as
    `benchmarks.timing.TimedBackend`, repeated here so the frozen tree needs nothing new)."""

    def __init__(self, inner):
        self.inner = inner
        self.seconds = self.cpu = 0.0
        self.calls = 0
        self.name = inner.name
        self.threads = getattr(inner, "threads", 1)
        self.solver = getattr(inner, "solver", "cg")

    @property
    def meta(self):
        return getattr(self.inner, "meta", {})

    def step(self, state, dt):
        t, c = time.perf_counter(), time.process_time()
        try:
            return self.inner.step(state, dt)
        finally:
            self.seconds += time.perf_counter() - t
            self.cpu += time.process_time() - c
            self.calls += 1


def scene_of(spec):
    from mps.scenes.weir import class_scene, weir_surge
    # "member": the ladder's member, the paper scene with its params (adaptive_dt)
    sc = (weir_surge(l0=spec["l0"]) if spec["case"] in ("paper", "member")
          else class_scene(l0=spec["l0"]))
    if spec.get("params"):
        sc = sc.with_params(**spec["params"])
    return sc


def one_run(spec):
    """A single run: wall and CPU ms per step inside the step, CG iterations, peaks."""
    import numpy as np
    from mps.driver.simulate import run
    from mps.fast import NumbaBackend
    from mps.physics.step import Constants
    sc = scene_of(spec)
    kw = dict(spec.get("backend") or {})
    if kw.get("threads", 1) > 1:
        from mps.fast import threaded
        # the frozen tree has the passive wait of its day, today's tree the short spin
        (getattr(threaded, "prefer_short_wait", None) or threaded.prefer_passive_wait)()
    # the compiled kernels loaded from the cache (and the threads started) outside the time
    warm = NumbaBackend(sc, sc.params, Constants.of(sc.params), **kw)
    run(sc, 5 * sc.params.dt, backend=warm, snapshot_interval=1.0)
    timed = Timed(NumbaBackend(sc, sc.params, Constants.of(sc.params), **kw))
    load0 = os.getloadavg()[0]
    res = run(sc, spec["t_end"], backend=timed, snapshot_interval=spec["t_end"] / 4)
    cg = np.asarray(res.series["cg_iterations"][1:], dtype=float)
    rec = dict(status=res.meta["status"], steps=timed.calls, n_particles=int(sc.n),
               ms_per_step=1e3 * timed.seconds / max(timed.calls, 1),
               cpu_ms_per_step=1e3 * timed.cpu / max(timed.calls, 1),
               wall_s=float(res.meta["wall_seconds"]),
               cg_per_step=float(cg.mean()) if len(cg) else 0.0,
               load_1min=[load0, os.getloadavg()[0]])
    if res.meta["status"] == "ok":
        from benchmarks.cases import weir_measures
        e = weir_measures(sc, res)
        rec.update(peak_ratio=e["peak_ratio"], peak_q_weir=e["peak_q_weir"],
                   peak_q_in=e["peak_q_in"])
    if kw.get("threads", 1) > 1:
        # the OpenMP wait policy the threads ran with (read once, when they started)
        from benchmarks.hog import wait_policy     # (threaded runs are today's tree)
        rec["wait_policy"] = wait_policy(os.environ)
    guard = getattr(timed.inner, "guard", None)
    if guard is not None:
        rec["guard"] = guard.report().get("summary")
    return rec


def ensemble_run(spec):
    """The class click: K members on ``workers`` worker processes, its wall time (worker
    start included, as the dashboard's click sees it) and the members' peaks."""
    from mps.ensemble import execute
    from mps.ensemble.member import member_specs
    kw, params = dict(pond=True, slope_deg=10.0, l0=spec["l0"]), dict(spec.get("params") or {})
    import inspect
    if "count" in inspect.signature(member_specs).parameters:
        # the frozen engine (ead98e7 has mps.run, but its members are named by strings)
        specs = member_specs("class_scene", kw, count=spec["count"], t_end=spec["t_end"],
                             seed=0, params=params, tag="pond")
    else:                                   # the engine with the run spec (mps.run)
        from mps.run import named_spec
        specs = member_specs(named_spec("class_scene", kw, params=params, t_end=spec["t_end"],
                                        count=spec["count"], seed=0), tag="pond")
    load0 = os.getloadavg()[0]
    t = time.perf_counter()
    recs = execute(specs, workers=spec["workers"])
    wall = time.perf_counter() - t
    ok = [r for r in recs if r.get("status") == "ok"]
    return dict(status="ok" if len(ok) == len(recs) else "failed", wall_s=wall,
                count=len(recs), ok=len(ok), workers=spec["workers"],
                threads_per_member=1, load_1min=[load0, os.getloadavg()[0]],
                peak_ratio=[r.get("peak_ratio") for r in ok],
                peak_q_weir=[r.get("peak_q_weir") for r in ok],
                member_wall_s=[r.get("wall_seconds") for r in ok])


def main():
    spec = json.loads(sys.argv[1])
    rec = ensemble_run(spec) if spec["case"] == "ensemble" else one_run(spec)
    print(json.dumps(rec))


if __name__ == "__main__":
    main()
