"""The benchmark's cases: the grids (l0 ladders, solver tolerances, source terms, the
weir's switches), running one grid, and the error measures of each case.
"""
from __future__ import annotations

import sys

import numpy as np

from benchmarks.timing import (cpu_sample, interleaved, machine_load, peak_memory_mb,
                               run_timed, warm)

MM_T_END = 0.2


def front_measures(t, front):
    """Aligned and raw RMS front error and the clock shift (`mps.validation.front_errors`),
    and the front speed dZ/dT after T = 1.5 (experiment: 1.30; a least-squares slope)."""
    from mps.validation import front_errors
    from mps.scenes import MM_A
    try:
        e = front_errors(t, front)
    except ValueError as err:
        return dict(rms_aligned=float("nan"), rms_raw=float("nan"), shift_T=float("nan"),
                    speed_after_1_5=float("nan"), error=str(err))
    T = np.asarray(t) * np.sqrt(2 * 9.81 / MM_A)
    Z = np.maximum.accumulate(np.asarray(front) / MM_A)
    late = T >= 1.5
    speed = float(np.polyfit(T[late], Z[late], 1)[0]) if late.sum() >= 2 else float("nan")
    return dict(rms_aligned=e["rms_aligned"], rms_raw=e["rms_raw"], shift_T=e["time_shift_T"],
                speed_after_1_5=speed)


def fmt_errors(e):
    """A run's error measures as ``name=value, ...`` (the log line and the table)."""
    if not e:
        return ""
    keys = [k for k in ("error_mean", "error_std", "surface_drift_l0", "rms_aligned", "rms_raw",
                        "peak_q_in", "peak_q_weir", "peak_ratio", "volume_closure", "error")
            if k in e]
    return ", ".join(f"{k}={e[k]:.4g}" for k in keys)


def record(case, variant, backend, scene, res, engine, extra_errors, t_end):
    m = res.meta
    engine_s, engine_cpu = engine
    steps = max(int(m["steps"]), 1)
    n = int(sum(scene.counts().values()))
    cg = np.asarray(res.series["cg_iterations"][1:], dtype=float)
    return dict(case=case, variant=variant, backend=backend, l0=float(scene.l0),
                n_particles=n, n_fluid=int(scene.counts()["fluid"]),
                cg_tol=float(scene.params.cg_tol), source=scene.params.source,
                compressibility=float(scene.params.compressibility),
                t_end=float(t_end), t_reached=float(m["t_reached"]), status=m["status"],
                steps=steps, wall_s=float(m["wall_seconds"]), engine_s=float(engine_s),
                ms_per_step=1e3 * m["wall_seconds"] / steps,
                engine_ms_per_step=1e3 * engine_s / steps,
                engine_cpu_ms_per_step=1e3 * engine_cpu / steps,
                particle_steps_per_s=float(m["particle_steps_per_second"]),
                engine_particle_steps_per_s=(n * steps / engine_s if engine_s > 0 else 0.0),
                cg_iterations_per_step=float(cg.mean()) if len(cg) else 0.0,
                threads=int(m.get("threads", 1)), peak_mb=None, errors=extra_errors)


def tank_errors(scene, res):
    from mps.validation import hydrostatic_errors
    e = hydrostatic_errors(res)
    kind0 = res.snapshots["kind"][0]
    y0 = res.snapshots["pos"][0][:, 1]
    fluid = kind0 == 0
    top = fluid & (y0 > y0[fluid].max() - 0.5 * scene.l0)
    alive = top & (res.snapshots["kind"][-1] == 0)
    drift = (float(np.mean(res.snapshots["pos"][-1][alive, 1]) - np.mean(y0[top])) / scene.l0
             if alive.any() else float("nan"))
    return dict(error_mean=e["error_mean"], error_std=e["error_std"],
                surface_drift_l0=drift)


def mm_errors(res):
    from mps.validation import front_errors
    try:
        e = front_errors(res.series["t"], res.series["front"])
    except ValueError:
        return dict(rms_aligned=float("nan"), rms_raw=float("nan"), shift_T=float("nan"))
    return dict(rms_aligned=e["rms_aligned"], rms_raw=e["rms_raw"],
                shift_T=e["time_shift_T"])


