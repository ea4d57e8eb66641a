"""Issue 26's rows (``python -m benchmarks.speed26 [--quick] [--out DIR]``): this engine
against its own stepping frozen at the issue's filing (commit `FROZEN_COMMIT`), side by
side, and each lever alone.

The frozen stepping is the frozen *code*: ``git archive FROZEN_COMMIT mps`` unpacked into
OUT (`frozen_tree`) and put first on the ``PYTHONPATH`` of its runs, so nothing later in
the engine leaks into it.  Every run is its own interpreter (`benchmarks.speed_run`),
after a warm-up that loads the compiled kernels from the cache; the variants run
interleaved in rounds (the order reversed every other round, as ``bench --speedup``
does), ``repeats`` rounds; a row takes the variant's best run (the machine's noise only
adds time) and keeps every run's load.  Times are wall and process CPU inside the step
(the driver's gauges excluded); the ensemble row is the click's wall time, worker start
included.  No test asserts a time: the rows are what the machine gave, with its load.

Rows (`VARIANTS`): the paper scene (full channel, l0 = 0.02 m, fixed 1 ms, 3 s) and the
class geometry at l0 = 0.02 m (single run, and the K = 4 click on 2 workers), frozen and
today; a member of the ladder's finest rung (l0 = 0.00625 m, adaptive step, one round:
`MAX_ROUNDS`); the levers alone on today's engine (the CG tolerance, 2 threads with the
engine's short spin and with the passive wait it used before: `VARIANT_ENV`).  The levers
that change the flow are judged by their peaks over the K = 4 clicks (`lever_peaks`) and,
with ``--levers``, over K = 8 members of the ladder's 0.02 m rung (`benchmarks.levers`).
Results are written to OUT/speed26.json, resumable: a run already there is not redone.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: the engine as issue 26 was filed (main at its filing)
FROZEN_COMMIT = "ead98e7"
#: the engine as the second session on the issue began (main at 4311317): its rows show
#: what that session's changes alone gave, side by side
START_COMMIT = "4311317"
#: issue 26's targets: paper scene ms per step on one core, the K = 4 class click's wall
TARGET_MS, TARGET_CLICK_S = 1.6, 10.0
#: issue 26's threads target: the paper scene at l0 = 0.02 m on 2 threads, x the serial step
TARGET_THREADS = 1.6
T_END = 3.0
#: (key, case, tree, l0, Params changes, NumbaBackend keywords, why)
VARIANTS = [
    ("paper frozen", "paper", "frozen", 0.02, {}, {}, "the baseline"),
    ("paper today", "paper", "today", 0.02, {}, {}, "this branch, defaults"),
    ("paper cg_tol 1e-6", "paper", "today", 0.02, dict(cg_tol=1e-6), {},
     "lever: CG tolerance 1e-6 (default 1e-8)"),
    ("paper cg_tol 1e-4", "paper", "today", 0.02, dict(cg_tol=1e-4), {},
     "lever: CG tolerance 1e-4"),
    ("paper 2 threads", "paper", "today", 0.02, {}, dict(threads=2, guard=False),
     "lever: 2 threads, every step threaded (no guard)"),
    ("paper 2 threads passive", "paper", "today", 0.02, {}, dict(threads=2, guard=False),
     "the same with the passive wait the engine used before (OMP_WAIT_POLICY=PASSIVE)"),
    ("paper 4311317", "paper", "commit:" + START_COMMIT, 0.02, {}, {},
     "main as the second session began (its changes alone: today against this row)"),
    ("class frozen", "class", "frozen", 0.02, {}, {}, "the baseline"),
    ("class 4311317", "class", "commit:" + START_COMMIT, 0.02, {}, {},
     "main as the second session began"),
    ("class today", "class", "today", 0.02, {}, {}, "this branch, defaults"),
    ("class cg_tol 1e-4", "class", "today", 0.02, dict(cg_tol=1e-4), {},
     "lever: CG tolerance 1e-4"),
    ("member frozen", "member", "frozen", 0.00625, dict(adaptive_dt=True), {},
     "the finest ladder rung's member (paper scene, adaptive step): the baseline"),
    ("member today", "member", "today", 0.00625, dict(adaptive_dt=True), {},
     "the finest ladder rung's member, this branch"),
]
#: variants run at most this many rounds (a member of the finest ladder rung, l0 =
#: 0.00625 m: 22,763 particles, ~12,000 adaptive steps, some 5 min each on this machine)
MAX_ROUNDS = {"member frozen": 1, "member today": 1}
#: the process environment of a variant's runs, on top of this one's
VARIANT_ENV = {"paper 2 threads passive": {"OMP_WAIT_POLICY": "PASSIVE"}}
#: the K = 4 clicks (key, tree, Params changes)
CLICKS = [("click frozen", "frozen", {}), ("click today", "today", {}),
          ("click cg_tol 1e-4", "today", dict(cg_tol=1e-4)),
          ("click cg_tol 1e-6", "today", dict(cg_tol=1e-6))]


def frozen_tree(out, commit=FROZEN_COMMIT, root=ROOT):
    """``mps/`` of ``commit`` unpacked into OUT/frozen-COMMIT (once); returns the folder."""
    dest = Path(out) / f"frozen-{commit}"
    if (dest / "mps" / "__init__.py").exists():
        return dest
    dest.mkdir(parents=True, exist_ok=True)
    arch = subprocess.run(["git", "-C", str(root), "archive", commit, "mps"],
                          capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=arch, check=True)
    return dest


def run_spec(spec, tree, out, timeout=3600):
    """One run of ``spec`` in its own interpreter on ``tree`` ("today", "frozen", or
    "commit:REV" for the engine of another commit, unpacked as `frozen_tree` does)."""
    env = dict(os.environ)
    path = [str(ROOT)]
    if tree == "frozen":
        path.insert(0, str(frozen_tree(out)))
    elif tree.startswith("commit:"):
        path.insert(0, str(frozen_tree(out, tree.split(":", 1)[1])))
    env["PYTHONPATH"] = os.pathsep.join(path)
    env.update(spec.get("env") or {})
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "speed_run.py"),
                        json.dumps(spec)], capture_output=True, text=True, env=env,
                       timeout=timeout, cwd=str(out))
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("{")]
    if r.returncode != 0 or not lines:
        return dict(status="error", error=(r.stderr or r.stdout)[-400:])
    return json.loads(lines[-1])


def _finite(v):
    """NaN -> None (bench.json is strict JSON)."""
    if isinstance(v, float) and not np.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _finite(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_finite(x) for x in v]
    return v


def _load(path):
    return json.loads(path.read_text()) if path.exists() else dict(runs={})


def measure(out, repeats=3, t_end=T_END, clicks=True, click_repeats=1, log=print,
            only=None):
    """Run every variant ``repeats`` times interleaved, the K = 4 clicks in the first
    ``click_repeats`` rounds (resumable in OUT/speed26.json); ``only``: the keys to run
    (None: all)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "speed26.json"
    data = _load(path)
    runs = data["runs"]
    jobs = [(k, dict(case=c, l0=l0, t_end=t_end, params=p, backend=b,
                     **({"env": VARIANT_ENV[k]} if k in VARIANT_ENV else {})), tree,
             min(repeats, MAX_ROUNDS.get(k, repeats)))
            for k, c, tree, l0, p, b, _ in VARIANTS]
    if clicks:
        jobs += [(k, dict(case="ensemble", l0=0.02, t_end=t_end, count=4, workers=2,
                          params=p), tree, click_repeats) for k, tree, p in CLICKS]
    if only is not None:
        unknown = set(only) - {k for k, *_ in jobs}
        if unknown:
            raise ValueError(f"variants {sorted(unknown)} are not among "
                             f"{[k for k, *_ in jobs]}")
        jobs = [j for j in jobs if j[0] in set(only)]
    for r in range(max(repeats, click_repeats if clicks else 0)):
        for key, spec, tree, reps in (jobs if r % 2 == 0 else jobs[::-1]):
            have = runs.setdefault(key, [])
            if len(have) > r or r >= reps:
                continue
            t = time.perf_counter()
            rec = _finite(run_spec(spec, tree, out))
            rec.update(round=r, tree=tree, spec=spec,
                       utc=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()))
            have.append(rec)
            path.write_text(json.dumps(data, indent=1))
            log(f"  speed26 {key:22s} round {r}: {rec.get('status')} "
                f"{rec.get('ms_per_step', float('nan')):.3f} ms/step "
                f"cpu {rec.get('cpu_ms_per_step', float('nan')):.3f} "
                f"cg {rec.get('cg_per_step', float('nan')):.2f} wall {rec.get('wall_s', 0):.1f} s "
                f"load {rec.get('load_1min')} ({time.perf_counter() - t:.0f} s)")
    return data


