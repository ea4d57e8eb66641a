"""Fill the dashboard's results cache for a lecture: ``python -m app.precompute``.

The default grid is pond on/off x slopes 5, 10, 15, 20 degrees at the class scene, each an
ensemble of the dashboard's runs per click (`app.dashboard.CLASS_RUNS` = 4 for the class
scene, on every core: 8 ensembles, 32 runs of a few seconds each).  When both pond states
of a slope are there, the pond's effect on the weir peak is printed with its 90% interval.
Every flag narrows or widens the grid::

    python -m app.precompute                                  # the default grid
    python -m app.precompute --ensemble 8 --workers 2         # 8 runs per ensemble
    python -m app.precompute --slopes 10 15 --pond on         # 2 ensembles
    python -m app.precompute --slope-range 5 20 2.5 --resolution class fine
    python -m app.precompute --dry-run                        # list, run nothing
    python -m app.precompute --cache-dir /srv/mps-cache       # else $MPS_CACHE_DIR or app/cache

Runs already in the cache are skipped (the cache key covers every parameter and the engine
source, so a changed engine is recomputed).  Set NUMBA_NUM_THREADS as you like; results do
not depend on it.
"""
from __future__ import annotations

import argparse
import itertools
import math
import sys
import time
from dataclasses import replace

from . import ensemble as ens
from .cache import ResultCache
from .dashboard import (CLASS_RUNS, DT_DEFAULT, RESOLUTIONS, SCHEME_DEFAULT, SLOPE_MAX,
                        SLOPE_MIN, T_END, RunSpec, default_backend, estimate, run_spec)
from mps.params import SCHEMES


def _slopes(args):
    if args.slope_range is not None:
        lo, hi, step = args.slope_range
        if step <= 0:
            raise ValueError(f"--slope-range step={step:g} must be > 0")
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise ValueError(f"--slope-range {lo:g} {hi:g} {step:g}: START {lo:g} must be "
                             f"at most STOP {hi:g} (the range is START STOP STEP, in "
                             f"[{SLOPE_MIN:g}, {SLOPE_MAX:g}] degrees)")
        n = int(round((hi - lo) / step))
        values = [lo + k * step for k in range(n + 1) if lo + k * step <= hi + 1e-9]
    else:
        values = args.slopes
    for s in values:
        if not (SLOPE_MIN <= s <= SLOPE_MAX):
            raise ValueError(f"slope {s:g} is outside the dashboard's slider; slopes must be "
                             f"in [{SLOPE_MIN:g}, {SLOPE_MAX:g}] degrees")
    return [round(float(s), 6) for s in values]


def runs_of(args, resolution: str) -> int:
    """Runs per ensemble: ``--ensemble``, else the dashboard's default for the resolution
    (`CLASS_RUNS` for the class scene, 1 for the finer ones)."""
    k = getattr(args, "ensemble", None)
    return k if k is not None else (CLASS_RUNS if resolution == "class" else 1)


def grid(args):
    ponds = {"on": [True], "off": [False], "both": [True, False]}[args.pond]
    scheme = getattr(args, "scheme", None) or SCHEME_DEFAULT
    return [RunSpec(resolution=r, slope_deg=s, pond=p, dt=args.dt, t_end=args.t_end,
                    scheme=scheme, ensemble=runs_of(args, r)).check()
            for r, s, p in itertools.product(args.resolution, _slopes(args), ponds)]


