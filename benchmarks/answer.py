"""The answer to the paper: results/answer.json, from the convergence ladder's members.

    python -m mps answer --collect runs/ladder   # copy finished members into results/ladder
    python -m mps answer                         # results/answer.json and sensitivity.json

The ladder (`benchmarks.ladder`) runs the weir scene at l0 = 0.04 ... 0.00625 m, pond and
no pond, K members each; every member's record holds its peaks under each hydrograph form
(`mps.driver.hydrograph.FORMS`) and its raw 0.02 s series at six sections.  This module
turns the records committed under results/ladder/members/ into:

- per l0 a row: the peak ratio with the pond (mean, sd, 90% confidence interval of the
  mean: Student's t), without it, the pond effect on the weir peak (mean with - mean
  without, 90% percentile-bootstrap interval, `mps.ensemble.stats.pond_effect`), the
  ratio under every form, the wall time per member;
- a Richardson-type fit of the ratio against l0, r(l0) = r_inf + C l0^p, or the reason the
  data do not support one (`extrapolate`);
- the chance that one run read from raw 0.02 s bins shows a ratio >= 1.25 at the paper's
  l0 = 0.02 m;
- the sensitivity of the ratio to the gauged sections and the pond level (`sensitivity`).

With no ladder records it falls back to results/convergence.json's rows (smoothed form
only) and says so in ``source``.
"""
from __future__ import annotations

import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from mps.scenes.weir import SECTIONS as WEIR_SECTIONS   # the paper's inflow and crest sections

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "results"
LADDER = RESULTS / "ladder"
PAPER_RATIO = 1.25
PAPER_NOTE = ("Arai, Murata & Kanehara (Section 3, Figure 3): the weir's outflow peak is "
              "'about 25%' above the inflow peak, read from one run at l0 = 0.02 m, dt = "
              "1 ms, discharge per 0.02 s interval from the particles crossing the section; "
              "no ensemble, no resolution study")
CLASS_L0 = 0.04
PAPER_L0 = 0.02
LEVEL = 0.90
FORM_KEYS = ("smoothed", "raw_count", "raw_velocity")
#: what a compacted member record leaves out: series the answer never reads (the energies,
#: the smoothed hydrographs, which the raw crossings give back) and the worker's facts
DROP = ("energy", "hydrograph", "worker")
#: the sensitivity study's sections [m] and l0
INFLOW_SECTIONS = (WEIR_SECTIONS[0], 4.5, 4.87)
CREST_SECTIONS = (5.98, WEIR_SECTIONS[1], 6.06)
SENSITIVITY_L0 = 0.02


# ----------------------------------------------------------------------------------------
# statistics
def t_quantile(q: float, df: int) -> float:
    """The q-quantile of Student's t with ``df`` degrees of freedom (q in (0.5, 1)), by
    bisection on its CDF integrated numerically (no scipy in the requirements)."""
    if not (0.5 < q < 1.0) or df < 1:
        raise ValueError(f"q={q!r} must be in (0.5, 1) and df={df!r} at least 1")
    c = math.exp(math.lgamma((df + 1) / 2) - math.lgamma(df / 2)) / math.sqrt(df * math.pi)

    def cdf(x):                  # P(T <= x) for x >= 0: 1/2 + the integral from 0 to x
        s = np.linspace(0.0, x, 20001)
        f = c * (1 + s * s / df) ** (-(df + 1) / 2)
        return 0.5 + float(np.sum((f[1:] + f[:-1]) * np.diff(s)) / 2)

    lo, hi = 0.0, 1.0
    while cdf(hi) < q:
        hi *= 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if cdf(mid) < q else (lo, mid)
    return 0.5 * (lo + hi)


def chi2_sf(x: float, dof: int) -> float:
    """P(X >= x) for a chi-square variable with ``dof`` degrees of freedom (the pdf
    integrated numerically from 0 to x)."""
    if dof < 1:
        raise ValueError(f"dof={dof!r} must be at least 1")
    if x <= 0:
        return 1.0
    k = dof / 2.0
    s = np.linspace(0.0, x, 40001)[1:]
    logf = (k - 1) * np.log(s) - s / 2 - k * math.log(2) - math.lgamma(k)
    f = np.exp(logf)
    # the first panel by the pdf's own integral near 0: (s/2)^k / Gamma(k + 1)
    head = math.exp(k * math.log(s[0] / 2) - math.lgamma(k + 1))
    body = float(np.sum((f[1:] + f[:-1]) * np.diff(s)) / 2)
    return max(0.0, 1.0 - head - body)