def best(recs, key="ms_per_step"):
    ok = [r for r in recs if r.get("status") == "ok" and r.get(key) is not None]
    return min(ok, key=lambda r: r[key]) if ok else None


def _mean_sd(v):
    v = np.asarray([x for x in v if x is not None], dtype=float)
    if len(v) == 0:
        return None, None
    return float(v.mean()), (float(v.std(ddof=1)) if len(v) > 1 else None)


def rows(data):
    """The bench.json ``speed26`` section from the measured runs: ``steps`` (ms per step,
    CPU ms per step, CG iterations, ratio to the frozen run of the same scene, target),
    ``clicks`` (the K = 4 click's wall time, peaks mean +- sd) and ``lever_peaks``
    (each flow-changing lever's peak ratio against the frozen ensemble's, in standard
    errors of the difference)."""
    runs = data["runs"]
    steps = []
    for key, case, tree, l0, p, b, why in VARIANTS:
        bst = best(runs.get(key, []))
        if bst is None:
            continue
        base = best(runs.get(f"{case} frozen", []))
        cpu_best = best(runs.get(key, []), "cpu_ms_per_step")
        loads = [r["load_1min"][0] for r in runs.get(key, []) if r.get("load_1min")]
        row = dict(variant=key, case=case, l0=l0, why=why, params=p, backend=b,
                   n_particles=bst["n_particles"], steps=bst["steps"],
                   ms_per_step=bst["ms_per_step"],
                   cpu_ms_per_step=cpu_best["cpu_ms_per_step"],
                   cg_per_step=bst["cg_per_step"], peak_ratio=bst.get("peak_ratio"),
                   runs=len(runs[key]), load_1min=[min(loads), max(loads)] if loads else None)
        if base is not None:
            row["speedup_wall"] = base["ms_per_step"] / bst["ms_per_step"]
            row["speedup_cpu"] = (best(runs[f"{case} frozen"], "cpu_ms_per_step")
                                  ["cpu_ms_per_step"] / row["cpu_ms_per_step"])
        start = best(runs.get(f"{case} {START_COMMIT}", []), "cpu_ms_per_step")
        if start is not None:
            row["speedup_cpu_start"] = start["cpu_ms_per_step"] / row["cpu_ms_per_step"]
        if key == "paper today":
            row["target_ms"] = TARGET_MS
            row["meets"] = bool(bst["ms_per_step"] <= TARGET_MS)
        serial = best(runs.get("paper today", []))
        if key == "paper 2 threads" and serial is not None:
            # wall time (two cores against one): the best runs, and each round's pair
            row["x_serial"] = serial["ms_per_step"] / bst["ms_per_step"]
            mine = {r.get("round"): r for r in runs[key] if r.get("status") == "ok"}
            row["x_serial_rounds"] = [
                r["ms_per_step"] / mine[r["round"]]["ms_per_step"]
                for r in runs["paper today"]
                if r.get("status") == "ok" and r.get("round") in mine]
        steps.append(row)
    clicks = []
    for key, tree, p in CLICKS:
        recs = [r for r in runs.get(key, []) if r.get("status") == "ok"]
        if not recs:
            continue
        bst = min(recs, key=lambda r: r["wall_s"])
        pr = [x for r in recs for x in r["peak_ratio"]][:bst["count"]]
        q = [x for r in recs for x in r["peak_q_weir"]][:bst["count"]]
        m, sd = _mean_sd(bst["peak_ratio"])
        qm, qsd = _mean_sd(bst["peak_q_weir"])
        clicks.append(dict(variant=key, tree=tree, params=p, count=bst["count"],
                           workers=bst["workers"], threads_per_member=1,
                           wall_s=bst["wall_s"], target_s=TARGET_CLICK_S,
                           meets=bool(bst["wall_s"] <= TARGET_CLICK_S),
                           peak_ratio=m, peak_ratio_sd=sd, peak_q_weir=qm,
                           peak_q_weir_sd=qsd, members_peak_ratio=pr, members_q_weir=q,
                           runs=len(recs), load_1min=bst["load_1min"]))
    peaks = []
    base = next((c for c in clicks if c["variant"] == "click frozen"), None)
    for c in clicks:
        if base is None or c is base or c["peak_ratio"] is None:
            continue
        se = np.sqrt(sum((x["peak_ratio_sd"] or 0.0) ** 2 / x["count"] for x in (c, base)))
        d = c["peak_ratio"] - base["peak_ratio"]
        peaks.append(dict(variant=c["variant"], d_peak_ratio=d, se=float(se),
                          equal=bool(abs(d) <= 2 * se) if se > 0 else bool(d == 0)))
    return dict(frozen_commit=FROZEN_COMMIT, steps=steps, clicks=clicks, lever_peaks=peaks)


