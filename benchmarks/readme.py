"""``python -m mps report``: the README's result tables, rendered from results files.

Every figure in README.md's "Results" section sits between two markers::

    <!-- report:NAME -->
    ...table rendered from results/NAME.json...
    <!-- /report:NAME -->

and is written by this module from ``results/NAME.json`` (small, committed reference data;
each file records the commit and the engine's source hash it was computed on, see
`mps.output.provenance`).  ``python -m mps report`` rewrites the blocks;
``--check`` only compares (exit 1 on a difference: tests/test_readme.py does the same);
``--run NAME`` recomputes a results file first (``validation`` and ``surge-train`` here;
``bench`` comes from ``python -m mps bench --full --out results/bench`` (a run of sections
alone, e.g. ``bench --peers --ensemble --speedup``, is merged into it by ``--adopt``),
``convergence``
from ``python -m mps sweep ... --out results/sweep``).  Whenever the engine's hash differs
from the one a file was computed with, the command says so: the numbers are then those of
an older engine, still true of it, but due for a rerun.
"""
from __future__ import annotations

import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "results"
README = ROOT / "README.md"
BLOCK = re.compile(r"(<!-- report:([\w-]+) -->\n)(.*?)(<!-- /report:\2 -->)", re.S)


# ---------------------------------------------------------------------------------------
# results files
def load(name: str, results: Path = RESULTS) -> dict:
    path = results / f"{name}.json"
    if not path.exists():
        raise FileNotFoundError(f"{path} is missing: run `python -m mps report --run {name}` "
                                "(or the command in results/README.md)")
    return json.loads(path.read_text(encoding="utf-8"))


def save(name: str, data: dict, results: Path = RESULTS) -> Path:
    results.mkdir(parents=True, exist_ok=True)
    path = results / f"{name}.json"
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    tmp.replace(path)
    return path


def footer(data: dict) -> str:
    p = data.get("provenance", {})
    return (f"\n*Computed {p.get('utc', '?')} on commit `{p.get('commit', '?')}` (engine "
            f"`{p.get('engine_hash', '?')}`) by `{p.get('command', '?')}`.*\n")


def pct(x, signed=False) -> str:
    return f"{100 * x:+.1f}%" if signed else f"{100 * x:.1f}%"


# ---------------------------------------------------------------------------------------
# renderers: results dict -> Markdown
def render_validation(d: dict) -> str:
    from mps import validation as V
    t, m = d["still_tank"], d["martin_moyce"]
    rows = [
        "| case | measured | bound in the test |", "|---|---|---|",
        f"| still tank, l0 = {t['l0']} m, H = {t['height']} m, {t['t_end']:g} s: time-mean "
        f"pressure on the bed over the last second vs ρg(H − y) | {pct(t['error_mean'], True)} "
        f"| {pct(V.TANK_MEAN_BOUND)} |",
        f"| same: temporal spread of that pressure (textbook scheme; reported, not asserted) | "
        f"{pct(t['error_std'])} | — |",
        f"| Martin & Moyce (1952) dam break, a/l0 = {m['a_over_l0']:g}: RMS front error after the "
        f"experimenters' clock alignment | {pct(m['rms_aligned'])} (clock shift ΔT = "
        f"{m['time_shift_T']:+.2f}) | {pct(V.MM_RMS_BOUND)} |",
        f"| same, raw (no alignment) | {pct(m['rms_raw'])} | — |",
    ]
    for b in d.get("bore", []):
        rows.append(
            f"| wet-bed dam break (Stoker 1957), h1/h0 = {b['ratio']:g}, h0/l0 = "
            f"{b['h0_over_l0']:g}: bore speed / height against shallow-water theory | "
            f"{pct(b['bore_speed_error'], True)} / {pct(b['bore_height_error'], True)} | "
            f"{pct(V.BORE_SPEED_BOUND)} / {pct(V.BORE_HEIGHT_BOUND)} |")
    for w in d.get("rating", []):
        rows.append(
            f"| weir rating, crest {w['weir_thickness']:g} m thick, l0 = {w['l0']:g} m: q(H) "
            f"against the weir formula ({', '.join(w['regimes'])}), mean / RMS | "
            f"{pct(w['rating_mean_error'], True)} / {pct(w['rating_rms_error'])} | "
            f"{pct(V.RATING_MEAN_BOUND)} / {pct(V.RATING_RMS_BOUND)} |")
    return "\n".join(rows) + "\n" + footer(d)