def mean_ci(values, level=LEVEL) -> dict:
    """n, mean, sd (ddof 1) and the ``level`` confidence interval of the mean (Student's t;
    None with fewer than two values)."""
    v = np.asarray([x for x in values if x is not None], dtype=float)
    if len(v) == 0:
        return dict(n=0, mean=None, sd=None, lo=None, hi=None)
    m = float(v.mean())
    if len(v) < 2:
        return dict(n=1, mean=m, sd=None, lo=None, hi=None)
    sd = float(v.std(ddof=1))
    h = t_quantile(0.5 + level / 2, len(v) - 1) * sd / math.sqrt(len(v))
    return dict(n=int(len(v)), mean=m, sd=sd, lo=m - h, hi=m + h)


# ----------------------------------------------------------------------------------------
# member records
def compact(record: dict) -> dict:
    """A member record without `DROP`'s series, raw velocities to 1e-9 m^2/s."""
    out = {k: v for k, v in record.items() if k not in DROP}
    raw = out.get("raw")
    if raw:
        raw = dict(raw, velocity=[[round(v, 9) for v in row] for row in raw["velocity"]])
        out["raw"] = raw
    return out


def collect(src, dest=None) -> int:
    """Copy the finished members of sweep folder ``src`` (``src``/members/*.json) into
    ``dest`` (default results/ladder/members, or .../pond-level for a pond-level sweep),
    compacted; returns how many files were new or changed."""
    src = Path(src)
    folder = src / "members"
    if not folder.is_dir():
        raise ValueError(f"src={str(src)!r} has no members/ folder (a sweep's --out)")
    if dest is None:
        dest = LADDER / ("pond-level" if src.name.endswith("-pond-level") else "members")
    dest = Path(dest)
    n = 0
    for f in sorted(folder.glob("*.json")):
        if f.name.startswith("."):
            continue
        d = json.loads(f.read_text(encoding="utf-8"))
        d["record"] = compact(d["record"])
        text = json.dumps(d, sort_keys=True, separators=(",", ":")) + "\n"
        target = dest / f.name
        if target.exists() and target.read_text(encoding="utf-8") == text:
            continue
        dest.mkdir(parents=True, exist_ok=True)
        tmp = target.with_suffix(".json.tmp")
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(target)
        n += 1
    return n


def collect_peer(src, dest=None) -> int:
    """Copy the peer's finished weir members (`benchmarks.peer_weir`, ``src``/members)
    into ``dest`` (default results/weir-peer/members); returns how many were new."""
    src = Path(src) / "members"
    if not src.is_dir():
        raise ValueError(f"peer={str(src.parent)!r} has no members/ folder "
                         "(python -m benchmarks.peer_weir --out)")
    dest = Path(dest) if dest is not None else RESULTS / "weir-peer" / "members"
    n = 0
    for f in sorted(src.glob("*.json")):
        if f.name.startswith("."):
            continue
        text = json.dumps(json.loads(f.read_text(encoding="utf-8")), sort_keys=True,
                          separators=(",", ":")) + "\n"
        target = dest / f.name
        if target.exists() and target.read_text(encoding="utf-8") == text:
            continue
        dest.mkdir(parents=True, exist_ok=True)
        target.write_text(text, encoding="utf-8")
        n += 1
    return n


def peer_members(folder) -> list:
    """The peer's member records as (spec, record, None), the shape `rows_from_members`
    reads."""
    out = []
    for f in sorted(Path(folder).glob("*.json")) if Path(folder).is_dir() else ():
        d = json.loads(f.read_text(encoding="utf-8"))
        rec = d["record"]
        if "error" in rec:
            continue
        out.append((dict(scene_kwargs=dict(l0=rec["l0"], pond=rec["pond"])), rec, None))
    return out


def peer_failures(folder) -> list:
    out = []
    for f in sorted(Path(folder).glob("*.json")) if Path(folder).is_dir() else ():
        rec = json.loads(f.read_text(encoding="utf-8"))["record"]
        if "error" in rec:
            out.append(dict(file=f.name, error=rec["error"]))
    return out


def load_members(folder) -> list:
    """[(view, record, commit)] of every member file in ``folder``: ``view`` is
    ``{"scene_kwargs": options, "index": i, "stored": the file's spec}``, the options
    (``l0``, ``pond``, ``pond_level``, ...) read the same from a record written before the
    run spec and from one written after (`mps.ensemble.records.scene_options`)."""
    from mps.ensemble.records import scene_options
    folder = Path(folder)
    out = []
    for f in sorted(folder.glob("*.json")) if folder.is_dir() else ():
        d = json.loads(f.read_text(encoding="utf-8"))
        kw = scene_options(d["spec"])
        out.append((dict(scene_kwargs=kw, index=kw["index"], stored=d["spec"]), d["record"],
                    d.get("commit")))
    return out


def _ok(rec) -> bool:
    """A member whose peaks count: it finished, or it stopped after both peaks and kept
    them (`mps.ensemble.member.form_record`)."""
    return rec.get("forms") is not None and (
        rec.get("status") == "ok" or rec.get("after_both_peaks") is True)


