"""Raw and smoothed hydrographs of sweep members at three l0: lesson 08b's data.

    python -m mps.course.hydrographs                 # writes results/hydrographs.json
    python -m mps.course.hydrographs --l0 0.04 0.03 0.02 --members 4 --workers 2

The convergence sweep (`results/convergence.json`, `python -m mps sweep`) keeps each
member's smoothed peaks only.  Lesson 08b also shows the hydrographs themselves, raw (the
paper's 0.02 s windows, whole particles of l0^2 each) and smoothed (the 0.1 s centred mean
the peaks are read from), and the peak ratio each member gives when read from the raw
windows as the paper read its one run.  This module reruns members ``0 .. members-1`` of
the sweep's pond ensembles (the sweep's scene, step rule, seed and jitter: the same runs,
bit for bit) and keeps, per member, both hydrographs at x = 4.0 m and 6.02 m and the peaks
of each form (`mps.driver.hydrograph.peaks`, count and velocity).  Each member lands as
its own file in ``--cache`` (resumable); the file records the engine hash and commit.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PATH = ROOT / "results" / "hydrographs.json"
CONVERGENCE = ROOT / "results" / "convergence.json"
L0S = (0.04, 0.03, 0.02)
MEMBERS = 4
DIGITS = 5


def specs(conv: dict, l0s=L0S, members=MEMBERS, backend="numba") -> list:
    """The member specs: the sweep's pond members 0 .. members-1 at each l0."""
    from mps.ensemble.member import member_specs
    from mps.run import named_spec
    out = []
    for l0 in l0s:
        kw = dict(conv.get("scene_kwargs") or {}, l0=float(l0), pond=True)
        out += member_specs(named_spec(conv["scene"], kw, params=conv.get("params"),
                                       t_end=conv["t_end"], count=members,
                                       seed=conv["seed"], jitter=conv["jitter"],
                                       backend=backend), tag=f"l0={l0:g}")
    return out


def run_hydrographs(spec) -> dict:
    """One member: status, the peaks of both forms (smooth and raw) and both hydrographs
    (raw count, smoothed count) at 4.0 m and 6.02 m, rounded to 5 digits."""
    from mps.driver.hydrograph import peaks
    from mps.driver.simulate import run
    from mps.ensemble.member import build
    from mps.errors import SimulationUnstable
    scene = build(spec)
    status = "ok"
    try:
        result = run(scene, spec.t_end, backend=spec.backend, threads=1)
    except SimulationUnstable as e:
        result, status = e.result, "unstable"
    ex = result.extra
    secs = [float(s) for s in ex["q_sections"]]
    inflow, weir = scene.info["sections"][:2]        # the scene's own inflow and weir sections
    rows = [secs.index(inflow), secs.index(weir)]

    def series(key):
        return {tag: [round(float(v), DIGITS) for v in ex[key][s]]
                for tag, s in zip(("in", "weir"), rows)}
    return {"l0": float(scene.l0), "index": spec.index, "status": status,
            "peaks": {"count": peaks(ex, form="count"), "velocity": peaks(ex, form="velocity")},
            "t": [round(float(v), DIGITS) for v in ex["q_t"]], "window": float(ex["q_window"]),
            "raw": series("q_count"), "smooth": series("q_count_smooth"),
            "wall_seconds": float(result.meta["wall_seconds"])}


def build_file(out=PATH, cache=None, l0s=L0S, members=MEMBERS, workers=2, log=print) -> dict:
    from mps.ensemble import execute
    from mps.output.provenance import provenance
    conv = json.loads(CONVERGENCE.read_text())
    cache = Path(cache) if cache else ROOT / "runs" / "hydrographs-cache"
    cache.mkdir(parents=True, exist_ok=True)
    todo, done = [], {}
    for s in specs(conv, l0s, members):
        f = cache / f"{s.tag}-{s.index}.json"
        if f.exists():
            done[s.tag, s.index] = json.loads(f.read_text())
        else:
            todo.append(s)

    def land(spec, rec):
        (cache / f"{spec.tag}-{spec.index}.json").write_text(json.dumps(rec))
        done[spec.tag, spec.index] = rec
        log(f"  {spec.tag} member {spec.index}: {rec.get('status')}, "
            f"{rec.get('wall_seconds', 0):.0f} s")

    t0 = time.perf_counter()
    if todo:
        execute(todo, workers=workers, fn=run_hydrographs, on_result=land)
    data = {"scene": conv["scene"], "scene_kwargs": conv.get("scene_kwargs") or {},
            "t_end": conv["t_end"], "seed": conv["seed"], "jitter": conv["jitter"],
            "members": members, "l0s": [float(v) for v in l0s],
            "runs": [done[s.tag, s.index] for s in specs(conv, l0s, members)],
            "provenance": provenance(f"python -m mps.course.hydrographs --l0 "
                                     f"{' '.join(f'{v:g}' for v in l0s)} --members {members}"),
            "seconds": round(time.perf_counter() - t0, 1)}
    Path(out).write_text(dumps(data))
    return data


def dumps(data: dict) -> str:
    """The file's text: the header one key a line, each run on one line (a small diff)."""
    head = [f" {json.dumps(k)}: {json.dumps(v)}" for k, v in data.items() if k != "runs"]
    runs = ",\n".join("  " + json.dumps(r) for r in data["runs"])
    return "{\n" + ",\n".join(head) + ',\n "runs": [\n' + runs + "\n ]\n}\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mps.course.hydrographs", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--l0", type=float, nargs="+", default=list(L0S))
    ap.add_argument("--members", type=int, default=MEMBERS)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=str(PATH))
    ap.add_argument("--cache", default=None)
    args = ap.parse_args(argv)
    if any(not 0.005 <= v <= 0.1 for v in args.l0):
        raise SystemExit("--l0: each value must be in [0.005, 0.1] m")
    if not 1 <= args.members <= 64:
        raise SystemExit("--members must be in [1, 64]")
    data = build_file(args.out, args.cache, tuple(args.l0), args.members, args.workers)
    print(f"wrote {args.out}: {len(data['runs'])} members")
    return 0


if __name__ == "__main__":
    sys.exit(main())
