"""The peer in the benchmark: SPlisHSPlasH's DFSPH (Bender & Koschier 2015, the implicit
SPH a researcher would ``pip install pysplishsplash``) on the same Martin & Moyce column,
interleaved with this engine (``python -m mps bench --peers``).

- The scene: `write_scene` writes the 2D scene file (the box of the tank as an OBJ mesh
  of its own, since the wheel ships no scene data): the same column a x 2a against the
  left wall of a tank 6a long, fluid particle diameter = this engine's l0 (a/20: 800 fluid
  particles), water's density and viscosity, gravity 9.81.
- The peer runs in its own virtual environment (``OUT/peer-venv``, made with
  ``python -m venv`` and pip on first use, never a dependency of the project) and in its
  own interpreter (`benchmarks.peer_run`), so a crash of the peer cannot take the
  benchmark down; when it cannot run, the row says "peer unavailable" and why.
  pysplishsplash 2.19.0's bundled GL library clashes with the system's: importing it
  segfaults unless the system's ``libGLdispatch.so.0`` is preloaded (`gl_preload`).
- One front definition for both: the peer's particle positions go through this engine's
  own gauge (`mps.driver.gauges.FrontGauge`: the foremost fluid particle centre + l0/2
  from the wall's face) and `mps.validation.front_errors` (Table 2, aligned and raw).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from benchmarks.cases import front_measures

PEER = "SPlisHSPlasH DFSPH"
PEER_PACKAGE = "pysplishsplash==2.19.0"
PEER_MODULE = "pysplishsplash"
#: simulated time of the Martin & Moyce rows [s]: T = t sqrt(2g/a) = 3.7, all of Table 2
PEER_T_END = 0.2
#: the column width of the peer's scene [m]: Froude-similar to Martin & Moyce's a (lengths
#: x s, times and velocities x sqrt(s), s = PEER_A / MM_A, kinematic viscosity x s^1.5 so the
#: Reynolds number is kept too); at the experiment's own a = 57 mm (particle radius 1.4 mm)
#: the peer's volume-map boundary does not hold the water (the rows near the walls are
#: thrown off in the first steps, the column swells and runs through the walls), at a = 1 m
#: (radius 25 mm, the size of SPlisHSPlasH's own 2D dam break) it does.  Z = x/a and
#: T = t sqrt(2g/a) are the same in both; times are scaled back before any measure.
PEER_A = 1.0
#: hang guard of one peer run [s] (a run is ~5-40 s on this machine)
PEER_TIMEOUT = 1800


# ----------------------------------------------------------------------------------------
# the scene
def box_obj(path):
    """A unit cube [-0.5, 0.5]^3 as a triangle mesh (OBJ), outward normals."""
    v = [(x, y, z) for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)]
    # vertex k: x = k//4, y = (k//2)%2, z = k%2 (1-based in OBJ)
    quads = [(1, 2, 4, 3), (5, 7, 8, 6), (1, 5, 6, 2), (3, 4, 8, 7), (1, 3, 7, 5),
             (2, 6, 8, 4)]
    lines = [f"v {x} {y} {z}" for x, y, z in v]
    for a, b, c, d in quads:
        lines += [f"f {a} {b} {c}", f"f {a} {c} {d}"]
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
    return str(path)


def scene_dict(a, ratio=20, t_end=PEER_T_END, obj="box.obj", nu=1e-6):
    """The peer's 2D Martin & Moyce scene: column a x 2a (particle centres at (i + 1/2) l0
    from the wall and the bed, as this engine's; SPlisHSPlasH fills a block with centres
    from start + l0 to end - l0, so the block reaches l0/2 beyond the column), tank [0, 6a] x [0, 3a], particle radius l0/2 with l0 = a/ratio.

    DFSPH with the CFL step (cflMethod 1, factor 1, at most 5 ms), SPlisHSPlasH's
    defaults for the solver tolerances (density error 0.01 %, divergence 0.1 %) and the
    volume-map boundary (Bender et al. 2019); water: 1000 kg/m^3, nu = 1e-6 m^2/s.

    The box mesh lies l0 outside the tank's faces: the first particle centres are then 1.5 l0
    (3 particle radii) from the mesh, as in SPlisHSPlasH's own 2D dam break scene
    (fluid block start = wall + r, first centre at start + 2r); with the mesh at the
    faces (centres r from it) the first step throws the wall rows off at ~0.3 m/s and the
    run blows up.  The wall's face, from which the front is measured, is x = 0: l0/2 from
    the first centres, as in this engine's scenes."""
    if ratio < 2:
        raise ValueError(f"ratio={ratio} is too small; a/l0 must be at least 2")
    l0 = a / ratio
    width, height = 6 * a, 3 * a
    return {
        "Configuration": {
            "particleRadius": 0.5 * l0, "sim2D": True, "density0": 1000,
            "gravitation": [0, -9.81, 0], "simulationMethod": 4,
            "boundaryHandlingMethod": 2, "timeStepSize": 1e-4, "cflMethod": 1,
            "cflFactor": 1.0, "cflMaxTimeStepSize": 0.005, "maxIterations": 100,
            "maxError": 0.01, "maxIterationsV": 100, "maxErrorV": 0.1,
            "enableDivergenceSolver": True, "stopAt": float(t_end),
            "enablePartioExport": False, "enableVTKExport": False,
            "enableStateExport": False},
        "Materials": [{"id": "Fluid", "viscosity": nu, "viscosityMethod": 1,
                       "colorMapType": 0}],
        "RigidBodies": [{
            "geometryFile": obj, "translation": [width / 2, height / 2, 0],
            "rotationAxis": [1, 0, 0], "rotationAngle": 0,
            "scale": [width + 2 * l0, height + 2 * l0, 10 * l0],
            "isDynamic": False, "isWall": True, "mapInvert": True, "mapThickness": 0.0,
            "mapResolution": [2 * int(ratio), int(ratio), 10]}],
        "FluidBlocks": [{"denseMode": 0, "start": [-0.5 * l0, -0.5 * l0, -0.5],
                         "end": [a + 0.5 * l0, 2 * a + 0.5 * l0, 0.5], "translation": [0, 0, 0],
                         "scale": [1, 1, 1]}],
    }


