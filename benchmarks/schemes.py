"""The scheme table of issue 18: every pressure scheme (`mps.params.SCHEMES`) on the
still tank, Martin & Moyce's dam break and the weir scene.

``python -m mps bench --schemes [NAME ...] [--l0 L ...] [--members K] [--workers N]
--out DIR`` runs `scheme_table` (the schemes of `TABLE_SCHEMES`): per scheme the
validations' own cases (`validation_rows`: the still tank, Martin & Moyce, Stoker's bore
at two depth ratios, the weir rating) and the paper's weir scene as an ensemble with and
without the pond at each l0 (`weir_rows`), into DIR/schemes.json (with its provenance,
written after every part) and DIR/schemes.md; ``python -m mps report --adopt schemes
DIR/schemes.json`` makes it results/schemes.json, the README's ``report:schemes`` block.

`scheme_rows(quick=True)` runs them and returns one dict per scheme; `markdown(rows)` makes
the table; `paper_scene_stability()` runs the paper's full weir scene with every scheme at
the fixed 1 ms and with the adaptive step (long: run it once, in the background, not in
tests).  ``python -m benchmarks.schemes [--full] [--stability]`` prints them.

Measures (each a small function, so the benchmark and the lesson can call them):

- still tank (`mps.scenes.hydrostatic_tank`): the bed probe's time-mean error and spread
  against rho g (H - y) (`mps.validation.hydrostatic_errors`, second half of the run);
- Martin & Moyce (`dam_break("martin-moyce")`): the front's RMS error after the
  experimenters' clock alignment and without it (`mps.validation.front_errors`), and the
  front speed dZ/dT fitted for T >= 1.5 (`front_speed`; the same fit on the experiment's
  Table 2 gives 1.30);
- weir: the fraction of the released potential energy not found as kinetic energy at
  t = 1.3 s (`energy_lost`) and the peak ratio of the smoothed hydrographs at 6.02 m and
  4.0 m (`mps.driver.hydrograph.peaks`).

Hooks: ``extra`` maps a column prefix to a function (scheme_params: dict) -> dict of
numbers (e.g. the wet-bed bore and the weir rating of the validations), whose entries are
added to each row as ``prefix_key``.  The ensembles (mean +- sd of the peak ratio) come from
the ensembles issue; ``weir`` takes their scene builder.
"""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from mps.params import SCHEMES

MM_T_END = 0.2          # s: T = t sqrt(2 g / a) reaches 3.7
FRONT_T_FROM = 1.5      # the front speed is fitted for T >= 1.5
FRONT_Z_MAX = 5.0       # ... while the front is short of the far wall (Z = 6)
ENERGY_T = 1.3          # s: the kinetic energy budget of the weir scene


def front_speed(t, front, a=None, g=9.81, T_from=FRONT_T_FROM, Z_max=FRONT_Z_MAX):
    """dZ/dT of the surge front, a least-squares line through (T, Z) for T >= ``T_from``
    and Z <= ``Z_max`` (Z = front/a, T = t sqrt(2g/a), the running maximum of the front as
    in `mps.validation.front_errors`).  NaN with fewer than 3 points."""
    from mps.scenes import MM_A
    a = MM_A if a is None else a
    T = np.asarray(t, dtype=float) * np.sqrt(2 * g / a)
    Z = np.maximum.accumulate(np.asarray(front, dtype=float) / a)
    use = (T >= T_from) & (Z <= Z_max)
    if use.sum() < 3:
        return float("nan")
    return float(np.polyfit(T[use], Z[use], 1)[0])


def experiment_front_speed(T_from=FRONT_T_FROM):
    """The same fit on Martin & Moyce's Table 2 (the reference of `front_speed`)."""
    from mps.validation import martin_moyce_front
    T, Z = martin_moyce_front()
    use = T >= T_from
    return float(np.polyfit(T[use], Z[use], 1)[0])


