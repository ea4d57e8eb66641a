"""One ensemble member: plain data that names a run, and the function that runs it.

A member is a `MemberSpec`: the ensemble's `mps.run.RunSpec` (scene from the registry,
options, `Params`, scheme, t_end, backend, K, seed, jitter), the member's index and a tag.
It pickles to any worker (a process of this machine or a Dask worker elsewhere) and
`run_member` turns it into a small dict of peaks.

The perturbation: member 0 runs the scene as built; member i >= 1 moves every fluid
particle's initial position by an independent normal displacement of standard deviation
``jitter * l0`` in x and in y, drawn from ``numpy.random.SeedSequence(seed,
spawn_key=(i,))`` (the i-th child of ``SeedSequence(seed).spawn``).  Member i's
perturbation therefore depends on (seed, i) alone: the first members of a larger ensemble
are the members of a smaller one.

Each member runs the serial numba step (``threads=1``), bitwise reproducible: the same
spec gives the same bytes on any run (`digest` is a SHA-256 over the recorded positions
and the crossing counts, to check that cheaply).

A member's record holds the hydrographs of the scene's gauged sections (``q_sections``,
the weir's) and the peaks of its first and last section; a scene without sections (the
dam break) gives the gauges it declares instead (``gauges``: e.g. the surge front).
"""
from __future__ import annotations

import hashlib
import os
import socket
import time
import dataclasses
from dataclasses import dataclass

import numpy as np

from mps.physics.kinds import FLUID
from mps.run import (COUNT_MAX, JITTER, JITTER_MAX, SEED_MAX, RunSpec,  # noqa: F401
                     check_count, check_jitter, check_seed)

#: a member's record keeps every ENERGY_STRIDE-th sample of the fluid's energies
ENERGY_STRIDE = 10
#: the series of the gauges a member's record keeps when its scene has no sections
#: (`gauge_series`): the surge front (`mps.driver.gauges.FrontGauge`) and the pressure
#: probe's pressure (`PressureProbe`)
GAUGE_SERIES = ("front", "probe_p")
#: the peaks kept per member (`mps.driver.hydrograph.peaks`, smoothed count form)
PEAK_KEYS = ("peak_q_in", "t_peak_in", "peak_q_weir", "t_peak_weir", "peak_ratio")


def check_workers(workers, name="workers"):
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) \
            or not 1 <= workers <= COUNT_MAX:
        raise ValueError(f"{name}={workers!r} must be a whole number of worker processes "
                         f"in [1, {COUNT_MAX}]")
    return int(workers)


# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MemberSpec:
    """Everything a worker needs to run member ``index`` of the ensemble ``run`` (plain
    data).  ``tag`` names the ensemble the member belongs to (e.g. ``"pond"``), for labels
    only."""
    run: RunSpec
    index: int
    tag: str = ""

    # the ensemble's facts, read from its run spec
    @property
    def seed(self) -> int:
        return self.run.seed

    @property
    def jitter(self) -> float:
        return self.run.jitter

    @property
    def t_end(self) -> float:
        return self.run.t_end

    @property
    def backend(self) -> str:
        return self.run.backend

    def to_dict(self) -> dict:
        return dict(run=self.run.to_dict(), index=self.index, tag=self.tag)

    @classmethod
    def from_dict(cls, d) -> "MemberSpec":
        return cls(run=RunSpec.from_dict(d["run"]), index=int(d["index"]),
                   tag=d.get("tag", ""))

    @classmethod
    def from_legacy(cls, d, count=1) -> "MemberSpec":
        """A member written before the run spec (``scene``, ``scene_kwargs``, ``t_end``,
        ``index``, ``seed``, ``jitter``, ``params``, ``backend``, ``tag``), as member of an
        ensemble of ``count`` (which does not change the member)."""
        from mps.run import named_spec
        run = named_spec(d["scene"], d.get("scene_kwargs"), params=d.get("params"),
                         t_end=d["t_end"], count=count, seed=d.get("seed", 0),
                         jitter=d.get("jitter", JITTER), backend=d.get("backend", "numba"))
        return cls(run=run, index=int(d["index"]), tag=d.get("tag", ""))

    @property
    def key(self) -> str:
        """A label unique within one ensemble run: tag and index."""
        return f"{self.tag or 'member'}-{self.index:04d}"


def member_specs(run: RunSpec, *, tag="", first=0):
    """Specs of members ``first`` .. ``run.count - 1`` of the ensemble ``run``."""
    if not isinstance(run, RunSpec):
        raise ValueError(f"run={run!r} must be an mps.run.RunSpec (mps.run.make_spec)")
    return [MemberSpec(run=run, index=i, tag=tag) for i in range(first, run.count)]


def perturb(scene, seed: int, index: int, jitter: float):
    """The scene with its fluid's initial positions moved for member ``index`` (module
    docstring); member 0 (or a zero jitter) is the scene itself."""
    if index == 0 or jitter == 0.0:
        return scene
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))
    fluid = scene.kind == FLUID
    pos = scene.pos.astype(float).copy()
    pos[fluid] += rng.standard_normal((int(fluid.sum()), 2)) * (jitter * scene.l0)
    return dataclasses.replace(scene, pos=pos)