def targets(sec):
    """How far each of issue 26's targets is from today's best row: (what, measured,
    target, factor still to gain; <= 1 means met).  The step is read in CPU ms (the wall
    time of one step on this shared machine is mostly the other processes' load); the
    click in wall seconds, as the class sees it."""
    out = []
    paper = next((r for r in sec["steps"] if r["variant"] == "paper today"), None)
    if paper is not None:
        out.append(("paper scene l0 = 0.02 m, CPU ms per step", paper["cpu_ms_per_step"],
                    TARGET_MS, paper["cpu_ms_per_step"] / TARGET_MS))
    thr = next((r for r in sec["steps"] if r["variant"] == "paper 2 threads"
                and r.get("x_serial")), None)
    if thr is not None:
        rounds = thr.get("x_serial_rounds") or []
        what = "2 threads on the paper scene l0 = 0.02 m, x the serial step (wall, best runs"
        if rounds:
            what += (f"; each round's pair: median {float(np.median(rounds)):.2f}x, "
                     f"{min(rounds):.2f}-{max(rounds):.2f}x")
        out.append((what + ")", thr["x_serial"], TARGET_THREADS,
                    TARGET_THREADS / thr["x_serial"]))
    click = next((c for c in sec["clicks"] if c["variant"] == "click today"), None)
    if click is not None:
        out.append(("K = 4 class click at l0 = 0.02 m, wall s", click["wall_s"],
                    TARGET_CLICK_S, click["wall_s"] / TARGET_CLICK_S))
    return out