def _form_ratio(rec, form):
    return (rec.get("forms") or {}).get(form, {}).get("peak_ratio")


def rows_from_members(members, *, seed=0) -> list:
    """One row per l0 of `answer.json`'s schema, coarsest first."""
    from mps.ensemble.stats import pond_effect
    by = {}
    for spec, rec, _ in members:
        kw = spec["scene_kwargs"]
        by.setdefault(float(kw["l0"]), {}).setdefault(bool(kw["pond"]), []).append(rec)
    rows = []
    for l0 in sorted(by, reverse=True):
        pond = [r for r in by[l0].get(True, []) if _ok(r)]
        dry = [r for r in by[l0].get(False, []) if _ok(r)]
        r = mean_ci([_form_ratio(m, "smoothed") for m in pond])
        nr = mean_ci([_form_ratio(m, "smoothed") for m in dry])
        pe = pond_effect([m["forms"]["smoothed"]["peak_q_weir"] for m in pond],
                         [m["forms"]["smoothed"]["peak_q_weir"] for m in dry], seed=seed)
        d = dict(pe.get("difference") or {})
        if min(len(pond), len(dry)) < 2:       # one member: a bootstrap of nothing
            d.update(lo90=None, hi90=None)
        walls = [m["wall_seconds"] for m in by[l0].get(True, []) + by[l0].get(False, [])
                 if m.get("wall_seconds") is not None]
        forms = {}
        for f in FORM_KEYS:
            s = mean_ci([_form_ratio(m, f) for m in pond])
            forms[f] = dict(ratio_mean=s["mean"], ratio_sd=s["sd"])
        rows.append(dict(
            l0=l0, K_pond=len(pond), K_no_pond=len(dry),
            ratio_mean=r["mean"], ratio_sd=r["sd"], ratio_lo=r["lo"], ratio_hi=r["hi"],
            no_pond_ratio_mean=nr["mean"], no_pond_ratio_sd=nr["sd"],
            pond_effect_mean=d.get("value"), pond_effect_lo=d.get("lo90"),
            pond_effect_hi=d.get("hi90"), forms=forms,
            wall_seconds_per_member=float(np.mean(walls)) if walls else None))
    return rows


def rows_from_convergence(table) -> list:
    """The fallback: results/convergence.json's rows in the schema (smoothed form only:
    those members kept no raw series)."""
    rows = []
    for row in sorted(table["rows"], key=lambda r: -r["l0"]):
        p, n = row.get("pond") or {}, row.get("no_pond") or {}
        pm = [m["peak_ratio"] for m in p.get("members", []) if m.get("status") == "ok"]
        r = mean_ci(pm)
        d = (row.get("pond_effect") or {}).get("difference") or {}
        walls = [x["wall_seconds_per_member"] for x in (p, n)
                 if x.get("wall_seconds_per_member") is not None]
        forms = {f: dict(ratio_mean=None, ratio_sd=None) for f in FORM_KEYS}
        forms["smoothed"] = dict(ratio_mean=r["mean"], ratio_sd=r["sd"])
        rows.append(dict(
            l0=float(row["l0"]), K_pond=int(p.get("finished", 0)),
            K_no_pond=int(n.get("finished", 0)),
            ratio_mean=r["mean"], ratio_sd=r["sd"], ratio_lo=r["lo"], ratio_hi=r["hi"],
            no_pond_ratio_mean=(n.get("peak_ratio") or {}).get("mean"),
            no_pond_ratio_sd=(n.get("peak_ratio") or {}).get("sd"),
            pond_effect_mean=d.get("value"), pond_effect_lo=d.get("lo90"),
            pond_effect_hi=d.get("hi90"), forms=forms,
            wall_seconds_per_member=float(np.mean(walls)) if walls else None))
    return rows


# ----------------------------------------------------------------------------------------
# the fit
P_RANGE = (0.25, 4.0)
P_GRID = np.linspace(*P_RANGE, 376)
RESAMPLES = 1000


def fit(l0s, means, ses):
    """Weighted least squares of r(l0) = r_inf + C l0^p over p in `P_RANGE` (a grid; r_inf
    and C linear at each p).  Returns (r_inf, C, p, chi2)."""
    h = np.asarray(l0s, float)
    y = np.asarray(means, float)
    w = 1.0 / np.maximum(np.asarray(ses, float), 1e-12) ** 2
    x = h[None, :] ** P_GRID[:, None]                 # (grid, l0): the normal equations
    s0, s1, s2 = w.sum(), (w * x).sum(1), (w * x * x).sum(1)
    sy, sxy = (w * y).sum(), (w * x * y).sum(1)
    c = (s0 * sxy - s1 * sy) / (s0 * s2 - s1 * s1)
    r = (sy - c * s1) / s0
    chi2 = (w * (r[:, None] + c[:, None] * x - y) ** 2).sum(1)
    k = int(np.argmin(chi2))
    return float(r[k]), float(c[k]), float(P_GRID[k]), float(chi2[k])


