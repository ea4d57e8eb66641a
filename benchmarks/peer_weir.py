"""The second method on the paper's scene (issue 28, item 4): SPlisHSPlasH's DFSPH (the
benchmark's peer, `benchmarks.peers`, in its own virtual environment) on the weir scene,
gauged by this engine's own hydrograph.

    python -m benchmarks.peer_weir --out runs/peer-weir --l0 0.04 0.02 --members 4

- The water: this engine's own scene (`mps.scenes.weir.weir_surge`, the member's seeded
  perturbation included, `mps.ensemble.member.build`): the same block, the same pond, the
  same particles; the peer starts from them (`benchmarks.peer_weir_run`).
- The solids: the scene's own rectangles (bed, end wall, weir; channel coordinates with
  gravity (g sin 10 deg, -g cos 10 deg) as in this engine) as box meshes with the peer's
  volume-map boundary, each face that water touches set ``PEER_GAP`` = l0 back into its
  solid: a volume-map wall holds water at rest 1.5 l0 from the mesh (3 particle radii,
  SPlisHSPlasH's own dam break), and this engine's first centres sit l0/2 from the face,
  so the mesh l0 behind the face puts the water's rest distance where the engine's face
  is; with the mesh on the face the first rows are thrown off (`benchmarks.peers`).
  Water that leaves the 10 m channel falls onto a catch floor 2 m below its end.
- No Froude scaling: at l0 = 0.02-0.04 m the particle radius is 10-20 mm, the range where
  the peer's boundary held the Martin & Moyce column (25 mm held, 1.4 mm did not); a run
  whose water leaves through the solids is refused (``check_inside``) with the evidence.
- The sections at 4.0 m and 6.02 m through `mps.driver.hydrograph.HydrographGauge`, every
  form (`FORMS`) as this engine's members.
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from benchmarks.peers import PEER, tail_of, box_obj, ensure_peer, peer_env

ROOT = Path(__file__).resolve().parent.parent
PEER_GAP = 1.0           # in l0: the mesh behind each wetted face
CATCH_DROP = 2.0         # m below the channel's end
PEER_DT_MAX = 0.001      # s, the CFL step's ceiling (the engine's adaptive step's)
TIMEOUT = 4 * 3600


def engine_water(l0, pond, index=0, seed=0, jitter=1e-6, t_end=3.0):
    """(fluid positions (N, 2), scene info) of this engine's member ``index``."""
    from mps.ensemble.member import MemberSpec, build
    from mps.physics.kinds import FLUID
    from mps.run import named_spec
    run = named_spec("weir_surge", dict(l0=l0, pond=pond, adaptive_dt=True), t_end=t_end,
                     count=index + 1, seed=seed, jitter=jitter)
    spec = MemberSpec(run=run, index=index)
    sc = build(spec)
    return sc.pos[sc.kind == FLUID].copy(), sc.info


def solids(l0, info, gap=PEER_GAP):
    """The scene's solids as boxes (x0, x1, y0, y1) [m], wetted faces ``gap`` l0 back."""
    d = gap * l0
    L, h, xw, tw = info["length"], info["weir_height"], info["weir_x"], info["weir_thickness"]
    boxes = [(-0.5, L, -0.4, -d),                                # the bed
             (-0.4, -d, -0.4, info["end_wall_height"]),          # the end wall
             (L - 1.0, L + 4.0, -CATCH_DROP - 0.3, -CATCH_DROP)]  # the catch floor
    if h > 0:
        boxes.append((xw + d, xw + tw - d, -0.4, h - d))           # the weir
    return boxes


def scene_dict(l0, info, n, t_end, folder):
    """The peer's scene file: DFSPH, CFL step under `PEER_DT_MAX`, volume-map boxes, and a
    fluid block of at least ``n`` particles out of the way (overwritten at the start)."""
    theta = math.radians(info["slope_deg"])
    obj = box_obj(Path(folder) / "box.obj")
    bodies = []
    for x0, x1, y0, y1 in solids(l0, info):
        sx, sy = x1 - x0, y1 - y0
        bodies.append({
            "geometryFile": obj, "translation": [0.5 * (x0 + x1), 0.5 * (y0 + y1), 0],
            "rotationAxis": [1, 0, 0], "rotationAngle": 0, "scale": [sx, sy, 10 * l0],
            "isDynamic": False, "isWall": False, "mapInvert": False, "mapThickness": 0.0,
            "mapResolution": [max(4, int(round(sx / (2 * l0)))),
                              max(4, int(round(sy / (2 * l0)))), 4]})
    # side x rows >= n particles (the peer fills [start, end] with centres from start + l0
    # on, l0 apart); the first n are overwritten with this engine's water before the first
    # step, the rest (fewer than `side`) are parked in one row on the catch floor
    side = int(math.ceil(math.sqrt(n)))
    rows = int(math.ceil(n / side))
    x0, y0 = 0.5, 3.0                                 # above the channel, out of the way
    blocks = [{"denseMode": 0, "start": [x0 - 0.5 * l0, y0 - 0.5 * l0, -0.5],
               "end": [x0 + (side + 0.75) * l0, y0 + (rows + 0.75) * l0, 0.5],
               "translation": [0, 0, 0], "scale": [1, 1, 1]}]
    return {
        "Configuration": {
            "particleRadius": 0.5 * l0, "sim2D": True, "density0": 1000,
            "gravitation": [9.81 * math.sin(theta), -9.81 * math.cos(theta), 0],
            "simulationMethod": 4, "boundaryHandlingMethod": 2, "timeStepSize": 1e-4,
            "cflMethod": 1, "cflFactor": 1.0, "cflMaxTimeStepSize": PEER_DT_MAX,
            "maxIterations": 100, "maxError": 0.01, "maxIterationsV": 100, "maxErrorV": 0.1,
            "enableDivergenceSolver": True, "stopAt": float(t_end),
            "enablePartioExport": False, "enableVTKExport": False,
            "enableStateExport": False},
        "Materials": [{"id": "Fluid", "viscosity": 1e-6, "viscosityMethod": 1,
                       "colorMapType": 0}],
        "RigidBodies": bodies,
        "FluidBlocks": blocks,
    }


