"""The share of each stage of the fast path's step (``python -m benchmarks.stage_profile``):
issue 26's "profile of the final step".

Every compiled stage `mps.fast.backend.NumbaBackend._step` calls is looked up by name in
`mps.fast.backend` (and `mps.fast.stages`, `mps.fast.threaded`) at call time, so the
profile wraps those names with timers for the duration of one run and restores them
after: the engine is not patched, and the numbers it computes are the same bits.  The
timer's own cost (two ``perf_counter`` calls per stage, ~10 stages) is ~1 µs per step,
under 0.1 % of a step at l0 = 0.02 m.  What remains outside the wrapped stages (the
candidate-list checks and rebuilds, the array allocations of ``_step``) is ``other``.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import time

#: (module attribute path, stage label); names looked up in mps.fast.backend at call time
STAGES = [
    ("stages.active_mask", "active mask"),
    ("neighbors.candidates", "candidate list rebuild"),
    ("neighbors.moved", "candidate list check"),
    ("stages.viscosity_and_gravity", "1-2 viscosity, gravity"),
    ("stages.collision", "3 collision"),
    ("stages.number_density_and_source", "4-6 n*, class, source"),
    ("assemble", "7-8 assembly"),
    ("solve_twolevel", "9 pressure solve (CG)"),
    ("pcg_sgs", "9 pressure solve (CG)"),
    ("gather_rows", "9 pressure solve (CG)"),
    ("stages.correct", "9b-11 correction"),
    ("stages.correct_cmps", "9b-11 correction"),
    ("threaded.viscosity_and_gravity", "1-2 viscosity, gravity"),
    ("threaded.collision", "3 collision"),
    ("threaded.number_density_and_source", "4-6 n*, class, source"),
    ("assemble_blocks", "7-8 assembly"),
    ("x_cuts", "7-8 assembly"),
    ("threaded.correct", "9b-11 correction"),
    ("threaded.candidates", "candidate list rebuild"),
]


@contextlib.contextmanager
def timed_stages(totals, clock=time.perf_counter):
    """Wrap the stages of `STAGES` with timers (``clock``) adding into ``totals``
    (label -> s)."""
    from mps.fast import backend
    saved = []
    for path, label in STAGES:
        parts = path.split(".")
        owner = backend
        for p in parts[:-1]:
            owner = getattr(owner, p)
        name = parts[-1]
        fn = getattr(owner, name)
        totals.setdefault(label, 0.0)

        def wrapped(*a, _fn=fn, _label=label, **k):
            t = clock()
            try:
                return _fn(*a, **k)
            finally:
                totals[_label] += clock() - t
        saved.append((owner, name, fn))
        setattr(owner, name, wrapped)
    try:
        yield totals
    finally:
        for owner, name, fn in reversed(saved):
            setattr(owner, name, fn)


def profile(scene, t_end, backend_kw=None, warm_steps=5, cpu=True):
    """Run ``scene`` to ``t_end`` on a NumbaBackend(**backend_kw) with the stages timed,
    in process CPU time (``cpu``, the default: on a shared machine another process's load
    does not add to it; one thread) or wall time.  Returns dict(steps, step_ms,
    cg_per_step, stages: {label: ms per step}, share, clock)."""
    from mps.driver.simulate import run
    from mps.fast import NumbaBackend
    from mps.physics.step import Constants
    from benchmarks.timing import TimedBackend
    kw = dict(backend_kw or {})
    # warm-up (compile / load the cache) outside the profile
    be = NumbaBackend(scene, scene.params, Constants.of(scene.params), **kw)
    run(scene, warm_steps * scene.params.dt, backend=be, snapshot_interval=1.0)
    be = TimedBackend(NumbaBackend(scene, scene.params, Constants.of(scene.params), **kw))
    totals = {}
    with timed_stages(totals, time.process_time if cpu else time.perf_counter):
        res = run(scene, t_end, backend=be, snapshot_interval=t_end)
    steps = be.calls
    cg = res.series["cg_iterations"][1:]
    step_s = be.cpu if cpu else be.seconds
    stages = {k: 1e3 * v / steps for k, v in totals.items() if v > 0}
    stages["other"] = max(1e3 * step_s / steps - sum(stages.values()), 0.0)
    return dict(steps=steps, step_ms=1e3 * step_s / steps,
                cg_per_step=float(sum(cg) / max(len(cg), 1)),
                stages=stages, share={k: v / (1e3 * step_s / steps)
                                      for k, v in stages.items()},
                clock="process CPU" if cpu else "wall")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", choices=("paper", "class"), default="paper")
    ap.add_argument("--l0", type=float, default=0.02)
    ap.add_argument("--t-end", type=float, default=1.0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default=None, help="also write the profile here")
    ap.add_argument("--wall", action="store_true", help="wall time (default: process CPU)")
    a = ap.parse_args(argv)
    from mps.scenes.weir import class_scene, weir_surge
    sc = weir_surge(l0=a.l0) if a.scene == "paper" else class_scene(l0=a.l0)
    out = profile(sc, a.t_end, dict(threads=a.threads), cpu=not a.wall)
    out.update(scene=a.scene, l0=a.l0, t_end=a.t_end, threads=a.threads,
               n_particles=int(sc.n))
    print(f"{a.scene} l0={a.l0} t_end={a.t_end} N={sc.n}: {out['steps']} steps, "
          f"{out['step_ms']:.3f} {out['clock']} ms/step, {out['cg_per_step']:.2f} CG it/step"
          f", load {os.getloadavg()[0]:.1f}")
    for k, v in sorted(out["stages"].items(), key=lambda kv: -kv[1]):
        print(f"  {k:28s} {v:7.3f} ms  {100 * out['share'][k]:5.1f} %")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
