"""The class dashboard: the surge over a weir, with the pond and the slope as switches.

`app/dashboard.ipynb` (the Voila entry) only calls `build()`; everything else is here, so
it can be tested without a browser (tests/app/test_dashboard.py)::

    from app.dashboard import build
    dash = build()          # a Dashboard; dash.widget is the page
    dash.widget

What the page does: choose pond on/off, the bed slope (5-20 degrees), the resolution
(the class scene; a finer one; the paper's l0 = 0.02 m) and, under "Advanced", the time
step, the pressure scheme (`mps.params.SCHEMES` by name) and the number of runs; the
expected run time is shown before running (from the cache, or particle count x steps x
the speed measured on this machine).  A class run is an ensemble of `CLASS_RUNS` runs
(`app.ensemble`: member 0 the scene itself, the others with their initial fluid positions
moved by 1e-6 l0) on worker processes.  Run starts it in a background thread, so the page
stays responsive and Cancel works; a progress bar shows simulated time and the time left.
Then: the particle animation of run 0 (play and scrub; block water blue, pond water red),
the hydrographs at x = 4.0 m and 6.02 m (an ensemble: the members' band and their mean),
a readout of both peaks and their ratio as mean ± sd over the runs (``ratio 1.43 ± 0.05
(4 runs)``), the pond's effect on the weir peak with its 90% interval once both pond
states of a slope are known, an overlay of earlier runs (Clear empties it), and CSV / PNG
downloads.  Every finished run is stored in the results cache (`app.cache`), so asking
again answers at once; `python -m app.precompute` fills it before a lecture.

Errors a user can cause (an unstable run, an impossible parameter) appear as a message
in the page; the kernel stays up and the controls stay usable.
"""
from __future__ import annotations

import base64
import functools
import html
import io
import logging
import os
import sys
import threading
import time
import traceback
import warnings
from dataclasses import dataclass, replace

import numpy as np

from mps.ensemble.member import JITTER, MemberSpec, check_count, check_workers
from mps.run import RunSpec as EngineRunSpec, class_spec, weir_spec
from mps.scenes.weir import SECTIONS as WEIR_SECTIONS
from mps.errors import Cancelled, SimulationUnstable
from mps.driver.hydrograph import peaks
from mps.output.result import Result
from mps.params import SCHEMES
from mps.physics.kinds import FLUID, WALL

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
#: at most this many runs in the overlay (the oldest leaves first)
MAX_OVERLAY = 6
#: runs per click of the class scene (an ensemble, `app.ensemble`).  Measured on the
#: 2-core development machine (app/README-dashboard.md, "How many runs a click makes"):
#: 4 runs on 2 worker processes answer a cold click in about the time of 2 single runs
#: (each worker runs 2), which is the budget the course set for a class run
CLASS_RUNS = 4
#: the Advanced menu's choices of runs per click
RUN_CHOICES = (1, 2, 4, 8)
#: the Advanced menu's default pressure scheme (`mps.params.SCHEMES`: the textbook's)
SCHEME_DEFAULT = "textbook"
#: environment variables `build` reads (``python -m app.serve --runs K --workers N``
#: sets them for every kernel)
RUNS_ENV, WORKERS_ENV = "MPS_DASHBOARD_RUNS", "MPS_DASHBOARD_WORKERS"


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
    "fine": Resolution("fine", "finer (l0 = 0.03 m, class switches)", "l0 0.03",
                       functools.partial(class_spec, l0=0.03), 1.1e-6),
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
             cancel=None, workers=None):
    """Run (or fetch from ``cache``) what ``spec`` asks for: ``(result, how)``.

    ``how`` is 'cache', 'computed' or 'shared' (another session computed it meanwhile).
    A spec of K > 1 runs is an ensemble on `workers_for` worker processes
    (`app.ensemble`): the result is run 0's with the ensemble added, and ``progress``
    gets (simulated seconds summed over the runs, K x t_end, runs done, wall seconds).
    Raises what the engine raises: ValueError, `SimulationUnstable`, `Cancelled`.
    """
    from mps.driver.simulate import run
    backend = backend or default_backend()
    scene = spec.scene()

    def compute(report, cancel_fn):
        if spec.ensemble == 1:
            result = run(scene, spec.t_end, backend=backend,
                         snapshot_interval=SNAPSHOT_INTERVAL, progress=report,
                         cancel=cancel_fn)
        else:
            recs = ens.run_members(spec.members(backend), workers=workers_for(spec, workers),
                                   backend=backend, progress=report, cancel=cancel_fn)
            result = ens.assemble(recs, seed=spec.seed, jitter=JITTER)
        if cache is not None and result.meta["steps"] > 0:
            cache.record_rate(spec.resolution, result.meta["wall_seconds"] /
                              (scene.n * result.meta["steps"]))
        return result

    if cache is None:
        return compute(progress, cancel), "computed"
    key, desc = _key_and_description(spec, scene, backend)
    return cache.get_or_compute(key, compute, description=desc, progress=progress,
                                cancel=cancel, estimate_s=estimate(
                                    spec, cache, backend, workers, scene)["seconds_uncached"])