def energy_lost(result, t=ENERGY_T):
    """1 - KE(t) / (PE(0) - PE(t)): the part of the potential energy released by ``t``
    that is not kinetic energy at ``t`` (dissipated: by the schemes' numerics, by the
    bore into the pond, by viscosity).  Fluid only; NaN before any energy is released or
    when particles left the domain by ``t`` (their energy is not counted).  ``result``
    is a run's result or a series dict (t, kinetic_energy, potential_energy, n_ghost;
    e.g. an ensemble member's ``energy`` record)."""
    s = result if isinstance(result, dict) else result.series
    k = int(np.searchsorted(s["t"], t))
    if k >= len(s["t"]) or np.asarray(s["n_ghost"])[k] > 0:
        return float("nan")
    released = s["potential_energy"][0] - s["potential_energy"][k]
    if released <= 0:
        return float("nan")
    return float(1.0 - (s["kinetic_energy"][k] - s["kinetic_energy"][0]) / released)


def tank_row(changes, ratio, height=0.25, t_end=0.5, backend="numba"):
    from mps.scenes import hydrostatic_tank
    from mps.driver.simulate import run
    from mps.validation import hydrostatic_errors
    scene = hydrostatic_tank(l0=height / ratio, height=height, **changes)
    r = run(scene, t_end, backend=backend, snapshot_interval=t_end)
    if r.meta["status"] != "ok":
        return dict(tank_mean=float("nan"), tank_spread=float("nan"), tank_wall_s=float("nan"))
    e = hydrostatic_errors(r)
    return dict(tank_mean=e["error_mean"], tank_spread=e["error_std"],
                tank_wall_s=float(r.meta["wall_seconds"]))


def mm_row(changes, ratio, t_end=MM_T_END, backend="numba"):
    from mps.scenes import dam_break, MM_A
    from mps.driver.simulate import run
    from mps.validation import front_errors
    scene = dam_break("martin-moyce", l0=MM_A / ratio, **changes)
    r = run(scene, t_end, backend=backend, snapshot_interval=t_end)
    t, f = r.series["t"], r.series["front"]
    try:
        e = front_errors(t, f)
        rms_al, rms_raw = e["rms_aligned"], e["rms_raw"]
    except ValueError:
        rms_al = rms_raw = float("nan")
    return dict(mm_rms_aligned=rms_al, mm_rms_raw=rms_raw, mm_front_speed=front_speed(t, f),
                mm_wall_s=float(r.meta["wall_seconds"]))


def weir_row(scene, t_end=3.0, backend="numba"):
    """KE lost by 1.3 s and the peak ratio of one weir run; status and where it stopped."""
    from mps.driver.simulate import run
    from mps.driver.hydrograph import peaks
    from mps.errors import SimulationUnstable
    t0 = time.perf_counter()
    try:
        r = run(scene, t_end, backend=backend, snapshot_interval=t_end / 3)
        status, why = "ok", ""
    except SimulationUnstable as e:
        r, status, why = e.result, "unstable", f"{e.reason} at t={e.result.meta['t_reached']:.3f}"
    pk = peaks(r.extra)["smooth"] if status == "ok" else {}
    ratio = pk.get("peak_ratio")
    return dict(weir_status=status, weir_stop=why, weir_energy_lost=energy_lost(r),
                weir_peak_ratio=float("nan") if ratio is None else float(ratio),
                weir_courant_max=float(np.max(r.series["courant"])),
                weir_wall_s=time.perf_counter() - t0)