#: the sections of bench.json that a benchmark run can add without its grid (``--peers``,
#: ``--ensemble``, ``--speedup``, ...): `adopt` merges them into results/bench.json, each
#: with its own provenance (``section_provenance``)
BENCH_SECTIONS = ("peers", "ensemble", "class_speedup", "courant", "hog", "speed26")


def render_bench(d: dict) -> str:
    """The side-by-side speed ratios of one benchmark run (ratios travel; times do not),
    then its peer, ensemble and class-speedup sections where it has them."""
    m = d["machine"]
    out = [f"Benchmark `{d['mode']}` of {m['when']} on {m['cpus']} CPUs (load before "
           f"{m['load_before']}, after {m['load_after']}); ms per step of the engine, one core.",
           "", "| case | variant | l0 [m] | particles | numba ms/step | slower path | "
           "its ms/step | ratio |", "|---|---|---|---|---|---|---|---|"]
    by = {(r["case"], r["variant"], r["backend"], r["l0"]): r for r in d["runs"]}
    for x in d["ratios"]:
        fast = by.get((x["case"], x["variant"], "numba", x["l0"]))
        slow = by.get((x["case"], x["variant"], x["slow"], x["l0"]))
        if not fast or not slow:
            continue
        out.append(f"| {x['case']} | {x['variant']} | {x['l0']:.4g} | {x['n_particles']:,} | "
                   f"{fast['engine_ms_per_step']:.2f} | {x['slow']} | "
                   f"{slow['engine_ms_per_step']:.2f} | {x['ratio_engine']:.1f} |")
    if d.get("interleaved"):
        out += ["", "numpy against numba stepping in turns in one process (both see the same "
                "machine):", "", "| scene | l0 [m] | particles | numpy ms/step | numba ms/step | "
                "numpy / numba |", "|---|---|---|---|---|---|"]
        for x in d["interleaved"]:
            out.append(f"| {x['variant']} | {x['l0']:.4g} | {x['n_particles']:,} | "
                       f"{x['numpy_ms']:.2f} | {x['numba_ms']:.2f} | {x['ratio']:.1f} |")
    text = "\n".join(out) + "\n" + footer(d)
    for key, title, fn in (("peers", "The peer on Martin & Moyce (`--peers`)", _peers),
                           ("ensemble", "Class ensembles (`--ensemble`)", _ensemble),
                           ("class_speedup", "The class scene against its stepping of "
                            "issue 21's filing (`--speedup`)", _speedup),
                           ("courant", "Work against precision by Courant number "
                            "(`--courant`)", _courant),
                           ("hog", "Threads beside a CPU hog (`--hog`)", _hog),
                           ("speed26", "This engine against its stepping of issue 26's "
                            "filing (`python -m benchmarks.speed26`)", _speed26)):
        if d.get(key):
            sec = dict(d, provenance=d.get("section_provenance", {}).get(key,
                                                                           d.get("provenance")))
            text += f"\n**{title}**{_when(sec, key)}\n\n" + fn(d[key]) + footer(sec)
    return text


def _when(sec, key):
    m = (sec.get("section_provenance") or {}).get(key, {}).get("machine") or sec["machine"]
    return f" ({m['when']}, {m['cpus']} CPUs, load before {m['load_before']}, after " \
           f"{m['load_after']})"


def _speed26(sec):
    from benchmarks.speed26 import table
    return table(sec)


def _peers(rows):
    from benchmarks.peers import table
    return table(rows)


def _ensemble(rows):
    from benchmarks.ensemble_rows import markdown
    return ("K members with and without the pond on worker processes against one class run "
            "in the same process; each row with the machine's load over its phase (busy: "
            "the whole machine's busy CPUs, this run's own workers included).\n\n"
            + markdown(rows))


