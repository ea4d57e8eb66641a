"""The one answer to the paper's question, as every view states it.

The paper (Section 3) reports the weir's outflow peak about 25 % above the inflow peak, from
one run at l0 = 0.02 m.  This project answers from an ensemble at several l0: the class
scene (l0 = 0.04 m) is a coarse view whose peak ratio moves with l0.  `load` reads that
answer from ``results/answer.json`` (the convergence issue's file) or, while it is absent,
builds the same schema from ``results/convergence.json``; `sentence` renders the one
statement the dashboard, the web page, lessons 00/08/09 and the README show; `robust`
renders the pond effect (pond against no pond) with its interval at each l0.

Standard library only (the statement is also rendered into the web page's bundle), no
global state: every function takes the answer dict it speaks about.

The answer's schema (``results/answer.json``)::

    {"paper": {"ratio": 1.25, "note": str}, "form": "smoothed",
     "rows": [{"l0", "K_pond", "K_no_pond", "ratio_mean", "ratio_sd", "ratio_lo", "ratio_hi",
               "no_pond_ratio_mean", "no_pond_ratio_sd", "pond_effect_mean",
               "pond_effect_lo", "pond_effect_hi",
               "forms": {"smoothed": {"ratio_mean", "ratio_sd"}, "raw_count": ...,
                         "raw_velocity": ...},
               "wall_seconds_per_member"}, ...],          # coarsest l0 first
     "class_l0": 0.04, "finest_l0": float,
     "extrapolated": {"ratio": float | None, "lo", "hi", "method", "reason"},
     "single_run_raw_ge_1_25": {"probability", "l0", "members"},
     "second_method": None | {...}, "source": str, "created_utc": str}

Units: l0 in m, the pond effect (weir peak with pond minus without) in m^2/s; ratios are
the weir's peak over the inflow peak (x = 6.02 m over x = 4.0 m).
"""
from __future__ import annotations

import json
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ANSWER_PATH = ROOT / "results" / "answer.json"
CONVERGENCE_PATH = ROOT / "results" / "convergence.json"

#: the paper's number and how it was obtained (Section 3 and Figure 3 of the paper: one run,
#: l0 = 0.02 m, dt = 1 ms, discharge counted in 0.02 s intervals)
PAPER = {"ratio": 1.25,
         "note": "one run at l0 = 0.02 m, dt = 1 ms; discharge from the particles crossing "
                 "each section in 0.02 s intervals (Section 3, Figure 3)"}
CLASS_L0 = 0.04
FORMS = ("smoothed", "raw_count", "raw_velocity")
ROW_KEYS = ("l0", "K_pond", "K_no_pond", "ratio_mean", "ratio_sd", "ratio_lo", "ratio_hi",
            "no_pond_ratio_mean", "no_pond_ratio_sd", "pond_effect_mean", "pond_effect_lo",
            "pond_effect_hi", "forms", "wall_seconds_per_member")
TOP_KEYS = ("paper", "form", "rows", "class_l0", "finest_l0", "extrapolated",
            "single_run_raw_ge_1_25", "second_method", "source", "created_utc")


# ---------------------------------------------------------------------------------------
# reading
def load(answer_path=None, convergence_path=None) -> dict:
    """The answer: ``results/answer.json`` if it is there, else `from_convergence` of
    ``results/convergence.json`` (its ``source`` says so).  Checked by `check`."""
    answer_path = Path(answer_path) if answer_path else ANSWER_PATH
    if answer_path.exists():
        return check(json.loads(answer_path.read_text()))
    convergence_path = Path(convergence_path) if convergence_path else CONVERGENCE_PATH
    return from_convergence(json.loads(convergence_path.read_text()),
                            name=convergence_path.name)