def scheme_rows(quick=True, schemes=None, backend="numba", extra=None, weir=None):
    """One row per scheme (`mps.params.SCHEMES`, or the names in ``schemes``).

    ``quick``: still tank H/l0 = 10, Martin & Moyce a/l0 = 10, the class weir scene
    (l0 = 0.04, adaptive step, to x = 7 m); otherwise H/l0 = 20, a/l0 = 20 and the paper's
    scene at l0 = 0.02 with the adaptive step.  ``weir(changes) -> scene`` replaces the weir
    scene; ``extra`` adds columns (see the module docstring)."""
    from mps.params import SCHEMES
    from mps.scenes.weir import weir_surge, class_scene
    names = list(SCHEMES) if schemes is None else list(schemes)
    unknown = [n for n in names if n not in SCHEMES]
    if unknown:
        raise ValueError(f"schemes={unknown} are not known; schemes are {list(SCHEMES)}")
    ratio = 10 if quick else 20
    if weir is None:
        weir = ((lambda ch: class_scene(**ch)) if quick else
                (lambda ch: weir_surge(l0=0.02, adaptive_dt=True, **ch)))
    rows = []
    for name in names:
        ch = SCHEMES[name]
        row = dict(scheme=name)
        row.update(tank_row(ch, ratio, backend=backend))
        row.update(mm_row(ch, ratio, backend=backend))
        row.update(weir_row(weir(ch), backend=backend))
        for prefix, fn in (extra or {}).items():
            row.update({f"{prefix}_{k}": v for k, v in fn(dict(ch)).items()})
        rows.append(row)
        print(f"  {name}: {row}", file=sys.stderr, flush=True)
    return rows


def paper_scene_stability(schemes=None, t_end=3.0, l0=0.02, backend="numba"):
    """Every scheme on the paper's scene (`weir_surge(l0=0.02)`), fixed 1 ms and adaptive:
    one row per (scheme, step) with the weir measures and how the run ended."""
    from mps.params import SCHEMES
    from mps.scenes.weir import weir_surge
    rows = []
    for name in (list(SCHEMES) if schemes is None else schemes):
        for adaptive in (False, True):
            row = dict(scheme=name, step="adaptive" if adaptive else "fixed 1 ms")
            try:
                sc = weir_surge(l0=l0, adaptive_dt=adaptive, **SCHEMES[name])
            except ValueError as e:           # a combination the scene refuses
                row.update(weir_status="refused", weir_stop=str(e)[:160])
                rows.append(row)
                continue
            row.update(weir_row(sc, t_end=t_end, backend=backend))
            rows.append(row)
            print(f"  {row}", file=sys.stderr, flush=True)
    return rows


# ---------------------------------------------------------------------------------------
# the scheme table of ``python -m mps bench --schemes`` (results/schemes.json, README)

#: the schemes of the table: every named scheme of `mps.params.SCHEMES` (one list for the
#: table, the dashboard's menu and the stability tests), among them the textbook source
#: with the CMPS gradient and Khayyer & Gotoh's pieces (the higher-order Laplacian with
#: HS+ECS, and with the CMPS gradient too: the combination their papers use)
TABLE_SCHEMES = dict(SCHEMES)