def froude_scale(a=PEER_A):
    """s = a / MM_A: the peer's lengths are the experiment's x s, its times x sqrt(s)."""
    from mps.scenes import MM_A
    return a / MM_A


def write_scene(folder, a=PEER_A, ratio=20, t_end=PEER_T_END):
    """Write ``box.obj`` and ``mm_scene.json`` into ``folder`` for a column ``a`` wide,
    Froude-similar to Martin & Moyce's (``t_end`` is the experiment's time [s], scaled by
    sqrt(s), and water's nu by s^1.5); returns the scene's path."""
    s = froude_scale(a)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    obj = box_obj(folder / "box.obj")
    path = folder / "mm_scene.json"
    path.write_text(json.dumps(scene_dict(a, ratio, t_end * s ** 0.5, obj=obj,
                                          nu=1e-6 * s ** 1.5), indent=1), encoding="utf-8")
    return str(path)


# ----------------------------------------------------------------------------------------
# one front definition for both
def front_series(x_max_list, l0, face_x=0.0):
    """The front [m] of each sample from the peer's foremost fluid particle centre, through
    this engine's own gauge (`mps.driver.gauges.FrontGauge`): centre + l0/2 - face_x.

    ``x_max_list``: per sample, the largest x of a fluid particle centre, or an array of
    the sample's fluid particle positions (N, 2)."""
    from mps.driver.gauges import FrontGauge
    from mps.physics.kinds import FLUID
    g = FrontGauge(face_x, l0)
    for x in x_max_list:
        pos = np.asarray(x, dtype=float)
        if pos.ndim == 0:
            pos = np.array([[float(pos), 0.0]])
        pos = np.ascontiguousarray(pos[:, :2])
        kind = np.full(len(pos), FLUID, dtype=np.int8)
        g.record(0.0, SimpleNamespace(pos=pos, kind=kind))
    return g.series()["front"]


# ----------------------------------------------------------------------------------------
# the peer's environment and run
def gl_preload():
    """The system's ``libGLdispatch.so.0`` (``ldconfig -p``), or None when absent."""
    try:
        out = subprocess.run(["ldconfig", "-p"], capture_output=True, text=True,
                             timeout=30).stdout
    except (OSError, subprocess.SubprocessError):
        out = ""
    for line in out.splitlines():
        if "libGLdispatch.so.0" in line and "=>" in line:
            return line.split("=>")[1].strip()
    for p in ("/lib/x86_64-linux-gnu/libGLdispatch.so.0",
              "/usr/lib/x86_64-linux-gnu/libGLdispatch.so.0"):
        if os.path.exists(p):
            return p
    return None


