"""The dashboard's runs: what the controls ask for, as the engine's one run spec.

`RunSpec` is what the page's controls ask for (resolution, slope, pond, time step,
pressure scheme, runs per click); `RunSpec.run` turns it into the engine's
`mps.run.RunSpec` (the registry's weir at that resolution, `RESOLUTIONS`), which builds
the scene and names the ensemble.  `run_spec` runs it (one run in this process, K > 1 on
worker processes, `app.ensemble`) or answers from the results cache (`app.cache`);
`estimate` says beforehand how long it will take.  No widgets and no figures here
(`app.dashboard_widgets`, `app.dashboard_figures`).
"""
from __future__ import annotations

import functools
import os
from dataclasses import dataclass, replace

import numpy as np

from mps.ensemble.member import JITTER, MemberSpec, check_count, check_workers
from mps.params import SCHEMES
from mps.run import RunSpec as EngineRunSpec, class_spec, weir_spec

from . import ensemble as ens
from .cache import ESTIMATE_MAX_S, ResultCache, clip_seconds, describe, run_key

#: simulated time of every dashboard run [s]: the paper's Figure 3 spans 0-3 s
T_END = 3.0
#: one animation frame every SNAPSHOT_INTERVAL s of simulated time
SNAPSHOT_INTERVAL = 0.05
SLOPE_MIN, SLOPE_MAX, SLOPE_STEP = 5.0, 20.0, 1.0
#: time-step choices (s) of the Advanced menu, a deliberate change from the scene's own
#: step rule; 0.001 s is the paper's.  The large ones go unstable on purpose (Courant
#: number above 1), which is a lesson in itself.
DT_CHOICES = (0.0005, 0.001, 0.002, 0.005, 0.01)
#: the default time step: None = the scene's own step rule, so the default run is exactly
#: `class_scene()` (adaptive, dt <= 2 ms), the scene of the web page and the lessons
DT_DEFAULT = None
#: the dt menu's value for DT_DEFAULT (a widget option cannot carry None)
DT_SCENE = "scene"
#: runs per click of the class scene (an ensemble, `app.ensemble`).  Measured on the
#: 2-core development machine (app/README-dashboard.md, "How many runs a click makes"):
#: 4 runs on 2 worker processes answer a cold click in about the time of 2 single runs
#: (each worker runs 2), which is the budget the course set for a class run
CLASS_RUNS = 4
#: the Advanced menu's choices of runs per click
RUN_CHOICES = (1, 2, 4, 8)
#: the Advanced menu's default pressure scheme (`mps.params.SCHEMES`: the textbook's)
SCHEME_DEFAULT = "textbook"


@dataclass(frozen=True)
class Resolution:
    name: str
    label: str
    short: str
    #: the run spec of this resolution: ``spec(slope_deg=, pond=, **changes)`` is an
    #: `mps.run.RunSpec` of the registry's weir (`mps.run.class_spec` or `weir_spec`), so
    #: the single run and an ensemble's member 0 are one scene by construction
    spec: object
    #: seconds per particle-step assumed before this machine has measured one (numba, one
    #: thread, measured on the 2-core development machine: `python -m mps bench --full`,
    #: 2026-12-15, weir rows at dt <= 1 ms)
    default_rate: float

    def run(self, slope_deg, pond, **changes) -> EngineRunSpec:
        """The `mps.run.RunSpec` at this resolution (``changes``: `Params` fields and the
        spec's own fields, e.g. ``scheme``, ``count``)."""
        return self.spec(slope_deg=float(slope_deg), pond=bool(pond), **changes)

    def build(self, slope_deg, pond, **changes):
        return self.run(slope_deg, pond, **changes).build()


RESOLUTIONS = {
    "class": Resolution("class", "class scene (l0 = 0.04 m)", "class", class_spec,
                        0.85e-6),
    # 0.025 m, a rung of the convergence ladder: it divides the weir (0.2 m) and the
    # block (0.4, 0.5, 1.5 m), so the scene is the paper's geometry; 0.03 m built a weir
    # of 0.21 m and a block 3 % too large
    "fine": Resolution("fine", "finer (l0 = 0.025 m, class switches)", "l0 0.025",
                       functools.partial(class_spec, l0=0.025), 1.1e-6),
    "paper": Resolution("paper", "paper (l0 = 0.02 m, whole channel)", "paper",
                        functools.partial(weir_spec, l0=0.02), 1.1e-6),
}
#: a typical top speed of the surge [m/s] (about 3 m/s in the class scene's runs), used only
#: to guess how many steps an adaptive time step takes
SURGE_SPEED = 3.0


