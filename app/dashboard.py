"""The class dashboard: the surge over a weir, with the pond and the slope as switches.

`app/dashboard.ipynb` (the Voila entry) only calls `build()`; everything else is in three
modules, each with one job, so it can be tested without a browser (tests/app/)::

    app.dashboard_run       what the controls ask for (RunSpec) as the engine's run spec;
                            run_spec (run or answer from the cache), estimate
    app.dashboard_figures   hydrographs (PNG, CSV), frames, readouts, download links
    app.dashboard_widgets   Dashboard: the widgets and the background run

This module builds the page (`build`) and re-exports the three modules' public names, so
``app.dashboard.X`` keeps working::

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

import logging
import os
import sys

from mps.params import SCHEMES

from .cache import ResultCache
from .dashboard_figures import (SECTIONS, FrameRenderer, answer_html, data_link,
                                draw_hydrographs, hydrograph_csv, hydrograph_png, light,
                                overlay_html, plot_ensemble, pond_effect_html, readout,
                                readout_html)
from .dashboard_run import (CLASS_RUNS, DT_CHOICES, DT_DEFAULT, DT_SCENE, RESOLUTIONS,
                            RUN_CHOICES, SCHEME_DEFAULT, SLOPE_MAX, SLOPE_MIN, SLOPE_STEP,
                            SNAPSHOT_INTERVAL, SURGE_SPEED, T_END, Resolution, RunSpec,
                            default_adaptive, default_backend, default_dt, duration_text,
                            estimate, key_and_description, progress_text, run_spec,
                            workers_for)
from .dashboard_widgets import MAX_OVERLAY, Dashboard

#: environment variables `build` reads (``python -m app.serve --runs K --workers N``
#: sets them for every kernel)
RUNS_ENV, WORKERS_ENV = "MPS_DASHBOARD_RUNS", "MPS_DASHBOARD_WORKERS"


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


__all__ = ["build", "log_to_server", "RUNS_ENV", "WORKERS_ENV", "Dashboard", "MAX_OVERLAY",
           "SCHEMES",
           "CLASS_RUNS", "DT_CHOICES", "DT_DEFAULT", "DT_SCENE", "RESOLUTIONS", "RUN_CHOICES",
           "SCHEME_DEFAULT", "SLOPE_MAX", "SLOPE_MIN", "SLOPE_STEP", "SNAPSHOT_INTERVAL",
           "SURGE_SPEED", "T_END", "Resolution", "RunSpec", "default_adaptive",
           "default_backend", "default_dt", "duration_text", "estimate",
           "key_and_description", "progress_text", "run_spec", "workers_for", "SECTIONS", "FrameRenderer",
           "answer_html", "data_link", "draw_hydrographs", "hydrograph_csv",
           "hydrograph_png", "light", "overlay_html", "plot_ensemble", "pond_effect_html", "readout",
           "readout_html"]