def peer_env(threads=1):
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    gl = gl_preload()
    if gl:
        env["LD_PRELOAD"] = gl
    return env


def venv_python(venv):
    return str(Path(venv) / "bin" / "python")


def ensure_peer(venv, install=True, package=PEER_PACKAGE, module=PEER_MODULE):
    """The peer's interpreter in ``venv`` with ``module`` importable: (python, None), or
    (None, reason).  Makes the venv and pip-installs ``package`` when ``install``."""
    py = venv_python(venv)
    if not os.path.exists(py):
        if not install:
            return None, f"no virtual environment at {venv}"
        r = subprocess.run([sys.executable, "-m", "venv", str(venv)], capture_output=True,
                           text=True, timeout=600)
        if r.returncode != 0 or not os.path.exists(py):
            return None, f"python -m venv {venv} failed: {tail_of(r.stderr)}"
    ok, why = _imports(py, module)
    if ok:
        return py, None
    if not install:
        return None, f"{module} does not import in {venv}: {why}"
    r = subprocess.run([py, "-m", "pip", "install", "-q", package], capture_output=True,
                       text=True, timeout=1800)
    if r.returncode != 0:
        return None, f"pip install {package} failed: {tail_of(r.stderr or r.stdout)}"
    ok, why = _imports(py, module)
    return (py, None) if ok else (None, f"{module} does not import after install: {why}")


def _imports(py, module):
    try:
        r = subprocess.run([py, "-c", f"import {module}"], capture_output=True, text=True,
                           env=peer_env(), timeout=300)
    except subprocess.TimeoutExpired:
        return False, "import timed out"
    if r.returncode == 0:
        return True, None
    sig = f" (signal {-r.returncode})" if r.returncode < 0 else ""
    return False, f"exit {r.returncode}{sig}: {tail_of(r.stderr)}"


def tail_of(text, n=300):
    text = (text or "").strip()
    return text[-n:] if text else "(no message)"


def run_peer(python, folder, ratio=20, t_end=PEER_T_END, threads=1, timeout=PEER_TIMEOUT):
    """One peer run in its own interpreter: dict with wall_s, steps, mean_dt, t, front,
    n_fluid, or dict(error=reason) when it failed."""
    from mps.scenes import MM_A
    scene = write_scene(folder, ratio=ratio, t_end=t_end)
    out = Path(folder) / "peer_result.json"
    if out.exists():
        out.unlink()
    script = str(Path(__file__).resolve().parent / "peer_run.py")
    try:
        r = subprocess.run([python, script, scene, str(out)], capture_output=True, text=True,
                           env=peer_env(threads), timeout=timeout, cwd=str(folder))
    except subprocess.TimeoutExpired:
        return dict(error=f"peer run exceeded {timeout} s")
    if r.returncode != 0 or not out.exists():
        sig = f" (signal {-r.returncode})" if r.returncode < 0 else ""
        return dict(error=f"peer run exit {r.returncode}{sig}: {tail_of(r.stderr)}")
    d = json.loads(out.read_text())
    s = froude_scale()
    bad = check_inside(d, PEER_A, PEER_A / ratio)
    if bad:
        return dict(error=bad)
    # back to the experiment's scale: lengths / s, times / sqrt(s)
    ts = s ** 0.5
    t = np.asarray(d["t"]) / ts
    front = front_series(np.asarray(d["x_max"]) / s, MM_A / ratio)
    dts = np.asarray(d["dt"][1:]) / ts
    return dict(wall_s=d["wall_s"], sim_s=(d["timed_to_t"] - d["timed_from_t"]) / ts,
                steps=d["steps"], mean_dt=float(dts.mean()) if len(dts) else float("nan"),
                t=t, front=front, n_fluid=d["n_fluid"], t_reached=float(t[-1]),
                callback_s=d["callback_s"])