def extrapolate(samples: dict, *, seed=0, resamples=RESAMPLES) -> dict:
    """The ratio extrapolated to l0 -> 0 from ``samples`` {l0: member ratios}, or the plain
    statement that the data do not support it.

    Supported only when (1) four or more l0 have two or more members each (three fix
    r_inf, C and p exactly and leave nothing to test the law with); (2) the three finest
    means move monotonically (Richardson's premise: the error shrinks steadily with l0);
    (3) the change between the two finest l0 exceeds twice its standard error (else there
    is no trend to extrapolate: the finest mean stands, within its interval); (4) the law
    fits the means within their errors (chi-square p-value >= 0.05); (5) the fitted order
    p lies inside `P_RANGE` in 90% of member bootstrap refits.  The interval is the
    5th-95th percentile of r_inf over refits on members resampled within each l0.
    """
    method = ("weighted least squares r(l0) = r_inf + C l0^p, p on a grid in "
              f"[{P_RANGE[0]:g}, {P_RANGE[1]:g}], weights 1/se^2 of each l0's mean; interval: "
              f"5th-95th percentile of r_inf over {resamples} refits with members "
              "resampled within each l0")
    none = dict(ratio=None, lo=None, hi=None, method=method)
    ks = sorted((l0 for l0, v in samples.items() if len(v) >= 2), reverse=True)
    if len(ks) < 4:
        return dict(none, reason=f"only {len(ks)} l0 with two or more finished members "
                    f"({', '.join(f'{k:g}' for k in ks) or 'none'}); a fit of r_inf, C "
                    "and p that the data can test needs four (three fit it exactly)")
    v = {k: np.asarray(samples[k], float) for k in ks}
    m = np.array([v[k].mean() for k in ks])
    se = np.array([v[k].std(ddof=1) / math.sqrt(len(v[k])) for k in ks])
    d1, d2 = m[-2] - m[-3], m[-1] - m[-2]
    if d1 * d2 <= 0:
        return dict(none, reason=f"the three finest means are not monotone in l0 "
                    f"({', '.join(f'{k:g}: {x:.3f}' for k, x in zip(ks[-3:], m[-3:]))}): "
                    "not in Richardson's asymptotic range")
    se_last = math.hypot(se[-1], se[-2])
    if abs(d2) < 2 * se_last:
        return dict(none, reason=f"the two finest means differ by {d2:+.3f}, within twice "
                    f"its standard error ({2 * se_last:.3f}): no trend left to "
                    f"extrapolate; the finest l0's mean and interval stand")
    r_inf, c, p, chi2 = fit(ks, m, se)
    pval = chi2_sf(chi2, len(ks) - 3)
    if pval < 0.05:
        return dict(none, reason=f"the law r_inf + C l0^p does not fit the means within "
                    f"their errors (best p = {p:.2f}, chi2 = {chi2:.2f} on {len(ks) - 3} "
                    f"degrees of freedom, p-value {pval:.3f})")
    rng = np.random.default_rng([int(seed), 0xA5])
    fits, edge = [], 0
    for _ in range(resamples):
        mb, sb = [], []
        for k in ks:
            x = v[k][rng.integers(0, len(v[k]), len(v[k]))]
            mb.append(x.mean())
            sb.append(max(x.std(ddof=1), 1e-6) / math.sqrt(len(x)))
        r, _, pb, _ = fit(ks, mb, sb)
        fits.append(r)
        edge += pb in (P_GRID[0], P_GRID[-1])
    if edge > 0.1 * resamples:
        return dict(none, reason=f"the fitted order p reaches the edge of [{P_RANGE[0]:g}, "
                    f"{P_RANGE[1]:g}] in {edge} of {resamples} refits (best p = {p:.2f}): "
                    "the data do not fix the convergence order")
    lo, hi = np.percentile(fits, [5, 95])
    return dict(ratio=r_inf, lo=float(lo), hi=float(hi), method=method,
                reason=f"supported: the three finest means move monotonically, the last "
                f"change exceeds twice its standard error; best p = {p:.2f}, chi2 = "
                f"{chi2:.2f} on {len(ks) - 3} degrees of freedom (p-value {pval:.2f})")


