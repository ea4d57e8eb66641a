"""A resumable convergence sweep: l0 values x pond (with, without or both) x K members.

Every member's record lands atomically (written beside, then renamed) as one small JSON
file ``OUT/members/<l0>_<pond>_<index>.json`` holding its spec and its record; a rerun
reads them and computes only the members that have none (a failed or interrupted member
leaves no file, so a rerun tries it again).  A stop request (``stopped()``: the command
line's SIGINT/SIGTERM, `mps.ensemble.interrupt`) stops the running members at their next
step; the finished ones are on disk, the table is not written (it would be of a part),
and `sweep` returns ``{"interrupted": {...}}`` saying how many members are done.  Progress (members done / total, time left) goes to stderr.
At the end ``OUT/convergence.json``, ``OUT/convergence.md`` (per l0: the peak ratio's mean
+- sd with and without the pond, the pond effect with its 90% bootstrap interval, the
inflow peak, the wall time per member) and ``OUT/convergence.png``.

The default scene is the full weir scene (`mps.scenes.weir.weir_surge`: the paper's
geometry, fixed dt = 0.001 s, the textbook PPE source) as ``python -m mps weir`` runs it.
"""
from __future__ import annotations

import functools
import json
import math
import os
import subprocess
import sys
import time

from mps.ensemble import check_options, ensemble_stats, execute
from mps.ensemble.member import JITTER, MemberSpec, member_specs, run_member
from mps.ensemble.stats import pond_effect
from mps.output.atomic import file_mode, write_atomic
from mps.run import NAMED

#: the sweep's scenes (``--scene``): each a function of flat keywords to an `mps.run.RunSpec`
#: of the registry's weir (the full scene as ``python -m mps weir`` runs it, or the class
#: scene's reduced resolution)
SCENES = NAMED      # the --scene names (mps.run.NAMED)

PONDS = {"both": (True, False), "on": (True,), "off": (False,)}
#: a member record of these statuses gets no file (a rerun runs the member again): its
#: worker died, it was interrupted, or it stopped at its step budget (a larger budget may
#: finish it)
NOT_KEPT = ("failed", "interrupted", "step-budget")
L0_RANGE = (0.005, 0.2)


def check_l0s(l0s):
    """The l0 list: at least one, each a finite number in [0.005, 0.2] m, kept in the
    order given without repeats."""
    if isinstance(l0s, (int, float)):
        l0s = [l0s]
    out = []
    for v in l0s or ():
        try:
            x = float(v)
        except (TypeError, ValueError):
            x = math.nan
        if isinstance(v, bool) or not (math.isfinite(x) and L0_RANGE[0] <= x <= L0_RANGE[1]):
            raise ValueError(f"l0={v!r} must be a particle size in [{L0_RANGE[0]:g}, "
                             f"{L0_RANGE[1]:g}] m")
        if x not in out:
            out.append(x)
    if not out:
        raise ValueError("l0 must list at least one particle size in "
                         f"[{L0_RANGE[0]:g}, {L0_RANGE[1]:g}] m")
    return out


def check_pond(pond):
    if pond not in PONDS:
        raise ValueError(f"pond={pond!r} must be one of {', '.join(PONDS)}")
    return pond


def check_out(out) -> str:
    """``out``: a folder path the sweep can make and write into (it, or its nearest
    existing parent, a folder this user can write; its ``members`` a folder if there),
    checked before any member runs.  Nothing is created."""
    if not isinstance(out, (str, os.PathLike)) or not str(out).strip():
        raise ValueError(f"out={out!r} must be a folder path")
    real = os.path.realpath(os.path.abspath(os.fspath(out)))
    up = real
    while not os.path.exists(up):
        up = os.path.dirname(up)
    if not os.path.isdir(up):
        raise ValueError(f"out={os.fspath(out)!r}: {up!r} is a file or a device, not a "
                         f"folder; give a folder")
    if not os.access(up, os.W_OK | os.X_OK):
        raise ValueError(f"out={os.fspath(out)!r}: {up!r} is read-only for this user")
    for name in ("members",):
        sub = os.path.join(real, name)
        if os.path.exists(sub) and not os.path.isdir(sub):
            raise ValueError(f"out={os.fspath(out)!r}: {sub!r} is not a folder (the "
                             f"sweep keeps one file per member there)")
    return os.fspath(out)


def tag(l0, pond) -> str:
    return f"l0={l0:g}_{'pond' if pond else 'no_pond'}"