def _key_and_description(spec, scene, backend):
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
    ``scene``: ``spec.scene()`` when the caller has built it (`run_spec` has)."""
    backend = backend or default_backend()
    scene = spec.scene() if scene is None else scene
    step = scene.params.dt
    if scene.params.adaptive_dt:
        step = min(step, scene.params.courant * scene.l0 / SURGE_SPEED)
    steps = int(np.ceil(spec.t_end / step - 1e-9))
    res = RESOLUTIONS[spec.resolution]
    cached = cache is not None and cache.has(*_key_and_description(spec, scene, backend))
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
        text = (f"expected run time about {_duration(seconds)} ({runs}{scene.n} particles × "
                f"{'about ' if scene.params.adaptive_dt else ''}{steps} steps at "
                f"{rate * 1e6:.2f} µs per particle-step, "
                f"{'measured on this machine' if measured else 'a typical speed'})")
    return dict(cached=cached, seconds=0.0 if cached else seconds, seconds_uncached=seconds,
                particles=scene.n, steps=steps, text=text)


def _duration(s: float) -> str:
    s = clip_seconds(s)
    if s < 90:
        return f"{s:.0f} s"
    if s < 5400:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.1f} h" + (" or more" if s >= ESTIMATE_MAX_S else "")


def readout(result) -> dict:
    """The smoothed peaks (m^2/s, s) and their ratio of run 0 (the animated one), as
    `mps.driver.hydrograph.peaks` gives them; `app.ensemble.stats_of` has the ensemble's."""
    return peaks(result.extra)["smooth"]


#: the gauged sections the hydrographs show [m] and how they are drawn
SECTIONS = tuple(zip(WEIR_SECTIONS, ("--", "-"), ("in", "weir")))


def hydrograph_csv(result) -> str:
    """The hydrograph of ``result`` as CSV text: window centre and discharges (of run 0;
    for an ensemble also the runs' mean, min and max of the smoothed form)."""
    ex = result.extra
    secs = [float(x) for x in np.asarray(ex["q_sections"])]
    cols = [("t [s]", np.asarray(ex["q_t"]))]
    for key, what in (("q_count_smooth", "smoothed 0.1 s"), ("q_count", "raw 0.02 s"),
                      ("q_velocity_smooth", "velocity form, smoothed")):
        for s, x in enumerate(secs):
            cols.append((f"q at x={x:g} m, {what} [m^2/s]", np.asarray(ex[key])[s]))
    n = ens.stats_of(result)["finished"]
    for x, _, _ in SECTIONS:
        band = ens.band_of(result, x)
        if band is not None and len(band[0]) == len(cols[0][1]):
            for name, col in zip(("mean", "min", "max"), band[1:]):
                cols.append((f"q at x={x:g} m, smoothed 0.1 s, {name} of {n} runs [m^2/s]",
                             col))
    lines = [",".join(f'"{name}"' for name, _ in cols)]
    for row in zip(*(c for _, c in cols)):
        lines.append(",".join(f"{v:.6g}" for v in row))
    return "\n".join(lines) + "\n"


def _light(result):
    """What the overlay keeps of a run: meta and hydrograph, not the snapshots."""
    return Result(meta=dict(result.meta), extra=dict(result.extra))


def plot_ensemble(ax, result, colour, label):
    """An ensemble's hydrographs at 4.0 m (dashed) and 6.02 m (solid): the band from the
    lowest to the highest of its runs (`app.ensemble.band_of`), their mean, and a dot at
    the mean peak (mean time, mean height); the ratio as mean ± sd in the legend."""
    stats = ens.stats_of(result)
    for x, ls, tag in SECTIONS:
        t, mean, lo, hi = ens.band_of(result, x)
        ax.fill_between(t, lo, hi, color=colour, alpha=0.18, lw=0)
        ax.plot(t, mean, ls, color=colour, lw=1.8,
                label=f"x = {x:g} m ({label}): mean")
        q, tp = stats[f"peak_q_{tag}"]["mean"], stats[f"t_peak_{tag}"]["mean"]
        if q is not None and tp is not None:
            ax.plot(tp, q, "o", color=colour)
    ax.plot([], [], " ", label=ens.ratio_text(stats))


