"""One ensemble member: plain data that names a scene, and the function that runs it.

A member is a `MemberSpec`: a scene factory (a short name from `SCENES` or an importable
``"module:function"``) with its keyword arguments, `mps.params.Params` overrides, t_end,
the member's index, the ensemble's seed and the jitter.  It pickles to any worker (a
process of this machine or a Dask worker elsewhere) and `run_member` turns it into a
small dict of peaks.

The perturbation: member 0 runs the scene as built; member i >= 1 moves every fluid
particle's initial position by an independent normal displacement of standard deviation
``jitter * l0`` in x and in y, drawn from ``numpy.random.SeedSequence(seed,
spawn_key=(i,))`` (the i-th child of ``SeedSequence(seed).spawn``).  Member i's
perturbation therefore depends on (seed, i) alone: the first members of a larger ensemble
are the members of a smaller one.

Each member runs the serial numba step (``threads=1``), bitwise reproducible: the same
spec gives the same bytes on any run (`digest` is a SHA-256 over the recorded positions
and the crossing counts, to check that cheaply).
"""
from __future__ import annotations

import dataclasses
import hashlib
import importlib
import math
import numbers
import os
import socket
import time
from dataclasses import dataclass, field

import numpy as np

from mps.physics.kinds import FLUID

#: scene factories by short name (any other factory: ``"package.module:function"``)
SCENES = {
    "weir_surge": "mps.scenes.weir:weir_surge",
    "class_scene": "mps.scenes.weir:class_scene",
    "surge_train": "mps.scenes.weir:surge_train",
}
#: default jitter: standard deviation of the initial displacement, in units of l0
JITTER = 1e-6
JITTER_MAX = 0.1
COUNT_MAX = 1024
SEED_MAX = 2 ** 63 - 1
#: a member's record keeps every ENERGY_STRIDE-th sample of the fluid's energies
ENERGY_STRIDE = 10
#: the peaks kept per member (`mps.driver.hydrograph.peaks`, smoothed count form)
PEAK_KEYS = ("peak_q_in", "t_peak_in", "peak_q_weir", "t_peak_weir", "peak_ratio")


# ----------------------------------------------------------------------------------------
# input checks (ValueError naming the parameter and its allowed range)
def check_count(count, name="count"):
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) \
            or not 1 <= count <= COUNT_MAX:
        raise ValueError(f"{name}={count!r} must be a whole number of members in "
                         f"[1, {COUNT_MAX}]")
    return int(count)


def check_jitter(jitter, name="jitter"):
    if isinstance(jitter, bool) or not isinstance(jitter, numbers.Real):
        raise ValueError(f"{name}={jitter!r} must be a number in [0, {JITTER_MAX}] "
                         f"(units of l0)")
    j = float(jitter)
    if not math.isfinite(j) or not 0.0 <= j <= JITTER_MAX:
        raise ValueError(f"{name}={jitter!r} must be a finite number in [0, {JITTER_MAX}] "
                         f"(standard deviation of the initial displacement, in units of l0)")
    return j


def check_seed(seed, name="seed"):
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) \
            or not 0 <= seed <= SEED_MAX:
        raise ValueError(f"{name}={seed!r} must be a whole number in [0, 2**63 - 1]")
    return int(seed)


def check_workers(workers, name="workers"):
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) \
            or not 1 <= workers <= COUNT_MAX:
        raise ValueError(f"{name}={workers!r} must be a whole number of worker processes "
                         f"in [1, {COUNT_MAX}]")
    return int(workers)


def factory(name):
    """The scene factory called ``name`` (a key of `SCENES` or ``"module:function"``)."""
    path = SCENES.get(name, name)
    if not isinstance(path, str) or ":" not in path:
        raise ValueError(f"scene={name!r} is not known; scene must be one of "
                         f"{', '.join(SCENES)} or an importable 'module:function'")
    mod, _, fn = path.partition(":")
    try:
        return getattr(importlib.import_module(mod), fn)
    except (ImportError, AttributeError) as e:
        raise ValueError(f"scene={name!r} cannot be imported ({e}); scene must be one of "
                         f"{', '.join(SCENES)} or an importable 'module:function'") from None


# ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MemberSpec:
    """Everything a worker needs to run member ``index`` of an ensemble (plain data).

    ``jitter`` is the standard deviation of the initial displacement in units of l0;
    ``params`` are `Params` overrides applied to the built scene (`Scene.with_params`);
    ``tag`` names the ensemble the member belongs to (e.g. ``"pond"``), for labels only.
    """
    scene: str
    scene_kwargs: dict
    t_end: float
    index: int
    seed: int
    jitter: float = JITTER
    params: dict = field(default_factory=dict)
    backend: str = "numba"
    tag: str = ""

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d) -> "MemberSpec":
        return cls(**d)

    @property
    def key(self) -> str:
        """A label unique within one ensemble run: tag and index."""
        return f"{self.tag or 'member'}-{self.index:04d}"