def check_args(args) -> list:
    """Every flag of the command before any work (ValueError naming the flag): the grid's
    specs, ``--workers``, ``--cache-dir`` (a folder or a name that can become one)."""
    specs = grid(args)
    if not specs:
        raise ValueError("the grid is empty: give --slopes or a --slope-range with at "
                         "least one slope")
    if args.workers is not None:
        from mps.ensemble.member import check_workers
        check_workers(args.workers, "--workers")
    if args.cache_dir is not None:
        from mps.cli.checks import check_out_folder
        check_out_folder(args.cache_dir, "--cache-dir")
    return specs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m app.precompute", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--slopes", type=float, nargs="+", default=[5.0, 10.0, 15.0, 20.0],
                    metavar="DEG", help="bed slopes [degrees] (default: 5 10 15 20)")
    ap.add_argument("--slope-range", type=float, nargs=3, default=None,
                    metavar=("FROM", "TO", "STEP"), help="slopes FROM..TO every STEP")
    ap.add_argument("--pond", choices=("on", "off", "both"), default="both")
    ap.add_argument("--resolution", nargs="+", choices=list(RESOLUTIONS), default=["class"])
    ap.add_argument("--dt", type=float, default=DT_DEFAULT,
                    help="time step [s] (default: the scene's own step rule, as the "
                         "dashboard's default run)")
    ap.add_argument("--t-end", type=float, default=T_END, dest="t_end",
                    help=f"simulated time [s] (the dashboard uses {T_END:g})")
    ap.add_argument("--ensemble", type=int, default=None, metavar="K",
                    help=f"runs per ensemble, 1-1024 (default: the dashboard's, "
                         f"{CLASS_RUNS} for the class scene, 1 for the finer ones)")
    ap.add_argument("--workers", type=int, default=None, metavar="N",
                    help="worker processes of an ensemble (default: every core)")
    ap.add_argument("--scheme", choices=list(SCHEMES), default=SCHEME_DEFAULT,
                    help="pressure scheme (mps.params.SCHEMES; default: textbook)")
    ap.add_argument("--cache-dir", default=None, help="cache folder")
    ap.add_argument("--backend", default=None, help="numba (default if installed) or numpy")
    ap.add_argument("--dry-run", action="store_true", help="list the runs, compute nothing")
    args = ap.parse_args(argv)
    try:
        specs = check_args(args)
    except ValueError as e:
        ap.error(str(e))
    cache = ResultCache(args.cache_dir)
    backend = args.backend or default_backend()
    print(f"cache: {cache.folder}  backend: {backend}  runs: {len(specs)}")
    todo, total_est = [], 0.0
    for spec in specs:
        try:
            e = estimate(spec, cache, backend, args.workers)
        except ValueError as err:
            print(f"  {spec.label():40s} invalid: {err}")
            continue
        state = "cached" if e["cached"] else f"~{e['seconds']:.0f} s"
        print(f"  {spec.label():40s} {e['particles']:6d} particles  {state}")
        if not e["cached"]:
            todo.append(spec)
            total_est += e["seconds"]
    if args.dry_run or not todo:
        print(f"{len(todo)} to compute (about {total_est:.0f} s)" if todo else
              "nothing to compute")
        return 0
    print(f"computing {len(todo)} runs, about {total_est:.0f} s")
    failed, done = 0, {}
    for k, spec in enumerate(todo, 1):
        t0 = time.perf_counter()
        try:
            result, how = run_spec(spec, cache, backend=backend, workers=args.workers)
        except Exception as e:          # report and go on with the rest of the grid
            failed += 1
            print(f"[{k}/{len(todo)}] {spec.label()}: FAILED {type(e).__name__}: {e}")
            continue
        st = ens.stats_of(result)
        print(f"[{k}/{len(todo)}] {spec.label()}: {how} in {time.perf_counter() - t0:.1f} s;"
              f" peaks {ens.value_text(st['peak_q_in'], '.3f')} / "
              f"{ens.value_text(st['peak_q_weir'], '.3f')} m^2/s, {ens.ratio_text(st)}")
        bad = ens.failures_text(st)
        if bad:
            print("  " + bad.replace("\n", "\n  "))
        done[spec] = result
        other = replace(spec, pond=not spec.pond)
        if other in done:
            pond, dry = (result, done[other]) if spec.pond else (done[other], result)
            print(f"  slope {spec.slope_deg:g}°: "
                  f"{ens.pond_effect_text(ens.pond_effect_of(pond, dry, seed=spec.seed))}")
        sys.stdout.flush()
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
