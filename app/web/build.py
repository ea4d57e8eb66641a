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
   hydrographs).  Each run is cached in ``OUT/cache/`` (or ``--cache``) under a key of its
   parameters and a hash of the engine's source, written atomically, so rebuilding is
   quick and two builds may share a cache.
3. ``OUT/live.zip``: the engine's numpy path (the ``mps`` package without its numba and
   matplotlib modules) and the page's numpy helpers, for the live mode's web worker.
4. The page: index.html, main.py, page.py, pyscript.json, worker.mjs, style.css and
   site.json (the live mode's Pyodide URL and timeout, what was built).
"""
from __future__ import annotations

import argparse
import functools
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time
import warnings
import zipfile
from pathlib import Path

from . import RUNTIME, page

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
DEFAULT_OUT = HERE / "build"
DEFAULT_RUNTIME = HERE / "_runtime"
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
PAGE_FILES = ("index.html", "main.py", "page.py", "pyscript.json", "worker.mjs", "style.css")
PYODIDE_FILES = ("pyodide.mjs", "pyodide.asm.mjs", "pyodide.asm.wasm", "python_stdlib.zip",
                 "pyodide-lock.json")
#: engine parts the browser does not get: the numba fast path and matplotlib's plotting
LIVE_EXCLUDE = ("mps/fast", "mps/output/plotting.py")
#: the live mode gives up when the Pyodide distribution has not shown within this many
#: seconds that it has numpy (the issue: "says so within 10 s") ...
LIVE_TIMEOUT = 9.0
#: ... and when, numpy being there, Pyodide and numpy have not loaded within this many
LIVE_LOAD_TIMEOUT = 120.0


def log(msg):
    print(msg, flush=True)


# ---------------------------------------------------------------------------------------
# runtime
def runtime_dir_name(name: str, version: str) -> str:
    return name.replace("@", "").replace("/", "-") + "-" + version


def fetch_runtime(runtime_dir=DEFAULT_RUNTIME, runtime=None) -> dict:
    """``npm pack`` + untar each pinned package unless already there; {name: package dir}."""
    runtime = RUNTIME if runtime is None else runtime
    runtime_dir = Path(runtime_dir)
    runtime_dir.mkdir(parents=True, exist_ok=True)
    out = {}
    for name, version in runtime.items():
        target = runtime_dir / runtime_dir_name(name, version)
        pkg = target / "package"
        if (pkg / "package.json").exists():
            got = json.loads((pkg / "package.json").read_text()).get("version")
            if got != version:
                raise ValueError(f"{pkg} holds {name} {got}, not the pinned {version}; "
                                 f"delete {target}")
            out[name] = pkg
            continue
        npm = shutil.which("npm")
        if npm is None:
            raise ValueError("npm is not installed: the build fetches the page's runtime with "
                             "`npm pack` (install Node.js/npm)")
        log(f"fetching {name}@{version} (npm pack)")
        tmp = Path(tempfile.mkdtemp(prefix=".fetch-", dir=runtime_dir))
        try:
            proc = subprocess.run([npm, "pack", f"{name}@{version}", "--silent"], cwd=tmp,
                                  capture_output=True, text=True, timeout=300)
            tgz = sorted(tmp.glob("*.tgz"))
            if proc.returncode != 0 or not tgz:
                raise ValueError(f"npm pack {name}@{version} failed: "
                                 f"{proc.stderr.strip() or proc.stdout.strip()}")
            with tarfile.open(tgz[0]) as tf:
                _extract(tf, tmp / "x")
            try:
                os.replace(tmp / "x", target)
            except OSError:
                if not (pkg / "package.json").exists():  # a parallel build did not win
                    raise
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        out[name] = pkg
    return out


def _extract(tf, dest):
    if sys.version_info >= (3, 12) or hasattr(tarfile, "data_filter"):
        tf.extractall(dest, filter="data")
    else:  # pragma: no cover - Python < 3.11.4
        for m in tf.getmembers():
            if m.name.startswith("/") or ".." in Path(m.name).parts:
                raise ValueError(f"unsafe path in the npm tarball: {m.name}")
        tf.extractall(dest)


def copy_runtime(pkgs: dict, out: Path):
    """The runtime files the page loads: PyScript's dist (no source maps), Pyodide's core."""
    core = pkgs["@pyscript/core"] / "dist"
    dst = out / "pyscript"
    tmp = Path(tempfile.mkdtemp(prefix=".pyscript-", dir=out))
    shutil.copytree(core, tmp / "d", ignore=shutil.ignore_patterns("*.map"))
    if dst.exists():  # swap, so that a page being served never sees half a folder
        os.replace(dst, tmp / "old")
    os.replace(tmp / "d", dst)
    shutil.rmtree(tmp, ignore_errors=True)
    dst = out / "pyodide"
    dst.mkdir(parents=True, exist_ok=True)
    for f in PYODIDE_FILES:
        src = pkgs["pyodide"] / f
        if (dst / f).exists() and (dst / f).stat().st_size == src.stat().st_size and \
                (dst / f).stat().st_mtime >= src.stat().st_mtime:
            continue
        fd, part = tempfile.mkstemp(prefix=".tmp-", dir=dst)
        os.close(fd)
        shutil.copy2(src, part)
        os.replace(part, dst / f)


# ---------------------------------------------------------------------------------------
# explore bundle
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


def run_cache_path(cache: Path, slope, pond, t_end, frame_interval, backend, ehash) -> Path:
    spec = json.dumps(dict(slope=slope, pond=pond, t_end=t_end, frames=frame_interval,
                           backend=backend, engine=ehash), sort_keys=True)
    h = hashlib.sha256(spec.encode()).hexdigest()[:12]
    return cache / f"{page.run_key(slope, pond)}-{h}.run"


def bundle_scene(slope, pond):
    """The scene of the bundle's run at ``slope`` degrees with or without the pond: the
    class scene, `mps.scenes.weir.class_scene`, with its own step rule (the dashboard's
    default run is the same scene, tests/scenes/test_class_scene.py)."""
    from mps.scenes.weir import class_scene
    return class_scene(slope, pond)


def compute_run(slope, pond, t_end, frame_interval, backend, cache, ehash):
    """(info, blob, seconds, cached) of one class-scene run, from the cache when there."""
    path = run_cache_path(Path(cache), slope, pond, t_end, frame_interval, backend, ehash)
    if path.exists():
        try:
            header, blob = page.unpack(path.read_bytes())
            info = header["runs"][0]
            return info, blob[info["offset"]:info["offset"] + info["length"]], 0.0, True
        except (ValueError, KeyError, IndexError):
            pass  # a damaged cache file: compute again
    from mps.errors import SimulationUnstable
    from mps.driver.simulate import run
    from .bundle import encode_run, pack_runs
    scene = bundle_scene(slope, pond)
    t0 = time.perf_counter()
    with warnings.catch_warnings():  # the engine keeps them in result.meta["warnings"]
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            result = run(scene, t_end, backend=backend, snapshot_interval=frame_interval)
            status, message = "ok", ""
        except SimulationUnstable as e:
            result, status, message = e.result, "unstable", str(e)
    seconds = time.perf_counter() - t0
    info, blob = encode_run(result, scene, status=status, message=message)
    _atomic_write(path, pack_runs(scene, [(info, blob)]))
    return info, blob, seconds, False


def member_cache_path(cache: Path, spec, ehash: str) -> Path:
    """Where run ``spec.index`` >= 1 of a scene's ensemble is cached (its record, JSON)."""
    key = json.dumps(dict(spec=spec.to_dict(), engine=ehash), sort_keys=True)
    h = hashlib.sha256(key.encode()).hexdigest()[:12]
    return Path(cache) / f"{spec.tag}-m{spec.index}-{h}.json"


def bundle_member(spec, frame_interval, cache, ehash) -> dict:
    """One run of a scene's ensemble (in a worker process): run 0 is `compute_run` (the
    frames the page animates; its record carries them as ``frames``), the others are
    `mps.ensemble.member.run_member` records, each cached (`member_cache_path`)."""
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
    path = member_cache_path(cache, spec, ehash)
    try:
        rec = json.loads(path.read_text())
        if rec.get("index") == spec.index and rec.get("status") in ("ok", "unstable"):
            return dict(rec, cached=True, seconds=0.0)
    except (OSError, ValueError, AttributeError):
        pass  # not there, or damaged: run it
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        rec = run_member(spec)
    _atomic_write(path, json.dumps(rec).encode())
    return dict(rec, cached=False, seconds=time.perf_counter() - t0)


def _section(rec, x: float) -> list:
    secs = rec["hydrograph"]["sections"]
    return rec["hydrograph"]["q"][min(range(len(secs)), key=lambda k: abs(secs[k] - x))]


def scene_ensemble(records, *, seed: int, jitter: float) -> dict:
    """The bundle's ensemble block of one scene: `mps.ensemble.ensemble_stats` of its runs
    (K, seed, jitter, each peak's and the ratio's n/mean/sd/min/max/lo90/hi90, every run's
    peaks, the runs that did not finish) and ``band``: per section ('in' 4.0 m, 'weir'
    6.02 m) the mean, lowest and highest smoothed discharge over the finished runs."""
    from mps.ensemble import ensemble_stats
    plain = [{k: v for k, v in r.items() if k not in ("frames", "hydrograph", "worker")}
             for r in records]
    out = ensemble_stats(plain, seed=seed, jitter=jitter)
    ok = [r for r in records if r.get("status") == "ok" and r.get("hydrograph")]
    t = records[0]["hydrograph"]["t"]
    ok = [r for r in ok if len(r["hydrograph"]["t"]) == len(t)]
    if ok:
        band = {"t": list(t), "runs": len(ok)}
        for tag, x in (("in", 4.0), ("weir", 6.02)):
            cols = list(zip(*(_section(r, x) for r in ok)))
            band[tag] = {name: [round(f(c), BAND_DIGITS) for c in cols] for name, f in
                         (("mean", lambda c: sum(c) / len(c)), ("lo", min), ("hi", max))}
        out["band"] = band
    return out


def _atomic_write(path: Path, data: bytes):
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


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
    _atomic_write(out / "explore.bin", data)
    computed = [r for r in records if not r.get("cached")]
    return {"runs": len(runs), "ensemble": ensemble, "members": len(records),
            "computed": len(computed),
            "engine_seconds": round(sum(r.get("seconds", 0.0) for r in computed), 1),
            "seconds": round(time.perf_counter() - t0, 1), "bytes": len(data),
            "unstable": unstable,
            "members_not_finished": [f"{r.get('tag')} run {r.get('index')}"
                                     for r in records if r.get("status") != "ok"]}


# ---------------------------------------------------------------------------------------
# live-mode code and page files
def write_live_zip(out: Path):
    """``out/live.zip``: mps (numpy path) + app/web/{__init__,page,bundle,live}.py."""
    buf = out / "live.zip"
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", dir=out)
    os.close(fd)
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for f in sorted((ROOT / "mps").rglob("*.py")):
            rel = f.relative_to(ROOT).as_posix()
            if any(rel == x or rel.startswith(x + "/") for x in LIVE_EXCLUDE) or needs_native(f):
                continue
            z.write(f, str(f.relative_to(ROOT)))
        z.writestr("app/__init__.py", "")
        for name in ("__init__.py", "page.py", "bundle.py", "live.py"):
            z.write(HERE / name, f"app/web/{name}")
    os.chmod(tmp, 0o644)
    os.replace(tmp, buf)
    return buf


def needs_native(path: Path) -> bool:
    """True when a module imports numba or matplotlib at its top level (the browser has
    neither); the numpy path never imports such a module."""
    import ast
    try:
        tree = ast.parse(path.read_text(encoding="utf-8"))
    except (SyntaxError, UnicodeDecodeError):
        return True
    for node in tree.body:
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        if any(n.split(".")[0] in ("numba", "matplotlib") for n in names):
            return True
    return False


def resolve_pyodide_url(value, out: Path) -> str:
    """The live mode's Pyodide: None -> the page's own runtime (no numpy: the notice);
    an http(s) URL as given; a local folder holding a full distribution is linked as
    ``out/pyodide-full/``."""
    if value is None:
        return "./pyodide/"
    if value.startswith(("http://", "https://")) or value.startswith("./"):
        return value if value.endswith("/") else value + "/"
    src = Path(value).expanduser()
    if not (src / "pyodide.mjs").exists() or not (src / "pyodide-lock.json").exists():
        raise ValueError(f"--pyodide-url={value!r}: a local folder must hold a Pyodide "
                         f"distribution (pyodide.mjs, pyodide-lock.json and the wheels)")
    dst = out / "pyodide-full"
    if dst.is_symlink() or dst.is_file():
        dst.unlink()
    elif dst.exists():
        shutil.rmtree(dst)
    # a link, not a copy: a full distribution is hundreds of MB (copy with `cp -rL` to deploy)
    os.symlink(src.resolve(), dst, target_is_directory=True)
    return "./pyodide-full/"


def live_numpy(out: Path, pkgs: dict, pyodide_url, numpy_wheel, runtime_dir) -> dict:
    """The live mode's numpy (`app.web.wheel`): the pinned wheel beside the runtime,
    unless a full distribution (``--pyodide-url``) brings its own."""
    from . import wheel
    if pyodide_url is not None and numpy_wheel is None:
        return {"file": None, "why": "numpy comes from the --pyodide-url distribution"}
    return wheel.provide(out, pkgs["pyodide"] / "pyodide-lock.json",
                         Path(runtime_dir) / "wheels", numpy_wheel, log=log)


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
        _atomic_write(out / f, (HERE / f).read_bytes())
    site = {"pyodide_url": resolve_pyodide_url(pyodide_url, out), "numpy_wheel": numpy_entry,
            "live_timeout_s": live_timeout, "live_load_timeout_s": live_load_timeout,
            "runtime": RUNTIME,
            "bundle": {"file": "explore.bin", "bytes": summary["bytes"],
                       "runs": summary["runs"], "ensemble": ensemble,
                       "slopes": list(slopes), "t_end": t_end,
                       "frame_interval": frame_interval},
            "built": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
    _atomic_write(out / "site.json", json.dumps(site, indent=1).encode())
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