#: the validations' own cases (tests/test_validation*.py)
TANK_CASE = dict(l0=0.025, height=0.5, t_end=2.0, t_from=1.0)
MM_A_OVER_L0 = 20
BORE_H0, BORE_H0_OVER_L0, BORE_TAU_END, BORE_RATIOS = 0.1, 20, 8.1, (0.1, 0.45)
RATING_CASE = dict(l0=0.01, head=0.1, weir_thickness=0.1, reservoir=1.2, t_end=2.0)


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def validation_rows(changes, backend="numba"):
    """The validations' cases for one scheme (``changes`` to `Params`): still tank (mean,
    spread), Martin & Moyce (aligned and raw RMS, front speed for T >= 1.5), the wet-bed
    bore at both depth ratios (speed and height errors against Stoker), the weir rating
    (mean and RMS of q/q_formula - 1); each with its wall time.  A run that stops
    unstable gives NaN and its message."""
    import math
    from mps.driver.simulate import run
    from mps.errors import SimulationUnstable
    from mps.scenes import hydrostatic_tank, dam_break, MM_A
    from mps.scenes.flume import wet_bed_dam_break
    from mps.scenes.rating import weir_rating
    from mps import validation as V
    nan = float("nan")
    row, notes = {}, []

    def attempt(name, fn):
        try:
            return _timed(fn)
        except SimulationUnstable as e:
            notes.append(f"{name}: {e}")
            return None, float("nan")

    tc = TANK_CASE
    r, w = attempt("tank", lambda: run(hydrostatic_tank(l0=tc["l0"], height=tc["height"],
                                                        **changes), tc["t_end"],
                                       backend=backend, snapshot_interval=tc["t_end"]))
    e = V.hydrostatic_errors(r, t_from=tc["t_from"]) if r is not None else {}
    row.update(tank_mean=e.get("error_mean", nan), tank_spread=e.get("error_std", nan),
               tank_wall_s=w)
    r, w = attempt("martin-moyce", lambda: run(dam_break("martin-moyce",
                                                         l0=MM_A / MM_A_OVER_L0, **changes),
                                               MM_T_END, backend=backend,
                                               snapshot_interval=MM_T_END))
    if r is not None:
        t, f = r.series["t"], r.series["front"]
        fe = V.front_errors(t, f, a=MM_A)
        row.update(mm_rms_aligned=fe["rms_aligned"], mm_rms_raw=fe["rms_raw"],
                   mm_front_speed=front_speed(t, f))
    else:
        row.update(mm_rms_aligned=nan, mm_rms_raw=nan, mm_front_speed=nan)
    row["mm_wall_s"] = w
    for ratio in BORE_RATIOS:
        key = f"bore_{ratio:g}"
        r, w = attempt(key, lambda: run(
            wet_bed_dam_break(h0=BORE_H0, h1=ratio * BORE_H0, l0=BORE_H0 / BORE_H0_OVER_L0,
                              **changes), BORE_TAU_END * math.sqrt(BORE_H0 / 9.81),
            backend=backend, snapshot_interval=1.0))
        m = V.bore_measurement(r) if r is not None else {}
        row.update({f"{key}_speed_error": m.get("bore_speed_error", nan),
                    f"{key}_height_error": m.get("bore_height_error", nan),
                    f"{key}_wall_s": w})
    rc = RATING_CASE
    r, w = attempt("rating", lambda: run(weir_rating(
        l0=rc["l0"], head=rc["head"], weir_thickness=rc["weir_thickness"],
        reservoir=rc["reservoir"], **changes), rc["t_end"], backend=backend,
        snapshot_interval=rc["t_end"]))
    m = V.rating_measurement(r) if r is not None else {}
    row.update(rating_mean_error=m.get("rating_mean_error", nan),
               rating_rms_error=m.get("rating_rms_error", nan), rating_wall_s=w)
    row["notes"] = notes
    return row


def weir_rows(changes, l0, count, workers=None, t_end=3.0, adaptive_dt=True, seed=0):
    """The paper's weir scene (`weir_surge`, full channel, 10 deg, ``t_end``) for one
    scheme at ``l0``: an ensemble of ``count`` members with and without the pond
    (`mps.ensemble.run_pair`): the peak ratio's mean and sd with and without the pond, the
    pond effect on the weir peak (difference and ratio of the means, 90% bootstrap), the
    kinetic energy lost by 1.3 s (`energy_lost`, mean and sd over the pond members) and
    the wall time per member."""
    from mps.ensemble import run_pair
    params = dict(changes, adaptive_dt=adaptive_dt)
    from mps.run import weir_spec
    pair = run_pair(weir_spec(l0=l0, count=count, t_end=t_end, seed=seed, changes=params),
                    workers=workers)
    out = dict(l0=l0, count=count, adaptive_dt=adaptive_dt)
    for tag in ("pond", "no_pond"):
        st = pair[tag]
        out[f"{tag}_finished"] = st["finished"]
        out[f"{tag}_ratio"] = st.get("peak_ratio")
        out[f"{tag}_failed"] = [f["message"][:200] for f in st["failed"]]
    out["pond_effect"] = pair["pond_effect"]
    lost = [energy_lost(m["energy"]) for m in pair["pond"]["records"] if m.get("energy")]
    lost = [v for v in lost if v == v]
    out["energy_lost_mean"] = float(np.mean(lost)) if lost else float("nan")
    out["energy_lost_sd"] = float(np.std(lost, ddof=1)) if len(lost) > 1 else float("nan")
    walls = [m["wall_seconds"] for tag in ("pond", "no_pond")
             for m in pair[tag]["records"] if m.get("wall_seconds")]
    out["wall_per_member_s"] = float(np.mean(walls)) if walls else float("nan")
    return out