def member_specs(scene, scene_kwargs=None, *, count, t_end, seed=0, jitter=JITTER,
                 params=None, backend="numba", tag="", first=0):
    """Specs of members ``first`` .. ``count - 1`` of an ensemble (inputs checked)."""
    count = check_count(count)
    seed = check_seed(seed)
    jitter = check_jitter(jitter)
    factory(scene)                                 # fails now, not in a worker
    if isinstance(t_end, bool) or not isinstance(t_end, numbers.Real) or \
            not (math.isfinite(float(t_end)) and 0 < float(t_end) <= 1.0e4):
        raise ValueError(f"t_end={t_end!r} must be in (0, 10000] s")
    return [MemberSpec(scene=scene, scene_kwargs=dict(scene_kwargs or {}), t_end=float(t_end),
                       index=i, seed=seed, jitter=jitter, params=dict(params or {}),
                       backend=backend, tag=tag) for i in range(first, count)]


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


def build(spec: MemberSpec):
    """The member's scene: factory(**scene_kwargs), Params overrides, perturbation."""
    scene = factory(spec.scene)(**spec.scene_kwargs)
    if spec.params:
        scene = scene.with_params(**spec.params)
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


def worker_init(t_created=None, backend="numba"):
    """Start-up of a worker process: warm numba once, remember how long it took.

    ``t_created`` is the parent's ``time.time()`` when it asked for the worker, so
    ``start_seconds`` is the process start and imports (same machine only)."""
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
    try:
        out["forms"] = form_peaks(extra)
    except ValueError:                  # a scene without the 4.0 m and 6.02 m sections
        return out
    if status != "ok":
        sm = out["forms"]["smoothed"]
        t = np.asarray(extra["q_t"])
        last = int(np.searchsorted(t, t_reached, side="right")) - 2   # last full window
        q = np.asarray(extra["q_count_smooth"])
        secs = np.asarray(extra["q_sections"])
        fell = last >= 0 and all(
            q[int(np.argmin(np.abs(secs - X))), last] < 0.5 * sm[f"peak_q_{tag}"]
            for tag, X in (("in", 4.0), ("weir", 6.02)))
        out["after_both_peaks"] = bool(
            fell and sm["peak_q_in"] > 0 and sm["peak_q_weir"] > 0 and
            t_reached >= max(sm["t_peak_in"], sm["t_peak_weir"]) + AFTER_PEAKS_MARGIN)
    return out


def run_member(spec: MemberSpec, *, progress=None, cancel=None,
               keep_result: bool = False) -> dict:
    """Run one member and return its record: the spec's index, seed and jitter, status
    ('ok' or 'unstable', with the message), the peaks of `mps.driver.hydrograph.peaks`
    (0.1 s smoothed count form at 4.0 m and 6.02 m, as ``python -m mps weir`` reports),
    the smoothed hydrographs at both sections, run facts and the worker's facts.

    ``progress`` and ``cancel`` go to `mps.driver.simulate.run` (a cancelled run raises
    `mps.errors.Cancelled`); ``keep_result`` also returns the run's `Result` itself under
    ``"result"`` (snapshots included: e.g. the dashboard animates member 0)."""
    from mps.driver.hydrograph import peaks
    from mps.driver.simulate import run
    from mps.errors import SimulationUnstable
    scene = build(spec)
    status, message = "ok", ""
    try:
        result = run(scene, spec.t_end, backend=spec.backend, threads=1, progress=progress,
                     cancel=cancel)
    except SimulationUnstable as e:
        result, status, message = e.result, "unstable", str(e)
    rec = dict(index=spec.index, seed=spec.seed, jitter=spec.jitter, tag=spec.tag,
               status=status, message=message)
    if status == "ok":
        rec.update(peaks(result.extra)["smooth"])
    else:
        rec.update({k: None for k in PEAK_KEYS})
    ex = result.extra
    rec.update(form_record(ex, status, result.meta["t_reached"]))
    secs = [float(s) for s in ex["q_sections"]]
    rec["hydrograph"] = dict(t=[float(v) for v in ex["q_t"]], sections=secs,
                             q=[[float(v) for v in row] for row in ex["q_count_smooth"]])
    if keep_result:
        rec["result"] = result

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