@functools.lru_cache(maxsize=None)
def default_dt(resolution: str) -> float:
    """The (largest) time step of the scene of ``resolution`` by its own step rule [s]."""
    return float(RESOLUTIONS[resolution].build(10.0, True).params.dt)


@functools.lru_cache(maxsize=None)
def default_adaptive(resolution: str) -> bool:
    """Whether the scene of ``resolution`` uses the adaptive time step by default."""
    return bool(RESOLUTIONS[resolution].build(10.0, True).params.adaptive_dt)


def default_backend() -> str:
    from mps.driver.simulate import numba_available
    return "numba" if numba_available() else "numpy"


@dataclass(frozen=True)
class RunSpec:
    """What the controls ask for."""
    resolution: str = "class"
    slope_deg: float = 10.0
    pond: bool = True
    #: time step [s] (the largest step when adaptive); None: the scene's own step rule
    dt: float | None = DT_DEFAULT
    #: adaptive time step (dt is then the largest step); None: the scene's own default
    adaptive: bool | None = None
    t_end: float = T_END
    #: the pressure scheme, a name of `mps.params.SCHEMES` (its changes to `Params`)
    scheme: str = SCHEME_DEFAULT
    #: runs (K members of an ensemble, `app.ensemble`); 1 is a single run
    ensemble: int = 1
    #: the ensemble's seed (`mps.ensemble.member`)
    seed: int = 0

    def check(self) -> "RunSpec":
        if self.resolution not in RESOLUTIONS:
            raise ValueError(f"resolution={self.resolution!r} is not known; resolution must "
                             f"be one of {', '.join(RESOLUTIONS)}")
        s = float(self.slope_deg)
        if not (SLOPE_MIN <= s <= SLOPE_MAX):
            raise ValueError(f"slope_deg={s:g} is outside the dashboard's range; slope_deg "
                             f"must be in [{SLOPE_MIN:g}, {SLOPE_MAX:g}] degrees")
        if self.scheme not in SCHEMES:
            raise ValueError(f"scheme={self.scheme!r} is not known; scheme must be one of "
                             f"{', '.join(SCHEMES)}")
        check_count(self.ensemble, "ensemble")
        return self

    def run(self, backend: str = "numba") -> EngineRunSpec:
        """What the controls ask for as the engine's one run spec (`mps.run.RunSpec`): the
        registry's weir at this resolution, the scheme's changes, t_end and the ensemble."""
        self.check()
        kw = {} if self.dt is None else dict(dt=float(self.dt))
        if self.adaptive is not None:
            kw["adaptive_dt"] = bool(self.adaptive)
        return RESOLUTIONS[self.resolution].run(
            self.slope_deg, self.pond, **kw, scheme=self.scheme, t_end=float(self.t_end),
            count=self.ensemble, seed=int(self.seed), jitter=JITTER, backend=backend)

    def member(self, index: int = 0, backend: str = "numba") -> MemberSpec:
        """Member ``index`` of this run's ensemble as `mps.ensemble` runs it."""
        return MemberSpec(run=self.run(backend), index=int(index))

    def members(self, backend: str = "numba") -> list:
        return [self.member(i, backend) for i in range(self.ensemble)]

    def scene(self):
        """The run's scene: member 0 of its ensemble (the scene as built, unperturbed)."""
        return self.run().build()

    def step(self) -> float:
        """The time step this run uses [s] (its largest step when adaptive)."""
        return default_dt(self.resolution) if self.dt is None else float(self.dt)

    def is_adaptive(self) -> bool:
        return default_adaptive(self.resolution) if self.adaptive is None else self.adaptive

    def normalized(self) -> "RunSpec":
        """The same run with ``dt`` and ``adaptive`` = None when they are the scene's own
        (so that two specs of one run compare equal)."""
        self.check()
        spec = self
        if spec.dt is not None and float(spec.dt) == default_dt(spec.resolution):
            spec = replace(spec, dt=None)
        if spec.adaptive is not None and spec.adaptive == default_adaptive(spec.resolution):
            spec = replace(spec, adaptive=None)
        return spec

    def label(self) -> str:
        text = (f"{'pond' if self.pond else 'no pond'}, {self.slope_deg:g}°, "
                f"{RESOLUTIONS[self.resolution].short}")
        norm = self.normalized()
        if norm.dt is not None or norm.adaptive is not None:
            text += f", dt {'≤ ' if self.is_adaptive() else ''}{self.step():g} s"
        if self.scheme != SCHEME_DEFAULT:
            text += f", {self.scheme}"
        if self.ensemble > 1:
            text += f", {self.ensemble} runs"
        return text

    def slug(self) -> str:
        return (f"{self.resolution}_slope{self.slope_deg:g}_{'pond' if self.pond else 'nopond'}"
                + ("" if self.normalized().dt is None else f"_dt{self.step():g}")
                + ("" if self.normalized().adaptive is None else
                   ("_adaptive" if self.adaptive else "_fixed"))
                + ("" if self.scheme == SCHEME_DEFAULT else
                   "_" + "".join(c if c.isalnum() else "-" for c in self.scheme))
                + ("" if self.ensemble == 1 else f"_{self.ensemble}runs"))