def weir_measures(scene, res):
    from mps.driver.hydrograph import peaks, WINDOW
    ex = res.extra
    pk = peaks(ex)["smooth"]
    # volume closure of the reach [4.0, 6.02) between the first and the last snapshot
    t_last = float(res.snapshots["t"][-1])
    secs = np.asarray(ex["q_sections"])
    s_in, s_out = 0, len(secs) - 1         # the scene's inflow and weir sections
    use = ex["q_t"] + 0.5 * WINDOW <= t_last + 1e-9
    v_in = float(np.sum(ex["q_velocity"][s_in, use]) * WINDOW)
    v_out = float(np.sum(ex["q_velocity"][s_out, use]) * WINDOW)

    def stored(k):
        x = res.snapshots["pos"][k][:, 0]
        fl = res.snapshots["kind"][k] == 0
        return float(np.sum(fl & (x >= secs[s_in]) & (x < secs[s_out]))) * scene.l0 ** 2
    ds = stored(-1) - stored(0)
    closure = (v_in - v_out - ds) / v_in if v_in > 0 else float("nan")
    return dict(peak_q_in=pk["peak_q_in"], peak_q_weir=pk["peak_q_weir"],
                peak_ratio=pk["peak_ratio"] if pk["peak_ratio"] is not None else float("nan"),
                t_peak_weir=pk["t_peak_weir"], volume_closure=closure)



# ----------------------------------------------------------------------------------------
# the grids
#: The accuracy option beyond the textbook: Tanaka & Masunaga's (2010) mixed source term
#: (density weight 0.02) with quasi-compressibility: the PPE diagonal's c/dt^2 with
#: c = 1e-7 1/Pa, an artificial sound speed 1/sqrt(rho c) = 100 m/s (more than 10 times
#: the fastest flow of these scenes, so the density changes stay below 0.1%), instead of
#: water's 0.45e-9.  Tuned on the still tank at H/l0 = 40 (weights 0.003-0.03,
#: c = 1e-8..2e-7 tried) and checked on Martin & Moyce at a/l0 = 20.  It is the scheme
#: 'mixed+QC' of `mps.params.SCHEMES`; the name predates the scheme table, which found
#: it outside two validation bounds: the recommended preset is
#: `mps.params.Params.preset("accurate")` (README, "Which pressure scheme").
ACCURATE = dict(__import__("mps.params", fromlist=["SCHEMES"]).SCHEMES["mixed+QC"])
MIXED = dict(source="mixed")

GRIDS = {
    "quick": dict(
        tank_height=0.25, tank_ratios=(10, 14, 18, 22), tank_t_end=0.5,
        tank_extra=[("mixed+QC", ACCURATE, 10), ("mixed+QC", ACCURATE, 22),
                    ("mixed", MIXED, 22), ("cg_tol=1e-3", dict(cg_tol=1e-3), 22)],
        tank_numpy=(10,),
        mm_ratios=(8, 10, 12, 15), mm_extra=[("cg_tol=1e-3", dict(cg_tol=1e-3), 15),
                                             ("mixed+QC", ACCURATE, 15)],
        mm_numpy=(8,),
        weir_l0=(0.1, 0.08, 0.06, 0.05), weir_t_end=2.0, weir_extra=[],
        weir_switch_l0=0.08, weir_numpy=(),
        speed_db=(0.025, 0.0125, 0.01), speed_steps=40, textbook_db=(0.025,),
        textbook_steps=5, scaling_weir=(), tol_ladder_l0=None, targets=False,
        interleaved_l0=(0.08,), interleaved_steps=20),
    "default": dict(
        tank_height=0.5, tank_ratios=(10, 20, 30, 40), tank_t_end=2.0,
        tank_extra=[("mixed+QC", ACCURATE, 10), ("mixed+QC", ACCURATE, 20),
                    ("mixed+QC", ACCURATE, 30), ("mixed+QC", ACCURATE, 40),
                    ("mixed", MIXED, 40)],
        tank_numpy=(10, 20),
        mm_ratios=(10, 15, 20, 25), mm_extra=[("mixed+QC", ACCURATE, k) for k in (10, 15, 20, 25)],
        mm_numpy=(10, 15),
        weir_l0=(0.08, 0.06, 0.05, 0.04, 0.03), weir_t_end=3.0,
        weir_extra=[("class mixed+QC", ACCURATE, 0.04)],
        weir_switch_l0=0.04, weir_numpy=(0.08,),
        speed_db=(0.025, 0.0125, 0.01), speed_steps=200, textbook_db=(0.025, 0.0125),
        textbook_steps=10, scaling_weir=(0.04, 0.03, 0.02, 0.015), tol_ladder_l0=0.05,
        targets=True, target_repeats=1, interleaved_l0=(0.08, 0.05, 0.04),
        interleaved_steps=200),
    "full": dict(
        tank_height=0.5, tank_ratios=(10, 20, 30, 40, 50), tank_t_end=2.0,
        tank_extra=[("mixed+QC", ACCURATE, k) for k in (10, 20, 30, 40, 50)] +
                   [("mixed", MIXED, 40)],
        tank_numpy=(10, 20, 30, 40, 50),
        mm_ratios=(10, 15, 20, 25, 30),
        mm_extra=[("mixed+QC", ACCURATE, k) for k in (10, 15, 20, 25, 30)],
        mm_numpy=(10, 15, 20, 25, 30),
        weir_l0=(0.08, 0.06, 0.05, 0.04, 0.03, 0.02), weir_t_end=3.0,
        weir_extra=[("class mixed+QC", ACCURATE, 0.04), ("class mixed+QC", ACCURATE, 0.03)],
        weir_switch_l0=0.04, weir_numpy=(0.08, 0.06, 0.05, 0.04, 0.03, 0.02),
        speed_db=(0.025, 0.0125, 0.01), speed_steps=300, textbook_db=(0.025, 0.0125, 0.01),
        textbook_steps=5, scaling_weir=(0.04, 0.03, 0.02, 0.015, 0.01), tol_ladder_l0=0.04,
        scaling_repeats=3, targets=True, target_repeats=3,
        interleaved_l0=(0.08, 0.06, 0.05, 0.04, 0.03, 0.02), interleaved_steps=300),
}
TOLS = (1e-3, 1e-4, 1e-5, 1e-6, 1e-8)

