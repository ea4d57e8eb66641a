"""``python -m app.web build``: runtime, explore bundle and page files into one folder.

1. The pinned runtime (`app.web.RUNTIME`) is fetched with ``npm pack NAME@VERSION`` into
   ``app/web/_runtime/`` (skipped when it is already there) and the files the page needs
   are copied to ``OUT/pyscript/`` and ``OUT/pyodide/``; the live mode's numpy wheel
   (`app.web.wheel`: pinned, fetched by pip, checked against the runtime's ABI) is put
   beside them in ``OUT/pyodide/`` (``--numpy-wheel none`` or pip failing: no live mode).
2. The explore bundle ``OUT/explore.bin``: the class scene
   (`mps.scenes.weir.class_scene`) for pond on/off x the slope grid, each an ensemble of
   ``--ensemble`` K runs (`mps.ensemble`: run 0 the scene itself, with its frames; runs
   1..K-1 with their initial fluid positions moved by 1e-6 l0), run by the engine (numba
   when installed) on ``--jobs`` worker processes.  Per scene the bundle stores run 0's
   frames and hydrographs and the ensemble's statistics (`scene_ensemble`: K, mean, sd,
   min, max, lo90, hi90 of each peak and the ratio, every run's peaks, the band of the
   hydrographs).  Each run is cached in ``OUT/cache/`` (or ``--cache``), the results cache
   of `app.cache` (the dashboard's: a key of its parameters and a hash of the engine's
   source, SHA-256 validated, written atomically), so rebuilding is quick and two builds
   may share a cache.
3. ``OUT/live.zip``: the engine's numpy path (the ``mps`` package without its numba and
   matplotlib modules) and the page's numpy helpers, for the live mode's web worker.
4. The page: index.html, main.py, page.py, canvas.py, pyscript.json, worker.mjs, style.css and
   site.json (the live mode's Pyodide URL and timeout, what was built).

One module a step: `app.web.runtime` (1), `app.web.explore` (2: the runs, kept in the
results cache of `app.cache`), `app.web.pagefiles` (3, 4); this one puts them together
(`build`) and is the command line's (`add_build_args`, `build_from_args`).  The steps'
public names stay importable from here.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from mps.output.atomic import write_atomic

from . import RUNTIME
from .explore import (BAND_DIGITS, ENSEMBLE, FRAME_INTERVAL, FULL_SLOPES, QUICK_ENSEMBLE,
                      QUICK_SLOPES, T_END, build_bundle, bundle_member, bundle_scene,
                      compute_run, engine_hash, member_record, parse_slopes, resolve_backend,
                      scene_ensemble)
from .pagefiles import (LIVE_EXCLUDE, PAGE_FILES, live_numpy, needs_native,
                        resolve_pyodide_url, write_live_zip)
from .runtime import (DEFAULT_RUNTIME, PYODIDE_FILES, copy_runtime, fetch_runtime, log,
                      runtime_dir_name)

HERE = Path(__file__).resolve().parent
DEFAULT_OUT = HERE / "build"
#: the live mode gives up when the Pyodide distribution has not shown within this many
#: seconds that it has numpy (the issue: "says so within 10 s") ...
LIVE_TIMEOUT = 9.0
#: ... and when, numpy being there, Pyodide and numpy have not loaded within this many
LIVE_LOAD_TIMEOUT = 120.0


def build(out=DEFAULT_OUT, slopes=FULL_SLOPES, t_end=T_END, frame_interval=FRAME_INTERVAL,
          backend="auto", cache=None, jobs=None, pyodide_url=None, runtime_dir=DEFAULT_RUNTIME,
          live_timeout=LIVE_TIMEOUT, live_load_timeout=LIVE_LOAD_TIMEOUT,
          ensemble=ENSEMBLE, numpy_wheel=None) -> dict:
    """Everything `python -m app.web build` does; returns the summary it writes to
    ``out/site.json``."""
    from mps.params import check_positive
    t_end = check_positive("t_end", t_end, 30.0)
    frame_interval = check_positive("frame_interval", frame_interval, 1.0)
    live_timeout = check_positive("live_timeout", live_timeout, 9.5)
    live_load_timeout = check_positive("live_load_timeout", live_load_timeout, 3600.0)
    if jobs is not None and (not isinstance(jobs, int) or jobs < 1):
        raise ValueError(f"jobs={jobs!r} must be a whole number >= 1")
    from mps.ensemble.member import check_count
    ensemble = check_count(ensemble, "ensemble")
    backend = resolve_backend(backend)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    pkgs = fetch_runtime(runtime_dir)
    copy_runtime(pkgs, out)
    log(f"runtime: {', '.join(f'{n}@{v}' for n, v in RUNTIME.items())}")
    numpy_entry = live_numpy(out, pkgs, pyodide_url, numpy_wheel, runtime_dir)
    log(f"explore bundle: {len(slopes)} slopes x pond on/off, {ensemble} runs each, t_end "
        f"{t_end:g} s")
    summary = build_bundle(out, slopes, t_end, frame_interval, backend, cache, jobs, ensemble)
    write_live_zip(out)
    for f in PAGE_FILES:
        write_atomic(out / f, (HERE / f).read_bytes(), mode=0o644)
    site = {"pyodide_url": resolve_pyodide_url(pyodide_url, out), "numpy_wheel": numpy_entry,
            "live_timeout_s": live_timeout, "live_load_timeout_s": live_load_timeout,
            "runtime": RUNTIME,
            "bundle": {"file": "explore.bin", "bytes": summary["bytes"],
                       "runs": summary["runs"], "ensemble": ensemble,
                       "slopes": list(slopes), "t_end": t_end,
                       "frame_interval": frame_interval},
            "built": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
    write_atomic(out / "site.json", json.dumps(site, indent=1).encode(), mode=0o644)
    summary["total_seconds"] = round(time.perf_counter() - t0, 1)
    summary["out"] = str(out)
    log(f"explore.bin: {summary['bytes'] / 1e6:.2f} MB, {summary['runs']} scenes x "
        f"{ensemble} runs ({summary['computed']} computed in {summary['engine_seconds']} s "
        f"of engine time); built {out} in {summary['total_seconds']} s")
    if summary["unstable"]:
        log(f"warning: unstable runs (kept up to the failure): {summary['unstable']}")
    if summary["members_not_finished"]:
        log("warning: ensemble runs that did not finish (left out of the statistics, "
            f"listed in the bundle): {summary['members_not_finished']}")
    return summary


def add_build_args(p: argparse.ArgumentParser):
    p.add_argument("--out", default=str(DEFAULT_OUT), help="output folder (default app/web/build)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true",
                   help=f"the CI grid: slopes {', '.join(f'{s:g}' for s in QUICK_SLOPES)}")
    g.add_argument("--slopes", default=None,
                   help="slope grid [degrees]: start:stop:step or a comma list (default 5:20:1)")
    p.add_argument("--t-end", type=float, default=T_END, help="simulated time per run [s]")
    p.add_argument("--frame-interval", type=float, default=FRAME_INTERVAL,
                   help="time between stored frames [s]")
    p.add_argument("--backend", default="auto", help="engine backend: auto, numba, numpy")
    p.add_argument("--cache", default=None, help="run cache folder (default OUT/cache)")
    p.add_argument("--jobs", type=int, default=None,
                   help="worker processes of the engine (default: every core)")
    p.add_argument("--ensemble", type=int, default=None, metavar="K",
                   help=f"runs per scene, an ensemble (default {ENSEMBLE}; with --quick "
                        f"{QUICK_ENSEMBLE})")
    p.add_argument("--pyodide-url", default=None,
                   help="a full Pyodide distribution for the live mode: an http(s) URL "
                        "(e.g. https://cdn.jsdelivr.net/pyodide/v314.0.8/full/) or a local "
                        "folder (linked into the build); default: the page's own runtime, "
                        "which has no numpy")
    p.add_argument("--numpy-wheel", default=None, metavar="FILE|none",
                   help="the live mode's numpy: default the pinned Pyodide wheel "
                        "(app/web/wheel.py), fetched by pip; FILE: that wheel; none: no "
                        "live mode (explore only)")
    p.add_argument("--live-timeout", type=float, default=LIVE_TIMEOUT,
                   help="seconds the live mode waits for the Pyodide distribution to show "
                        "it has numpy before it gives up (<= 9.5)")
    p.add_argument("--live-load-timeout", type=float, default=LIVE_LOAD_TIMEOUT,
                   help="seconds it then waits for Pyodide and numpy to load")
    p.add_argument("--runtime-dir", default=str(DEFAULT_RUNTIME), help=argparse.SUPPRESS)


def build_from_args(args) -> int:
    slopes = QUICK_SLOPES if args.quick else (
        parse_slopes(args.slopes) if args.slopes else FULL_SLOPES)
    from mps.cli.checks import check_web_build
    check_web_build(args)
    build(out=args.out, slopes=slopes, t_end=args.t_end, frame_interval=args.frame_interval,
          backend=args.backend, cache=args.cache, jobs=args.jobs, pyodide_url=args.pyodide_url,
          ensemble=args.ensemble if args.ensemble is not None else
          (QUICK_ENSEMBLE if args.quick else ENSEMBLE),
          runtime_dir=args.runtime_dir, live_timeout=args.live_timeout,
          numpy_wheel=args.numpy_wheel,
          live_load_timeout=args.live_load_timeout)
    return 0


__all__ = ["build", "add_build_args", "build_from_args", "DEFAULT_OUT", "LIVE_TIMEOUT",
           "LIVE_LOAD_TIMEOUT", "BAND_DIGITS", "ENSEMBLE", "FRAME_INTERVAL", "FULL_SLOPES",
           "QUICK_ENSEMBLE", "QUICK_SLOPES", "T_END", "build_bundle", "bundle_member",
           "bundle_scene", "compute_run", "engine_hash", "member_record", "parse_slopes",
           "resolve_backend", "scene_ensemble", "LIVE_EXCLUDE", "PAGE_FILES", "live_numpy",
           "needs_native", "resolve_pyodide_url", "write_live_zip", "DEFAULT_RUNTIME",
           "PYODIDE_FILES", "copy_runtime", "fetch_runtime", "log", "runtime_dir_name"]