def from_convergence(conv: dict, name: str = "convergence.json") -> dict:
    """The answer's schema built from a convergence sweep (`python -m mps sweep --pond
    both`): per l0 the pond ensemble's smoothed peak ratio (mean, sd, the members' 5th-95th
    percentiles), the no-pond ratio and the pond effect's bootstrap interval.  What the
    sweep did not measure is None: the raw forms, an extrapolation to l0 -> 0, the chance
    of a single raw-binned run at +25 %, a second method."""
    rows = []
    for r in sorted(conv.get("rows", []), key=lambda r: -float(r["l0"])):
        pond, no_pond = r["pond"], r["no_pond"]
        pr, npr = pond["peak_ratio"], no_pond["peak_ratio"]
        diff = (r.get("pond_effect") or {}).get("difference") or {}
        rows.append({
            "l0": float(r["l0"]), "K_pond": int(pr["n"]), "K_no_pond": int(npr["n"]),
            "ratio_mean": pr["mean"], "ratio_sd": pr["sd"],
            "ratio_lo": pr["lo90"], "ratio_hi": pr["hi90"],
            "no_pond_ratio_mean": npr["mean"], "no_pond_ratio_sd": npr["sd"],
            "pond_effect_mean": diff.get("value"), "pond_effect_lo": diff.get("lo90"),
            "pond_effect_hi": diff.get("hi90"),
            "forms": {"smoothed": {"ratio_mean": pr["mean"], "ratio_sd": pr["sd"]},
                      "raw_count": None, "raw_velocity": None},
            "wall_seconds_per_member": pond.get("wall_seconds_per_member")})
    prov = conv.get("provenance") or {}
    answer = {
        "paper": dict(PAPER), "form": "smoothed", "rows": rows, "class_l0": CLASS_L0,
        "finest_l0": min(r["l0"] for r in rows) if rows else None,
        "extrapolated": {"ratio": None, "lo": None, "hi": None, "method": "none",
                         "reason": f"results/{name} has no extrapolation to l0 -> 0; "
                                   "the finest l0 is reported"},
        "single_run_raw_ge_1_25": {"probability": None, "l0": None, "members": 0},
        "second_method": None,
        "source": (f"built by mps.answer from results/{name} (the sweep's smoothed peaks; "
                   f"engine {prov.get('engine_hash', '?')}, {prov.get('utc', '?')}): "
                   "results/answer.json is not there yet, so the raw forms, the "
                   "extrapolation and the single-run chance are not measured"),
        "created_utc": conv.get("created_utc", "")}
    return check(answer)


def check(answer: dict) -> dict:
    """``answer`` itself if it has the schema's keys, a class row and finite numbers where
    a sentence needs them; else ValueError naming what is missing."""
    if not isinstance(answer, dict):
        raise ValueError(f"answer: expected a dict, got {type(answer).__name__}")
    missing = [k for k in TOP_KEYS if k not in answer]
    if missing:
        raise ValueError(f"answer: missing keys {missing}")
    rows = answer["rows"]
    if not rows:
        raise ValueError("answer['rows']: needs at least one l0 row")
    for r in rows:
        gone = [k for k in ROW_KEYS if k not in r]
        if gone:
            raise ValueError(f"answer['rows'] l0 = {r.get('l0')}: missing keys {gone}")
        if not float(r["l0"]) > 0:
            raise ValueError(f"answer['rows']: l0 must be > 0 m, got {r['l0']}")
    l0s = [float(r["l0"]) for r in rows]
    if l0s != sorted(l0s, reverse=True):
        raise ValueError(f"answer['rows']: must run coarsest l0 first, got {l0s}")
    row(answer, answer["class_l0"])
    return answer


def row(answer: dict, l0: float) -> dict:
    """The row at ``l0`` [m] (within 1e-9 m); ValueError naming the l0s there are."""
    for r in answer["rows"]:
        if abs(float(r["l0"]) - float(l0)) < 1e-9:
            return r
    have = ", ".join(f"{float(r['l0']):g}" for r in answer["rows"])
    raise ValueError(f"l0 = {l0} m: the answer has rows at l0 = {have} m only")


