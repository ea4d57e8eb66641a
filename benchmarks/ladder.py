"""The convergence ladder of issue 28: the weir scene at l0 that divide its geometry (0.2,
0.4, 0.5 and 1.5 m, so the scene is the paper's at every rung), pond and no pond, the
adaptive step, 3 s, as a resumable sweep (`mps.sweep.sweep`).

    python -m benchmarks.ladder --out runs/ladder            # every rung, coarsest first
    python -m benchmarks.ladder --out runs/ladder --rungs 0.04 0.025

Every member also gauges the sensitivity sections (`SECTIONS`: the inflow at 4.0, 4.5 and
4.87 m, the crest at 5.98, 6.02 and 6.06 m) and keeps its raw 0.02 s series
(`mps.ensemble.member.form_record`), so every hydrograph form at every section is read from
the same members, without a rerun.  `python -m mps answer --collect runs/ladder` copies the
finished members (compacted) into results/ladder/members/ for the answer file.
"""
from __future__ import annotations

import argparse
import sys

from mps.scenes.weir import SECTIONS as WEIR   # the paper's inflow and crest sections

#: (l0 [m], members K per pond setting), coarsest first
RUNGS = ((0.04, 8), (0.025, 8), (0.02, 8), (0.0125, 8), (0.01, 8), (0.00625, 4))
#: the gauged sections [m]: the paper's 4.0 and 6.02 and the sensitivity study's
SECTIONS = (WEIR[0], 4.5, 4.87, 5.98, WEIR[1], 6.06)
T_END = 3.0
SEED = 0
#: every member's scene options: the full scene with the adaptive step (at most the
#: paper's 1 ms), the sensitivity sections
SCENE_KWARGS = dict(adaptive_dt=True, sections=SECTIONS)
#: the pond-level sensitivity: at l0 = 0.02 m, K = 4, the pond filled one l0 below the
#: crest (the crest itself is the ladder's own 0.02 m pond row); its members go to
#: OUT-pond-level (their tags would collide with the ladder's)
POND_LEVEL_L0, POND_LEVEL_K = 0.02, 4


def rungs(only=None):
    if not only:
        return list(RUNGS)
    want = [float(v) for v in only]
    out = [(l0, k) for l0, k in RUNGS if any(abs(l0 - w) < 1e-12 for w in want)]
    if len(out) != len(want):
        raise ValueError(f"rungs={only!r}: each must be one of "
                         f"{', '.join(f'{l0:g}' for l0, _ in RUNGS)}")
    return out


def pond_level_out(out) -> str:
    return f"{out.rstrip('/')}-pond-level"


def run(out, only=None, workers=None, pond_level=True):
    """Every rung (or those in ``only``) coarsest first; after the 0.02 m rung the
    pond-level members (`POND_LEVEL_L0`)."""
    from mps.sweep import sweep
    for l0, count in rungs(only):
        sweep([l0], "both", count, out, seed=SEED, t_end=T_END, workers=workers,
              scene_kwargs=dict(SCENE_KWARGS), plot=False)
        if pond_level and abs(l0 - POND_LEVEL_L0) < 1e-12:
            sweep([l0], "on", POND_LEVEL_K, pond_level_out(out), seed=SEED, t_end=T_END,
                  workers=workers, plot=False,
                  scene_kwargs=dict(SCENE_KWARGS, pond_level=0.2 - POND_LEVEL_L0))


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.ladder", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, help="the sweep's folder (resumable)")
    ap.add_argument("--rungs", nargs="+", help="only these l0 [m]")
    ap.add_argument("--workers", type=int, default=None)
    a = ap.parse_args(argv)
    try:
        run(a.out, a.rungs, a.workers)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
