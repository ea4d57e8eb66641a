"""The time step as a work-precision axis (``python -m mps bench --courant``): the
Courant-limited adaptive step (`mps.params.Params`: ``adaptive_dt``, ``courant``) swept
over Courant numbers, per scene and per PPE source scheme, error against wall time.

The step of a run at Courant number C is dt = min(C l0 / (|u|max + g dt), dt_max)
(`mps.driver.simulate.run`), with the largest step dt_max = C l0 / U, U = sqrt(2 g H) the
free-fall speed of the scene's water height H: so C is also the Courant number of the
flow's own velocity scale, and the still tank (|u| ~ 0) is swept too.

Scenes and their accuracy (the validation bounds of tests/validation/test_validation.py):
- still tank (H = 0.5 m, H/l0 = 20, 1 s): |time-mean bed pressure error| <=
  `mps.validation.TANK_MEAN_BOUND`;
- Martin & Moyce (a/l0 = 20, 0.2 s, all of Table 2): aligned RMS front error <=
  `mps.validation.MM_RMS_BOUND`; the issue's target (aligned <= 4.5 %, raw <= 11 %) is
  flagged as well;
- the class weir scene (l0 = 0.04 m): no validation bound exists; its error is the
  relative difference of the smoothed peak discharge at the weir (6.02 m) from the run at
  the smallest Courant number of the same scheme, accurate when <= `WEIR_BOUND`.
A run is stable when it ends with status 'ok' (no Courant stop, no NaN, no wall breach).
"""
from __future__ import annotations

import math

import numpy as np

COURANTS = (0.05, 0.1, 0.2, 0.3, 0.5)
#: the source schemes of `mps.params.Params` (``source``); 'mixed' with the benchmark's
#: tuned weight and quasi-compressibility (`benchmarks.cases.ACCURATE`)
SCHEMES = ("textbook", "mixed+QC")
#: the weir's accuracy: peak discharge within 5 % of the smallest-Courant run (the
#: benchmark's l0 ladder moves it by more than that between l0 = 0.05 and 0.04 m)
WEIR_BOUND = 0.05
#: the issue's Martin & Moyce target
MM_TARGET_ALIGNED, MM_TARGET_RAW = 0.045, 0.11

#: "quick" is a smoke run of the sweep (a/l0 = 10, the weir at l0 = 0.08 m, whose surge
#: needs the full 3 s to reach the weir); "default" is the sweep of the issue
GRIDS = {
    "quick": dict(tank_ratio=10, tank_t_end=0.5, mm_ratio=10, weir_l0=0.08, weir_t_end=3.0,
                  courants=(0.1, 0.3)),
    "default": dict(tank_ratio=20, tank_t_end=1.0, mm_ratio=20, weir_l0=0.04, weir_t_end=3.0,
                    courants=COURANTS),
}
TANK_H = 0.5


def velocity_scale(case, scene):
    """U = sqrt(2 g H) [m/s] of the scene's water height H."""
    g = scene.params.g
    if case == "tank":
        h = scene.info["water_height"]
    elif case == "mm":
        h = scene.info["column_height"]
    else:                      # the weir's reservoir block, 0.4 m
        h = 0.4
    return math.sqrt(2 * g * h)


def scheme_params(scheme):
    from benchmarks.cases import ACCURATE
    if scheme == "textbook":
        return {}
    if scheme == "mixed+QC":
        return dict(ACCURATE)
    raise ValueError(f"scheme={scheme!r} is not known; scheme must be one of "
                     f"{', '.join(SCHEMES)}")


def build(case, grid, courant=None, scheme="textbook"):
    """The scene of ``case`` ('tank', 'mm', 'weir') at the sweep's resolution, with the
    Courant-limited step at ``courant`` (None: the scene's own default step)."""
    from mps.scenes import hydrostatic_tank, dam_break, MM_A
    from mps.scenes.weir import class_scene
    kw = scheme_params(scheme)
    if case == "tank":
        make = lambda **k: hydrostatic_tank(l0=TANK_H / grid["tank_ratio"], height=TANK_H, **k)
    elif case == "mm":
        make = lambda **k: dam_break("martin-moyce", l0=MM_A / grid["mm_ratio"], **k)
    elif case == "weir":
        make = lambda **k: class_scene(l0=grid["weir_l0"], **k)
    else:
        raise ValueError(f"case={case!r} is not known; case must be tank, mm or weir")
    sc = make(**kw)
    if courant is None:
        return sc
    return make(**kw, **courant_params(case, courant, sc))


