"""Encode engine results for the page (numpy): the explore bundle and live-run containers.

Used by the build (CPython, results from the numba path) and by the live mode's web worker
(Pyodide, the numpy path).  The format and its decoder are in `page` (standard library).
"""
from __future__ import annotations

import numpy as np

from . import page

#: quantisation step of stored positions [m]: l0/40 for the class scene (l0 = 0.04 m),
#: far below a pixel of the page's canvas (about 7 mm)
RES = 0.001


def scene_outline(scene) -> dict:
    """The static part the page draws: solid rectangles, domain, sections, l0."""
    info = scene.info
    return {"solids": [list(map(float, r)) for r in scene.solids],
            "domain": [float(v) for v in scene.domain],
            "sections": [float(s) for s in info.get("sections", [])],
            "weir_x": float(info.get("weir_x", 0.0)),
            "weir_height": float(info.get("weir_height", 0.0)),
            "x_end": float(info.get("x_end", scene.domain[1])),
            "end_wall_height": float(info.get("end_wall_height", 0.0)),
            "l0": float(scene.l0)}


def quantise(pos, kind, box, res=RES):
    """(F, n, 2) positions -> (F, n, 2) uint16 counts of ``res`` from the box corner;
    particles that are not fluid (ghosts: left the computation) become MISSING."""
    x0, x1, y0, y1 = box
    q = np.empty(pos.shape, dtype=np.int64)
    q[..., 0] = np.rint((pos[..., 0] - x0) / res)
    q[..., 1] = np.rint((pos[..., 1] - y0) / res)
    q = np.clip(q, 0, page.QMAX)
    q[kind != 0] = page.MISSING
    return q.astype(np.uint16)


def encode_positions(q) -> bytes:
    """numpy version of `page.encode_frames` (same bytes): frame differences mod 2^16,
    low-byte plane then high-byte plane."""
    q = np.asarray(q, dtype=np.uint16).reshape(q.shape[0], -1)
    d = q.copy()
    d[1:] = q[1:] - q[:-1]          # uint16 arithmetic wraps mod 2^16
    flat = d.ravel()
    return (flat & 0xFF).astype(np.uint8).tobytes() + (flat >> 8).astype(np.uint8).tobytes()


def _rounded(a, digits=6):
    return [round(float(v), digits) for v in np.asarray(a, dtype=float)]


def encode_run(result, scene, *, live: bool = False, status=None, message=""):
    """(info dict, blob bytes) of one run for the container (offset/length added later).

    Only the scene's fluid particles are kept.  Hydrographs are the engine's smoothed
    count form (0.1 s centred mean of 0.02 s windows); peaks are `mps.driver.hydrograph.peaks`."""
    from mps.driver.hydrograph import peaks
    from mps.scenes.weir import SECTIONS
    snaps = result.snapshots
    fluid = np.flatnonzero(np.asarray(result.static["kind0"]) == 0)
    pos = np.asarray(snaps["pos"])[:, fluid, :].astype(float)
    kind = np.asarray(snaps["kind"])[:, fluid]
    box = [float(v) for v in scene.domain]
    q = quantise(pos, kind, box)
    groups = np.asarray(result.static["group"])[fluid].astype(np.uint8)
    ex = result.extra
    secs = list(np.asarray(ex["q_sections"], dtype=float))
    x_in, x_weir = SECTIONS           # the weir's inflow and weir sections
    s_in = int(np.argmin(np.abs(np.asarray(secs) - x_in)))
    s_weir = int(np.argmin(np.abs(np.asarray(secs) - x_weir)))
    pk = peaks(ex)["smooth"]
    meta = result.meta
    info = {
        "key": page.run_key(scene.info["slope_deg"], scene.info["pond"]),
        "slope_deg": float(scene.info["slope_deg"]), "pond": bool(scene.info["pond"]),
        "t": _rounded(snaps["t"], 4), "n": int(len(fluid)), "res": RES, "box": box,
        "hydro": {"t": _rounded(ex["q_t"], 4),
                  "q_in": _rounded(ex["q_count_smooth"][s_in]),
                  "q_weir": _rounded(ex["q_count_smooth"][s_weir]),
                  "x_in": float(secs[s_in]), "x_weir": float(secs[s_weir]),
                  "form": "count, 0.1 s centred mean"},
        "peaks": {k: (None if v is None else float(v)) for k, v in pk.items()},
        "meta": {"status": status or meta.get("status", "ok"), "message": message,
                 "steps": int(meta.get("steps", 0)), "t_end": float(meta.get("t_end", 0.0)),
                 "t_reached": float(meta.get("t_reached", 0.0)),
                 "wall_seconds": round(float(meta.get("wall_seconds", 0.0)), 3),
                 "backend": meta.get("backend"), "l0": float(scene.l0),
                 "n_particles": meta.get("n_particles"), "live": bool(live),
                 "warnings": [str(w) for w in meta.get("warnings", [])]},
    }
    return info, groups.tobytes() + encode_positions(q)


def pack_runs(scene, runs, **extra) -> bytes:
    """The container of ``runs`` [(info, blob), ...] with the outline of ``scene``."""
    infos, blobs, offset = [], [], 0
    for info, blob in runs:
        info = dict(info, offset=offset, length=len(blob))
        infos.append(info)
        blobs.append(blob)
        offset += len(blob)
    header = {"version": page.FORMAT_VERSION, "scene": scene_outline(scene), "runs": infos}
    header.update(extra)
    return page.pack(header, b"".join(blobs))