# ----------------------------------------------------------------------------------------
# sensitivity, from the members' raw series
def section_ratio(rec, l0, inflow, crest, form="smoothed"):
    """A member's peak ratio between two of its gauged sections, read from its raw 0.02 s
    crossings (smoothed: their 0.1 s moving average; raw_count: as they are)."""
    from mps.driver.hydrograph import SMOOTH, moving_average
    raw = rec.get("raw")
    if not raw:
        return None
    secs = np.asarray(raw["sections"])
    idx = []
    for x in (inflow, crest):
        s = int(np.argmin(np.abs(secs - x)))
        if abs(secs[s] - x) > 1e-9:
            return None
        idx.append(s)
    w = raw["window"]
    q = np.asarray(raw["crossings"], float) * (l0 * l0) / w
    if form == "smoothed":
        q = moving_average(q, max(1, int(round(SMOOTH / w))))
    qi, qw = q[idx[0]].max(), q[idx[1]].max()
    return float(qw / qi) if qi > 0 else None


def sensitivity(members, pond_level_members=(), l0=SENSITIVITY_L0) -> dict:
    """The ratio (smoothed form, pond) at ``l0`` against the inflow section (crest at 6.02
    m), the crest section (inflow at 4.0 m) and the pond level (crest; one l0 below)."""
    recs = [r for s, r, _ in members if abs(s["scene_kwargs"]["l0"] - l0) < 1e-12
            and s["scene_kwargs"]["pond"] and _ok(r)
            and s["scene_kwargs"].get("pond_level") is None]
    low = [r for s, r, _ in pond_level_members if abs(s["scene_kwargs"]["l0"] - l0) < 1e-12
           and _ok(r)]

    def row(what, value, rs, inflow, crest):
        st = mean_ci([section_ratio(r, l0, inflow, crest) for r in rs])
        return dict(vary=what, value=value, inflow_x=inflow, crest_x=crest, K=st["n"],
                    ratio_mean=st["mean"], ratio_sd=st["sd"], ratio_lo=st["lo"],
                    ratio_hi=st["hi"])

    rows = [row("inflow section [m]", x, recs, x, WEIR_SECTIONS[1]) for x in INFLOW_SECTIONS]
    rows += [row("crest section [m]", x, recs, WEIR_SECTIONS[0], x) for x in CREST_SECTIONS]
    rows.append(row("pond level [m above the bed at the weir]", 0.2, recs, *WEIR_SECTIONS))
    note = ("every row is read from the same members (the ladder's own, each gauging all "
            "six sections)")
    if abs(l0 - SENSITIVITY_L0) < 1e-12:
        rows.append(row("pond level [m above the bed at the weir]", round(0.2 - l0, 12),
                        low, *WEIR_SECTIONS))
        note = ("every row but the last is read from the same members (the ladder's own, "
                "each gauging all six sections); the last from members with the pond "
                "filled one l0 below the crest")
    else:
        note += (f"; the same reading at another rung than the study's "
                 f"{SENSITIVITY_L0:g} m, for the trend with l0")
    return dict(l0=l0, form="smoothed", level=LEVEL, rows=rows, note=note)


def sensitivity_tables(members, pond_level_members=()) -> list:
    """`sensitivity` at the study's l0 (0.02 m, first) and at every other l0 of the ladder
    with at least 4 finished pond members (the same reading, for the trend with l0; the
    pond-level row is measured at 0.02 m only)."""
    l0s = sorted({float(s["scene_kwargs"]["l0"]) for s, r, _ in members
                  if s["scene_kwargs"]["pond"] and _ok(r)}, reverse=True)
    count = {l0: sum(1 for s, r, _ in members if abs(s["scene_kwargs"]["l0"] - l0) < 1e-12
                     and s["scene_kwargs"]["pond"] and _ok(r)) for l0 in l0s}
    out = [sensitivity(members, pond_level_members, SENSITIVITY_L0)]
    out += [sensitivity(members, (), l0) for l0 in l0s
            if count[l0] >= 4 and abs(l0 - SENSITIVITY_L0) > 1e-12]
    return out


# ----------------------------------------------------------------------------------------
def single_run_probability(members, l0=PAPER_L0, threshold=PAPER_RATIO) -> dict:
    """The share of pond members at ``l0`` whose raw 0.02 s count ratio is >= 1.25."""
    v = [_form_ratio(r, "raw_count") for s, r, _ in members
         if abs(s["scene_kwargs"]["l0"] - l0) < 1e-12 and s["scene_kwargs"]["pond"]
         and s["scene_kwargs"].get("pond_level") is None and _ok(r)]
    v = [x for x in v if x is not None]
    return dict(probability=float(np.mean([x >= threshold for x in v])) if v else None,
                l0=l0, members=len(v))