def courant_params(case, courant, scene=None):
    """Params of the Courant-limited step at ``courant`` for ``case``: adaptive_dt, courant
    and the largest step dt = courant l0 / U (`velocity_scale`)."""
    if not (0 < courant <= 1):
        raise ValueError(f"courant={courant} is out of range; courant must be in (0, 1]")
    if scene is None:
        from mps.scenes import dam_break, MM_A
        if case != "mm":
            raise ValueError("courant_params needs the scene unless case='mm'")
        scene = dam_break("martin-moyce", l0=MM_A / 20)
    u = velocity_scale(case, scene)
    return dict(adaptive_dt=True, courant=float(courant),
                dt=round(courant * scene.l0 / u, 12))


def measure(case, scene, res):
    """(primary error, error dict) of a run of ``case``."""
    from benchmarks.cases import tank_errors, weir_measures, front_measures
    if case == "tank":
        e = tank_errors(scene, res)
        return abs(e["error_mean"]), e
    if case == "mm":
        e = front_measures(res.series["t"], res.series["front"])
        return e["rms_aligned"], e
    e = weir_measures(scene, res)
    return float("nan"), e            # relative to the reference: `weir_reference`


def one(case, grid, courant, scheme, backend="numba"):
    from benchmarks.timing import run_timed
    t_end = grid[f"{case}_t_end"] if case != "mm" else 0.2
    sc = build(case, grid, courant, scheme)
    try:
        res, _ = run_timed(sc, t_end, backend, snapshot_interval=t_end / 4)
    except Exception as e:          # an unstable run raises with what it had
        res = getattr(e, "result", None)
        if res is None:
            return dict(case=case, scheme=scheme, courant=courant, status=f"error: {e}",
                        stable=False, accurate=False, error=float("nan"), errors={})
    m = res.meta
    dts = np.asarray(res.series["dt"][1:], dtype=float)
    ok = m["status"] == "ok"
    err, errs = measure(case, sc, res) if ok else (float("nan"), {})
    t_reached = float(m["t_reached"])
    return dict(case=case, scheme=scheme, courant=courant, l0=float(sc.l0),
                dt_max=float(sc.params.dt), adaptive=bool(sc.params.adaptive_dt),
                status=m["status"], stable=ok, t_end=t_end, t_reached=t_reached,
                steps=int(m["steps"]), mean_dt=float(dts.mean()) if len(dts) else float("nan"),
                wall_s=float(m["wall_seconds"]),
                wall_per_sim_s=float(m["wall_seconds"]) / t_reached if t_reached > 0
                else float("nan"), error=err, errors=errs)


def accuracy(rows):
    """Set ``accurate`` (and, for Martin & Moyce, ``target``) on each row; the weir's error
    is taken against the smallest-Courant stable run of its scheme."""
    from mps.validation import TANK_MEAN_BOUND, MM_RMS_BOUND
    for r in rows:
        if r["case"] == "weir" and r["stable"]:
            ref = [q for q in rows if q["case"] == "weir" and q["scheme"] == r["scheme"]
                   and q["stable"] and q["courant"] is not None]
            if ref:
                q = min(ref, key=lambda q: q["courant"])
                a, b = r["errors"]["peak_q_weir"], q["errors"]["peak_q_weir"]
                r["error"] = abs(a / b - 1.0) if b else float("nan")
                r["reference"] = f"Courant {q['courant']:g}"
        e = r["error"]
        bound = dict(tank=TANK_MEAN_BOUND, mm=MM_RMS_BOUND, weir=WEIR_BOUND)[r["case"]]
        r["bound"] = bound
        r["accurate"] = bool(r["stable"] and np.isfinite(e) and e <= bound)
        if r["case"] == "mm":
            ee = r["errors"]
            r["target"] = bool(r["stable"] and ee.get("rms_aligned", 1) <= MM_TARGET_ALIGNED
                               and ee.get("rms_raw", 1) <= MM_TARGET_RAW)
    return rows


def largest(rows):
    """Per (case, scheme): the largest Courant number whose run is stable and accurate,
    and (Martin & Moyce) the largest meeting the issue's target."""
    out = []
    keys = sorted({(r["case"], r["scheme"]) for r in rows})
    for case, scheme in keys:
        rs = [r for r in rows if r["case"] == case and r["scheme"] == scheme
              and r["courant"] is not None]
        good = [r for r in rs if r["accurate"]]
        best = max(good, key=lambda r: r["courant"]) if good else None
        d = dict(case=case, scheme=scheme,
                 largest_stable=max((r["courant"] for r in rs if r["stable"]), default=None),
                 largest_accurate=best["courant"] if best else None,
                 wall_per_sim_s=best["wall_per_sim_s"] if best else None)
        if case == "mm":
            tg = [r for r in rs if r.get("target")]
            b = max(tg, key=lambda r: r["courant"]) if tg else None
            d.update(largest_target=b["courant"] if b else None,
                     target_wall_per_sim_s=b["wall_per_sim_s"] if b else None)
        out.append(d)
    return out