def build(spec: MemberSpec, scene=None):
    """The member's scene: the run spec's scene (``scene``, if already built), perturbed."""
    scene = spec.run.build() if scene is None else scene
    return perturb(scene, spec.seed, spec.index, spec.jitter)


# ----------------------------------------------------------------------------------------
# the worker side
_WORKER = {}   # this process's facts as a worker (set once by `worker_init`; per process)


def warm(backend="numba"):
    """Load (or compile, the first time on a machine) every numba kernel a weir run uses:
    a few steps of a coarse weir scene with and without the pond, with idle walls and
    the adaptive step (the class switches) and without (the full scene)."""
    if backend == "numpy":
        return
    from mps.driver.simulate import run
    from mps.scenes.weir import weir_surge
    for kw in (dict(pond=True, x_end=7.0, idle_walls=True, adaptive_dt=True, dt=0.005),
               dict(pond=False, dt=0.005)):
        run(weir_surge(l0=0.1, **kw), 0.015, backend=backend)


def worker_init(t_created=None, backend="numba", quiet_signals=False):
    """Start-up of a worker process: warm numba once, remember how long it took.

    ``t_created`` is the parent's ``time.time()`` when it asked for the worker, so
    ``start_seconds`` is the process start and imports (same machine only).
    ``quiet_signals``: ignore SIGINT and SIGTERM (the parent stops the members,
    `mps.ensemble.interrupt`)."""
    if quiet_signals:
        import signal
        for s in (signal.SIGINT, signal.SIGTERM):
            try:
                signal.signal(s, signal.SIG_IGN)
            except ValueError:           # not the main thread (a threads-only Dask worker)
                break
    t0 = time.time()
    _WORKER.update(pid=os.getpid(), host=socket.gethostname(),
                   start_seconds=(t0 - t_created) if t_created else None)
    warm(backend)
    _WORKER["warm_seconds"] = time.time() - t0


