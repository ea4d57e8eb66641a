"""What a run records while `mps.driver.simulate.run` steps it, and the `Result` it makes.

`Recorder` holds the time series (the step diagnostics and every gauge), the snapshots,
the warnings and the releases of later blocks, and turns them into the one result format
(`mps.output.result.Result`) at the end, or at the step where the run stops unstable
(`Recorder.fail`), so a stopped run keeps everything recorded up to its last good step.
"""
from __future__ import annotations

import time

import numpy as np

from mps.errors import SimulationUnstable
from mps.output.fields import stored
from mps.output.result import Result
from mps.physics.kinds import KIND_NAMES

#: the step diagnostics recorded every step (`mps.physics.step.StepInfo`, after dt)
DIAG_NAMES = ("dt", "cg_iterations", "cg_residual", "courant", "n_surface", "n_inner",
              "n_unconnected", "n_outflow", "n_fluid_inner")


class Recorder:
    """The series, snapshots and facts of one run of ``scene``."""

    def __init__(self, scene, params, gauges, stepper, *, solver, threads, t_end,
                 compile_seconds):
        self.scene, self.params, self.gauges, self.stepper = scene, params, gauges, stepper
        self.solver, self.threads, self.t_end = solver, threads, t_end
        self.compile_seconds = compile_seconds
        self.courant_retries = 0        # steps taken again under the adaptive step's stop
        self.diag = {k: [] for k in DIAG_NAMES}
        self.times = []
        self.snaps = {"t": [], "pos": [], "vel": [], "p": [], "kind": []}
        self.warnings = []
        self.pending = [dict(r) for r in scene.info.get("releases", ())]
        self.released = []
        self.wall0 = time.perf_counter()
        self.particle_steps = 0

    def first_step_done(self):
        """The first step is over: its time (from the run's clock start) is added to
        ``compile_seconds``, which holds building the stepper.  numba compiles each kernel
        at its first call, so the first step of a cold run is nearly all compiling:
        ``meta["compile_seconds"]`` is building the stepper plus the first step, and the
        first step's part of it is also inside ``wall_seconds``."""
        self.compile_seconds += time.perf_counter() - self.wall0

    def record(self, t, info, state):
        """One sample: the step's diagnostics and every gauge at ``state``."""
        self.times.append(t)
        for k, v in zip(DIAG_NAMES, info):
            self.diag[k].append(v)
        for g in self.gauges:
            g.record(t, state)

    def snapshot(self, t, state):
        self.snaps["t"].append(t)
        self.snaps["pos"].append(state.pos.astype(np.float32))
        self.snaps["vel"].append(stored(state.vel))    # float32, or float64 if it would
        self.snaps["p"].append(stored(state.p))        # underflow (mps.output.fields)
        self.snaps["kind"].append(state.kind.copy())

    def result(self, status, message="") -> Result:
        """The run so far as a `Result` with ``status`` and ``message``."""
        scene, params, stepper = self.scene, self.params, self.stepper
        wall = time.perf_counter() - self.wall0
        for rel in self.pending:
            note = (f"the block planned for t={rel['t']:g} s was never released: its space "
                    f"was not free of water before the run ended")
            if note not in self.warnings:
                self.warnings.append(note)
        series = {"t": np.asarray(self.times)}
        for k in DIAG_NAMES:
            series[k] = np.asarray(self.diag[k])
        for g in self.gauges:
            series.update(g.series())
        snap = {k: np.asarray(v) for k, v in self.snaps.items()}
        extra = {}
        for g in self.gauges:
            if hasattr(g, "extra"):
                extra.update(g.extra())
        times = self.times
        meta = dict(scene=scene.name, info=scene.info, params=params.to_dict(),
                    backend=stepper.name, solver=getattr(stepper, "solver", self.solver),
                    n_particles=scene.counts(),
                    threads=getattr(stepper, "threads", self.threads),
                    steps=len(times) - 1, t_end=self.t_end,
                    t_reached=times[-1] if times else 0.0,
                    wall_seconds=wall, compile_seconds=self.compile_seconds,
                    particle_steps_per_second=self.particle_steps / wall if wall > 0
                    else 0.0,
                    status=status, message=message, warnings=self.warnings,
                    releases=self.released, courant_retries=self.courant_retries,
                    group_names={str(k): v for k, v in scene.group_names.items()},
                    gravity_dir=list(scene.gravity_dir), domain=list(scene.domain))
        meta.update(getattr(stepper, "meta", None) or {})
        return Result(meta=meta, series=series, snapshots=snap,
                      static={"group": scene.group.copy(), "kind0": scene.kind.copy()},
                      extra=extra)

    def fail(self, state, reason, text, t, k, particle=None):
        """Stop the run: `SimulationUnstable` naming the time, the step, the particle and
        the reason, with the result recorded so far."""
        where = ""
        if particle is not None:
            x, y = state.pos[particle]
            where = (f", particle {particle} ({KIND_NAMES[int(state.kind[particle])]}, "
                     f"at x={x:.4g} m, y={y:.4g} m)")
        msg = f"run unstable at t={t:.4f} s, step {k}{where}: {text}"
        raise SimulationUnstable(msg, t=t, step=k, particle=particle, reason=reason,
                                 result=self.result("unstable", msg))