def check_inside(d, l0, info):
    """None when no fluid particle went through the bed or the end wall (within l0), else
    the evidence: a run whose water leaves through its solids is not the scene."""
    if d["x_min"] < -PEER_GAP * l0 - l0:
        return (f"the peer's water went through the end wall (x_min = {d['x_min']:.3f} m)")
    if d["y_min"] < -CATCH_DROP - 0.3 - l0:
        return f"the peer's water went through the catch floor (y_min = {d['y_min']:.3f} m)"
    return None


def run_member(python, folder, l0, pond, index, t_end=3.0, seed=0, timeout=TIMEOUT):
    """One peer member: its record (status, forms, raw series, wall) or dict(error=...)."""
    from mps.driver.hydrograph import form_peaks
    folder = Path(folder).resolve()
    folder.mkdir(parents=True, exist_ok=True)
    water, info = engine_water(l0, pond, index, seed, t_end=t_end)
    scene = folder / "weir_scene.json"
    scene.write_text(json.dumps(scene_dict(l0, info, len(water), t_end, folder), indent=1))
    out = folder / "peer_weir_result.json"
    if out.exists():
        out.unlink()
    job = folder / "job.json"
    job.write_text(json.dumps(dict(scene=str(scene), particles=water.tolist(),
                                   park=[info["length"] + 2.0, -CATCH_DROP + 0.5 * l0],
                                   sections=list(info["sections"]), l0=l0, t_end=t_end,
                                   repo=str(ROOT), out=str(out))))
    script = str(Path(__file__).resolve().parent / "peer_weir_run.py")
    t0 = time.time()
    try:
        r = subprocess.run([python, script, str(job)], capture_output=True, text=True,
                           env=peer_env(1), timeout=timeout, cwd=str(folder))
    except subprocess.TimeoutExpired:
        return dict(error=f"peer run exceeded {timeout} s")
    if r.returncode != 0 or not out.exists():
        sig = f" (signal {-r.returncode})" if r.returncode < 0 else ""
        return dict(error=f"peer run exit {r.returncode}{sig}: {tail_of(r.stderr or r.stdout)}")
    d = json.loads(out.read_text())
    bad = check_inside(d, l0, info)
    if bad:
        return dict(error=bad)
    ex = {k: np.asarray(d[k]) for k in ("q_t", "q_sections", "q_count", "q_velocity",
                                         "q_count_smooth", "q_crossings", "q_window")}
    return dict(status="ok", l0=l0, pond=pond, index=index, seed=seed,
                forms=form_peaks(ex), wall_seconds=d["wall_s"],
                wall_seconds_total=time.time() - t0, steps=d["steps"], n_fluid=d["n_fluid"],
                t_reached=d["t_reached"],
                raw=dict(window=float(ex["q_window"]), sections=ex["q_sections"].tolist(),
                         crossings=ex["q_crossings"].astype(int).tolist(),
                         velocity=[[round(float(v), 9) for v in row]
                                   for row in ex["q_velocity"]]))


def member_path(out, l0, pond, index):
    return Path(out) / "members" / f"l0={l0:g}_{'pond' if pond else 'no_pond'}_{index:04d}.json"


def run(out, l0s=(0.04, 0.02), members=4, t_end=3.0, install=True, log=print):
    """Every member (resumable: a member with a file is not run again), l0 by l0, pond and
    no pond interleaved by index."""
    py, why = ensure_peer((Path(out) / "peer-venv").resolve(), install=install)
    if py is None:
        raise ValueError(f"the peer is unavailable: {why}")
    from mps.sweep import write_json
    for l0 in l0s:
        for index in range(members):
            for pond in (True, False):
                path = member_path(out, l0, pond, index)
                if path.exists():
                    continue
                rec = run_member(py, Path(out) / "run", l0, pond, index, t_end)
                log(f"peer weir l0={l0:g} pond={pond} #{index}: "
                    + (rec["error"] if "error" in rec else
                       f"ratio {rec['forms']['smoothed']['peak_ratio']:.3f}, "
                       f"{rec['wall_seconds']:.0f} s"))
                write_json(str(path), dict(peer=PEER, record=rec))


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.peer_weir", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True)
    ap.add_argument("--l0", type=float, nargs="+", default=[0.04, 0.02])
    ap.add_argument("--members", type=int, default=4)
    ap.add_argument("--t-end", type=float, default=3.0)
    a = ap.parse_args(argv)
    try:
        run(a.out, a.l0, a.members, a.t_end)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