def workers_for(spec: RunSpec, workers: int | None = None) -> int:
    """Worker processes of ``spec``'s ensemble: ``workers`` (default: every core), at most
    one per run."""
    w = check_workers(workers, "workers") if workers is not None else (os.cpu_count() or 1)
    return max(1, min(spec.ensemble, w))


def run_spec(spec: RunSpec, cache: ResultCache | None = None, *, backend=None, progress=None,
             cancel=None, workers=None, scene=None):
    """Run (or fetch from ``cache``) what ``spec`` asks for: ``(result, how)``.

    ``how`` is 'cache', 'computed' or 'shared' (another session computed it meanwhile).
    A spec of K > 1 runs is an ensemble on `workers_for` worker processes
    (`app.ensemble`): the result is run 0's with the ensemble added, and ``progress``
    gets (simulated seconds summed over the runs, K x t_end, runs done, wall seconds).
    ``scene``: ``spec.scene()`` when the caller has built it (`app.dashboard_widgets`
    keeps the scenes it built); the members of an ensemble perturb copies of it.
    Raises what the engine raises: ValueError, `SimulationUnstable`, `Cancelled`.
    """
    from mps.driver.simulate import run
    backend = backend or default_backend()
    scene = spec.scene() if scene is None else scene

    def compute(report, cancel_fn):
        if spec.ensemble == 1:
            result = run(scene, spec.t_end, backend=backend,
                         snapshot_interval=SNAPSHOT_INTERVAL, progress=report,
                         cancel=cancel_fn)
        else:
            recs = ens.run_members(spec.members(backend), workers=workers_for(spec, workers),
                                   backend=backend, progress=report, cancel=cancel_fn,
                                   scene=scene)
            result = ens.assemble(recs, seed=spec.seed, jitter=JITTER)
        if cache is not None and result.meta["steps"] > 0:
            cache.record_rate(spec.resolution, result.meta["wall_seconds"] /
                              (scene.n * result.meta["steps"]))
        return result

    if cache is None:
        return compute(progress, cancel), "computed"
    key, desc = key_and_description(spec, scene, backend)
    return cache.get_or_compute(key, compute, description=desc, progress=progress,
                                cancel=cancel, estimate_s=estimate(
                                    spec, cache, backend, workers, scene)["seconds_uncached"])