def _courant(cr):
    from benchmarks.courant import markdown
    return markdown(cr).split("\n", 2)[2]            # its own heading is the section title


def _hog(rows):
    from benchmarks.hog import markdown
    return markdown(rows).split("\n", 2)[2]          # its own heading is the section title


def _speedup(sp):
    from benchmarks.speedup import table
    return table(sp)


def render_surge_train(d: dict) -> str:
    out = ["| weir | pond fill when surge 2 arrives | surge 1 peak ratio | surge 2 peak ratio |",
           "|---|---|---|---|"]
    for r in d["rows"]:
        weir = "solid" if r["slit_height"] is None else f"slit {r['slit_height']:g} m"
        out.append(f"| {weir} | {pct(r['pond_fill'])} | {r['ratio_1']:.2f} | "
                   f"**{r['ratio_2']:.2f}** |")
    return "\n".join(out) + "\n" + footer(d)


def render_convergence(d: dict) -> str:
    """The sweep's own table (`mps.sweep.markdown`) of results/convergence.json."""
    from mps.sweep import markdown
    return markdown(d) + footer(d)


def render_schemes(d: dict) -> str:
    """The scheme table (`benchmarks.schemes.table_markdown`) of results/schemes.json."""
    from benchmarks.schemes import table_markdown
    from mps import validation as V
    w = d["config"]["weir"]
    return (f"Every scheme on the validations' own cases (still tank l0 = "
            f"{d['config']['tank']['l0']} m, H = {d['config']['tank']['height']} m; Martin & "
            f"Moyce a/l0 = {d['config']['mm_a_over_l0']}; Stoker's bore h0/l0 = "
            f"{d['config']['bore']['h0_over_l0']}; the weir rating l0 = "
            f"{d['config']['rating']['l0']} m), then the paper's weir scene (full channel, "
            f"10°, {w['t_end']:g} s, adaptive step) as an ensemble of {w['count']} members "
            f"with and without the pond at l0 = {', '.join(f'{x:g}' for x in w['l0s'])} m "
            "(ratio: mean ± sd over the members).  The validation tests' bounds "
            f"(textbook scheme): still tank mean {pct(V.TANK_MEAN_BOUND)}, Martin & Moyce "
            f"aligned RMS {pct(V.MM_RMS_BOUND)}, bore speed / height "
            f"{pct(V.BORE_SPEED_BOUND)} / {pct(V.BORE_HEIGHT_BOUND)}, rating mean / RMS "
            f"{pct(V.RATING_MEAN_BOUND)} / {pct(V.RATING_RMS_BOUND)}.\n\n"
            + table_markdown(d) + footer(d))


def render_answer(d: dict) -> str:
    """What the engine says about the paper's +25% (`benchmarks.answer.render`)."""
    from benchmarks.answer import render
    return render(d)


def render_sensitivity(d: dict) -> str:
    """The ratio against the gauged sections and the pond level (results/sensitivity.json)."""
    from benchmarks.answer import render_sensitivity as r
    return r(d)


RENDERERS = {"validation": render_validation, "bench": render_bench,
             "surge-train": render_surge_train, "convergence": render_convergence,
             "schemes": render_schemes, "answer": render_answer,
             "sensitivity": render_sensitivity}


def register(name, fn):
    """A renderer for ``<!-- report:name -->`` blocks (other result families add theirs)."""
    RENDERERS[name] = fn