def sweep(mode="default", cases=("mm", "tank", "weir"), schemes=SCHEMES, backend="numba",
          courants=None, log=print):
    """Run the sweep: per case and scheme, the scene's default step and each Courant
    number; returns dict(rows, largest)."""
    grid = GRIDS[mode]
    courants = grid["courants"] if courants is None else courants
    rows = []
    for case in cases:
        for scheme in schemes:
            for c in (None,) + tuple(courants):
                r = one(case, grid, c, scheme, backend)
                rows.append(r)
                log(f"  courant {case:5s} {scheme:9s} C={'default' if c is None else c!s:8s}"
                    f" {r['status']:8s} wall/sim {r.get('wall_per_sim_s', float('nan')):8.2f} s"
                    f"  error {r['error']:.4g}")
    accuracy(rows)
    return dict(rows=rows, largest=largest(rows))


def markdown(cr):
    """The work-precision table by Courant number."""
    lines = ["## Time step as a work-precision axis (Courant sweep)", "",
             "| case | scheme | Courant | status | steps | mean dt [s] | wall s / sim s | "
             "error | errors | accurate |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in cr["rows"]:
        c = "default (fixed)" if r["courant"] is None else f"{r['courant']:g}"
        if r["case"] == "weir" and r["courant"] is None:
            c = "default (class)"
        e = r.get("errors") or {}
        extra = (f"aligned {100 * e['rms_aligned']:.2f}%, raw {100 * e['rms_raw']:.2f}%, "
                 f"shift {e['shift_T']:+.3f} T" if r["case"] == "mm" and "rms_aligned" in e
                 else "")
        if r["case"] == "tank" and "error_mean" in e:
            extra = f"mean {100 * e['error_mean']:+.2f}%, drift {e['surface_drift_l0']:+.2f} l0"
        if r["case"] == "weir" and "peak_q_weir" in e:
            extra = f"peak q weir {e['peak_q_weir']:.4g} m^2/s vs {r.get('reference', '-')}"
        lines.append(f"| {r['case']} | {r['scheme']} | {c} | {r['status']} | "
                     f"{r.get('steps', '-')} | {r.get('mean_dt', float('nan')):.3g} | "
                     f"{r.get('wall_per_sim_s', float('nan')):.2f} | {r['error']:.4g} | "
                     f"{extra} | {'yes' if r['accurate'] else 'no'}"
                     + (" (target met)" if r.get("target") else "") + " |")
    lines += ["", "| case | scheme | largest stable Courant (of the sweep) | largest accurate "
              "Courant | wall s / sim s there | largest Courant meeting the issue's target "
              "(Martin & Moyce: aligned <= 4.5 %, raw <= 11 %) |", "|---|---|---|---|---|---|"]
    for d in cr["largest"]:
        w = d["wall_per_sim_s"]
        tg = "-" if d["case"] != "mm" else (
            "none" if d["largest_target"] is None else
            f"{d['largest_target']:g} ({d['target_wall_per_sim_s']:.2f} s / sim s)")
        lines.append(f"| {d['case']} | {d['scheme']} | {d['largest_stable']} | "
                     f"{d['largest_accurate']} | {'-' if w is None else f'{w:.2f}'} | {tg} |")
    return "\n".join(lines) + "\n"


def plot(cr, path):
    """Error against wall time per simulated second, one panel per case, one line per
    scheme, each point labelled with its Courant number."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    cases = [c for c in ("tank", "mm", "weir") if any(r["case"] == c for r in cr["rows"])]
    fig, axes = plt.subplots(1, max(len(cases), 1), figsize=(5 * max(len(cases), 1), 4))
    axes = np.atleast_1d(axes)
    for ax, case in zip(axes, cases):
        for scheme in SCHEMES:
            rs = [r for r in cr["rows"] if r["case"] == case and r["scheme"] == scheme
                  and r["courant"] is not None and r["stable"] and np.isfinite(r["error"])
                  and r["error"] > 0]
            if not rs:
                continue
            x = [r["wall_per_sim_s"] for r in rs]
            y = [r["error"] for r in rs]
            ax.loglog(x, y, "o-", label=scheme)
            for r in rs:
                ax.annotate(f"C={r['courant']:g}", (r["wall_per_sim_s"], r["error"]),
                            fontsize=7)
        bound = next((r["bound"] for r in cr["rows"] if r["case"] == case), None)
        if bound:
            ax.axhline(bound, color="grey", ls="--", lw=0.8, label="bound")
        ax.set_title(case)
        ax.set_xlabel("wall s per simulated s")
        ax.set_ylabel("error")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