def key_and_description(spec, scene, backend):
    """The cache key of ``spec``'s run and the description its entry must carry: the
    scene (its `Params` carry the scheme's changes), t_end, the backend, the engine's
    source and, for K > 1 runs, the ensemble's count, seed and jitter."""
    ensemble = None if spec.ensemble == 1 else dict(count=spec.ensemble, seed=spec.seed,
                                                    jitter=JITTER)
    desc = describe(scene, spec.t_end, SNAPSHOT_INTERVAL, backend, ensemble)
    desc["dashboard"] = dict(resolution=spec.resolution, slope_deg=spec.slope_deg,
                             pond=spec.pond, dt=spec.step(), adaptive=spec.is_adaptive(),
                             scheme=spec.scheme, runs=spec.ensemble)
    return run_key(scene, spec.t_end, SNAPSHOT_INTERVAL, backend, ensemble), desc


def estimate(spec: RunSpec, cache: ResultCache | None = None, backend=None,
             workers=None, scene=None) -> dict:
    """What the page says before a run: {'cached', 'seconds', 'particles', 'steps', 'text'}.

    K runs on w workers take ceil(K / w) times one run (the workers run in parallel).
    ``scene``: ``spec.scene()`` when the caller has built it."""
    backend = backend or default_backend()
    scene = spec.scene() if scene is None else scene
    step = scene.params.dt
    if scene.params.adaptive_dt:
        step = min(step, scene.params.courant * scene.l0 / SURGE_SPEED)
    steps = int(np.ceil(spec.t_end / step - 1e-9))
    res = RESOLUTIONS[spec.resolution]
    cached = cache is not None and cache.has(*key_and_description(spec, scene, backend))
    # a measured rate is used only if it is sane (`app.cache.clean_rates`); the estimate
    # is clipped to [0, ESTIMATE_MAX_S] whatever the file said
    rates = cache.rates() if cache is not None else {}
    measured = spec.resolution in rates
    rate = rates.get(spec.resolution, res.default_rate)
    w = workers_for(spec, workers)
    rounds = -(-spec.ensemble // w)
    seconds = clip_seconds(scene.n * steps * rate * rounds)
    if cached:
        text = "in the cache: the answer comes at once"
    else:
        runs = ("" if spec.ensemble == 1 else
                f"{spec.ensemble} runs on {w} worker process{'es' if w > 1 else ''}, each ")
        text = (f"expected run time about {duration_text(seconds)} ({runs}{scene.n} particles × "
                f"{'about ' if scene.params.adaptive_dt else ''}{steps} steps at "
                f"{rate * 1e6:.2f} µs per particle-step, "
                f"{'measured on this machine' if measured else 'a typical speed'})")
    return dict(cached=cached, seconds=0.0 if cached else seconds, seconds_uncached=seconds,
                particles=scene.n, steps=steps, text=text)


def progress_text(spec: RunSpec, t, t_end, step, wall, workers=None) -> tuple:
    """(fraction done, status line) of a run's progress report ``(t, t_end, step, wall)``
    (for an ensemble: simulated seconds summed over its runs, runs done).  The numbers may
    come from another session's progress file: nothing but finite, non-negative values
    reaches the page."""
    t, t_end, wall = (float(x) if np.isfinite(x) else 0.0 for x in (t, t_end, wall))
    t_end = max(t_end, 0.0)
    t = min(max(t, 0.0), t_end)
    wall = clip_seconds(wall)
    frac = t / t_end if t_end > 0 else 0.0
    left = wall * (1.0 - frac) / frac if frac > 0 else float("nan")
    left_text = f"about {duration_text(left)} left" if np.isfinite(left) else ""
    if spec.ensemble > 1:
        done = min(max(int(step), 0), spec.ensemble)
        w = workers_for(spec, workers)
        return frac, (f"running {spec.ensemble} runs on {w} worker "
                      f"process{'es' if w > 1 else ''}: {done} of {spec.ensemble} "
                      f"done · {t:.1f} s of {t_end:.1f} s simulated in all · "
                      f"{wall:.0f} s elapsed · {left_text}")
    return frac, (f"running: t = {t:.2f} s of {t_end:.2f} s simulated · "
                  f"{wall:.0f} s elapsed · {left_text}")


def duration_text(s: float) -> str:
    s = clip_seconds(s)
    if s < 90:
        return f"{s:.0f} s"
    if s < 5400:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.1f} h" + (" or more" if s >= ESTIMATE_MAX_S else "")