def check_inside(d, a, l0):
    """None when every fluid particle centre of the peer's run stayed in the tank
    [0, 6a] x [0, 3a] (within l0), else why not: a run whose water leaves through the
    walls is no dam break, and its numbers would not be the peer's."""
    xmax = float(np.nanmax(d["x_max"]))
    if d["x_min"] < -l0 or d["y_min"] < -l0 or xmax > 6 * a + l0:
        return (f"the peer's run is not valid: its particles left the tank (x from "
                f"{d['x_min']:.4g} to {xmax:.4g} m, lowest y {d['y_min']:.4g} m; the tank is "
                f"[0, {6 * a:.4g}] x [0, {3 * a:.4g}] m): the scene's boundary does not hold "
                f"the water in this version of the peer")
    return None


def markdown(rows):
    """The peers table of bench.md."""
    return "## The peer, side by side (Martin & Moyce, 1 thread each)\n\n" + table(rows)


def table(rows):
    """The peers rows as a Markdown table, with the sentence that says how to read it
    (bench.md and the README's speed section)."""
    lines = ["wall s per simulated s (the peer: from its second step, the boundary's volume "
             "map and our recording callback excluded); front error RMS against Table 2, "
             "aligned and raw, one front definition for both (`mps.driver.gauges.FrontGauge`"
             "); ratio = this / peer, marked \u2020 where an aligned error exceeds "
             f"{100 * ALIGNED_BOUND:g}% (not a comparison at equal error).", "",
             "| case | peer | this wall/sim s | peer wall/sim s | ratio | this aligned / raw "
             "| peer aligned / raw | this steps, mean dt | peer steps, mean dt |",
             "|---|---|---|---|---|---|---|---|---|"]
    f = lambda v, k=1.0, fmt=".2f": "-" if v is None else format(k * v, fmt)
    for r in rows:
        if r.get("peer_unavailable"):
            lines.append(f"| {r['case']} | {r['peer']}: **peer unavailable** "
                         f"({r['peer_unavailable']}) | {f(r['this_wall_per_sim_s'])} | - | - | "
                         f"{f(r['this_rms_aligned'], 100)}% / {f(r['this_rms_raw'], 100)}% | - |"
                         f" {r['this_steps']}, {r['this_mean_dt']:.3g} s | - |")
            continue
        lines.append(f"| {r['case']} | {r['peer']} | {f(r['this_wall_per_sim_s'])} | "
                     f"{f(r['peer_wall_per_sim_s'])} | {f(r['ratio'])}"
                     f"{DAGGER if r.get('equal_error') is False else ''} | "
                     f"{f(r['this_rms_aligned'], 100)}% / {f(r['this_rms_raw'], 100)}% | "
                     f"{f(r['peer_rms_aligned'], 100)}% / {f(r['peer_rms_raw'], 100)}% | "
                     f"{r['this_steps']}, {r['this_mean_dt']:.3g} s | "
                     f"{r['peer_steps']}, {r['peer_mean_dt']:.3g} s |")
    return "\n".join(lines) + "\n"


def run_this(ratio=20, t_end=PEER_T_END, backend="numba", **params):
    """This engine on the same column: dict wall_s (the whole run, gauges included), steps,
    mean_dt, t, front."""
    from mps.scenes import dam_break, MM_A
    from benchmarks.timing import run_timed
    sc = dam_break("martin-moyce", l0=MM_A / ratio, **params)
    res, _eng = run_timed(sc, t_end, backend, snapshot_interval=t_end)
    m = res.meta
    dts = np.asarray(res.series["dt"][1:], dtype=float)
    return dict(wall_s=float(m["wall_seconds"]), steps=int(m["steps"]),
                mean_dt=float(dts.mean()) if len(dts) else float("nan"),
                t=np.asarray(res.series["t"]), front=np.asarray(res.series["front"]),
                status=m["status"], t_reached=float(m["t_reached"]))