def class_row(answer: dict) -> dict:
    return row(answer, answer["class_l0"])


def finest_row(answer: dict) -> dict:
    return min(answer["rows"], key=lambda r: float(r["l0"]))


# ---------------------------------------------------------------------------------------
# texts
def _pm(mean, sd, digits=2) -> str:
    if mean is None:
        return "-"
    return f"{mean:.{digits}f}" + ("" if sd is None else f" \u00b1 {sd:.{digits}f}")


def _runs(n) -> str:
    return f"{n} run{'s' if n != 1 else ''}"


def class_text(answer: dict, class_result=None) -> str:
    """'class scene, l0 = 0.04 m: ratio 1.34 ± 0.11 (4 runs)'.  ``class_result``: the
    statistics a view just computed for the class scene (a dict with ``peak_ratio`` =
    {mean, sd} and ``count``/``finished``, as `mps.ensemble` and the dashboard give); without
    it, the answer's class row."""
    if class_result is not None:
        d = class_result.get("peak_ratio") or {}
        n, k = class_result.get("finished", 0), class_result.get("count", 0)
        runs = f"{n} of {k} runs" if n != k else _runs(k)
        value = _pm(d.get("mean"), d.get("sd"))
    else:
        r = class_row(answer)
        runs, value = _runs(r["K_pond"]), _pm(r["ratio_mean"], r["ratio_sd"])
    return f"class scene, l0 = {answer['class_l0']:g} m: ratio {value} ({runs})"


def converged_text(answer: dict) -> str:
    """The extrapolation (l0 -> 0) with its interval when the answer has one, else the
    finest row: 'finest (l0 = 0.015 m): ratio 0.99 ± 0.06 (8 runs)'."""
    ex = answer.get("extrapolated") or {}
    if ex.get("ratio") is not None:
        span = (f" [{ex['lo']:.2f}, {ex['hi']:.2f}]"
                if ex.get("lo") is not None and ex.get("hi") is not None else "")
        return f"converged (l0 \u2192 0, {ex.get('method')}): ratio {ex['ratio']:.2f}{span}"
    r = finest_row(answer)
    return (f"finest (l0 = {r['l0']:g} m): ratio {_pm(r['ratio_mean'], r['ratio_sd'])} "
            f"({_runs(r['K_pond'])})")


def paper_text(answer: dict) -> str:
    return f"the paper: about {answer['paper']['ratio']:.2f} from one run"


def _target(answer: dict):
    """(value, lo, hi) the finest statement stands for: the extrapolation or the finest
    row's mean with its members' 5th-95th percentiles."""
    ex = answer.get("extrapolated") or {}
    if ex.get("ratio") is not None:
        return ex["ratio"], ex.get("lo"), ex.get("hi")
    r = finest_row(answer)
    return r["ratio_mean"], r["ratio_lo"], r["ratio_hi"]


def reason(answer: dict, class_result=None) -> str:
    """One line: why the class number, the finest one and the paper's differ, decided from
    the numbers (the class ratio outside the finest's interval = unconverged)."""
    c = class_row(answer)
    mean = c["ratio_mean"]
    if class_result is not None and (class_result.get("peak_ratio") or {}).get("mean") is not None:
        mean = class_result["peak_ratio"]["mean"]
    value, lo, hi = _target(answer)
    moved = lo is not None and hi is not None and not lo <= mean <= hi
    single = answer.get("single_run_raw_ge_1_25") or {}
    if moved:
        text = (f"the ratio moves with l0 ({mean:.2f} at {c['l0']:g} m, "
                f"{value:.2f} at the finest): the class number is a coarse, unconverged view, "
                "not the answer")
    else:
        text = (f"the class ratio {mean:.2f} lies within the finest runs' "
                "spread: at this resolution it has settled")
    paper = answer["paper"]["ratio"]
    if lo is not None and hi is not None and not lo <= paper <= hi:
        text += (f"; the paper's {paper:.2f} lies outside that spread ({lo:.2f}-{hi:.2f}): "
                 "it is one run, read from raw 0.02 s bins")
    if single.get("probability") is not None:
        text += (f" (a single raw-binned run at l0 = {single['l0']:g} m reads >= 1.25 with "
                 f"probability {single['probability']:.2f}, {single['members']} runs)")
    return text


