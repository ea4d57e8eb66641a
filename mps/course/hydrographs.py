"""Raw and smoothed hydrographs of convergence-ladder members at three l0: lesson 08b's data.

    python -m mps.course.hydrographs                 # writes results/hydrographs.json
    python -m mps.course.hydrographs --l0 0.04 0.02 0.01 --members 3

The convergence ladder (`benchmarks.ladder`, its members in results/ladder/members/, the
table in results/convergence.json) keeps each member's raw 0.02 s series at its sections:
the net crossings and the raw velocity form per window.  Lesson 08b shows the hydrographs
themselves, raw (the paper's 0.02 s windows, whole particles of l0^2 each) and smoothed
(the 0.1 s centred mean the peaks are read from), and the peak ratio each member gives
when read from the raw windows.  This module reads them back from the records
(`mps.driver.hydrograph.arrays_from_raw`; nothing is rerun) for pond members
``0 .. members-1`` at each l0, and keeps per member both hydrographs at the scene's
inflow and crest sections and the peaks of each form (`mps.driver.hydrograph.peaks`,
count and velocity).  The smoothed count peaks it reads must equal the ones the member
stored when it ran (to 1e-12): a record whose series do not give back its own peaks is
refused.  Lesson 08b checks the file against the engine by rerunning one member
(`mps.course.rerun`).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PATH = ROOT / "results" / "hydrographs.json"
MEMBERS_DIR = ROOT / "results" / "ladder" / "members"
L0S = (0.04, 0.02, 0.01)
MEMBERS = 3
DIGITS = 5


def _records(folder) -> dict:
    """{(l0, pond, index): (spec, record)} of the member records in ``folder``."""
    from mps.ensemble.records import member_spec, scene_options
    out = {}
    for f in sorted(Path(folder).glob("*.json")):
        d = json.loads(f.read_text(encoding="utf-8"))
        kw = scene_options(d["spec"])
        if kw.get("pond_level") is not None:
            continue                      # the pond-level sensitivity's members: not the ladder's
        m = member_spec(d["spec"])
        out[float(kw["l0"]), bool(kw["pond"]), m.index] = (m, d["record"], d)
    return out


def member_hydrographs(spec, rec: dict) -> dict:
    """One member: status, the peaks of both forms (smooth and raw; count and velocity)
    and both hydrographs (raw count, smoothed count) at the inflow and crest sections,
    rounded to 5 digits, read from its record's raw series."""
    from mps.driver.hydrograph import arrays_from_raw, peaks
    from mps.scenes.weir import SECTIONS
    l0 = float(spec.run.params_dict["l0"])
    ex = arrays_from_raw(rec["raw"], l0, gauged=SECTIONS)
    pk = {"count": peaks(ex, form="count"), "velocity": peaks(ex, form="velocity")}
    stored = rec.get("forms", {}).get("smoothed")
    if stored is not None:
        got = pk["count"]["smooth"]
        off = {k: (stored[k], got[k]) for k in stored
               if stored[k] is not None and abs(stored[k] - got[k]) > 1e-12 * max(1, abs(stored[k]))}
        if off:
            raise ValueError(f"member {spec.tag} {spec.index}: its raw series give "
                             f"other smoothed peaks than it stored: {off}")
    secs = [float(v) for v in ex["q_sections"]]
    rows = [secs.index(float(SECTIONS[0])), secs.index(float(SECTIONS[1]))]

    def series(key):
        return {tag: [round(float(v), DIGITS) for v in ex[key][s]]
                for tag, s in zip(("in", "weir"), rows)}
    return {"l0": l0, "index": int(spec.index), "status": rec.get("status", "ok"),
            "peaks": pk, "t": [round(float(v), DIGITS) for v in ex["q_t"]],
            "window": float(ex["q_window"]), "raw": series("q_count"),
            "smooth": series("q_count_smooth"),
            "wall_seconds": float(rec.get("wall_seconds", 0.0))}


def build(folder=MEMBERS_DIR, l0s=L0S, members=MEMBERS) -> dict:
    from mps.output.provenance import provenance
    recs = _records(folder)
    runs, first = [], None
    for l0 in l0s:
        for k in range(members):
            key = next((c for c in recs if abs(c[0] - l0) < 1e-12 and c[1] and c[2] == k), None)
            if key is None:
                have = sorted({c[0] for c in recs if c[1]})
                raise ValueError(f"l0={l0:g}: no pond member {k} in {folder} (pond members at "
                                 f"l0 = {', '.join(f'{v:g}' for v in have)} m)")
            sp, rec, d = recs[key]
            first = first or (sp, d)
            runs.append(member_hydrographs(sp, rec))
    m, d = first
    if m.run.scene != "weir":
        raise ValueError(f"{folder}: members of scene {m.run.scene!r}; the hydrographs are the "
                         "weir scene's (weir_surge)")
    kw = dict(m.run.params_dict, **m.run.options_dict)
    kw = {k: list(v) if isinstance(v, tuple) else v for k, v in kw.items()
          if k not in ("l0", "pond")}
    return {"scene": "weir_surge", "scene_kwargs": kw, "t_end": m.run.t_end,
            "seed": m.run.seed, "jitter": m.run.jitter, "members": members,
            "l0s": [float(v) for v in l0s], "commit": d.get("commit"),
            "source": "results/ladder/members (the convergence ladder's pond members; their "
                      "raw 0.02 s series read back, nothing rerun)",
            "provenance": provenance(f"python -m mps.course.hydrographs --l0 "
                                     f"{' '.join(f'{v:g}' for v in l0s)} --members {members}"),
            "runs": runs}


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
    ap.add_argument("--records", default=str(MEMBERS_DIR),
                    help="the ladder's member records (default results/ladder/members)")
    ap.add_argument("--out", default=str(PATH))
    args = ap.parse_args(argv)
    try:
        if not 1 <= args.members <= 64:
            raise ValueError(f"--members={args.members}: must be in [1, 64]")
        data = build(args.records, tuple(args.l0), args.members)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    Path(args.out).write_text(dumps(data), encoding="utf-8")
    print(f"wrote {args.out}: {len(data['runs'])} members at l0 = {data['l0s']} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
