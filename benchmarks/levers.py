"""Speed levers that change the flow, judged over an ensemble (issue 26: "the tolerance
justified by the ensemble, not by one run"):

    python -m benchmarks.levers --out runs/levers [--workers N]

Each lever (`LEVERS`) runs K = 8 members of the convergence ladder's l0 = 0.02 m pond rung
(`benchmarks.ladder`: the paper scene, adaptive step, 3 s, the same seed, jitter and
sections) with its Params changes, as a resumable sweep into OUT/<lever>; its peaks are set
beside the ladder's own members of that rung (results/ladder/members, the default
Params), member for member the same initial jitter.  For every hydrograph form the
difference of the mean peak ratios and its standard error (sqrt(sd_a^2/K + sd_b^2/K):
the members diverge within the first second, so pairing by seed does not reduce it,
measured: the paired differences' sd is about twice the ensemble's) are reported; a lever
is "within the noise" when every form's |difference| <= 2 standard errors.  That says
the lever does not move the answer by more than the ensemble can see (at K = 8 and l0 =
0.02 m about +-0.04 in the smoothed ratio), not that it changes nothing.

The ladder ran on an older commit: `check_default` reruns its member 0 on this engine and
records whether every form's peak comes back bit for bit (OUT/default-check.json, in each
row as ``default_reproduced``).  The result goes into OUT/levers.json, which ``python -m benchmarks.speed26 --levers
OUT/levers.json`` puts into its section (rendered in the README's speed section).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
LADDER_MEMBERS = ROOT / "results" / "ladder" / "members"
#: (name, Params changes): the levers judged
LEVERS = (("cg_tol 1e-6", dict(cg_tol=1e-6)), ("cg_tol 1e-4", dict(cg_tol=1e-4)))
L0, K = 0.02, 8
FORMS = ("smoothed", "raw_count", "raw_velocity")


def folder_of(out, name):
    return Path(out) / name.replace(" ", "=")


def run(out, workers=None, levers=LEVERS):
    """The levers' sweeps (resumable), one after the other."""
    from mps.sweep import sweep
    from benchmarks.ladder import SCENE_KWARGS, SEED, T_END
    for name, changes in levers:
        sweep([L0], "on", K, str(folder_of(out, name)), seed=SEED, t_end=T_END,
              workers=workers, scene_kwargs=dict(SCENE_KWARGS), params=dict(changes),
              plot=False)


def check_default(default=LADDER_MEMBERS, index=0):
    """Run the default rung's member ``index`` on this engine (default Params, the
    ladder's spec) and say whether it gives back the stored record's peaks in every form
    (bit for bit: the ladder ran on an older commit, and the levers are set beside it as
    if it were this engine's).  Returns dict(member, equal, stored, now)."""
    from mps.sweep import plan
    from mps.ensemble.member import run_member
    from benchmarks.ladder import SCENE_KWARGS, SEED, T_END
    spec = [s for s in plan([L0], "on", K, seed=SEED, t_end=T_END,
                            scene_kwargs=dict(SCENE_KWARGS)) if s.index == index][0]
    stored = _records(default)[index]["record"]["forms"]
    now = run_member(spec)["forms"]
    pick = lambda f: {form: f[form]["peak_ratio"] for form in FORMS}
    return dict(member=index, equal=bool(pick(stored) == pick(now)), stored=pick(stored),
                now=pick(now))


def _records(folder, tag=f"l0={L0:g}_pond"):
    out = []
    for k in range(K):
        path = Path(folder) / f"{tag}_{k:04d}.json"
        if not path.exists():
            raise FileNotFoundError(f"{path} is missing: run `python -m benchmarks.levers "
                                    f"--out ...` to finish the sweep")
        d = json.loads(path.read_text())
        out.append(d)
    return out