def sentence(answer: dict, class_result=None) -> str:
    """The ONE statement of the answer: the class scene, the finest (or converged)
    resolution and the paper, with a one-line reason, e.g. ``class scene, l0 = 0.04 m:
    ratio 1.34 ± 0.11 (4 runs) · finest (l0 = 0.015 m): ratio 0.99 ± 0.06 (8 runs) · the
    paper: about 1.25 from one run. Why: the ratio moves with l0 ...``."""
    return (f"{class_text(answer, class_result)} \u00b7 {converged_text(answer)} \u00b7 "
            f"{paper_text(answer)}. Why: {reason(answer, class_result)}.")


def robust(answer: dict) -> str:
    """The robust statement: the pond effect (weir peak with the pond minus without,
    m^2/s) with its 90 % interval at each l0, and whether it is above zero at every l0."""
    parts, above = [], []
    for r in answer["rows"]:
        m, lo, hi = r["pond_effect_mean"], r["pond_effect_lo"], r["pond_effect_hi"]
        if m is None:                   # a rung whose no-pond members have not landed
            parts.append(f"l0 = {r['l0']:g} m: not measured yet")
            continue
        parts.append(f"l0 = {r['l0']:g} m: {m:+.2f} m\u00b2/s [{lo:+.2f}, {hi:+.2f}]")
        above.append(lo is not None and lo > 0)
    where = "every l0" if len(above) == len(answer["rows"]) else "every l0 measured"
    head = (f"the pond raises the weir's peak against no pond at {where}"
            if above and all(above) else f"the pond does not raise the weir's peak at {where}")
    return f"{head} (90 % intervals; weir peak with pond minus without): {'; '.join(parts)}."


# ---------------------------------------------------------------------------------------
# the README's statement: python -m mps.answer --readme
README = ROOT / "README.md"
README_MARK = ("<!-- answer -->", "<!-- /answer -->")


def readme_block(answer: dict) -> str:
    """The README's block between ``<!-- answer -->`` and ``<!-- /answer -->``: the one
    statement, the robust one, and where they come from."""
    return (f"{README_MARK[0]}\n**The answer, in one statement** (`mps.answer`, the same sentence as "
            f"the dashboard, the web page and lessons 00, 08 and 09 show): {sentence(answer)}\n\n"
            f"**The robust statement:** {robust(answer)}\n\n"
            f"*Source: {answer['source']}; rendered by `python -m mps.answer --readme`.*\n"
            f"{README_MARK[1]}")


def render_readme(text: str, answer: dict) -> str:
    """``text`` with its answer block replaced by `readme_block`; ValueError if it has none."""
    a, b = README_MARK
    i, j = text.find(a), text.find(b)
    if i < 0 or j < i:
        raise ValueError(f"the README has no {a} ... {b} block")
    return text[:i] + readme_block(answer) + text[j + len(b):]


def main(argv=None) -> int:
    import argparse
    ap = argparse.ArgumentParser(prog="python -m mps.answer",
                                 description="print the one statement of the answer "
                                             "(or write it into README.md)")
    ap.add_argument("--readme", action="store_true", help="re-render README.md's answer block")
    args = ap.parse_args(argv)
    answer = load()
    if args.readme:
        README.write_text(render_readme(README.read_text(encoding="utf-8"), answer),
                          encoding="utf-8")
        print(f"wrote the answer block of {README}")
    else:
        print(sentence(answer))
        print(robust(answer))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
