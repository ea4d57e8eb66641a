"""The explore bundle of the web page: the class scene's ensembles, run and cached.

`build_bundle` runs, for pond on/off x the slope grid, an ensemble of K runs of the class
scene (`mps.scenes.weir.class_scene` through `mps.run.class_spec`; `mps.ensemble`: run 0
the scene itself, with its frames; runs 1..K-1 with their initial fluid positions moved
by 1e-6 l0) on worker processes and writes ``OUT/explore.bin`` (`app.web.bundle`): per
scene run 0's frames and hydrographs and the ensemble's statistics (`scene_ensemble`).

Every run is kept in the results cache of `app.cache` (the dashboard's, with its SHA-256
validation): run 0 as a `Result` entry (`compute_run`), runs 1..K-1 as record entries
(`bundle_member`), both keyed by what fixes them and `engine_hash`, so rebuilding is quick,
two builds may share a folder, and an edited or damaged entry is moved aside and run again.
A run that goes unstable is encoded up to its failure, and not cached.
"""
from __future__ import annotations

import functools
import hashlib
import os
import time
import warnings
from pathlib import Path

from mps.output.atomic import write_atomic

from ..cache import ResultCache, describe, record_key, run_key
from . import page
from .runtime import log

HERE = Path(__file__).resolve().parent
#: the full grid: 5-20 degrees by 1 degree, pond on and off (32 runs)
FULL_SLOPES = tuple(float(s) for s in range(5, 21))
#: the CI grid (``--quick``): 2 slopes x pond on/off
QUICK_SLOPES = (8.0, 12.0)
#: runs per scene (an ensemble): the dashboard's class runs per click
#: (`app.dashboard.CLASS_RUNS`); the CI grid keeps 2, the fewest that give a spread
ENSEMBLE = 4
QUICK_ENSEMBLE = 2
#: digits the bundle keeps of the band's discharges [m^2/s]
BAND_DIGITS = 5
T_END = 3.0
FRAME_INTERVAL = 0.05


def parse_slopes(text: str) -> tuple:
    """'5:20:1' (start:stop:step, inclusive) or '8,12' -> sorted slopes [degrees]."""
    text = text.strip()
    try:
        if ":" in text:
            a, b, *c = (float(v) for v in text.split(":"))
            step = c[0] if c else 1.0
            if step <= 0 or b < a:
                raise ValueError
            n = int(round((b - a) / step))
            vals = [a + k * step for k in range(n + 1)]
        else:
            vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"--slopes={text!r} must be 'start:stop:step' or a comma list of "
                         f"degrees in [0, 45], e.g. 5:20:1 or 8,12") from None
    vals = sorted({round(v, 1) for v in vals})
    if not vals or any(not 0.0 <= v <= 45.0 for v in vals):
        raise ValueError(f"--slopes={text!r}: slopes must be in [0, 45] degrees")
    return tuple(vals)


def engine_hash() -> str:
    """Hash of the engine's source (`mps.output.provenance.engine_hash`), the encoder and
    the bundle format: a changed engine invalidates the cache."""
    from mps.output.provenance import engine_hash as engine_source_hash
    h = hashlib.sha256(f"format {page.FORMAT_VERSION} engine {engine_source_hash()}".encode())
    h.update((HERE / "bundle.py").read_bytes())
    return h.hexdigest()[:16]


def bundle_scene(slope, pond):
    """The scene of the bundle's run at ``slope`` degrees with or without the pond: the
    class scene, `mps.scenes.weir.class_scene`, with its own step rule (the dashboard's
    default run is the same scene, tests/scenes/test_class_scene.py)."""
    from mps.scenes.weir import class_scene
    return class_scene(slope, pond)