def table(sec):
    """The speed26 section as Markdown (the README's speed section, `benchmarks.readme`)."""
    f = lambda v, fmt=".2f": "-" if v is None else format(v, fmt)
    lines = [f"Against the stepping frozen at {sec['frozen_commit']} (its code, run side by "
             "side, interleaved, best of the rounds; wall and CPU ms inside the step; the "
             "load is the 1-minute load average on this 2-core machine during the runs).",
             "", "| variant | N | steps | runs | ms/step | CPU ms/step | CG it/step | x frozen "
             f"(wall / CPU) | x {START_COMMIT} (CPU) | peak ratio | load |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in sec["steps"]:
        sp = (f"{f(r.get('speedup_wall'))} / {f(r.get('speedup_cpu'))}"
              if r.get("speedup_wall") else "-")
        ld = "-" if not r.get("load_1min") else f"{r['load_1min'][0]:.1f}-{r['load_1min'][1]:.1f}"
        lines.append(f"| {r['variant']} | {r['n_particles']} | {r['steps']} | {r['runs']} | "
                     f"{f(r['ms_per_step'], '.3f')} | {f(r['cpu_ms_per_step'], '.3f')} | "
                     f"{f(r['cg_per_step'])} | {sp} | {f(r.get('speedup_cpu_start'))} | "
                     f"{f(r['peak_ratio'], '.3f')} | {ld} |")
    if sec["clicks"]:
        lines += ["", "The K = 4 class click at l0 = 0.02 m (2 workers, 1 thread each; wall "
                  "time of the click, worker start included; target 10 s):", "",
                  "| click | wall s | peak ratio, mean +- sd | weir peak, mean +- sd | load |",
                  "|---|---|---|---|---|"]
        for c in sec["clicks"]:
            lines.append(f"| {c['variant']} | {c['wall_s']:.1f} | {f(c['peak_ratio'], '.3f')}"
                         f" +- {f(c['peak_ratio_sd'], '.3f')} | {f(c['peak_q_weir'], '.4f')} "
                         f"+- {f(c['peak_q_weir_sd'], '.4f')} | "
                         f"{c['load_1min'][0]:.1f}-{c['load_1min'][1]:.1f} |")
    tg = targets(sec)
    if tg:
        lines += ["", "Targets (issue 26) against today's best run:", ""]
        for what, got, want, factor in tg:
            lines.append(f"- {what}: {got:.2f} against {want:g}: "
                         + ("met" if factor <= 1 else f"missed by {factor:.2f}x"))
    for prof in sec.get("profiles", []):
        lines += ["", f"Profile of today's step ({prof['scene']} scene, l0 = {prof['l0']:g} m, "
                  f"{prof['steps']} steps, {prof['clock']} time: {prof['step_ms']:.3f} ms per "
                  f"step, {prof['cg_per_step']:.2f} CG iterations; `python -m "
                  "benchmarks.stage_profile`):", "", "| stage | ms/step | share |",
                  "|---|---|---|"]
        for k, v in sorted(prof["stages"].items(), key=lambda kv: -kv[1]):
            lines.append(f"| {k} | {v:.3f} | {100 * prof['share'][k]:.1f}% |")
    if sec["lever_peaks"]:
        lines += ["", "Levers that change the flow, judged over the K = 4 ensembles (difference"
                  " of the mean peak ratio from the frozen click's, and its standard error):",
                  ""]
        for p in sec["lever_peaks"]:
            lines.append(f"- {p['variant']}: {p['d_peak_ratio']:+.3f} +- {p['se']:.3f} "
                         f"({'within' if p['equal'] else 'outside'} 2 standard errors)")
    from benchmarks.levers import table as lever_table
    lines += lever_table(sec.get("lever_ensembles") or [])
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="bench-out")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--t-end", type=float, default=T_END)
    ap.add_argument("--no-clicks", action="store_true")
    ap.add_argument("--click-repeats", type=int, default=1)
    ap.add_argument("--variants", nargs="+", default=None, metavar="KEY",
                    help="run only these variants and clicks (default: all)")
    ap.add_argument("--profile", nargs="*", default=[],
                    help="stage profiles (`benchmarks.stage_profile --json`) to add")
    ap.add_argument("--levers", default=None, metavar="FILE",
                    help="the levers judged over ensembles (`benchmarks.levers`' levers.json)"
                         " to add to the section")
    ap.add_argument("--render-only", action="store_true",
                    help="no new runs: the rows of the runs already in OUT/speed26.json")
    a = ap.parse_args(argv)
    if a.render_only:
        data = _load(Path(a.out) / "speed26.json")
    else:
        data = measure(a.out, a.repeats, a.t_end, clicks=not a.no_clicks,
                       click_repeats=a.click_repeats,
                       log=lambda m: print(m, file=sys.stderr, flush=True),
                       only=a.variants)
    sec = rows(data)
    sec["profiles"] = [_finite(json.loads(Path(f).read_text())) for f in a.profile]
    if a.levers:
        sec["lever_ensembles"] = _finite(json.loads(Path(a.levers).read_text()))
    (Path(a.out) / "speed26-rows.json").write_text(json.dumps(sec, indent=1))
    # a bench.json of this section alone, for ``python -m mps report --adopt bench FILE``
    rounds = [r["round"] for recs in data["runs"].values() for r in recs if "round" in r]
    done = sorted((r for recs in data["runs"].values() for r in recs
                   if r.get("utc") and r.get("load_1min")), key=lambda r: r["utc"])
    machine = dict(cpus=os.cpu_count(),
                   when=f"{done[0]['utc']} - {done[-1]['utc']}" if done else "-",
                   load_before=round(done[0]["load_1min"][0], 2) if done else None,
                   load_after=round(done[-1]["load_1min"][-1], 2) if done else None)
    (Path(a.out) / "bench-speed26.json").write_text(json.dumps(dict(
        mode="speed26", machine=machine, speed26=sec,
        command=f"python -m benchmarks.speed26 --repeats {a.repeats} --click-repeats "
                f"{a.click_repeats} --t-end {a.t_end:g} ({max(rounds) + 1 if rounds else 0} "
                f"round(s) of the variants done)"), indent=1))
    print(table(sec))
    return 0


if __name__ == "__main__":
    sys.exit(main())