# ----------------------------------------------------------------------------------------
# the class scene's stepping, frozen (issue 21's "today's engine"), and the levers
#: The class scene's stepping when issue 21 was filed, frozen as values (commit eafcd29 of
#: 2026-12-15, the last commit before the issue): `mps/scenes/weir.py` CLASS_SCENE
#: adaptive_dt=True with the largest step dt = class_dt(0.04) = 0.002 s; `mps/params.py`
#: defaults courant=0.2, courant_stop=1.0, cg_tol=1e-8, cg_maxiter=2000; `mps/fast.py`
#: NumbaBackend(skin=0.6 l0, two_level=True) on one thread.  A later change of any
#: default leaves these values alone: `benchmarks.speedup` runs them beside today's.
FROZEN_CLASS = dict(
    commit="eafcd29", label="class scene as of eafcd29 (adaptive, dt <= 2 ms, Courant 0.2, "
                            "cg_tol 1e-8, skin 0.6 l0)",
    params=dict(adaptive_dt=True, dt=0.002, courant=0.2, courant_stop=1.0, cg_tol=1e-8,
                cg_maxiter=2000),
    backend=dict(skin=0.6, two_level=True))
#: The dashboard's default run of the same commit (app/dashboard.py: DT_DEFAULT = 0.001 s
#: handed to class_scene, whose adaptive step it capped): the class scene under 1 ms.
FROZEN_DASHBOARD = dict(
    commit="eafcd29", label="dashboard default as of eafcd29 (class scene, adaptive, "
                            "dt <= 1 ms)",
    params=dict(FROZEN_CLASS["params"], dt=0.001), backend=dict(FROZEN_CLASS["backend"]))
#: The levers of issue 21 item 2, each on top of the frozen stepping (name, Params changes,
#: NumbaBackend changes, why it might buy time).  A first interleaved pass at load ~40
#: (benchmarks.speedup): the largest step binds (mean dt 1.88 ms under 2 ms), so a larger
#: Courant number buys nothing without a larger dt; the skin changes only when the list is
#: rebuilt, and the results are bitwise the same (mps/fast/neighbors.py: the list's
#: contents do not depend on the rebuild schedule); cg_tol 1e-6 kept the weir peak.
CLASS_LEVERS = [
    ("dt <= 3 ms", dict(dt=0.003), {},
     "the largest step binds: with it higher, the Courant rule alone sets the step"),
    ("Courant 0.3, dt <= 3 ms", dict(courant=0.3, dt=0.003), {},
     "a 1.5x longer step where the flow is fast"),
    ("Courant 0.4, dt <= 4 ms", dict(courant=0.4, dt=0.004), {},
     "a 2x longer step where the flow is fast"),
    ("cg_tol 1e-6", dict(cg_tol=1e-6), {},
     "fewer CG iterations: a relative residual of 1e-6 is 100x below the PPE source's own "
     "relaxation error (gamma = 0.2 takes a fifth of the density error per step)"),
    ("cg_tol 1e-4", dict(cg_tol=1e-4), {}, "fewer CG iterations still"),
    ("skin 1.0 l0", {}, dict(skin=1.0), "fewer neighbour-list rebuilds, longer lists"),
    ("skin 1.5 l0", {}, dict(skin=1.5), "fewer rebuilds still, longer lists still"),
    ("skin 1.0 l0 + cg_tol 1e-6", dict(cg_tol=1e-6), dict(skin=1.0),
     "the two levers that kept the weir peak, together"),
    ("skin 1.0 l0 + cg_tol 1e-6 + Courant 0.3, dt <= 3 ms",
     dict(cg_tol=1e-6, courant=0.3, dt=0.003), dict(skin=1.0),
     "all three: the step's change is the one that moves the peaks"),
]


