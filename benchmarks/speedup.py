"""The class scene against its own stepping of issue 21's filing (``python -m mps bench
--speedup``): issue 21's target "class scene (3 s of flow) >= 2x faster than today's
engine in the same run", and each lever of its item 2 measured on its own.

Variants (`benchmarks.cases`): the frozen stepping (`FROZEN_CLASS`: the values of commit
eafcd29, run on today's code), today's class scene (`mps.scenes.weir.class_scene()` with
today's defaults and backend), the dashboard's default run of that commit
(`FROZEN_DASHBOARD`, for the record: the dashboard now runs the class scene's own step),
and each of `CLASS_LEVERS` alone on top of the frozen stepping.  All of them run
interleaved in rounds (each round runs every variant once, the order reversed every
other round, so that all see the same machine), ``repeats`` rounds; a variant's wall time
is its best run (the machine's noise only adds time), serial, numba, compile excluded;
beside it the process's CPU time of the run (best of its runs), which another process's
load does not add to (short of cache and memory-bus contention) on this shared machine.

Accuracy: the weir scene has no reference solution at this resolution and its flow is
chaotic, so "at equal error" is read two ways, both shown: the weir peak within
`benchmarks.courant.WEIR_BOUND` (5 %) of the frozen run's (the Courant sweep's bound), and
the peak ratio's change against the spread of a class ensemble's members (the ``ensemble``
rows of the same benchmark run, when they ran: `benchmarks.ensemble_rows`); and, for the levers
that change the flow and buy time (`CHECKED_LEVERS`), over ensembles of their own against
one of the frozen stepping (`ensemble_check`), since one chaotic run against another says
little.  No default changes here: a lever is only reported.
"""
from __future__ import annotations

import os
import time

import numpy as np

from benchmarks.cases import (CLASS_LEVERS, FROZEN_CLASS, FROZEN_DASHBOARD, log,
                              weir_measures)
from benchmarks.timing import TimedBackend, cpu_sample, machine_load

T_END = 3.0
TARGET = 2.0
TODAY = "class scene today (class_scene(), today's defaults)"


def variants(levers=CLASS_LEVERS):
    """[(name, Params changes or None for today's class scene, NumbaBackend keywords or
    None for today's backend, why)]: frozen, today, the frozen dashboard run, the levers."""
    fz, fb = FROZEN_CLASS["params"], FROZEN_CLASS["backend"]
    out = [(FROZEN_CLASS["label"], dict(fz), dict(fb), "the baseline"),
           (TODAY, None, None, "the target's numerator"),
           (FROZEN_DASHBOARD["label"], dict(FROZEN_DASHBOARD["params"]),
            dict(FROZEN_DASHBOARD["backend"]), "the dashboard's default run of that commit")]
    for name, p, b, why in levers:
        out.append((f"lever: {name}", dict(fz, **p), dict(fb, **b), why))
    return out


def run_one(params, backend_kw, t_end=T_END):
    """One serial numba run of the class scene (slope 10 deg, pond) with ``params`` (None:
    today's class scene as it is) on a NumbaBackend of ``backend_kw`` (None: today's
    backend by name); returns the run's record."""
    from mps.driver.simulate import run
    from mps.errors import SimulationUnstable
    from mps.scenes.weir import class_scene
    sc = class_scene() if params is None else class_scene(**params)
    if backend_kw is None:
        inner = "numba"
    else:
        from mps.fast import NumbaBackend
        from mps.physics.step import Constants
        inner = NumbaBackend(sc, sc.params, Constants.of(sc.params), **backend_kw)
    timed = TimedBackend(inner)
    before = cpu_sample()
    cpu = time.process_time()
    try:
        res = run(sc, t_end, backend=timed, snapshot_interval=t_end / 4)
    except SimulationUnstable as e:
        res = e.result
    cpu = time.process_time() - cpu
    load = machine_load(before, cpu_sample())
    load["load_1min"] = round(os.getloadavg()[0], 2)
    m = res.meta
    dts = np.asarray(res.series["dt"][1:], dtype=float)
    cg = np.asarray(res.series["cg_iterations"][1:], dtype=float)
    rec = dict(status=m["status"], wall_s=float(m["wall_seconds"]), cpu_s=cpu,
               steps=int(m["steps"]),
               t_reached=float(m["t_reached"]),
               mean_dt=float(dts.mean()) if len(dts) else float("nan"),
               cg_per_step=float(cg.mean()) if len(cg) else 0.0,
               rebuilds=getattr(timed.inner, "rebuilds", None), load=load)
    if m["status"] == "ok":
        e = weir_measures(sc, res)
        rec.update(peak_q_in=e["peak_q_in"], peak_q_weir=e["peak_q_weir"],
                   peak_ratio=e["peak_ratio"], t_peak_weir=e["t_peak_weir"])
    else:
        rec.update(peak_q_in=None, peak_q_weir=None, peak_ratio=None, t_peak_weir=None)
    return rec