def scheme_table(schemes=None, l0s=(0.02,), count=4, workers=None, backend="numba",
                 out=None, command="", log=None, validations=True):
    """The scheme table: for each scheme of `TABLE_SCHEMES` (or the names ``schemes``),
    `validation_rows` (unless ``validations`` is False) and `weir_rows` at each l0 of
    ``l0s``.  With ``out`` (a path) the
    table is written after every scheme (a long run keeps what it finished).  Returns the
    results dict of results/schemes.json."""
    import json
    from mps.output.provenance import provenance
    names = list(TABLE_SCHEMES) if schemes is None else list(schemes)
    unknown = [n for n in names if n not in TABLE_SCHEMES]
    if unknown:
        raise ValueError(f"schemes={unknown} are not known; schemes are "
                         f"{list(TABLE_SCHEMES)}")
    data = dict(provenance=provenance(command), experiment_front_speed=experiment_front_speed(),
                config=dict(tank=TANK_CASE, mm_a_over_l0=MM_A_OVER_L0, mm_t_end=MM_T_END,
                            bore=dict(h0=BORE_H0, h0_over_l0=BORE_H0_OVER_L0,
                                      tau_end=BORE_TAU_END, ratios=list(BORE_RATIOS)),
                            rating=RATING_CASE, weir=dict(l0s=list(l0s), count=count,
                                                          t_end=3.0, adaptive_dt=True)),
                rows=[])
    def save():
        if out is not None:
            from mps.output.atomic import file_mode, write_atomic
            from mps.output.result import jsonable
            write_atomic(out, lambda f: json.dump(data, f, indent=1, sort_keys=True,
                                                  default=jsonable),
                         text=True, suffix=".json", mode=file_mode())

    for name in names:
        ch = TABLE_SCHEMES[name]
        row = dict(scheme=name, changes=ch, weir=[])
        if validations:
            row.update(validation_rows(ch, backend=backend))
        data["rows"].append(row)
        save()
        if log:
            log(f"  {name}: validations done")
        for l0 in l0s:
            row["weir"].append(weir_rows(ch, l0, count, workers=workers))
            save()
            if log:
                log(f"  {name}: weir at l0 = {l0:g} done")
    return data


def _pm(st, fmt="{:.2f}"):
    if not st or st.get("mean") is None:
        return "n/a"
    sd = st.get("sd")
    return fmt.format(st["mean"]) + ("" if sd is None else " ± " + fmt.format(sd))


def _pct(v, signed=True):
    if v is None or v != v:
        return "n/a"
    return f"{100 * v:+.1f}%" if signed else f"{100 * v:.1f}%"