def log(msg):
    print(msg, file=sys.stderr, flush=True)


def run_grid(mode="quick", backends=("numba", "numpy"), threads=1):
    """Run the grid of ``mode`` ('quick', 'default', 'full'); returns (records, compile
    seconds, interleaved ratios).  ``threads`` > 1 adds the target runs on that many
    threads (everything else is serial)."""
    from mps.scenes import hydrostatic_tank, dam_break, MM_A
    from mps.scenes.weir import weir_surge, class_scene
    G = GRIDS[mode]
    fast = "numba" if "numba" in backends else "numpy"
    compile_s = warm(fast)
    runs = []

    def add(case, variant, backend, scene, t_end, errors_fn, **kw):
        before = cpu_sample()
        res, eng = run_timed(scene, t_end, backend, **kw)
        load = machine_load(before, cpu_sample())
        rec = record(case, variant, backend, scene, res, eng, errors_fn(res), t_end)
        rec.update(load)
        runs.append(rec)
        log(f"  {case:8s} {variant:22s} {backend:8s} l0={scene.l0:<8.4g} N={rec['n_particles']:6d}"
             f" {rec['ms_per_step']:8.3f} ms/step  cg {rec['cg_iterations_per_step']:5.1f}"
             f"  {fmt_errors(rec['errors'])}")
        return rec

    # still tank
    H = G["tank_height"]
    for k in G["tank_ratios"]:
        for b in backends:
            if b == "numpy" and k not in G["tank_numpy"] and fast != "numpy":
                continue
            sc = hydrostatic_tank(l0=H / k, height=H)
            add("tank", f"textbook H/l0={k}", b, sc, G["tank_t_end"],
                lambda r, sc=sc: tank_errors(sc, r), snapshot_interval=G["tank_t_end"])
    for name, kw, k in G["tank_extra"]:
        sc = hydrostatic_tank(l0=H / k, height=H, **kw)
        add("tank", f"{name} H/l0={k}", fast, sc, G["tank_t_end"],
            lambda r, sc=sc: tank_errors(sc, r), snapshot_interval=G["tank_t_end"])
    # Martin & Moyce
    for k in G["mm_ratios"]:
        for b in backends:
            if b == "numpy" and k not in G["mm_numpy"] and fast != "numpy":
                continue
            sc = dam_break("martin-moyce", l0=MM_A / k)
            add("mm", f"textbook a/l0={k}", b, sc, MM_T_END, mm_errors,
                snapshot_interval=MM_T_END)
    for name, kw, k in G["mm_extra"]:
        sc = dam_break("martin-moyce", l0=MM_A / k, **kw)
        add("mm", f"{name} a/l0={k}", fast, sc, MM_T_END, mm_errors,
            snapshot_interval=MM_T_END)
    # weir: l0 ladder of the class-scene switches, then switch ablation and tolerances
    T = G["weir_t_end"]
    snap = T / 4
    weir_runs = []
    for l0 in G["weir_l0"]:
        sc = class_scene(l0=l0)
        weir_runs.append(add("weir", "class switches", fast, sc, T,
                             lambda r, sc=sc: weir_measures(sc, r), snapshot_interval=snap))
        if l0 in G["weir_numpy"] and fast != "numpy":
            weir_runs.append(add("weir", "class switches", "numpy", sc, T,
                                 lambda r, sc=sc: weir_measures(sc, r),
                                 snapshot_interval=snap))
    for name, kw, l0 in G["weir_extra"]:
        sc = class_scene(l0=l0, **kw)
        weir_runs.append(add("weir", name, fast, sc, T, lambda r, sc=sc: weir_measures(sc, r),
                             snapshot_interval=snap))
    l0 = G["weir_switch_l0"]
    switches = [("full scene, all walls", dict(x_end=None, idle_walls=False)),
                ("full scene, idle_walls", dict(x_end=None, idle_walls=True)),
                ("x_end=7, all walls", dict(x_end=7.0, idle_walls=False)),
                ("class switches, dt<=0.001", dict(x_end=7.0, idle_walls=True,
                                                    adaptive_dt=True, dt=0.001)),
                ("class switches, dt<=0.003", dict(x_end=7.0, idle_walls=True,
                                                    adaptive_dt=True, dt=0.003))]
    for name, kw in switches:
        sc = weir_surge(l0=l0, **kw)
        weir_runs.append(add("weir", name, fast, sc, T, lambda r, sc=sc: weir_measures(sc, r),
                             snapshot_interval=snap))
    if G["tol_ladder_l0"] is not None:
        for tol in TOLS:
            sc = class_scene(l0=G["tol_ladder_l0"], cg_tol=tol)
            weir_runs.append(add("weir", f"class cg_tol={tol:g}", fast, sc, T,
                                 lambda r, sc=sc: weir_measures(sc, r), snapshot_interval=snap))
        for tol in (1e-3, 1e-5):
            sc = dam_break("martin-moyce", l0=MM_A / 20, cg_tol=tol)
            add("mm", f"cg_tol={tol:g} a/l0=20", fast, sc, MM_T_END, mm_errors,
                snapshot_interval=MM_T_END)
    weir_reference(weir_runs)

    # speed: the issue-2 table (textbook dam break), numpy against numba, textbook mode
    for l0 in G["speed_db"]:
        for b in backends:
            sc = dam_break("textbook", l0=l0)
            rec = add("speed", "dam break textbook", b, sc, G["speed_steps"] * sc.params.dt,
                      lambda r: {}, snapshot_interval=1.0)
            rec["peak_mb"] = peak_memory_mb(sc, b)
    for l0 in G["textbook_db"]:
        sc = dam_break("textbook", l0=l0)
        rec = add("speed", "dam break textbook", "textbook", sc,
                  G["textbook_steps"] * sc.params.dt, lambda r: {}, snapshot_interval=1.0)
        rec["peak_mb"] = peak_memory_mb(sc, "textbook", steps=2)
    # the ladder in rounds (the VM's speed drifts by up to 1.7x between phases; one run
    # per size made the exponent a draw): the exponent takes each size's fastest run
    sreps = G.get("scaling_repeats", 1)
    for k in range(sreps):
        for l0 in G["scaling_weir"]:
            for b in backends:
                sc = weir_surge(l0=l0)
                steps = 100 if b == "numba" else 20
                rec = add("scaling", "weir full scene" + (f" #{k + 1}" if sreps > 1 else ""),
                          b, sc, steps * sc.params.dt, lambda r: {}, snapshot_interval=1.0)
                if k == 0:
                    rec["peak_mb"] = peak_memory_mb(sc, b, steps=5)
    if G["targets"] and fast == "numba":
        # each target run repeated (the VM's speed drifts between runs): the targets take
        # the best, and every run is in the table
        reps = G["target_repeats"]
        for k in range(reps):
            for th in sorted({1, threads}):
                for name, sc in (("target class scene 3 s", class_scene()),
                                 ("target paper l0=0.02 3 s", weir_surge(l0=0.02))):
                    add("target", name + (f", {th} threads" if th > 1 else "") +
                        (f" #{k + 1}" if reps > 1 else ""), "numba", sc, 3.0,
                        lambda r, sc=sc: weir_measures(sc, r), snapshot_interval=0.75,
                        threads=th)
    inter = []
    if "numba" in backends and "numpy" in backends:
        for l0 in G["interleaved_l0"]:
            inter.append(interleaved(class_scene(l0=l0), G["interleaved_steps"]))
            x = inter[-1]
            log(f"  interleaved class scene l0={l0:<6g} N={x['n_particles']:6d} numpy "
                 f"{x['numpy_ms']:.3f} numba {x['numba_ms']:.3f} ms/step, {x['ratio']:.2f}x")
    return runs, compile_s, inter



def weir_reference(weir_runs):
    """Errors of the weir runs against the finest run of the grid (textbook source,
    default tolerance); the reference is named in each record."""
    cand = [r for r in weir_runs if r["variant"] == "class switches" and r["status"] == "ok"]
    if not cand:
        return
    ref = min(cand, key=lambda r: (r["l0"], r["backend"] != "numba"))
    label = f"class switches l0={ref['l0']:g} ({ref['backend']})"
    for r in weir_runs:
        e = r["errors"]
        rel = {}
        for k in ("peak_q_in", "peak_q_weir", "peak_ratio"):
            a, b = e.get(k, float("nan")), ref["errors"].get(k, float("nan"))
            rel[k] = abs(a / b - 1.0) if b and np.isfinite(b) else float("nan")
        e.update(err_peak_q_in=rel["peak_q_in"], err_peak_q_weir=rel["peak_q_weir"],
                 err_peak_ratio=rel["peak_ratio"], reference=label,
                 error=max(rel.values()))