def worker_facts():
    """pid, host, start and warm-up seconds of this worker, and its peak memory so far."""
    import resource
    out = dict(_WORKER) if _WORKER else dict(pid=os.getpid(), host=socket.gethostname(),
                                             start_seconds=None, warm_seconds=None)
    # ru_maxrss is in kilobytes on Linux
    out["maxrss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return out


def digest(result) -> str:
    """SHA-256 over the recorded positions and the hydrograph's crossing counts."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(result.snapshots["pos"]).tobytes())
    if "q_crossings" in result.extra:
        h.update(np.ascontiguousarray(result.extra["q_crossings"]).tobytes())
    return h.hexdigest()


def gauge_series(result) -> dict:
    """The series of the gauges a scene without sections declares (every ENERGY_STRIDE-th
    sample): the surge front (``front``, from ``wall_face_x``) and the pressure probe
    (``probe_p``), with their maxima, as plain lists."""
    ser = result.series
    out = {}
    for k in GAUGE_SERIES:
        if k in ser and len(ser[k]):
            v = np.asarray(ser[k], dtype=float)
            out[k] = [float(x) for x in v[::ENERGY_STRIDE]]
            out[f"max_{k}"] = float(np.nanmax(v))
    if out:
        out["t"] = [float(x) for x in np.asarray(ser["t"])[::ENERGY_STRIDE]]
    return out


#: a member that stopped keeps its peaks (``after_both_peaks``) when both smoothed peaks
#: came at least this long before the stop [s] and both sections' smoothed discharge had
#: fallen below half its peak by the last full window
AFTER_PEAKS_MARGIN = 0.3


def form_record(extra, status, t_reached) -> dict:
    """What a member keeps of its hydrograph beyond the default peaks: ``forms``, the peaks
    under every form of `mps.driver.hydrograph.FORMS` (up to the stop for a member that
    stopped), ``raw``, the raw 0.02 s series at every section (crossing counts and the
    slab velocity form, enough to read any form at any section again), and for a stopped
    member ``after_both_peaks`` (see `AFTER_PEAKS_MARGIN`)."""
    from mps.driver.hydrograph import form_peaks
    out = dict(raw=dict(window=float(np.asarray(extra["q_window"])),
                        sections=[float(v) for v in extra["q_sections"]],
                        crossings=np.asarray(extra["q_crossings"]).astype(int).tolist(),
                        velocity=[[float(v) for v in row] for row in extra["q_velocity"]]))
    from mps.driver.hydrograph import gauged_sections
    try:
        out["forms"] = form_peaks(extra)
    except ValueError:                  # a scene without its inflow and weir sections
        return out
    if status != "ok":
        sm = out["forms"]["smoothed"]
        t = np.asarray(extra["q_t"])
        last = int(np.searchsorted(t, t_reached, side="right")) - 2   # last full window
        q = np.asarray(extra["q_count_smooth"])
        secs = np.asarray(extra["q_sections"])
        fell = last >= 0 and all(
            q[int(np.argmin(np.abs(secs - X))), last] < 0.5 * sm[f"peak_q_{tag}"]
            for tag, X in zip(("in", "weir"), gauged_sections(extra)))
        out["after_both_peaks"] = bool(
            fell and sm["peak_q_in"] > 0 and sm["peak_q_weir"] > 0 and
            t_reached >= max(sm["t_peak_in"], sm["t_peak_weir"]) + AFTER_PEAKS_MARGIN)
    return out


def run_member(spec: MemberSpec, *, progress=None, cancel=None,
               keep_result: bool = False, scene=None, max_steps=None) -> dict:
    """Run one member and return its record: the spec's index, seed and jitter, status
    ('ok' or 'unstable', with the message), the peaks of `mps.driver.hydrograph.peaks`
    (0.1 s smoothed count form at the scene's inflow and weir sections, as ``python -m
    mps weir`` reports), the smoothed hydrographs at its sections, run facts and the
    worker's facts.  A scene without sections (the dam break) has no peaks; its record
    gives the series of the gauges it declares under ``gauges`` (`gauge_series`).

    ``progress`` and ``cancel`` go to `mps.driver.simulate.run` (a cancelled run raises
    `mps.errors.Cancelled`); ``keep_result`` also returns the run's `Result` itself under
    ``"result"`` (snapshots included: e.g. the dashboard animates member 0).  ``scene``:
    the run spec's scene when the caller has built it already (perturbed here).

    A member under the adaptive step runs under a running step budget
    (`mps.driver.budget.StepBudget`, capped at ``max_steps``, default its `CAP`): one
    whose step collapses or whose count passes the budget stops, keeps what it had and is
    recorded with ``status: "step-budget"`` and the budget's message (when, where, the dt,
    the limit); every adaptive member's record has the budget's facts (``step_budget``)."""
    from mps.driver.budget import CAP, StepBudget
    from mps.driver.gauges import default_gauges
    from mps.driver.simulate import run
    from mps.errors import Cancelled, SimulationUnstable
    scene = build(spec, scene)
    status, message = "ok", ""
    budget = StepBudget(spec.t_end, scene.params, CAP if max_steps is None else max_steps) \
        if scene.params.adaptive_dt else None
    gauges = None if budget is None else default_gauges(scene, spec.t_end) + [budget]

    def stop():
        return (cancel is not None and cancel()) or (budget is not None and budget())
    try:
        result = run(scene, spec.t_end, backend=spec.backend, threads=1, progress=progress,
                     cancel=stop if (cancel is not None or budget is not None) else None,
                     gauges=gauges)
    except SimulationUnstable as e:
        result, status, message = e.result, "unstable", str(e)
    except Cancelled as e:
        if budget is None or not budget.tripped or (cancel is not None and cancel()):
            raise                               # the caller's own stop
        result, status, message = e.result, "step-budget", budget.message
    rec = record_of(spec, result, status, message)
    if budget is not None:
        rec["step_budget"] = budget.facts()
    if keep_result:
        rec["result"] = result
    return rec


def record_of(spec: MemberSpec, result, status: str, message: str = "") -> dict:
    """A member's record from its (possibly partial) `Result` (see `run_member`): peaks
    only when it finished ('ok')."""
    from mps.driver.hydrograph import peaks
    rec = dict(index=spec.index, seed=spec.seed, jitter=spec.jitter, tag=spec.tag,
               status=status, message=message)
    ex = {} if result is None else result.extra
    sectioned = "q_sections" in ex
    if status == "ok" and sectioned:
        rec.update(peaks(ex)["smooth"])
    else:
        rec.update({k: None for k in PEAK_KEYS})
    if result is None:
        return rec
    if all(k in ex for k in ("q_sections", "q_t", "q_count_smooth")):
        rec.update(form_record(ex, status, result.meta["t_reached"]))
        secs = [float(s) for s in ex["q_sections"]]
        rec["hydrograph"] = dict(t=[float(v) for v in ex["q_t"]], sections=secs,
                                 q=[[float(v) for v in row] for row in ex["q_count_smooth"]])
    else:
        rec["gauges"] = gauge_series(result)

    # the fluid's energies every ENERGY_STRIDE-th sample (the scheme table's energy budget)
    ser = result.series
    rec["energy"] = {k: [float(v) for v in np.asarray(ser[k])[::ENERGY_STRIDE]]
                     for k in ("t", "kinetic_energy", "potential_energy", "n_ghost")
                     if k in ser}
    m = result.meta
    rec.update(digest=digest(result), steps=m["steps"], t_reached=m["t_reached"],
               courant_retries=m.get("courant_retries"),
               wall_seconds=m["wall_seconds"], n_particles=m["n_particles"],
               backend=m["backend"], worker=worker_facts())
    return rec