def build(ladder=LADDER, results=RESULTS, *, seed=0) -> tuple:
    """(answer, sensitivity) from the ladder's records, or (answer, None) from
    results/convergence.json when there are none."""
    members = load_members(Path(ladder) / "members")
    low = load_members(Path(ladder) / "pond-level")
    created = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    if members:
        rows = rows_from_members(members, seed=seed)
        commits = sorted({c for *_, c in members if c})
        kept = sum(r.get("status") != "ok" and _ok(r) for _, r, _ in members)
        lost = sum(not _ok(r) for _, r, _ in members)
        source = (f"results/ladder/members: {len(members)} member records of "
                  f"benchmarks.ladder (weir_surge, adaptive step, 3 s, seed {seed}; commit"
                  f"{'s' if len(commits) > 1 else ''} {', '.join(c[:12] for c in commits)})"
                  f"; {kept} stopped after both peaks and kept them, {lost} stopped "
                  f"before and are left out")
        samples = {}
        for s, r, _ in members:
            if s["scene_kwargs"]["pond"] and _ok(r):
                samples.setdefault(float(s["scene_kwargs"]["l0"]), []).append(
                    _form_ratio(r, "smoothed"))
        prob = single_run_probability(members)
        sens = dict(tables=sensitivity_tables(members, low), source=source,
                    created_utc=created)
    else:
        table = json.loads((Path(results) / "convergence.json").read_text(encoding="utf-8"))
        rows = rows_from_convergence(table)
        source = (f"results/convergence.json (no ladder records yet): "
                  f"{table.get('provenance', {}).get('command', '?')}; the old lattice cut "
                  "(at 0.03 and 0.015 m not the paper's geometry)")
        samples = {float(r["l0"]): [m["peak_ratio"] for m in r["pond"]["members"]
                                    if m.get("status") == "ok"] for r in table["rows"]}
        prob = dict(probability=None, l0=PAPER_L0, members=0)
        sens = None
    ext = extrapolate(samples, seed=seed)
    peer = peer_members(Path(results) / "weir-peer" / "members")
    second = None
    if peer:
        from benchmarks.peers import PEER
        second = dict(name=f"{PEER} (pysplishsplash 2.19.0, benchmarks.peer_weir: this "
                      "engine's water and solids, its gauges)",
                      rows=rows_from_members(peer, seed=seed))
    answer = {
        "paper": {"ratio": PAPER_RATIO, "note": PAPER_NOTE},
        "form": "smoothed",
        "rows": rows,
        "class_l0": CLASS_L0,
        "finest_l0": min(r["l0"] for r in rows) if rows else None,
        "extrapolated": ext,
        "single_run_raw_ge_1_25": prob,
        "second_method": second,
        "source": source,
        "created_utc": created,
    }
    return answer, sens