def spread_of(ensemble_rows):
    """(sd of the pond members' peak ratio, sd of their weir peak) from the ``ensemble``
    rows of `benchmarks.ensemble_rows.benchmark_rows` (None where they did not run)."""
    sd = {}
    for r in ensemble_rows or ():
        if r.get("tag") == "pond" and r.get("key") in ("peak_ratio", "peak_q_weir"):
            sd[r["key"]] = r["value"]
    return sd.get("peak_ratio"), sd.get("peak_q_weir")


#: the levers that change the flow and buy time: their error is also judged over an
#: ensemble each (`ensemble_check`); a skin changes no result (bitwise), so it needs none
CHECKED_LEVERS = ("dt <= 3 ms", "Courant 0.3, dt <= 3 ms", "cg_tol 1e-4")


def _mean_sd(v):
    v = np.asarray([x for x in v if x is not None], dtype=float)
    if len(v) == 0:
        return float("nan"), float("nan")
    return float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else float("nan")


def ensemble_check(levers=CLASS_LEVERS, names=CHECKED_LEVERS, count=4, workers=2,
                   t_end=T_END, seed=0, execute=None, log=log):
    """The levers of ``names`` judged over ensembles, not single chaotic runs: K members
    with the pond (`mps.ensemble.member_specs`: the ensembles' seeded 1e-6 l0 jitter,
    member 0 unperturbed) of the frozen stepping and of each lever, on ``workers`` worker
    processes (``execute``: `mps.ensemble.execute`, tests pass a stand-in).  Per set: mean
    and sample sd of the peak ratio and the weir peak; per lever the difference of its
    means from the frozen ones with the standard error of that difference,
    sqrt(sd1^2/K1 + sd2^2/K2), and ``equal``: both differences within 2 standard errors
    (no evidence at K members that the lever moves the peaks)."""
    from mps.ensemble.member import member_specs
    from mps.run import class_spec
    if execute is None:
        from mps.ensemble import execute
    fz = FROZEN_CLASS["params"]
    sets = [(FROZEN_CLASS["label"], dict(fz))] + [
        (f"lever: {n}", dict(fz, **p)) for n, p, b, _ in levers if n in names and not b]
    rows = []
    for name, params in sets:
        specs = member_specs(class_spec(10.0, True, count=count, t_end=t_end, seed=seed,
                                        changes=params, backend="numba"), tag="pond")
        recs = execute(specs, workers=workers)
        ok = [r for r in recs if r.get("status") == "ok"]
        ratio, ratio_sd = _mean_sd([r.get("peak_ratio") for r in ok])
        q, q_sd = _mean_sd([r.get("peak_q_weir") for r in ok])
        rows.append(dict(variant=name, params=params, count=len(recs), ok=len(ok),
                         peak_ratio=ratio, peak_ratio_sd=ratio_sd, peak_q_weir=q,
                         peak_q_weir_sd=q_sd, member_wall_s=_mean_sd(
                             [r.get("wall_seconds") for r in ok])[0]))
        log(f"  speedup ensemble {name[:60]:60s} {len(ok)}/{len(recs)} ok  ratio "
            f"{ratio:.3f} +- {ratio_sd:.3f}  q_weir {q:.4f} +- {q_sd:.4f}")
    base = rows[0]
    for r in rows:
        for key in ("peak_ratio", "peak_q_weir"):
            d = r[key] - base[key]
            se = float(np.sqrt(r[f"{key}_sd"] ** 2 / max(r["ok"], 1) +
                               base[f"{key}_sd"] ** 2 / max(base["ok"], 1)))
            r[f"d_{key}"], r[f"se_{key}"] = d, se
        r["equal"] = bool(r["ok"] == r["count"] and all(
            np.isfinite(r[f"se_{k}"]) and abs(r[f"d_{k}"]) <= 2 * r[f"se_{k}"]
            for k in ("peak_ratio", "peak_q_weir")))
    return rows


