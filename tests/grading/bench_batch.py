"""How long a class takes to grade: this grader against another commit's, side by side.

    python tests/grading/bench_batch.py [--count 40] [--rounds 2] [--jobs 2] [--base COMMIT]

Makes ``--count`` submissions (`make_batch.make`), exports the grader of ``--base``
(default ead98e7, the grader before issue 30: workers forked from a zygote, no copy of the
student's files, no similarity report) with ``git archive`` into a temporary folder, and
grades the same submissions with both, alternating (base, this, base, this, ...) so that
both see the same load.  Prints one row per run (wall seconds and the CPU seconds of the
grading process and its children) and the ratio of the medians, this / base.  The times
are only comparable within one run of this script (a shared machine).
"""
from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

GRADING = Path(__file__).resolve().parent
ROOT = GRADING.parents[1]
sys.path.insert(0, str(GRADING))


def grade(root: Path, subs: Path, out: Path, jobs: int, timeout: float):
    """(wall s, cpu s) of one ``pytest tests/grading --submissions`` run from ``root``."""
    env = dict(os.environ, PYTHONPATH=str(root), PYTHONDONTWRITEBYTECODE="1")
    env.pop("PYTEST_ADDOPTS", None)
    cmd = [sys.executable, "-m", "pytest", "tests/grading", "-q", "-p", "no:cacheprovider",
           f"--submissions={subs}", f"--gradebook={out / 'grades.csv'}",
           f"--grading-jobs={jobs}", f"--grading-timeout={timeout:g}"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    proc = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True,
                          timeout=3600)   # hang guard
    wall = time.monotonic() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode != 0:
        raise RuntimeError(f"grading from {root} failed:\n{proc.stdout[-2000:]}{proc.stderr[-2000:]}")
    return wall, cpu


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--count", type=int, default=40)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=10.0)
    ap.add_argument("--base", default="ead98e7")
    args = ap.parse_args(argv)
    if args.count < 1 or args.rounds < 1 or args.jobs < 1:
        ap.error("--count, --rounds and --jobs must be >= 1")
    import make_batch
    with tempfile.TemporaryDirectory(prefix="bench-batch-") as tmp:
        tmp = Path(tmp)
        base = tmp / "base"
        base.mkdir()
        archive = subprocess.run(["git", "archive", args.base, "tests/grading", "lessons",
                                  "mps"], cwd=ROOT, capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(base)], input=archive, check=True)
        subs = tmp / "subs"
        make_batch.make(subs, args.count)
        n = sum(1 for p in subs.iterdir() if p.is_dir())
        rows = []
        for r in range(args.rounds):
            for label, root in ((f"base {args.base}", base), ("this", ROOT)):
                out = tmp / f"out-{label.split()[0]}-{r}"
                wall, cpu = grade(root, subs, out, args.jobs, args.timeout)
                extra = " + similarity.csv, summary.md" if (out / "similarity.csv").exists() \
                    else ""
                rows.append((label, r, wall, cpu))
                print(f"| {label:<14} | round {r + 1} | {n} students | {wall:7.1f} s wall | "
                      f"{cpu:7.1f} s CPU |{extra}", flush=True)
        med = {k: (statistics.median(w for lb, _, w, _ in rows if lb.startswith(k)),
                   statistics.median(c for lb, _, _, c in rows if lb.startswith(k)))
               for k in ("base", "this")}
        print(f"median this / base: wall {med['this'][0] / med['base'][0]:.2f}, "
              f"CPU {med['this'][1] / med['base'][1]:.2f} ({args.jobs} jobs, load average "
              f"{os.getloadavg()[0]:.1f} at the end)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
