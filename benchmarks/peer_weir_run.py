"""Run SPlisHSPlasH on the weir scene and gauge it with this engine's own hydrograph: the
script the peer's interpreter runs (``peer-venv/bin/python peer_weir_run.py JOB.json``), so
that a crash of the peer cannot take the caller down.

JOB.json names the scene file, the fluid particles to start from (this engine's own
scene, member perturbation included: ``particles``, N x 2), the sections, l0, the
engine's repository root (for `mps.driver.hydrograph`, numpy only) and the output file.
The scene's fluid block makes at least N particles; after the peer's initialisation the
first N positions are overwritten with the engine's and every velocity zeroed, so both
methods start from the same water; the few left over are parked in one row on the catch
floor below the channel's end, out of every section's reach (the peer's particles cannot
be deactivated from Python: that gives NaN at the first step).  After every step the
positions and x-velocities of the active particles go through this engine's
`HydrographGauge` (its numpy path).
"""
from __future__ import annotations

import json
import os
import sys
import time


def main(argv):
    job = json.load(open(argv[1]))
    sys.path.insert(0, job["repo"])
    import numpy as np
    import pysplishsplash as sph
    from types import SimpleNamespace
    from mps.driver.hydrograph import HydrographGauge
    from mps.scenes.weir import gauged_pair
    from mps.physics.kinds import FLUID

    start = np.asarray(job["particles"], dtype=float)
    n = len(start)
    base = sph.Exec.SimulatorBase()
    scene = os.path.abspath(job["scene"])
    base.init(sceneFile=scene, useGui=False, initialPause=False, useCache=True,
              outputDir=os.path.join(os.path.dirname(scene), "output"), stopAt=-1.0)
    base.initSimulation()
    sim = sph.Simulation.getCurrent()
    tm = sph.TimeManager.getCurrent()
    fluid = sim.getFluidModel(0)
    made = fluid.numActiveParticles()
    if made < n or made - n > max(1, int(n ** 0.5) + 1):
        raise SystemExit(f"the peer's block made {made} particles for the {n} needed")
    pos = np.asarray(fluid.getFieldBuffer("position"))
    vel = np.asarray(fluid.getFieldBuffer("velocity"))
    pos[:n, 0], pos[:n, 1] = start[:, 0], start[:, 1]
    pos[:n, 2:] = 0.0
    vel[:] = 0.0
    px, py = job["park"]                # the extra particles: one row on the catch floor
    pos[n:made, 0] = px + job["l0"] * np.arange(made - n)
    pos[n:made, 1] = py
    check = np.asarray(fluid.getFieldBuffer("position"))[:n, :2]
    if not np.allclose(check, start, atol=1e-6):
        raise SystemExit("the peer's position buffer is not writable from Python")
    # the peer re-sorts its particles in memory as it runs (z-order): follow each by its id
    ids0 = np.asarray(fluid.getFieldBuffer("id"))[:made].astype(np.int64).copy()
    mine = ids0[:n]                                 # the id of this engine's particle k
    where = np.empty(int(ids0.max()) + 1, dtype=np.int64)

    def ordered(name):
        buf = np.asarray(fluid.getFieldBuffer(name))
        ids = np.asarray(fluid.getFieldBuffer("id"))[:made].astype(np.int64)
        where[ids] = np.arange(made)
        return buf[where[mine]]

    gauge = HydrographGauge(job["sections"], job["l0"], job["t_end"],
                            gauged=gauged_pair(job["sections"]))
    kind = np.full(n, FLUID, dtype=np.int8)
    steps = [0]
    last_t = [0.0]

    def record():
        p, v = ordered("position"), ordered("velocity")
        t = float(tm.getTime())
        last_t[0] = t
        gauge.record(t, SimpleNamespace(pos=np.ascontiguousarray(p[:, :2], dtype=float),
                                        vel=np.ascontiguousarray(v[:, :2], dtype=float),
                                        kind=kind))
        steps[0] += 1

    record()
    base.setTimeStepCB(record)
    t0 = time.perf_counter()
    base.runSimulation()
    wall = time.perf_counter() - t0
    p = ordered("position")
    base.cleanup()
    ex = gauge.extra()
    out = {k: (np.asarray(v).tolist()) for k, v in ex.items()}
    out.update(wall_s=wall, steps=steps[0] - 1, n_fluid=n, made=int(made),
               t_reached=last_t[0], x_min=float(p[:, 0].min()),
               y_min=float(p[:, 1].min()), x_max=float(p[:, 0].max()))
    json.dump(out, open(job["out"], "w"))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