def class_speedup(repeats=3, levers=CLASS_LEVERS, t_end=T_END, ensemble=None,
                  runner=run_one, check=CHECKED_LEVERS, check_kw=None, log=log):
    """dict(row=the target's row, variants=one row per variant, ensembles=the
    `ensemble_check` of the levers of ``check``); see the module docstring.
    ``ensemble``: the same run's ensemble rows (the members' spread);
    ``runner(params, backend_kw, t_end)`` runs one variant (tests pass a stand-in);
    ``check_kw``: keywords of `ensemble_check` (tests: a stand-in ``execute``)."""
    from benchmarks.courant import WEIR_BOUND
    vs = variants(levers)
    runs = {name: [] for name, *_ in vs}
    for k in range(max(1, int(repeats))):
        order = vs if k % 2 == 0 else vs[::-1]
        for name, p, b, _why in order:
            r = runner(p, b, t_end)
            runs[name].append(r)
            log(f"  speedup #{k + 1} {name[:60]:60s} {r['status']:8s} {r['wall_s']:7.2f} s "
                f"{r['steps']:5d} steps  ratio {r['peak_ratio']}")
    sd_ratio, sd_q = spread_of(ensemble)
    best = {name: min(rs, key=lambda r: r["wall_s"]) for name, rs in runs.items()}
    cpu = {name: min(x["cpu_s"] for x in rs) for name, rs in runs.items()}
    base = best[FROZEN_CLASS["label"]]
    base_cpu = cpu[FROZEN_CLASS["label"]]
    rows = []
    for name, p, b, why in vs:
        r = best[name]
        row = dict(variant=name, why=why, params=p, backend=b, status=r["status"],
                   wall_s=r["wall_s"], walls=[x["wall_s"] for x in runs[name]],
                   steps=r["steps"], mean_dt=r["mean_dt"], cg_per_step=r["cg_per_step"],
                   rebuilds=r["rebuilds"], peak_q_in=r["peak_q_in"],
                   peak_q_weir=r["peak_q_weir"], peak_ratio=r["peak_ratio"],
                   speedup=base["wall_s"] / r["wall_s"] if r["wall_s"] > 0 else None,
                   cpu_s=cpu[name], cpus=[x["cpu_s"] for x in runs[name]],
                   speedup_cpu=base_cpu / cpu[name] if cpu[name] > 0 else None,
                   load=r["load"],
                   load_max=max((x["load"].get("load_1min") or 0.0) for x in runs[name]))
        ok = r["status"] == "ok" and base["status"] == "ok"
        row["dq_weir"] = (r["peak_q_weir"] / base["peak_q_weir"] - 1.0
                          if ok and base["peak_q_weir"] else None)
        row["dratio"] = r["peak_ratio"] - base["peak_ratio"] if ok else None
        row["within_bound"] = bool(ok and abs(row["dq_weir"]) <= WEIR_BOUND)
        row["within_spread"] = (None if sd_ratio is None or not ok else
                                bool(abs(row["dratio"]) <= 2 * sd_ratio))
        rows.append(row)
    today = best[TODAY]
    ratio = base["wall_s"] / today["wall_s"]
    row = dict(case="class scene 3 s, today against the frozen stepping of eafcd29",
               frozen=FROZEN_CLASS["label"], frozen_commit=FROZEN_CLASS["commit"],
               frozen_wall_s=base["wall_s"], today_wall_s=today["wall_s"],
               frozen_peak_ratio=base["peak_ratio"], today_peak_ratio=today["peak_ratio"],
               frozen_peak_q_weir=base["peak_q_weir"], today_peak_q_weir=today["peak_q_weir"],
               frozen_steps=base["steps"], today_steps=today["steps"],
               ratio=ratio, target=TARGET, meets=bool(ratio >= TARGET),
               frozen_cpu_s=base_cpu, today_cpu_s=cpu[TODAY], ratio_cpu=base_cpu / cpu[TODAY],
               repeats=int(repeats), weir_bound=WEIR_BOUND,
               spread_sd_peak_ratio=sd_ratio, spread_sd_peak_q_weir=sd_q,
               load=today["load"], frozen_load=base["load"])
    ens = (ensemble_check(levers, names=check, t_end=t_end, log=log, **(check_kw or {}))
           if check else [])
    return dict(row=row, variants=rows, ensembles=ens)