# ---------------------------------------------------------------------------------------
# runners: compute a results file
def run_validation() -> dict:
    from mps.driver.simulate import run
    from mps.output.provenance import provenance
    from mps.scenes import dam_break, hydrostatic_tank, MM_A
    from mps import validation as V
    tank = dict(l0=0.025, height=0.5, t_end=2.0)
    r = run(hydrostatic_tank(l0=tank["l0"], height=tank["height"]), tank["t_end"],
            backend="numba")
    e = V.hydrostatic_errors(r, t_from=1.0)
    a_over_l0 = 20
    r2 = run(dam_break("martin-moyce", l0=MM_A / a_over_l0), 0.2, backend="numba")
    f = V.front_errors(r2.series["t"], r2.series["front"], a=MM_A)
    import math
    from mps.scenes.flume import wet_bed_dam_break
    from mps.scenes.rating import weir_rating
    # the cases of tests/validation/test_validation_bore.py and tests/validation/test_validation_weir.py
    h0, h0_over_l0, tau_end = 0.1, 20, 8.1
    bores = []
    for ratio in (0.1, 0.45):
        rb = run(wet_bed_dam_break(h0=h0, h1=ratio * h0, l0=h0 / h0_over_l0),
                 tau_end * math.sqrt(h0 / 9.81), backend="numba")
        m = V.bore_measurement(rb)
        bores.append(dict(ratio=ratio, h0=h0, h0_over_l0=h0_over_l0,
                          **{k: m[k] for k in ("bore_speed", "bore_height", "bore_speed_stoker",
                                               "bore_height_stoker", "bore_speed_error",
                                               "bore_height_error")}))
    ratings = []
    for thickness in (0.1, 0.04):
        rr = run(weir_rating(l0=0.01, head=0.1, weir_thickness=thickness, reservoir=1.2), 2.0,
                 backend="numba")
        m = V.rating_measurement(rr)
        ratings.append(dict(weir_thickness=thickness, l0=0.01, head=0.1,
                            regimes=sorted(set(m["regimes"])),
                            rating_mean_error=m["rating_mean_error"],
                            rating_rms_error=m["rating_rms_error"]))
    return dict(provenance=provenance("python -m mps report --run validation"),
                still_tank=dict(tank, error_mean=e["error_mean"], error_std=e["error_std"]),
                martin_moyce=dict(a_over_l0=a_over_l0, rms_aligned=f["rms_aligned"],
                                  rms_raw=f["rms_raw"], time_shift_T=f["time_shift_T"]),
                bore=bores, rating=ratings)


#: the surge-train table: two copies of the paper's block 5 s apart at class resolution
TRAIN_FLAGS = ["--l0", "0.04", "--x-end", "7", "--idle-walls", "--adaptive-dt", "--surges", "2"]
TRAIN_SLITS = (None, 0.04, 0.08, 0.12)


def run_surge_train() -> dict:
    """Run ``python -m mps weir ... --surges 2 [--slit-height H]`` for each weir and read
    the summaries (the command line's own numbers, nothing recomputed here)."""
    import subprocess
    import tempfile
    from mps.output.provenance import provenance
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for slit in TRAIN_SLITS:
            out = Path(tmp) / f"slit-{slit}"
            cmd = [sys.executable, "-m", "mps", "weir", *TRAIN_FLAGS, "--quiet", "--out", str(out)]
            if slit is not None:
                cmd += ["--slit-height", str(slit)]
            subprocess.run(cmd, check=True, cwd=ROOT)
            s = json.loads((out / "summary.json").read_text(encoding="utf-8"))
            surges = s["surges"]
            rows.append(dict(slit_height=slit, pond_fill=s["pond_fill_at_release"][0],
                             ratio_1=surges[0]["peak_ratio"], ratio_2=surges[1]["peak_ratio"]))
    return dict(provenance=provenance("python -m mps weir " + " ".join(TRAIN_FLAGS)
                                      + " [--slit-height H]  (python -m mps report --run surge-train)"),
                rows=rows)


RUNNERS = {"validation": run_validation, "surge-train": run_surge_train}


# ---------------------------------------------------------------------------------------
def render_readme(text: str, results: Path = RESULTS) -> tuple[str, list[str]]:
    """The README with every block rendered, and the warnings (stale engine hashes)."""
    from mps.output.provenance import engine_hash
    now = engine_hash()
    warnings = []

    def fill(m):
        name = m.group(2)
        if name not in RENDERERS:
            raise KeyError(f"README block report:{name} has no renderer "
                           f"(known: {', '.join(sorted(RENDERERS))})")
        data = load(name, results)
        was = data.get("provenance", {}).get("engine_hash")
        if was != now:
            warnings.append(f"results/{name}.json was computed with engine {was}, the engine "
                            f"is now {now}: rerun it")
        for key, prov in (data.get("section_provenance") or {}).items():
            if prov.get("engine_hash") != now:
                warnings.append(f"results/{name}.json's {key} was computed with engine "
                                f"{prov.get('engine_hash')}, the engine is now {now}: rerun it")
        return m.group(1) + RENDERERS[name](data) + m.group(4)

    return BLOCK.sub(fill, text), warnings