def table_markdown(data):
    """results/schemes.json as the README's two tables (validations; the weir scene)."""
    rows = data["rows"]
    ratios = data["config"]["bore"]["ratios"]
    head = ("| scheme | still tank mean / spread | Martin & Moyce RMS aligned / raw | "
            f"front speed dZ/dT (exp. {data['experiment_front_speed']:.2f}) | " +
            " | ".join(f"bore h1/h0 = {r:g}: speed / height" for r in ratios) +
            " | weir rating mean / RMS | wall per validation run [s] |")
    out = [head, "|" + "---|" * (6 + len(ratios))]
    def stopped(r, name):
        """'unstable (t = ...)' when the case ``name`` of row ``r`` stopped, else None."""
        import re
        for note in r.get("notes", []):
            if note.startswith(name + ":"):
                m = re.search(r"t=([0-9.]+) s", note)
                return f"unstable (t = {float(m.group(1)):.2f} s)" if m else "unstable"
        return None

    for r in rows:
        if "tank_mean" not in r:          # a --weir-only row
            continue
        walls = [r.get(k) for k in r if k.endswith("_wall_s")]
        walls = [w for w in walls if w == w]
        wall = f"{min(walls):.0f}-{max(walls):.0f}" if walls else "n/a"
        out.append(
            f"| {r['scheme']} | {_pct(r['tank_mean'])} / {_pct(r['tank_spread'], False)} | "
            f"{_pct(r['mm_rms_aligned'], False)} / {_pct(r['mm_rms_raw'], False)} | "
            + ("n/a" if r["mm_front_speed"] != r["mm_front_speed"]
               else f"{r['mm_front_speed']:.2f}") + " | " +
            " | ".join(stopped(r, f"bore_{x:g}") or
                       f"{_pct(r[f'bore_{x:g}_speed_error'])} / "
                       f"{_pct(r[f'bore_{x:g}_height_error'])}" for x in ratios) +
            " | " + (stopped(r, "rating") or f"{_pct(r['rating_mean_error'])} / "
                     f"{_pct(r['rating_rms_error'], False)}") + f" | {wall} |")
    out += ["", "| scheme | l0 [m] | finished (pond + no pond) | peak ratio, pond | "
            "peak ratio, no pond | pond effect q_weir pond / no pond (90%) | "
            "KE lost by 1.3 s | wall per member [s] |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        for w in r["weir"]:
            pe = w.get("pond_effect") or {}
            ratio = pe.get("ratio") or {}
            eff = ("n/a" if ratio.get("value") is None else
                   f"{ratio['value']:.3f} [{ratio['lo90']:.3f}, {ratio['hi90']:.3f}]")
            lost = ("n/a" if w["energy_lost_mean"] != w["energy_lost_mean"] else
                    _pct(w["energy_lost_mean"], False) +
                    ("" if w["energy_lost_sd"] != w["energy_lost_sd"] else
                     " ± " + _pct(w["energy_lost_sd"], False)))
            out.append(f"| {r['scheme']} | {w['l0']:g} | {w['pond_finished']}/{w['count']} + "
                       f"{w['no_pond_finished']}/{w['count']} | {_pm(w['pond_ratio'])} | "
                       f"{_pm(w['no_pond_ratio'])} | {eff} | {lost} | "
                       f"{w['wall_per_member_s']:.0f} |")
    return "\n".join(out) + "\n"


def _fmt(v):
    if isinstance(v, float):
        return "nan" if v != v else f"{v:.3g}"
    return str(v)


def markdown(rows):
    """The rows as a markdown table (columns in the order of the first row)."""
    if not rows:
        return ""
    cols = list(rows[0])
    out = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    out += ["| " + " | ".join(_fmt(r.get(c, "")) for c in cols) + " |" for r in rows]
    return "\n".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.schemes",
                                 description="the scheme table of issue 18")
    ap.add_argument("--full", action="store_true", help="H/l0 = a/l0 = 20, paper scene")
    ap.add_argument("--stability", action="store_true",
                    help="also the paper scene, fixed 1 ms and adaptive (long)")
    ap.add_argument("--schemes", nargs="*", default=None)
    a = ap.parse_args(argv)
    print(f"Martin & Moyce Table 2: dZ/dT for T >= {FRONT_T_FROM} = "
          f"{experiment_front_speed():.3f}")
    print(markdown(scheme_rows(quick=not a.full, schemes=a.schemes)))
    if a.stability:
        print(markdown(paper_scene_stability(a.schemes)))


if __name__ == "__main__":
    main()