def _f(v, fmt=".3f"):
    return "-" if v is None else format(v, fmt)


def markdown(sp):
    """The speedup section of bench.md."""
    return "## Class scene against its stepping of issue 21's filing\n\n" + table(sp)


def table(sp):
    """The sentence with the target's row and the variants' table (bench.md, README)."""
    from benchmarks.ensemble_rows import fmt_load
    r = sp["row"]
    sd = ("" if r["spread_sd_peak_ratio"] is None else
          f"; the class ensemble's members (pond) spread by sd {r['spread_sd_peak_ratio']:.3f}"
          f" in the peak ratio")
    lines = [f"Frozen: {r['frozen']}; best of {r['repeats']} interleaved runs each, serial. "
             f"Today {r['today_wall_s']:.2f} s against frozen {r['frozen_wall_s']:.2f} s: "
             f"**{r['ratio']:.2f}x** (target >= {r['target']:g}: "
             f"{'met' if r['meets'] else 'not met'}; by the process's CPU time, robust to "
             f"the other processes' load: {r['ratio_cpu']:.2f}x); peak ratio today "
             f"{_f(r['today_peak_ratio'])}, frozen {_f(r['frozen_peak_ratio'])}{sd}.", "",
             "| variant | status | wall [s] (best) | speedup vs frozen | CPU [s] (best) | "
             "speedup (CPU) | steps | mean dt [ms] | CG it/step | rebuilds | peak ratio | "
             "Δ ratio | Δ q_weir | q_weir within 5% / ratio within 2 sd of the members | "
             "machine |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for v in sp["variants"]:
        dq = "-" if v["dq_weir"] is None else f"{100 * v['dq_weir']:+.1f}%"
        dr = "-" if v["dratio"] is None else f"{v['dratio']:+.3f}"
        wi = ("yes" if v["within_bound"] else "no") + " / " + (
            "-" if v["within_spread"] is None else "yes" if v["within_spread"] else "no")
        lines.append(f"| {v['variant']} | {v['status']} | {v['wall_s']:.2f} | "
                     f"{_f(v['speedup'], '.2f')} | {v['cpu_s']:.2f} | "
                     f"{_f(v['speedup_cpu'], '.2f')} | {v['steps']} | {1e3 * v['mean_dt']:.3f} | "
                     f"{v['cg_per_step']:.1f} | {_f(v['rebuilds'], 'd')} | "
                     f"{_f(v['peak_ratio'])} | {dr} | {dq} | {wi} | {fmt_load(v['load'])} |")
    if sp.get("ensembles"):
        e0 = sp["ensembles"][0]
        lines += ["", f"The levers that change the flow, judged over ensembles ({e0['count']} "
                  "members with the pond each, the ensembles' seeded jitter; Δ: the lever's "
                  "mean minus the frozen mean ± the standard error of that difference; equal: "
                  "both within 2 standard errors):", "",
                  "| variant | members ok | peak ratio (mean ± sd) | weir peak [m²/s] (mean ± "
                  "sd) | Δ ratio | Δ weir peak | equal |", "|---|---|---|---|---|---|---|"]
        for e in sp["ensembles"]:
            lines.append(
                f"| {e['variant']} | {e['ok']}/{e['count']} | {e['peak_ratio']:.3f} ± "
                f"{e['peak_ratio_sd']:.3f} | {e['peak_q_weir']:.4f} ± {e['peak_q_weir_sd']:.4f}"
                f" | {e['d_peak_ratio']:+.3f} ± {e['se_peak_ratio']:.3f} | "
                f"{e['d_peak_q_weir']:+.4f} ± {e['se_peak_q_weir']:.4f} | "
                f"{'yes' if e['equal'] else 'no'} |")
    return "\n".join(lines) + "\n"