def compute_run(slope, pond, t_end, frame_interval, backend, cache, ehash):
    """(info, blob, seconds, cached) of one class-scene run (run 0 of a scene's ensemble,
    with its frames), from the results cache (`app.cache.ResultCache` in ``cache``) when
    there; ``ehash``: `engine_hash` (part of the key)."""
    from mps.errors import SimulationUnstable
    from mps.driver.simulate import run
    from .bundle import encode_run
    scene = bundle_scene(slope, pond)
    store = ResultCache(cache)
    key = run_key(scene, t_end, frame_interval, backend, view=ehash)
    desc = describe(scene, t_end, frame_interval, backend, view=ehash)
    hit = store.get(key, desc)
    if hit is not None:
        info, blob = encode_run(hit, scene, status="ok", message="")
        return info, blob, 0.0, True
    t0 = time.perf_counter()
    with warnings.catch_warnings():  # the engine keeps them in result.meta["warnings"]
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            result = run(scene, t_end, backend=backend, snapshot_interval=frame_interval)
            status, message = "ok", ""
        except SimulationUnstable as e:
            result, status, message = e.result, "unstable", str(e)
    seconds = time.perf_counter() - t0
    if status == "ok":
        store.put(key, result, desc)
    info, blob = encode_run(result, scene, status=status, message=message)
    return info, blob, seconds, False


def member_record(spec, ehash: str) -> tuple:
    """(key, description) of run ``spec.index`` >= 1 of a scene's ensemble in the results
    cache: its run spec and ``ehash``."""
    desc = dict(member=spec.to_dict(), engine=ehash)
    return record_key(desc), desc


def bundle_member(spec, frame_interval, cache, ehash) -> dict:
    """One run of a scene's ensemble (in a worker process): run 0 is `compute_run` (the
    frames the page animates; its record carries them as ``frames``), the others are
    `mps.ensemble.member.run_member` records, each cached (`member_record`)."""
    from mps.ensemble.member import PEAK_KEYS, run_member
    if spec.index == 0:
        slope, pond = spec.run.options_dict["slope_deg"], spec.run.options_dict["pond"]
        info, blob, seconds, cached = compute_run(slope, pond, spec.t_end, frame_interval,
                                                  spec.backend, cache, ehash)
        meta, ok = info["meta"], info["meta"]["status"] == "ok"
        h = info["hydro"]
        rec = dict(index=0, seed=spec.seed, jitter=spec.jitter, tag=spec.tag,
                   status=meta["status"], message=meta["message"],
                   **{k: info["peaks"][k] if ok else None for k in PEAK_KEYS},
                   hydrograph=dict(t=h["t"], sections=[h["x_in"], h["x_weir"]],
                                   q=[h["q_in"], h["q_weir"]]))
        return dict(rec, frames=(info, blob), seconds=seconds, cached=cached)
    store = ResultCache(cache)
    key, desc = member_record(spec, ehash)
    rec = store.get_record(key, desc)
    if rec is not None and rec.get("index") == spec.index:
        return dict(rec, cached=True, seconds=0.0)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        rec = run_member(spec)
    store.put_record(key, rec, desc)
    return dict(rec, cached=False, seconds=time.perf_counter() - t0)


def _section(rec, x: float) -> list:
    secs = rec["hydrograph"]["sections"]
    return rec["hydrograph"]["q"][min(range(len(secs)), key=lambda k: abs(secs[k] - x))]


def scene_ensemble(records, *, seed: int, jitter: float) -> dict:
    """The bundle's ensemble block of one scene: `mps.ensemble.ensemble_stats` of its runs
    (K, seed, jitter, each peak's and the ratio's n/mean/sd/min/max/lo90/hi90, every run's
    peaks, the runs that did not finish) and ``band``: per section ('in' and 'weir',
    `mps.scenes.weir.SECTIONS`) the mean, lowest and highest smoothed discharge over the
    finished runs."""
    from mps.ensemble import ensemble_stats
    from mps.scenes.weir import SECTIONS
    plain = [{k: v for k, v in r.items() if k not in ("frames", "hydrograph", "worker")}
             for r in records]
    out = ensemble_stats(plain, seed=seed, jitter=jitter)
    ok = [r for r in records if r.get("status") == "ok" and r.get("hydrograph")]
    t = records[0]["hydrograph"]["t"]
    ok = [r for r in ok if len(r["hydrograph"]["t"]) == len(t)]
    if ok:
        band = {"t": list(t), "runs": len(ok)}
        for tag, x in zip(("in", "weir"), SECTIONS):
            cols = list(zip(*(_section(r, x) for r in ok)))
            band[tag] = {name: [round(f(c), BAND_DIGITS) for c in cols] for name, f in
                         (("mean", lambda c: sum(c) / len(c)), ("lo", min), ("hi", max))}
        out["band"] = band
    return out


