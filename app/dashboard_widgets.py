"""The dashboard's page: the widgets and what they do (`Dashboard`).

The controls make an `app.dashboard_run.RunSpec`; Run starts it in a background thread
(`app.dashboard_run.run_spec`), so the page stays responsive and Cancel works; the result
is drawn by `app.dashboard_figures`.  Every scene a page asks for is built once and kept
(`Dashboard.scene_of`): the estimate, the run, its members and the pond counterpart's
cache lookup share it.
"""
from __future__ import annotations

import html
import threading
import time
import traceback
import warnings
from dataclasses import replace


from mps.ensemble.member import check_count, check_workers
from mps.errors import Cancelled, SimulationUnstable
from mps.params import SCHEMES

from . import dashboard_figures as figures
from . import ensemble as ens
from .cache import ResultCache
from .dashboard_run import (CLASS_RUNS, DT_CHOICES, DT_SCENE, RESOLUTIONS, RUN_CHOICES,
                            SCHEME_DEFAULT,
                            SLOPE_MAX, SLOPE_MIN, SLOPE_STEP, T_END, RunSpec, default_adaptive,
                            default_backend, default_dt, estimate, key_and_description,
                            progress_text, run_spec)

#: at most this many runs in the overlay (the oldest leaves first)
MAX_OVERLAY = 6
#: scenes a page keeps built (`Dashboard.scene_of`; a class scene is about 40 kB)
SCENES_KEPT = 8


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
        self._scenes = {}              # the scenes built so far (`scene_of`)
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
            spec = self.spec()
            e = estimate(spec, self.cache, self.backend, self.workers, self.scene_of(spec))
            cls = "mps-estimate mps-cached" if e["cached"] else "mps-estimate"
            self.estimate_html.value = f"<span class='{cls}'>{html.escape(e['text'])}</span>"
        except ValueError as err:
            self.estimate_html.value = (f"<span class='mps-estimate mps-error' "
                                        f"style='color:#b00'>{html.escape(str(err))}</span>")

    def scene_of(self, spec: RunSpec):
        """``spec.scene()``, built once per page: the estimate, the run, its members (which
        perturb copies) and the pond counterpart's cache lookup share it.  The scene does
        not depend on t_end or the ensemble; the last `SCENES_KEPT` are kept."""
        key = replace(spec.normalized(), t_end=T_END, ensemble=1, seed=0)
        with self._lock:
            scene = self._scenes.pop(key, None)
        if scene is None:
            scene = spec.scene()
        with self._lock:
            self._scenes[key] = scene                 # the newest last
            while len(self._scenes) > SCENES_KEPT:
                self._scenes.pop(next(iter(self._scenes)))
        return scene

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
                [(self.current[0], figures.light(self.current[1]))]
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
        frac, text = progress_text(self._active, t, t_end, step, wall, self.workers)
        self.progress.value = frac
        self._set_status(text, "mps-status mps-running")

    def _work(self, spec: RunSpec):
        t0 = time.perf_counter()
        final = ("failed", "mps-status mps-failed")
        try:
            spec = spec.normalized()
            self._active = spec
            result, how = run_spec(spec, self.cache, backend=self.backend,
                                   progress=self._on_progress, cancel=self._cancel.is_set,
                                   workers=self.workers, scene=self.scene_of(spec))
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
            self.runs.append((spec, figures.light(result)))
            self.runs = self.runs[-MAX_OVERLAY:]
            self.readout_html.value = figures.readout_html(ens.stats_of(result)) + figures.answer_html(spec, result)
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
        key, desc = key_and_description(other, self.scene_of(other), self.backend)
        return self.cache.get(key, desc)

    def _pond_effect(self, spec, result) -> str:
        """The pond effect's line once both pond states of the slope are known, else ''."""
        other = self.counterpart(spec)
        if other is None:
            return ""
        with_pond, without = (result, other) if spec.pond else (other, result)
        return figures.pond_effect_html(ens.pond_effect_of(with_pond, without, seed=spec.seed),
                                        spec.slope_deg)

    def _draw_hydrographs(self):
        if not self.runs:
            self.hydro_image.value = b""
            self.overlay_html.value = ""
            self.downloads.value = ""
            return
        png = figures.hydrograph_png([(s.label(), r) for s, r in self.runs])
        self.hydro_image.value = png
        self.overlay_html.value = figures.overlay_html(self.runs)
        spec, result = self.runs[-1]
        csv = figures.hydrograph_csv(result).encode()
        self.downloads.value = (
            figures.data_link(csv, "text/csv", f"hydrograph_{spec.slug()}.csv",
                      "download hydrograph (CSV)", "mps-download-csv") +
            figures.data_link(png, "image/png", f"hydrograph_{spec.slug()}.png",
                      "download figure (PNG)", "mps-download-png"))

    def _show_frames(self, result):
        with self._lock:
            self.renderer = figures.FrameRenderer(result)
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