def plan(l0s, pond="both", count=8, *, seed=0, jitter=JITTER, t_end=3.0,
         scene="weir_surge", scene_kwargs=None, params=None, backend="numba"):
    """The sweep's member specs, l0 by l0 (coarsest first as given), pond before no pond."""
    if scene not in SCENES:
        raise ValueError(f"scene={scene!r} is not known; scene must be one of "
                         f"{', '.join(SCENES)}")
    specs = []
    for l0 in check_l0s(l0s):
        for p in PONDS[check_pond(pond)]:
            kw = dict(scene_kwargs or {}, l0=l0, pond=p)
            run = SCENES[scene](**kw, changes=params, t_end=t_end, count=count, seed=seed,
                                jitter=jitter, backend=backend)
            specs += member_specs(run, tag=tag(l0, p))
    return specs


def member_path(out, spec) -> str:
    return os.path.join(out, "members", f"{spec.tag}_{spec.index:04d}.json")


def write_json(path, obj):
    """Write ``obj`` as JSON to ``path`` atomically (a temporary file beside it, renamed)."""
    return write_atomic(path, lambda fh: json.dump(obj, fh, indent=1), text=True,
                        suffix=".json")


def same_member(saved, spec) -> bool:
    """Whether the spec ``saved`` (a member file's, in the run-spec form or in the form
    written before it: ``scene`` + ``scene_kwargs``) is the member ``spec``."""
    if isinstance(saved, dict) and "scene_kwargs" in saved:
        try:
            saved = MemberSpec.from_legacy(saved, count=spec.run.count).to_dict()
        except (KeyError, TypeError, ValueError):
            return False
    return _as_stored(saved) == _as_stored(spec.to_dict())


def _as_stored(d):
    """``d`` as a member file holds it (JSON: tuples become lists), so a spec read back
    from its file compares equal to the spec that wrote it (a tuple option such as the
    weir's ``sections`` included)."""
    return json.loads(json.dumps(d, sort_keys=True))


#: the statuses a member file's record may have (`NOT_KEPT` ones are never written)
KEPT_STATUSES = ("ok", "unstable")


def damaged_record(record) -> str:
    """Why a member file's record cannot be used ('' when it can): not an object, no
    known status, a peak that is neither None nor a finite number."""
    from mps.ensemble.member import PEAK_KEYS
    if not isinstance(record, dict):
        return f"its record is a {type(record).__name__}, not an object"
    if record.get("status") not in KEPT_STATUSES:
        return f"its record's status {record.get('status')!r} is not one of {KEPT_STATUSES}"
    for key in PEAK_KEYS:
        v = record.get(key)
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or
                              not math.isfinite(v)):
            return f"its record's {key} is {v!r}, not a finite number"
    return ""


def load_done(out, specs, stream=None):
    """{spec number: record} of the members already on disk.  A file holding another
    sweep's member (another seed, jitter, t_end, scene...) is refused: ValueError naming
    ``out``; so is a member's path that is not a file.  A file that cannot be read, or
    whose record is damaged (`damaged_record`), is computed again (said on ``stream``)."""
    done = {}
    stream = sys.stderr if stream is None else stream
    for k, spec in enumerate(specs):
        path = member_path(out, spec)
        if not os.path.lexists(path):
            continue
        if not os.path.isfile(path):
            raise ValueError(f"out={out!r}: {path} is not a file (a member's record goes "
                             f"there); move it away or use another out folder")
        try:
            with open(path, encoding="utf-8") as fh:
                saved = json.load(fh)
        except (OSError, ValueError):
            stream.write(f"sweep: {path} cannot be read: the member is computed again\n")
            continue
        if not isinstance(saved, dict) or not same_member(saved.get("spec"), spec):
            spec_of = saved.get("spec") if isinstance(saved, dict) else saved
            raise ValueError(f"out={out!r} holds a member of another sweep ({path}: "
                             f"spec {spec_of} differs from {spec.to_dict()}); "
                             f"use another out folder or remove it")
        why = damaged_record(saved.get("record"))
        if why:
            stream.write(f"sweep: {path}: {why}: the member is computed again\n")
            continue
        done[k] = saved["record"]
    return done


