"""Pond on and off against the slope, as ensembles: the data of lesson 08's slope widget.

    python -m mps.course.pond_slope                 # writes results/pond-slope.json
    python -m mps.course.pond_slope --slopes 6 10 14 --count 4 --t-end 3 --workers 2

For every slope, `mps.ensemble.run_pair` runs ``count`` seeded members of the class scene
(`class_scene(slope_deg=...)`) with and without the pond; `entry` keeps what the lesson
plots and checks: each member's peaks, the ensemble statistics, the pond effect with its
90 % bootstrap interval, and the band (mean, min, max over the members) of the smoothed
hydrographs at x = 4.0 m (inflow) and 6.02 m (weir).  The lesson's "run this slope" button
calls `entry(run_pair(...))` too, so shipped and new runs have one format.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PATH = ROOT / "results" / "pond-slope.json"
SLOPES = (6.0, 8.0, 10.0, 12.0, 14.0)
COUNT, T_END = 4, 3.0
KEEP = ("count", "finished", "seed", "jitter", "peak_q_in", "peak_q_weir", "t_peak_in",
        "t_peak_weir", "peak_ratio", "members")


def _round(values, digits=5):
    return [round(float(v), digits) for v in values]


def entry(pair) -> dict:
    """What lesson 08 keeps of one `run_pair` result: per case (``pond``, ``no_pond``) the
    ensemble statistics and members' peaks, and the hydrograph band at both sections."""
    from mps.ensemble.stats import band
    out = {"pond_effect": pair["pond_effect"]}
    for tag in ("pond", "no_pond"):
        e = pair[tag]
        case = {k: e[k] for k in KEEP if k in e}
        bands = {}
        for name, section in (("inflow", 0), ("weir", 1)):
            b = band(e["records"], section)
            if b is not None:
                t, mean, lo, hi = b
                bands["t"] = _round(t, 4)
                bands[name] = dict(mean=_round(mean), min=_round(lo), max=_round(hi))
        case["band"] = bands
        out[tag] = case
    return out


def run_slope(slope, count=COUNT, t_end=T_END, workers=2, seed=0) -> dict:
    """One slope's pond/no-pond ensembles through the engine, as an `entry`."""
    from mps.ensemble import run_pair
    from mps.run import class_spec
    return entry(run_pair(class_spec(float(slope), count=count, t_end=t_end, seed=seed),
                          workers=workers))


def key(slope) -> str:
    return f"{float(slope):g}"


def load(path=PATH) -> dict:
    """The shipped file: {"slopes": {key(slope): entry}, "count", "t_end", "provenance"}."""
    return json.loads(Path(path).read_text())


def compute(slopes=SLOPES, count=COUNT, t_end=T_END, workers=2, seed=0, log=print) -> dict:
    from mps.output.provenance import provenance
    t0 = time.perf_counter()
    data = {}
    for s in slopes:
        t1 = time.perf_counter()
        data[key(s)] = run_slope(s, count, t_end, workers, seed)
        eff = data[key(s)]["pond_effect"]["difference"]
        log(f"slope {s:g} deg: pond effect on the weir peak {eff['value']:+.3f} m^2/s "
            f"[{eff['lo90']:+.3f}, {eff['hi90']:+.3f}] ({time.perf_counter() - t1:.0f} s)")
    cmd = (f"python -m mps.course.pond_slope --slopes {' '.join(key(s) for s in slopes)} "
           f"--count {count} --t-end {t_end:g} --workers {workers} --seed {seed}")
    return dict(scene="class_scene", count=count, t_end=t_end, seed=seed, slopes=data,
                wall_seconds=round(time.perf_counter() - t0, 1), provenance=provenance(cmd))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mps.course.pond_slope",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--slopes", type=float, nargs="+", default=list(SLOPES), metavar="DEG")
    ap.add_argument("--count", type=int, default=COUNT, help="members per case")
    ap.add_argument("--t-end", type=float, default=T_END, help="simulated seconds")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(PATH))
    a = ap.parse_args(argv)
    bad = [s for s in a.slopes if not 2.0 <= s <= 20.0]
    if bad:
        ap.error(f"--slopes {bad}: each slope must be in [2, 20] degrees")
    data = compute(a.slopes, a.count, a.t_end, a.workers, a.seed)
    Path(a.out).write_text(json.dumps(data, sort_keys=True, separators=(",", ":")) + "\n")
    print(f"wrote {a.out} ({len(a.slopes)} slopes, {data['wall_seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