def draw_hydrographs(ax, runs):
    """The overlay's hydrographs of ``runs`` [(label, result)], oldest first, on ``ax``:
    an ensemble as `plot_ensemble`, a single run as `mps.output.plotting.plot_hydrograph`."""
    from mps.output.plotting import plot_hydrograph
    for i, (label, res) in enumerate(runs):
        colour = f"C{i % 10}"
        if ens.band_of(res, SECTIONS[0][0]) is not None:
            plot_ensemble(ax, res, colour, label)
        else:
            plot_hydrograph(res, ax=ax, colour=colour, label_suffix=f" ({label})")
    bands = any(ens.band_of(r, SECTIONS[0][0]) is not None for _, r in runs)
    ax.set_title("q at x = 4.0 m dashed, 6.02 m solid; dots: the peaks"
                 + ("; shaded: lowest to highest of the runs" if bands else ""), fontsize=9)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("q [m$^2$/s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2 if len(runs) > 2 else 1, loc="upper right")
    ax.set_xlim(0, max(float(np.max(r.extra["q_t"])) for _, r in runs) + 0.02)


def hydrograph_png(runs, dpi=90) -> bytes:
    """PNG of the hydrographs of ``runs`` [(label, result)], oldest first."""
    from matplotlib.figure import Figure
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    fig = Figure(figsize=(8.4, 4.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    draw_hydrographs(ax, runs)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


class FrameRenderer:
    """Draws snapshot k of a result as a PNG (walls once, water by group)."""

    def __init__(self, result, dpi=80):
        from matplotlib.figure import Figure
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from mps.output.plotting import GROUP_COLOURS, WALL_COLOUR
        self.snap = result.snapshots
        self.group = np.asarray(result.static["group"])
        self.colours = np.array([GROUP_COLOURS.get(int(g), "#1f77b4") for g in self.group])
        self.dpi = dpi
        self.n_frames = len(self.snap["t"])
        info = result.meta.get("info", {})
        x_end = float(info.get("x_end", 10.0))
        self.fig = Figure(figsize=(9.6, 2.3))
        FigureCanvasAgg(self.fig)
        ax = self.ax = self.fig.add_subplot()
        pos0, kind0 = self.snap["pos"][0], self.snap["kind"][0]
        self.fig.subplots_adjust(left=0.04, right=0.99, top=0.86, bottom=0.22)
        # marker diameter = 0.9 l0 on the drawing's scale (points^2 for scatter)
        l0 = float(result.meta.get("params", {}).get("l0", 0.04))
        width_pt = 9.6 * 72 * 0.95
        diam = 0.9 * l0 * width_pt / (x_end + 0.25)
        w = kind0 == WALL
        ax.scatter(pos0[w, 0], pos0[w, 1], s=0.5 * diam ** 2, c=WALL_COLOUR, marker="s",
                   linewidths=0)
        self.water = ax.scatter([], [], s=diam ** 2, linewidths=0)
        ax.set_xlim(-0.2, x_end + 0.05)
        ax.set_ylim(-0.2, 0.75)
        ax.set_aspect("equal")
        ax.set_xlabel("x along the bed [m]   (blue: block water, red: pond water)", fontsize=8)
        ax.tick_params(labelsize=7)
        self.title = ax.set_title("", fontsize=9)
        self._cache = {}

    def png(self, k: int) -> bytes:
        k = int(min(max(k, 0), self.n_frames - 1))
        if k in self._cache:
            return self._cache[k]
        pos, kind = self.snap["pos"][k], self.snap["kind"][k]
        f = kind == FLUID
        self.water.set_offsets(pos[f])
        self.water.set_facecolor(self.colours[f])
        self.title.set_text(f"t = {float(self.snap['t'][k]):.2f} s")
        buf = io.BytesIO()
        self.fig.savefig(buf, format="png", dpi=self.dpi)
        self._cache[k] = buf.getvalue()
        return self._cache[k]


def data_link(data: bytes, mime: str, filename: str, text: str, cls: str) -> str:
    """An <a download> whose href carries the file itself (works in Voila, offline)."""
    b64 = base64.b64encode(data).decode("ascii")
    return (f'<a class="{cls}" download="{html.escape(filename)}" '
            f'href="data:{mime};base64,{b64}" style="margin-right:1.5em">{text}</a>')


class Dashboard:
    """The widgets and their logic.  ``self.widget`` is the page."""

    def __init__(self, cache: ResultCache | None = None, backend: str | None = None,
                 t_end: float = T_END, runs: int = CLASS_RUNS, workers: int | None = None):
        import ipywidgets as W
        self.W = W
        self.cache = cache if cache is not None else ResultCache()
        self.backend = backend or default_backend()
        self.t_end = t_end
        #: runs per click of the class scene (the other resolutions: 1) and the worker
        #: processes an ensemble gets (None: every core)
        self.class_runs = check_count(runs, "runs")
        self.workers = None if workers is None else check_workers(workers)
        self._active = RunSpec()       # the spec of the run going on (its progress text)
        self.runs = []                 # overlay: [(RunSpec, light Result)]
        self.current = None            # (RunSpec, Result, how)
        self.renderer = None
        self.last_error = None
        self._thread = None
        self._cancel = threading.Event()
        self._lock = threading.RLock()  # matplotlib drawing, state changes
        # the engine's warnings (e.g. "every fluid particle is free surface") are kept in
        # result.meta['warnings'] and shown in the page; do not also print them from the
        # run thread, where they would land as stray text in the page
        warnings.filterwarnings("ignore", category=RuntimeWarning, module=r"app\.dashboard")
        self.run_count = 0             # runs started (the status carries it: data-run)
        self.build_widgets()

    # --- widgets -----------------------------------------------------------------------
    def build_widgets(self):
        W = self.W
        wide = W.Layout(width="auto")
        self.pond = W.Checkbox(value=True, description="pond behind the weir", indent=False,
                               layout=W.Layout(width="14em"))
        self.slope = W.FloatSlider(value=10.0, min=SLOPE_MIN, max=SLOPE_MAX, step=SLOPE_STEP,
                                   description="bed slope (°)", readout_format=".0f",
                                   continuous_update=False,
                                   style={"description_width": "initial"},
                                   layout=W.Layout(width="22em"))
        self.resolution = W.Dropdown(options=[(r.label, r.name) for r in RESOLUTIONS.values()],
                                     value="class", description="resolution",
                                     layout=W.Layout(width="24em"))
        self.dt = W.Dropdown(options=[(f"the scene's step rule (class: adaptive, ≤ {default_dt('class'):g} s)", DT_SCENE)]
                             + [(f"{d:g} s" + (" (the paper's)" if d == 0.001 else ""), d)
                                for d in DT_CHOICES],
                             value=DT_SCENE, description="time step dt",
                             style={"description_width": "initial"})
        self.adaptive = W.Checkbox(value=default_adaptive("class"), indent=False,
                                   description="adaptive time step (dt is the largest step)")
        self.scheme = W.Dropdown(options=list(SCHEMES), value=SCHEME_DEFAULT,
                                 description="pressure scheme",
                                 style={"description_width": "initial"})
        choices = sorted(set(RUN_CHOICES) | {self.class_runs})
        self.ensemble = W.Dropdown(options=[(f"{k} run{'s' if k > 1 else ''}", k)
                                            for k in choices],
                                   value=self.default_runs("class"),
                                   description="runs per click",
                                   style={"description_width": "initial"})
        advanced = W.Accordion(children=[W.VBox([
            W.HBox([self.dt, self.adaptive]),
            W.HTML("<small>With a fixed, large time step particles move by more than l0 "
                   "per step (Courant number above 1): the engine stops such a run and "
                   "says where. The adaptive step keeps the Courant number at 0.2.</small>"),
            W.HBox([self.scheme, self.ensemble]),
            W.HTML("<small>The pressure scheme changes how the pressure Poisson equation "
                   "is built (<code>mps.params.SCHEMES</code>: the textbook's source, "
                   "the mixed source with quasi-compressibility, Khayyer &amp; Gotoh's "
                   "higher-order source and its error compensation). Runs per click: "
                   "an ensemble of runs whose initial fluid positions differ by 1e-6 "
                   "l0; the readout gives mean ± sd over them.</small>"),
        ])], titles=("Advanced",), selected_index=None)
        self.estimate_html = W.HTML(layout=wide)
        self.run_button = W.Button(description="Run", button_style="success", icon="play",
                                   tooltip="run the engine (or answer from the cache)")
        self.cancel_button = W.Button(description="Cancel", button_style="warning",
                                      icon="stop", disabled=True)
        self.progress = W.FloatProgress(value=0.0, min=0.0, max=1.0, description="",
                                        layout=W.Layout(width="24em"))
        self.status = W.HTML(value="<span class='mps-status' data-run='0'>ready</span>",
                             layout=wide)
        self.message = W.HTML(value="", layout=wide)
        self.readout_html = W.HTML(value="", layout=wide)
        self.pond_effect_html = W.HTML(value="", layout=wide)
        self.hydro_image = W.Image(format="png", layout=W.Layout(width="100%",
                                                                 max_width="840px"))
        self.overlay_html = W.HTML(value="", layout=wide)
        self.clear_button = W.Button(description="Clear overlay", icon="trash",
                                     tooltip="keep only the latest run")
        self.downloads = W.HTML(value="", layout=wide)
        self.play = W.Play(value=0, min=0, max=0, step=1, interval=150, description="play")
        self.frame = W.IntSlider(value=0, min=0, max=0, description="frame",
                                 continuous_update=True, layout=W.Layout(width="30em"))
        W.jslink((self.play, "value"), (self.frame, "value"))
        self.frame_image = W.Image(format="png", layout=W.Layout(width="100%",
                                                                 max_width="960px"))

        # stable CSS classes for tests and for a lecturer's own styling
        for w, cls in ((self.pond, "mps-pond"), (self.slope, "mps-slope"),
                       (self.resolution, "mps-resolution"), (self.dt, "mps-dt"),
                       (self.adaptive, "mps-adaptive"), (self.run_button, "mps-run"),
                       (self.cancel_button, "mps-cancel"), (self.clear_button, "mps-clear"),
                       (self.progress, "mps-progress"), (self.hydro_image, "mps-hydrograph"),
                       (self.frame_image, "mps-frame"), (self.play, "mps-play"),
                       (self.frame, "mps-frame-slider"), (advanced, "mps-advanced"),
                       (self.scheme, "mps-scheme"), (self.ensemble, "mps-runs"),
                       (self.pond_effect_html, "mps-pond-effect-box")):
            w.add_class(cls)
        for w in (self.pond, self.slope, self.dt, self.adaptive, self.scheme, self.ensemble):
            w.observe(self._on_change, names="value")
        self.resolution.observe(self._on_resolution, names="value")
        self.run_button.on_click(lambda _: self.start())
        self.cancel_button.on_click(lambda _: self.cancel())
        self.clear_button.on_click(lambda _: self.clear_overlay())
        self.frame.observe(self._on_frame, names="value")

        header = W.HTML(
            "<h2 style='margin:0.2em 0'>Surge over a weir (MPS)</h2>"
            "<p style='margin:0.2em 0'>A block of water is released at the top of a sloping "
            "channel and runs over a weir at x = 6.0 m, with or without a pond behind it. "
            "Compare the discharge at x = 4.0 m (upstream) and x = 6.02 m (over the weir): "
            "does the pond make the peak over the weir larger or smaller?</p>")
        controls = W.VBox([
            W.HBox([self.pond, self.slope, self.resolution]),
            advanced,
            self.estimate_html,
            W.HBox([self.run_button, self.cancel_button, self.progress]),
            self.status, self.message])
        anim = W.VBox([W.HTML("<b>Particles</b> (channel-aligned: x along the bed)"),
                       W.HBox([self.play, self.frame]), self.frame_image])
        hydro = W.VBox([W.HTML("<b>Hydrographs</b>"), self.readout_html,
                        self.pond_effect_html, self.hydro_image,
                        W.HBox([self.clear_button, self.downloads]), self.overlay_html])
        self.widget = W.VBox([header, controls, anim, hydro],
                             layout=W.Layout(max_width="1000px"))
        self.widget.add_class("mps-dashboard")
        self._update_estimate()

    def _ipython_display_(self):
        from IPython.display import display
        display(self.widget)

    # --- controls ----------------------------------------------------------------------
    def default_runs(self, resolution: str) -> int:
        """Runs per click by default: `class_runs` for the class scene, 1 for the finer
        ones (a run of several seconds each)."""
        return self.class_runs if resolution == "class" else 1

    def spec(self) -> RunSpec:
        spec = RunSpec(resolution=self.resolution.value, slope_deg=float(self.slope.value),
                       pond=bool(self.pond.value),
                       dt=None if self.dt.value == DT_SCENE else float(self.dt.value),
                       adaptive=bool(self.adaptive.value), t_end=self.t_end,
                       scheme=self.scheme.value, ensemble=int(self.ensemble.value))
        return spec.normalized()

    def _on_change(self, _change=None):
        self._update_estimate()

    def _on_resolution(self, change):
        # each resolution starts with its scene's own time-stepping and number of runs
        self.adaptive.value = default_adaptive(change["new"])
        self.ensemble.value = self.default_runs(change["new"])
        self._update_estimate()

    def _update_estimate(self):
        try:
            e = estimate(self.spec(), self.cache, self.backend, self.workers)
            cls = "mps-estimate mps-cached" if e["cached"] else "mps-estimate"
            self.estimate_html.value = f"<span class='{cls}'>{html.escape(e['text'])}</span>"
        except ValueError as err:
            self.estimate_html.value = (f"<span class='mps-estimate mps-error' "
                                        f"style='color:#b00'>{html.escape(str(err))}</span>")

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def start(self, spec: RunSpec | None = None):
        """Start a run in a background thread (what Run does); returns the thread."""
        if self.running:
            return self._thread
        spec = spec or self.spec()
        self._cancel.clear()
        self.run_count += 1
        self.run_button.disabled = True
        self.cancel_button.disabled = False
        self.message.value = ""
        self.progress.value = 0.0
        self.progress.bar_style = ""
        self._set_status("starting…")
        self._thread = threading.Thread(target=self._work, args=(spec,), daemon=True,
                                        name="mps-dashboard-run")
        self._thread.start()
        return self._thread

    def cancel(self):
        self._cancel.set()
        self._set_status("cancelling…")

    def wait(self, timeout=None) -> bool:
        """Wait for the running run (tests); True if none is running any more."""
        if self._thread is not None:
            self._thread.join(timeout)
        return not self.running

    def clear_overlay(self):
        with self._lock:
            self.runs = self.runs[-1:] if self.current is None else \
                [(self.current[0], _light(self.current[1]))]
            self._draw_hydrographs()

    # --- the run (background thread) ---------------------------------------------------
    def _set_status(self, text, cls="mps-status"):
        self.status.value = (f"<span class='{cls}' data-run='{self.run_count}'>"
                             f"{html.escape(text)}</span>")

    def _show_message(self, text, kind="error"):
        colour = {"error": "#b00020", "info": "#555"}[kind]
        self.message.value = (f"<div class='mps-message mps-{kind}' style='color:{colour};"
                              f"white-space:pre-wrap'>{html.escape(text)}</div>")

    def _on_progress(self, t, t_end, step, wall):
        # the numbers may come from another session's progress file: nothing but finite,
        # non-negative values reaches the page
        t, t_end, wall = (float(x) if np.isfinite(x) else 0.0 for x in (t, t_end, wall))
        t_end = max(t_end, 0.0)
        t = min(max(t, 0.0), t_end)
        wall = clip_seconds(wall)
        frac = t / t_end if t_end > 0 else 0.0
        self.progress.value = frac
        left = wall * (1.0 - frac) / frac if frac > 0 else float("nan")
        left_text = f"about {_duration(left)} left" if np.isfinite(left) else ""
        spec = self._active
        if spec.ensemble > 1:
            # an ensemble's numbers: simulated seconds summed over its runs, runs done
            done = min(max(int(step), 0), spec.ensemble)
            w = workers_for(spec, self.workers)
            self._set_status(f"running {spec.ensemble} runs on {w} worker "
                             f"process{'es' if w > 1 else ''}: {done} of {spec.ensemble} "
                             f"done · {t:.1f} s of {t_end:.1f} s simulated in all · "
                             f"{wall:.0f} s elapsed · {left_text}", "mps-status mps-running")
            return
        self._set_status(f"running: t = {t:.2f} s of {t_end:.2f} s simulated · "
                         f"{wall:.0f} s elapsed · {left_text}", "mps-status mps-running")

    def _work(self, spec: RunSpec):
        t0 = time.perf_counter()
        final = ("failed", "mps-status mps-failed")
        try:
            spec = spec.normalized()
            self._active = spec
            result, how = run_spec(spec, self.cache, backend=self.backend,
                                   progress=self._on_progress, cancel=self._cancel.is_set,
                                   workers=self.workers)
            took = time.perf_counter() - t0
            self.progress.value = 1.0
            self.progress.bar_style = "success"
            self.cache.shown(result, lambda: self._show_result(spec, result, how))
            where = {"cache": "from the cache", "shared": "computed by another session",
                     "computed": "computed"}[how]
            final = (f"done: {spec.label()} ({where}, {took:.1f} s)", "mps-status mps-done")
            notes = []
            if result.meta.get("warnings"):
                notes.append("Note from the engine: " + "\n".join(result.meta["warnings"]))
            failed = ens.failures_text(ens.stats_of(result))
            if failed:
                notes.append(failed + ("\nNot stored in the cache (a worker process died): "
                                       "run it again to complete it."
                                       if result.meta.get("status") == "incomplete" else ""))
            if notes:
                self._show_message("\n".join(notes), "info")
        except Cancelled as e:
            self.progress.bar_style = "warning"
            final = (f"cancelled: {spec.label()}", "mps-status mps-cancelled")
            self._show_message(f"Run cancelled ({e}). Nothing was stored.", "info")
        except SimulationUnstable as e:
            self.last_error = e
            self.progress.bar_style = "danger"
            final = (f"unstable: {spec.label()}", "mps-status mps-failed")
            self._show_message(f"The run went unstable and was stopped:\n{e}\n"
                               "The particles recorded up to then are shown; the hydrograph "
                               "and the overlay keep the last good run.")
            if e.result is not None and len(e.result.snapshots.get("t", [])):
                self._show_frames(e.result)
        except ValueError as e:
            self.last_error = e
            self.progress.bar_style = "danger"
            self.progress.value = 0.0
            final = ("not run: invalid input", "mps-status mps-failed")
            self._show_message(f"Invalid input: {e}")
        except Exception as e:     # never let a run take the page down
            self.last_error = e
            self.progress.bar_style = "danger"
            self._show_message(f"The run failed: {type(e).__name__}: {e}")
            traceback.print_exc()
        finally:
            self.run_button.disabled = False
            self.cancel_button.disabled = True
            try:
                self._update_estimate()
            except Exception:
                traceback.print_exc()
            # last: the status says the run is over only when the page is ready again
            self._set_status(*final)

    # --- views -------------------------------------------------------------------------
    def _show_result(self, spec, result, how):
        with self._lock:
            self.current = (spec, result, how)
            self.runs = [(s, r) for s, r in self.runs if s != spec]
            self.runs.append((spec, _light(result)))
            self.runs = self.runs[-MAX_OVERLAY:]
            self.readout_html.value = _readout_html(ens.stats_of(result)) + _answer_html(spec, result)
            self.pond_effect_html.value = self._pond_effect(spec, result)
            self._draw_hydrographs()
            self._show_frames(result)

    def counterpart(self, spec: RunSpec):
        """The result of ``spec`` with the pond switched, if this page has it (overlay) or
        the cache does; else None."""
        other = replace(spec, pond=not spec.pond).normalized()
        for s, r in self.runs:
            if s == other:
                return r
        if self.cache is None:
            return None
        key, desc = _key_and_description(other, other.scene(), self.backend)
        return self.cache.get(key, desc)

    def _pond_effect(self, spec, result) -> str:
        """The pond effect's line once both pond states of the slope are known, else ''."""
        other = self.counterpart(spec)
        if other is None:
            return ""
        with_pond, without = (result, other) if spec.pond else (other, result)
        effect = ens.pond_effect_of(with_pond, without, seed=spec.seed)
        d = effect.get("difference") or {}
        return (f"<div class='mps-pond-effect' data-difference='{d.get('value')!r}' "
                f"data-lo90='{d.get('lo90')!r}' data-hi90='{d.get('hi90')!r}'>"
                f"{html.escape(ens.pond_effect_text(effect))} "
                f"(slope {spec.slope_deg:g}°)</div>")

    def _draw_hydrographs(self):
        if not self.runs:
            self.hydro_image.value = b""
            self.overlay_html.value = ""
            self.downloads.value = ""
            return
        png = hydrograph_png([(s.label(), r) for s, r in self.runs])
        self.hydro_image.value = png
        self.overlay_html.value = _overlay_html(self.runs)
        spec, result = self.runs[-1]
        csv = hydrograph_csv(result).encode()
        self.downloads.value = (
            data_link(csv, "text/csv", f"hydrograph_{spec.slug()}.csv",
                      "download hydrograph (CSV)", "mps-download-csv") +
            data_link(png, "image/png", f"hydrograph_{spec.slug()}.png",
                      "download figure (PNG)", "mps-download-png"))

    def _show_frames(self, result):
        with self._lock:
            self.renderer = FrameRenderer(result)
            n = self.renderer.n_frames
            self.play.playing = False
            self.frame.max = self.play.max = n - 1
            # the last frame first: where the water went
            self.frame.value = n - 1
            self.frame_image.value = self.renderer.png(n - 1)

    def _on_frame(self, change):
        try:
            with self._lock:
                if self.renderer is not None:
                    self.frame_image.value = self.renderer.png(change["new"])
        except Exception:
            traceback.print_exc()


def _readout_html(stats) -> str:
    """The readout of a run's ensemble statistics (`app.ensemble.stats_of`; one run is an
    ensemble of one): each peak and the ratio as mean ± sd, and how many runs.  The spans
    carry the mean (``data-value``) and the sd (``data-sd``)."""
    def span(key, d, fmt):
        return (f"<span class='mps-{key}' data-value='{d.get('mean')!r}' "
                f"data-sd='{d.get('sd')!r}'>{ens.value_text(d, fmt)}</span>")
    return ("<div class='mps-readout' style='font-size:1.1em'>"
            f"peak at x = 4.0 m: {span('peak-in', stats['peak_q_in'], '.3f')} m²/s "
            f"(t = {ens.value_text(stats['t_peak_in'], '.2f')} s) · "
            f"peak at x = 6.02 m: {span('peak-weir', stats['peak_q_weir'], '.3f')} m²/s "
            f"(t = {ens.value_text(stats['t_peak_weir'], '.2f')} s) · weir / inflow peak "
            f"<b>ratio {span('peak-ratio', stats['peak_ratio'], '.2f')}</b> "
            f"(<span class='mps-runs' data-count='{stats['count']}' "
            f"data-finished='{stats['finished']}'>{ens.count_text(stats)}</span>)</div>")


def _answer_html(spec, result) -> str:
    """The one statement of the answer (`mps.answer.sentence`) beside every readout; the
    class scene's own ensemble (class resolution, 10°, pond, default scheme and step) is its
    class result, any other run is shown beside the answer file's class row."""
    from mps import answer
    norm = spec.normalized()
    is_class = (norm.resolution == "class" and norm.slope_deg == 10.0 and norm.pond
                and norm.scheme == SCHEME_DEFAULT and norm.dt is None
                and norm.adaptive is None and norm.t_end == T_END)
    a = answer.load()
    text = answer.sentence(a, ens.stats_of(result) if is_class else None)
    return (f"<div class='mps-answer' data-class-run='{int(is_class)}' "
            f"style='font-size:0.95em;margin-top:0.3em'>{html.escape(text)}</div>")


def _overlay_html(runs) -> str:
    from matplotlib.colors import to_hex
    rows = []
    for i, (spec, res) in enumerate(runs):
        st = ens.stats_of(res)
        colour = to_hex(f"C{i % 10}")
        rows.append(f"<tr class='mps-overlay-row'><td style='color:{colour}'>&#9632; {i + 1}</td>"
                    f"<td>{html.escape(spec.label())}</td>"
                    f"<td>{ens.value_text(st['peak_q_in'], '.3f')}</td>"
                    f"<td>{ens.value_text(st['peak_q_weir'], '.3f')}</td>"
                    f"<td>{ens.value_text(st['peak_ratio'], '.2f')}</td>"
                    f"<td>{ens.count_text(st)}</td></tr>")
    return ("<table class='mps-overlay' style='border-collapse:collapse'>"
            "<tr><th>#</th><th>run</th><th>peak 4.0 m</th><th>peak 6.02 m</th>"
            "<th>ratio</th><th>runs</th></tr>" + "".join(rows) + "</table>")


def log_to_server(logger_name: str = "app") -> logging.Handler:
    """Send the warnings of ``logger_name`` (e.g. a cache entry moved aside) to the server's
    log, not into the page.

    In a kernel, ``sys.stderr`` and even file descriptor 2 are captured and shown in the
    page; ipykernel keeps a copy of the original stderr (the Voila server's, whose log the
    lecturer reads) as ``sys.stderr._original_stdstream_copy``, and its own log writes
    there.  Outside a kernel this is plain ``sys.stderr``.  Added once per process."""
    logger = logging.getLogger(logger_name)
    for h in logger.handlers:
        if getattr(h, "_mps_server_log", False):
            return h
    fd = getattr(sys.stderr, "_original_stdstream_copy", None)
    stream = open(os.dup(fd), "w", buffering=1) if isinstance(fd, int) else sys.stderr
    handler = logging.StreamHandler(stream)
    handler.setFormatter(logging.Formatter("[%(name)s] %(levelname)s | %(message)s"))
    handler._mps_server_log = True
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    logger.propagate = False
    return handler


def _env_count(name, default):
    """A whole number from the environment variable ``name`` (ValueError naming it)."""
    text = os.environ.get(name, "").strip()
    if not text:
        return default
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"{name}={text!r} must be a whole number") from None


def build(cache_folder=None, backend=None, t_end: float = T_END, runs: int | None = None,
          workers: int | None = None) -> Dashboard:
    """The dashboard (what app/dashboard.ipynb shows).

    ``runs``: runs per click of the class scene (default `CLASS_RUNS`, or
    ``$MPS_DASHBOARD_RUNS``); ``workers``: worker processes of an ensemble (default every
    core, or ``$MPS_DASHBOARD_WORKERS``)."""
    log_to_server()
    cache = ResultCache(cache_folder) if cache_folder is not None else ResultCache()
    runs = _env_count(RUNS_ENV, CLASS_RUNS) if runs is None else runs
    workers = _env_count(WORKERS_ENV, None) if workers is None else workers
    return Dashboard(cache=cache, backend=backend, t_end=t_end, runs=runs, workers=workers)