def commit_of_source():
    """(commit, dirty) of the git checkout holding this package, or (None, None)."""
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True,
                              text=True, timeout=10)
        diff = subprocess.run(["git", "status", "--porcelain", "--", "."], cwd=here,
                              capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None, None
    if head.returncode != 0:
        return None, None
    return head.stdout.strip(), bool(diff.stdout.strip())


class Progress:
    """``members done / total`` and the time left, one line on stderr per member."""

    def __init__(self, total, earlier, stream=None):
        self.total, self.earlier = total, earlier
        self.stream = sys.stderr if stream is None else stream
        self.new = 0
        self.t0 = time.perf_counter()

    def __call__(self, spec, rec):
        if rec.get("status") in NOT_KEPT:          # no file: not done, a rerun runs it
            self.stream.write(f"sweep: {spec.tag} #{spec.index} {rec.get('status')}, not "
                              f"kept (a rerun runs it); {self.earlier + self.new}/"
                              f"{self.total} members done\n")
            self.stream.flush()
            return
        self.new += 1
        done = self.earlier + self.new
        wall = time.perf_counter() - self.t0
        left = wall / self.new * (self.total - done)
        note = "" if rec.get("status") == "ok" else f" ({rec.get('status')})"
        self.stream.write(f"sweep: {done}/{self.total} members done ({self.earlier} from "
                          f"earlier runs); {spec.tag} #{spec.index}{note}; elapsed "
                          f"{wall / 60:.1f} min, left ~{left / 60:.1f} min\n")
        self.stream.flush()


def sweep(l0s, pond="both", count=8, out="sweep-out", *, seed=0, jitter=JITTER,
          t_end=3.0, workers=None, scheduler=None, scene="weir_surge", scene_kwargs=None,
          params=None, backend="numba", fn=run_member, resamples=2000, plot=True,
          stream=None, stopped=None, stop_event=None, max_steps=None) -> dict:
    """Run (or finish) the sweep into ``out`` and write the convergence table; returns the
    table (the content of convergence.json).  Every input is checked before any member
    starts.  ``stopped`` and ``stop_event`` go to `mps.ensemble.execute` (``fn`` then
    watches the same stop, e.g. `mps.ensemble.interrupt.interruptible_member`); a sweep
    whose members were interrupted returns ``{"interrupted": dict(done, total, missing,
    command)}`` and writes no table.  ``max_steps``: the cap of each adaptive member's
    running step budget (`mps.driver.budget`; ``fn`` then takes it as ``max_steps=``); a
    member stopped by its budget is recorded failed (``status: "step-budget"``, with the
    message) and gets no file."""
    check_options(count, seed, jitter, workers, scheduler)
    if max_steps is not None:
        from mps.driver.budget import check_cap
        fn = functools.partial(fn, max_steps=check_cap(max_steps))
    specs = plan(l0s, pond, count, seed=seed, jitter=jitter, t_end=t_end, scene=scene,
                 scene_kwargs=scene_kwargs, params=params, backend=backend)
    out = check_out(out)
    if stopped is not None and not callable(stopped):
        raise ValueError(f"stopped={stopped!r} must be a function or None")
    stream = sys.stderr if stream is None else stream
    done = load_done(out, specs, stream)
    commit, dirty = commit_of_source()
    todo = [k for k in range(len(specs)) if k not in done]
    stream.write(f"sweep: {len(specs)} members ({len(done)} done earlier, {len(todo)} to "
                 f"run) into {out}\n")
    progress = Progress(len(specs), len(done), stream)

    def land(spec, rec):
        if rec.get("status") not in NOT_KEPT:
            write_json(member_path(out, spec), dict(spec=spec.to_dict(), record=rec,
                                                    commit=commit, dirty=dirty))
        progress(spec, rec)

    t0 = time.perf_counter()
    recs = execute([specs[k] for k in todo], workers=workers, scheduler=scheduler, fn=fn,
                   on_result=land, backend=backend, stopped=stopped, stop_event=stop_event)
    wall = time.perf_counter() - t0
    if any(r.get("status") == "interrupted" for r in recs):
        kept = sum(os.path.exists(member_path(out, s)) for s in specs)
        return dict(interrupted=dict(
            done=kept, total=len(specs), missing=len(specs) - kept, members_run=len(todo),
            wall_seconds=wall, command=command_line(l0s, pond, count, seed, out, t_end=t_end,
                                                    scene=scene, scene_kwargs=scene_kwargs)))
    for k, rec in zip(todo, recs):
        done[k] = rec
    table = convergence(specs, [done[k] for k in range(len(specs))], seed=seed,
                        jitter=jitter, resamples=resamples)
    from mps.output.provenance import provenance
    table.update(provenance=provenance(command_line(l0s, pond, count, seed, out, t_end=t_end,
                                                    scene=scene, scene_kwargs=scene_kwargs)),
                 commit=commit, dirty=dirty, scene=scene, scene_kwargs=scene_kwargs or {},
                 params=params or {}, t_end=t_end, count=count, seed=seed, jitter=jitter,
                 jitter_units="l0", pond=pond, scheduler=scheduler,
                 this_run=dict(members_run=len(todo), wall_seconds=wall),
                 created_utc=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
    write_json(os.path.join(out, "convergence.json"), table)
    write_atomic(os.path.join(out, "convergence.md"), markdown(table), text=True,
                 suffix=".md", mode=file_mode())
    if plot:
        try:
            plot_convergence(table, os.path.join(out, "convergence.png"))
        except Exception as e:              # a plot must never hide the sweep's numbers
            stream.write(f"warning: could not draw convergence.png: {e}\n")
    return table


def read_members(out):
    """(specs, records) of every member file under ``out``/members, in the sweep's order
    (l0 as first seen, pond before no pond, by index): a table of what has finished so
    far, e.g. while a sweep still runs."""
    from mps.ensemble.member import MemberSpec
    folder = os.path.join(os.fspath(out), "members")
    saved = []
    for name in sorted(os.listdir(folder)) if os.path.isdir(folder) else ():
        if name.endswith(".json") and not name.startswith("."):
            with open(os.path.join(folder, name), encoding="utf-8") as fh:
                d = json.load(fh)
            saved.append((MemberSpec.from_dict(d["spec"]), d["record"]))
    saved.sort(key=lambda sr: (-sr[0].run.params_dict["l0"],
                               not sr[0].run.options_dict["pond"], sr[0].index))
    return [s for s, _ in saved], [r for _, r in saved]


def convergence(specs, records, *, seed, jitter, resamples=2000) -> dict:
    """Per l0: the ensembles' statistics with / without the pond, the pond effect, the
    wall time per member."""
    rows = {}
    for spec, rec in zip(specs, records):
        l0, p = spec.run.params_dict["l0"], spec.run.options_dict["pond"]
        rows.setdefault(l0, {}).setdefault("pond" if p else "no_pond", []).append(rec)
    out = []
    for l0, parts in rows.items():
        row = dict(l0=l0)
        for name, members in parts.items():
            st = ensemble_stats(members, seed=seed, jitter=jitter)
            walls = [m["wall_seconds"] for m in members if m.get("wall_seconds") is not None]
            st["wall_seconds_per_member"] = sum(walls) / len(walls) if walls else None
            st["wall_seconds_total"] = sum(walls)
            st["n_particles"] = next((m["n_particles"] for m in members
                                      if m.get("n_particles")), None)
            row[name] = st
        if "pond" in parts and "no_pond" in parts:
            row["pond_effect"] = pond_effect(
                [m["peak_q_weir"] for m in parts["pond"] if m.get("status") == "ok"],
                [m["peak_q_weir"] for m in parts["no_pond"] if m.get("status") == "ok"],
                seed=seed, resamples=resamples)
        out.append(row)
    return dict(rows=out)


def _pm(d, digits=3):
    if not d or d.get("mean") is None:
        return "n/a"
    sd = "" if d.get("sd") is None else f" ± {d['sd']:.{digits}f}"
    return f"{d['mean']:.{digits}f}{sd}"


def _ci(d, digits=3):
    if not d:
        return "n/a"
    return f"{d['value']:.{digits}f} [{d['lo90']:.{digits}f}, {d['hi90']:.{digits}f}]"


def command_line(l0s, pond, count, seed, out, *, t_end=3.0, scene="weir_surge",
                 scene_kwargs=None) -> str:
    """The ``python -m mps sweep`` command that runs this sweep, every option that changes
    a member spelled out (the step rule above all: it moves the ratio)."""
    kw = dict(scene_kwargs or {})
    parts = [f"python -m mps sweep --l0 {' '.join(f'{v:g}' for v in l0s)} --pond {pond}",
             f"--ensemble {count} --seed {seed}"]
    if scene != "weir_surge":
        parts.append(f"--scene {scene}")
    if t_end != 3.0:
        parts.append(f"--t-end {t_end:g}")
    if "source" in kw:
        parts.append(f"--source {kw.pop('source')}")
    if "dt" in kw:
        parts.append(f"--dt {kw.pop('dt'):g}")
    if kw.pop("adaptive_dt", False):
        parts.append("--adaptive-dt")
    if kw:                                  # options the command line has no flag for
        parts.append(f"(scene options {kw})")
    return " ".join(parts + [f"--out {out}"])


def step_rule(table) -> str:
    """How the members stepped, in words, from the table's scene options."""
    kw = table.get("scene_kwargs") or {}
    dt = kw.get("dt")
    if kw.get("adaptive_dt"):
        return (f"adaptive step (Courant-limited, at most {dt:g} s)" if dt else
                "adaptive step (Courant-limited, at most the scene's dt)")
    return f"fixed step {dt:g} s" if dt else "the scene's step"


def markdown(table) -> str:
    """The convergence table in Markdown."""
    lines = [f"Convergence of the weir's peak ratio (scene `{table.get('scene')}`, "
             f"t_end = {table.get('t_end')} s, {step_rule(table)}, "
             f"K = {table.get('count')} members per cell, "
             f"seed {table.get('seed')}, jitter {table.get('jitter'):g} l0; commit "
             f"{table.get('commit') or 'unknown'}{' (dirty)' if table.get('dirty') else ''})"
             f".", "",
             "Peaks: 0.1 s smoothed count form at 4.0 m (in) and 6.02 m (weir). ratio: mean "
             "± sample sd over the members. Pond effect: mean weir peak with the pond minus "
             "(and over) without, 90% percentile-bootstrap interval over members.", "",
             "| l0 [m] | finished | ratio, pond | ratio, no pond | pond effect Δq_weir "
             "[m²/s] (90%) | q_weir pond / no pond (90%) | q_in peak, pond [m²/s] | "
             "q_in peak, no pond [m²/s] | wall per member [s] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in table["rows"]:
        p, n = r.get("pond"), r.get("no_pond")
        fin = " + ".join(f"{x['finished']}/{x['count']}" for x in (p, n) if x)
        pe = r.get("pond_effect") or {}
        walls = [x["wall_seconds_per_member"] for x in (p, n)
                 if x and x.get("wall_seconds_per_member") is not None]
        wall = f"{sum(walls) / len(walls):.1f}" if walls else "n/a"
        lines.append(
            f"| {r['l0']:g} | {fin} | {_pm(p and p['peak_ratio'])} | "
            f"{_pm(n and n['peak_ratio'])} | {_ci(pe.get('difference'))} | "
            f"{_ci(pe.get('ratio'))} | {_pm(p and p['peak_q_in'])} | "
            f"{_pm(n and n['peak_q_in'])} | {wall} |")
    return "\n".join(lines) + "\n"


def plot_convergence(table, path):
    """convergence.png: the peak ratio (mean ± sd, members as dots) and the pond effect
    (with its 90% interval) against l0."""
    from mps.output import plotting
    fig, (a1, a2) = plotting.figure(1, 2, figsize=(10, 4))
    for name, colour in (("pond", "#d62728"), ("no_pond", "#1f77b4")):
        rows = [r for r in table["rows"] if r.get(name) and
                r[name]["peak_ratio"]["mean"] is not None]
        if not rows:
            continue
        x = [r["l0"] for r in rows]
        m = [r[name]["peak_ratio"]["mean"] for r in rows]
        s = [r[name]["peak_ratio"]["sd"] or 0.0 for r in rows]
        a1.errorbar(x, m, yerr=s, color=colour, marker="o", capsize=4,
                    label=name.replace("_", " ") + " (mean ± sd)")
        for r in rows:
            v = [mm["peak_ratio"] for mm in r[name]["members"] if mm["peak_ratio"] is not None]
            a1.plot([r["l0"]] * len(v), v, ".", color=colour, alpha=0.35)
    a1.set_xlabel("l0 [m]")
    a1.set_ylabel("peak ratio q_weir / q_in")
    a1.invert_xaxis()
    a1.legend()
    a1.set_title("peak ratio against particle size")
    rows = [r for r in table["rows"] if (r.get("pond_effect") or {}).get("difference")]
    if rows:
        x = [r["l0"] for r in rows]
        d = [r["pond_effect"]["difference"] for r in rows]
        v = [e["value"] for e in d]
        a2.errorbar(x, v, yerr=[[e["value"] - e["lo90"] for e in d],
                                [e["hi90"] - e["value"] for e in d]],
                    marker="s", color="k", capsize=4, label="90% bootstrap interval")
        a2.axhline(0.0, color="grey", lw=0.8)
        a2.legend()
    a2.set_xlabel("l0 [m]")
    a2.set_ylabel("pond effect on the weir peak [m²/s]")
    a2.invert_xaxis()
    a2.set_title("with pond minus without")
    return plotting.save(fig, path)