def adopt(name: str, path: str, command: str, results: Path = RESULTS) -> Path:
    """Copy a results file another command wrote (e.g. bench.json) into results/NAME.json,
    with the provenance of this checkout when the file has none (run it right after the
    command, on the same checkout).

    A bench.json without a grid (``bench --peers``, ``--ensemble``, ``--speedup``, ...)
    is merged into an existing results/bench.json instead: its sections
    (`BENCH_SECTIONS`) replace the file's, each recorded in ``section_provenance`` with
    the provenance and machine of the run that made it; the grid stays as it was."""
    from mps.output.provenance import provenance
    data = json.loads(Path(path).read_text(encoding="utf-8"))
    if data.get("command"):          # bench.json says which command wrote it
        command = f"{data['command']} (adopted from {Path(path).name})"
    data.setdefault("provenance", provenance(command))
    target = results / f"{name}.json"
    if name == "bench" and not data.get("runs") and target.exists():
        have = load(name, results)
        for key in BENCH_SECTIONS:
            if key in data:
                have[key] = data[key]
                have.setdefault("section_provenance", {})[key] = dict(
                    data["provenance"], machine=data.get("machine"), mode=data.get("mode"))
        return save(name, have, results)
    return save(name, data, results)


def main(args) -> int:
    from mps.cli.checks import check_report
    check_report(args, RENDERERS)
    if args.adopt:
        name, path = args.adopt
        if name not in RENDERERS:
            print(f"--adopt {name}: not one of {', '.join(sorted(RENDERERS))}", file=sys.stderr)
            return 2
        print(f"results/{name}.json <- {path}", file=sys.stderr)
        adopt(name, path, f"python -m mps {'bench' if name == 'bench' else name} (adopted "
                          f"from {Path(path).name})")
    for name in args.run or ():
        if name not in RUNNERS:
            print(f"--run {name}: not one of {', '.join(sorted(RUNNERS))} (the others have "
                  "their own commands: see results/README.md)", file=sys.stderr)
            return 2
        print(f"computing results/{name}.json ...", file=sys.stderr)
        save(name, RUNNERS[name]())
    text = README.read_text(encoding="utf-8")
    try:
        new, warnings = render_readme(text)
    except (FileNotFoundError, KeyError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for w in warnings:
        print("warning:", w, file=sys.stderr)
    if args.check:
        if new != text:
            print("README.md differs from the results files: run `python -m mps report`",
                  file=sys.stderr)
            return 1
        print("README.md matches the results files")
        return 0
    if new != text:
        README.write_text(new, encoding="utf-8")
        print("README.md updated from the results files")
    else:
        print("README.md already matches the results files")
    return 0


def add_parser(subparsers):
    """``report [--check] [--run NAME ...]`` (entry point group ``mps.commands``)."""
    p = subparsers.add_parser("report", help="render README.md's result tables from results/")
    p.add_argument("--check", action="store_true",
                   help="only compare; exit 1 when a table differs from its results file")
    p.add_argument("--run", nargs="+", metavar="NAME",
                   help=f"recompute these results files first ({', '.join(RUNNERS)})")
    p.add_argument("--adopt", nargs=2, metavar=("NAME", "FILE"),
                   help="copy FILE (written by another command, e.g. bench.json) into "
                        "results/NAME.json first, with this checkout's provenance")
    p.set_defaults(func=main)
    return p


def _render_web_live(d: dict) -> str:  # the web page's live mode (app/web/livebench.py)
    from app.web.livebench import render
    return render(d) + footer(d)


register("web-live", _render_web_live)