def _changes(stored):
    """The Params changes a stored member ran with (either record form,
    `mps.ensemble.records`)."""
    spec = stored["spec"]
    if "run" in spec:
        return dict(spec["run"].get("changes") or {})
    return dict(spec.get("params") or {})


def judge(out, levers=LEVERS, default=LADDER_MEMBERS):
    """The levers' rows (list of dicts: variant, changes, count, l0, forms: {form: dict(
    lever_mean, lever_sd, default_mean, default_sd, diff, se)}, members (the lever's peak
    ratios per form), within_noise)."""
    base = _records(default)
    if any(_changes(b) for b in base):
        raise ValueError(f"the default members in {default} ran with changed Params: "
                         f"{[_changes(b) for b in base]}")
    rows = []
    for name, changes in levers:
        lev = _records(Path(folder_of(out, name)) / "members")
        got = [_changes(r) for r in lev]
        if any(g != changes for g in got):
            raise ValueError(f"{folder_of(out, name)} holds members with changes {got}, "
                             f"not {changes}")
        forms, members = {}, {}
        for form in FORMS:
            a = np.array([b["record"]["forms"][form]["peak_ratio"] for b in base])
            b = np.array([r["record"]["forms"][form]["peak_ratio"] for r in lev])
            se = float(np.sqrt(a.var(ddof=1) / len(a) + b.var(ddof=1) / len(b)))
            forms[form] = dict(lever_mean=float(b.mean()), lever_sd=float(b.std(ddof=1)),
                               default_mean=float(a.mean()), default_sd=float(a.std(ddof=1)),
                               diff=float(b.mean() - a.mean()), se=se)
            members[form] = [float(x) for x in b]
        rows.append(dict(variant=name, changes=changes, count=len(lev), l0=L0, forms=forms,
                         members=members,
                         within_noise=all(abs(f["diff"]) <= 2 * f["se"]
                                          for f in forms.values())))
    return rows


def table(rows):
    """The levers as Markdown lines (for `benchmarks.speed26.table`)."""
    if not rows:
        return []
    lines = ["", f"Levers that change the flow, judged over K = {rows[0]['count']} members of "
             f"the ladder's l0 = {rows[0]['l0']:g} m pond rung against the ladder's own "
             "(`python -m benchmarks.levers`; mean peak ratio, difference +- its standard "
             "error):", "",
             "| lever | smoothed | raw 0.02 s count | raw 0.02 s velocity | within the noise "
             "(all forms within 2 se) |", "|---|---|---|---|---|"]
    for r in rows:
        cells = [f"{f['lever_mean']:.3f} vs {f['default_mean']:.3f}: {f['diff']:+.3f} +- "
                 f"{f['se']:.3f}" for f in (r["forms"][k] for k in FORMS)]
        lines.append(f"| {r['variant']} | " + " | ".join(cells)
                     + f" | {'yes' if r['within_noise'] else 'no'} |")
    chk = rows[0].get("default_reproduced")
    if chk is not None:
        lines += ["", f"The ladder's member {chk['member']}, rerun on this engine, gives back "
                  f"its stored peaks {'bit for bit' if chk['equal'] else '**not exactly**'} "
                  f"(smoothed {chk['now']['smoothed']:.6f} against "
                  f"{chk['stored']['smoothed']:.6f})."]
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.levers", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, help="the sweeps' folder (resumable)")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--judge-only", action="store_true", help="no runs: judge what is there")
    a = ap.parse_args(argv)
    try:
        if not a.judge_only:
            run(a.out, a.workers)
        rows = judge(a.out)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    check = Path(a.out) / "default-check.json"
    if not check.exists() and not a.judge_only:
        check.write_text(json.dumps(check_default(), indent=1))
    if check.exists():
        for r in rows:
            r["default_reproduced"] = json.loads(check.read_text())
    path = Path(a.out) / "levers.json"
    path.write_text(json.dumps(rows, indent=1))
    print("\n".join(table(rows)))
    print(f"written: {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