def resolve_backend(backend: str) -> str:
    """'auto' -> 'numba' when it is installed, else 'numpy'; others as given."""
    if backend == "auto":
        from mps.driver.simulate import numba_available
        return "numba" if numba_available() else "numpy"
    if backend not in ("numba", "numpy"):
        raise ValueError(f"backend={backend!r} must be auto, numba or numpy")
    return backend


def build_bundle(out: Path, slopes, t_end=T_END, frame_interval=FRAME_INTERVAL,
                 backend="auto", cache=None, jobs=None, ensemble=ENSEMBLE, seed=0) -> dict:
    """Compute (or reuse) every run of every scene's ensemble of ``ensemble`` runs on
    ``jobs`` worker processes (default: every core) and write ``out/explore.bin``;
    returns a summary."""
    from mps.ensemble import execute
    from mps.ensemble.member import JITTER, check_count, member_specs
    from mps.run import class_spec
    from .answer import bundle_answer
    from .bundle import pack_runs
    ensemble = check_count(ensemble, "ensemble")
    backend = resolve_backend(backend)
    cache = Path(cache) if cache else out / "cache"
    ehash = engine_hash()
    scenes = [(s, pond) for pond in (True, False) for s in slopes]
    specs = [m for s, pond in scenes for m in member_specs(
        class_spec(s, pond, count=ensemble, t_end=t_end, seed=seed, jitter=JITTER,
                   backend=backend), tag=page.run_key(s, pond))]
    t0 = time.perf_counter()
    landed = []

    def report(spec, rec):
        landed.append(spec)
        took = "cached" if rec.get("cached") else f"{rec.get('seconds', 0.0):.1f} s"
        first = (str(rec.get("message") or "").splitlines() or [""])[0]
        log(f"  [{len(landed)}/{len(specs)}] {spec.tag} run {spec.index}: {took}, peak "
            f"ratio {page.fmt(rec.get('peak_ratio'))}"
            + ("" if rec.get("status") == "ok" else f"; {rec.get('status')}: {first}"))

    records = execute(specs, workers=jobs or os.cpu_count() or 1, backend=backend,
                      on_result=report, fn=functools.partial(
                          bundle_member, frame_interval=frame_interval, cache=str(cache),
                          ehash=ehash))
    runs, unstable = [], []
    for k, (s, pond) in enumerate(scenes):
        recs = records[k * ensemble:(k + 1) * ensemble]
        if "frames" not in recs[0]:
            raise ValueError(f"the bundle's run {page.run_key(s, pond)} failed: "
                             f"{recs[0].get('message')}")
        info, blob = recs[0]["frames"]
        info = dict(info, ensemble=scene_ensemble(recs, seed=seed, jitter=JITTER))
        runs.append((info, blob))
        if info["meta"]["status"] != "ok":
            unstable.append(info["key"])
    data = pack_runs(bundle_scene(slopes[0], True), runs, grid={
        "slopes": list(slopes), "ponds": [True, False], "t_end": t_end,
        "frame_interval": frame_interval, "ensemble": ensemble}, answer=bundle_answer(runs))
    write_atomic(out / "explore.bin", data, mode=0o644)
    computed = [r for r in records if not r.get("cached")]
    return {"runs": len(runs), "ensemble": ensemble, "members": len(records),
            "computed": len(computed),
            "engine_seconds": round(sum(r.get("seconds", 0.0) for r in computed), 1),
            "seconds": round(time.perf_counter() - t0, 1), "bytes": len(data),
            "unstable": unstable,
            "members_not_finished": [f"{r.get('tag')} run {r.get('index')}"
                                     for r in records if r.get("status") != "ok"]}