def convergence_table(ladder=LADDER) -> dict | None:
    """results/convergence.json: the sweep's own table (`mps.sweep.convergence`, which the
    README's convergence block and the lessons read) from the ladder's complete rungs:
    every member of both ensembles landed (K of `benchmarks.ladder.RUNGS`).  It replaces
    the earlier sweep's table (l0 = 0.04, 0.03, 0.02, 0.015 m, cut with the old lattice
    rule, so not the paper's geometry at 0.03 and 0.015 m).  None while no rung is
    complete."""
    from benchmarks.ladder import RUNGS, SCENE_KWARGS, SEED, T_END
    from mps.ensemble.member import JITTER
    from mps.ensemble.records import member_spec
    from mps.output.provenance import provenance
    from mps.sweep import convergence
    members = load_members(Path(ladder) / "members")
    want = dict(RUNGS)
    keep = []
    for l0, k in RUNGS:
        mine = [m for m in members if abs(m[0]["scene_kwargs"]["l0"] - l0) < 1e-12]
        if sum(m[0]["scene_kwargs"]["pond"] for m in mine) == k and \
                sum(not m[0]["scene_kwargs"]["pond"] for m in mine) == k:
            keep += sorted(mine, key=lambda m: (not m[0]["scene_kwargs"]["pond"],
                                                m[0]["index"]))
    if not keep:
        return None
    specs = [member_spec(sp["stored"]) for sp, _, _ in keep]
    table = convergence(specs, [r for _, r, _ in keep], seed=SEED, jitter=JITTER)
    commits = sorted({c for *_, c in keep if c})
    l0s = " ".join(f"{l0:g}" for l0 in want)
    table.update(
        provenance=provenance(f"python -m benchmarks.ladder --out DIR (l0 = {l0s}); "
                              "python -m mps answer --collect DIR"),
        commit=commits[0] if len(commits) == 1 else ", ".join(commits), dirty=False,
        scene="weir_surge", scene_kwargs=dict(SCENE_KWARGS, sections=list(
            SCENE_KWARGS["sections"])), params={}, t_end=T_END, count=max(want.values()),
        seed=SEED, jitter=JITTER, jitter_units="l0", pond="both", scheduler=None,
        source="results/ladder/members (the convergence ladder of issue 28: complete "
               "rungs only)",
        created_utc=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
    return table


def weir_peer_file(answer, results=RESULTS) -> dict | None:
    """results/weir-peer.json: the peer's rows beside this engine's at the same l0."""
    sm = answer.get("second_method")
    if not sm:
        return None
    mine = {r["l0"]: r for r in answer["rows"]}
    return dict(peer=sm["name"], rows=sm["rows"],
                engine_rows=[mine[r["l0"]] for r in sm["rows"] if r["l0"] in mine],
                failed=peer_failures(Path(results) / "weir-peer" / "members"),
                method=__import__("benchmarks.peer_weir", fromlist=["x"]).__doc__,
                source="results/weir-peer/members (python -m benchmarks.peer_weir)",
                created_utc=answer["created_utc"])


def write(results=RESULTS, ladder=LADDER) -> list:
    from mps.sweep import write_json
    answer, sens = build(ladder, results)
    paths = [write_json(os.path.join(results, "answer.json"), answer)]
    conv = convergence_table(ladder)
    if conv is not None:
        paths.append(write_json(os.path.join(results, "convergence.json"), conv))
    wp = weir_peer_file(answer, results)
    if wp is not None:
        paths.append(write_json(os.path.join(results, "weir-peer.json"), wp))
    if sens is not None:
        paths.append(write_json(os.path.join(results, "sensitivity.json"), sens))
    return paths


# ----------------------------------------------------------------------------------------
# the README's section
def _f(x, d=3, signed=False):
    if x is None:
        return "n/a"
    return f"{x:+.{d}f}" if signed else f"{x:.{d}f}"


def _pe(r) -> str:
    """The pond effect with its interval (the interval left out where there is none)."""
    if r["pond_effect_mean"] is None:
        return "n/a"
    if r["pond_effect_lo"] is None:
        return f"{r['pond_effect_mean']:+.3f}"
    return (f"{r['pond_effect_mean']:+.3f} [{r['pond_effect_lo']:+.3f}, "
            f"{r['pond_effect_hi']:+.3f}]")


def _pm(mean, sd) -> str:
    if mean is None:
        return "n/a"
    return f"{mean:.3f}" + ("" if sd is None else f" ± {sd:.3f}")


def render(a: dict) -> str:
    """The README block "What the engine says about the paper's +25%" from answer.json."""
    rows = a["rows"]
    out = [f"The paper: ratio {a['paper']['ratio']:g} ({a['paper']['note']}).", "",
           "Ratio = peak discharge at the weir crest (6.02 m) over the inflow peak (4.0 m), "
           "headline form: smoothed (0.1 s moving average of the 0.02 s crossing count). "
           "Mean ± sd over the members, [90% confidence interval of the mean]; pond effect: "
           "weir peak with the pond minus without [90% bootstrap interval]; the other forms "
           "are the same members read from raw 0.02 s bins. Wall: seconds per member on "
           "the shared machine while the ladder ran (what a row cost there, not a speed "
           "comparison).", "",
           "| l0 [m] | K pond / no pond | ratio, pond | ratio, no pond | pond effect "
           "[m²/s] | raw 0.02 s count | raw 0.02 s velocity | wall per member [s] |",
           "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        f = r["forms"]
        sd = "" if r["ratio_sd"] is None else f" ± {r['ratio_sd']:.3f}"
        ci = "" if r["ratio_lo"] is None else f" [{r['ratio_lo']:.3f}, {r['ratio_hi']:.3f}]"
        nsd = "" if r["no_pond_ratio_sd"] is None else f" ± {r['no_pond_ratio_sd']:.3f}"
        pe = _pe(r)

        def fm(k):
            x = f.get(k) or {}
            if x.get("ratio_mean") is None:
                return "n/a"
            s = "" if x.get("ratio_sd") is None else f" ± {x['ratio_sd']:.3f}"
            return f"{x['ratio_mean']:.3f}{s}"
        out.append(f"| {r['l0']:g} | {r['K_pond']} / {r['K_no_pond']} | "
                   f"{_f(r['ratio_mean'])}{sd}{ci} | {_f(r['no_pond_ratio_mean'])}{nsd} | "
                   f"{pe} | {fm('raw_count')} | {fm('raw_velocity')} | "
                   f"{_f(r['wall_seconds_per_member'], 1)} |")
    e = a["extrapolated"]
    out.append("")
    if e["ratio"] is None:
        out.append(f"**Extrapolation to l0 → 0: not supported by these data.** {e['reason']}.")
    else:
        out.append(f"**Extrapolated to l0 → 0: {e['ratio']:.3f} [{e['lo']:.3f}, "
                   f"{e['hi']:.3f}]** ({e['reason']}).")
    out.append(f"Fit: {e['method']}.")
    p = a["single_run_raw_ge_1_25"]
    if p.get("probability") is not None:
        out.append(f"\nOne run read from raw 0.02 s count bins at l0 = {p['l0']:g} m shows a "
                   f"ratio ≥ 1.25 in {p['probability']:.0%} of {p['members']} members.")
    fin = next((r for r in rows if r["l0"] == a["finest_l0"]), None)
    if fin and fin["ratio_mean"] is not None:
        above = fin["ratio_lo"] is not None and fin["ratio_lo"] > PAPER_RATIO
        below = fin["ratio_hi"] is not None and fin["ratio_hi"] < PAPER_RATIO
        verdict = ("above" if above else "below" if below else "not distinguishable from")
        out.append(f"\nAt the finest l0 so far ({fin['l0']:g} m) the smoothed ratio is "
                   f"{fin['ratio_mean']:.3f}, {verdict} the paper's 1.25 at 90% confidence.")
    sm = a["second_method"]
    if sm is None:
        out.append("\nSecond method: none yet.")
    else:
        mine = {r["l0"]: r for r in rows}
        out += ["", f"Second method: {sm['name']}; the same members' statistics, this "
                "engine's row at the same l0 beside it.", "",
                "| l0 [m] | method | K pond / no pond | ratio, pond | ratio, no pond | "
                "pond effect [m²/s] | raw 0.02 s count | wall per member [s] |",
                "|---|---|---|---|---|---|---|---|"]
        for r in sm["rows"]:
            for name, x in (("peer (DFSPH)", r), ("this engine (MPS)", mine.get(r["l0"]))):
                if x is None:
                    continue
                rc = x["forms"]["raw_count"]
                out.append(
                    f"| {x['l0']:g} | {name} | {x['K_pond']} / {x['K_no_pond']} | "
                    f"{_pm(x['ratio_mean'], x['ratio_sd'])} | "
                    f"{_pm(x['no_pond_ratio_mean'], x['no_pond_ratio_sd'])} | "
                    f"{_pe(x)} | "
                    f"{_pm(rc['ratio_mean'], rc['ratio_sd'])} | "
                    f"{_f(x['wall_seconds_per_member'], 1)} |")
    out.append(f"\nSource: {a['source']}; computed {a['created_utc']}.")
    return "\n".join(out) + "\n"


def render_sensitivity(d: dict) -> str:
    """Every table of results/sensitivity.json (`sensitivity_tables`)."""
    return "\n".join(render_sensitivity_table(s) for s in d["tables"])


def render_sensitivity_table(s: dict) -> str:
    out = [f"Sensitivity of the ratio (smoothed form, with the pond) at l0 = {s['l0']:g} m: "
           f"mean ± sd [90% confidence interval of the mean] over K members; {s['note']}.", "",
           "| varied | value | inflow x [m] | crest x [m] | K | ratio |", "|---|---|---|---|---|---|"]
    for r in s["rows"]:
        v = "n/a" if r["ratio_mean"] is None else (
            f"{r['ratio_mean']:.3f}" + ("" if r["ratio_sd"] is None else
                                        f" ± {r['ratio_sd']:.3f} [{r['ratio_lo']:.3f}, "
                                        f"{r['ratio_hi']:.3f}]"))
        out.append(f"| {r['vary']} | {r['value']:g} | {r['inflow_x']:g} | {r['crest_x']:g} "
                   f"| {r['K']} | {v} |")
    return "\n".join(out) + "\n"


# ----------------------------------------------------------------------------------------
def add_parser(sub):
    p = sub.add_parser("answer", help="results/answer.json: what the engine says about the "
                       "paper's +25%% (from the ladder's records)",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("--collect", nargs="+", metavar="DIR", default=(),
                   help="first copy the finished members of these sweep folders into "
                        "results/ladder/ (compacted)")
    p.add_argument("--peer", metavar="DIR", default=None,
                   help="first copy the peer's weir members (python -m benchmarks.peer_weir "
                        "--out DIR) into results/weir-peer/")
    p.add_argument("--results", default=str(RESULTS), help="results folder")
    p.set_defaults(func=_cli)


def _cli(args) -> int:
    for d in args.collect:
        n = collect(d, Path(args.results) / "ladder" /
                    ("pond-level" if str(d).rstrip("/").endswith("-pond-level") else "members"))
        print(f"collected {n} new member records from {d}")
    if args.peer:
        n = collect_peer(args.peer, Path(args.results) / "weir-peer" / "members")
        print(f"collected {n} new peer member records from {args.peer}")
    for p in write(Path(args.results), Path(args.results) / "ladder"):
        print(f"wrote {p}")
    return 0


def main(argv=None) -> int:
    import argparse
    ap = argparse.ArgumentParser(prog="python -m benchmarks.answer")
    sub = ap.add_subparsers(dest="command", required=True)
    add_parser(sub)
    args = ap.parse_args(["answer"] + list(sys.argv[1:] if argv is None else argv))
    try:
        return args.func(args)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