def peer_row(case, this, peer, peer_name=PEER):
    """The bench.json row of ``case`` from one run of each (`run_this`, `run_peer`)."""
    tm = front_measures(this["t"], this["front"])
    row = dict(case=case, peer=peer_name,
               this_wall_per_sim_s=this["wall_s"] / this["t_reached"],
               this_rms_aligned=tm["rms_aligned"], this_rms_raw=tm["rms_raw"],
               this_mean_dt=this["mean_dt"], this_steps=this["steps"],
               this_shift_T=tm["shift_T"], this_speed_after_1_5=tm["speed_after_1_5"])
    if "error" in peer:
        row.update(peer_wall_per_sim_s=None, ratio=None, peer_rms_aligned=None,
                   peer_rms_raw=None, peer_mean_dt=None, peer_steps=None,
                   peer_unavailable=peer["error"])
        return row
    pm = front_measures(peer["t"], peer["front"])
    pw = peer["wall_s"] / peer["sim_s"]
    # "at equal aligned error": the ratio counts only where both are within the bound
    row["aligned_bound"] = ALIGNED_BOUND
    row["equal_error"] = bool(tm["rms_aligned"] <= ALIGNED_BOUND
                              and pm["rms_aligned"] <= ALIGNED_BOUND)
    row.update(peer_wall_per_sim_s=pw, ratio=row["this_wall_per_sim_s"] / pw,
               peer_rms_aligned=pm["rms_aligned"], peer_rms_raw=pm["rms_raw"],
               peer_mean_dt=peer["mean_dt"], peer_steps=peer["steps"],
               peer_shift_T=pm["shift_T"], peer_speed_after_1_5=pm["speed_after_1_5"],
               peer_n_fluid=peer["n_fluid"])
    return row


#: the aligned front error at which the peer ratio is read (issue 26's target: this / peer
#: <= 0.5 at an aligned error <= 4.5 %, the fixed step's own error, 4.3 %, rounded up)
ALIGNED_BOUND = 0.045
DAGGER = " \u2020"
#: the Courant number of the recommended step when ``bench --peers`` runs without
#: ``--courant``: the sweep's largest accurate one for Martin & Moyce, textbook
#: (results/bench.json ``courant.largest``: 0.5 in the sweep adopted at a855836)
DEFAULT_COURANT = 0.5


def adopted_courant(results=None):
    """The recommended Courant number of Martin & Moyce, textbook scheme: the one the
    committed Courant sweep found (``courant.largest`` of results/bench.json: its
    ``largest_target``, else ``largest_accurate``), else `DEFAULT_COURANT`."""
    here = Path(__file__).resolve().parents[1] / "results"   # the repository's results/
    path = Path(here if results is None else results) / "bench.json"
    try:
        largest = json.loads(path.read_text()).get("courant", {}).get("largest", [])
    except (OSError, ValueError):
        largest = []
    for d in largest:
        if d.get("case") == "mm" and d.get("scheme") == "textbook":
            c = d.get("largest_target") or d.get("largest_accurate")
            if c:
                return float(c)
    return DEFAULT_COURANT


#: the variants of this engine set beside the peer: today's fixed step, and the
#: Courant-limited step at the Courant number of the sweep (`benchmarks.courant`)
def this_variants(courant=None):
    v = [("martin-moyce a/l0=20, fixed dt = 0.04 l0", {})]
    if courant is not None:
        from benchmarks.courant import courant_params
        v.append((f"martin-moyce a/l0=20, adaptive Courant {courant:g}",
                  courant_params("mm", courant)))
    return v


def run_peers(out, ratio=20, t_end=PEER_T_END, repeats=1, install=True, courant=None,
              venv=None, log=print):
    """The ``peers`` rows: this engine and the peer interleaved (this, peer, this, peer...),
    ``repeats`` times each; each row takes each side's fastest run."""
    folder = Path(out) / "peer-run"
    venv = Path(out) / "peer-venv" if venv is None else Path(venv)
    py, why = ensure_peer(venv, install=install)
    rows = []
    peer_best = None
    variants = this_variants(courant)
    best_this = {name: None for name, _ in variants}
    for _ in range(max(1, repeats)):
        for name, kw in variants:
            r = run_this(ratio, t_end, **kw)
            log(f"  peers  this   {name}: {r['wall_s']:.2f} s wall, {r['steps']} steps")
            if best_this[name] is None or r["wall_s"] < best_this[name]["wall_s"]:
                best_this[name] = r
        if py is not None:
            p = run_peer(py, folder, ratio, t_end)
            if "error" in p:
                why, py = p["error"], None
            else:
                log(f"  peers  {PEER}: {p['wall_s']:.2f} s wall, {p['steps']} steps")
                if peer_best is None or p["wall_s"] < peer_best["wall_s"]:
                    peer_best = p
    peer = peer_best if peer_best is not None else dict(error=why or "peer did not run")
    for name, _ in variants:
        rows.append(peer_row(name, best_this[name], peer))
    return rows
