"""The dashboard's ensembles: K seeded members of one run, in worker processes, as one
`Result` the dashboard shows and caches.

A dashboard run of K > 1 members is `mps.ensemble`'s ensemble of the run's scene (member
0 unperturbed, member i's initial fluid positions moved by a seeded 1e-6 l0 jitter).  The
members run on worker processes (`mps.ensemble.execute`); each writes its progress into a
small file of a temporary folder, which a thread of this process sums up for the progress
bar, and each checks for a ``cancel`` file there, so Cancel stops all of them.

What comes back is member 0's own `Result` (its snapshots animate the run; it is bitwise
the single run of the same spec) with the ensemble added:

- ``meta["ensemble"]``: `mps.ensemble.ensemble_stats` of the members (count, seed,
  jitter, mean/sd/min/max/lo90/hi90 of each peak quantity, every member's peaks and
  status, the ones that did not finish with their message);
- ``extra["ensemble_q"]`` (finished members x sections x windows, the smoothed count
  form) and ``extra["ensemble_t"]``: the members' hydrographs, the band of the plot (the
  layout ``python -m mps weir --ensemble`` uses too).

A single run (K = 1) is an ensemble of one: `stats_of` gives its statistics the same way.
"""
from __future__ import annotations

import functools
import json
import shutil
import tempfile
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from mps.ensemble import ensemble_stats, execute
from mps.ensemble.member import JITTER, PEAK_KEYS, run_member
from mps.output.atomic import write_atomic
from mps.ensemble.stats import pond_effect
from mps.errors import Cancelled, SimulationUnstable

#: how often the progress of the members is summed up [s]
POLL_S = 0.25


# ----------------------------------------------------------------------------------------
# the member, in a worker process
def dashboard_member(spec, folder: str, scene=None) -> dict:
    """`mps.ensemble.member.run_member` with its progress written to ``folder/<index>.json``
    and stopped by a file ``folder/cancel``; member 0 keeps its `Result` (the animation).
    ``scene``: the run's scene as the dashboard built it (the member perturbs a copy; None:
    the member builds it).  A cancelled member returns status 'cancelled' (its exception
    is not sent back)."""
    folder = Path(folder)
    prog = folder / f"{spec.index}.json"
    flag = folder / "cancel"

    def progress(t, t_end, step, wall):
        try:
            write_atomic(prog, json.dumps(dict(t=float(t), t_end=float(t_end))), text=True)
        except OSError:
            pass

    try:
        return run_member(spec, progress=progress, cancel=flag.exists,
                          keep_result=spec.index == 0, scene=scene)
    except Cancelled as e:
        return dict(index=spec.index, seed=spec.seed, jitter=spec.jitter, tag=spec.tag,
                    status="cancelled", message=str(e))


def _simulated(folder: Path, specs, done: set) -> float:
    """Simulated seconds of all members so far (a finished one counts its t_end)."""
    total = 0.0
    for s in specs:
        if s.index in done:
            total += s.t_end
            continue
        try:
            p = json.loads((folder / f"{s.index}.json").read_text())
            total += min(max(float(p["t"]), 0.0), s.t_end)
        except (OSError, ValueError, KeyError, TypeError):
            pass
    return total


def run_members(specs, *, workers: int, backend: str, progress=None, cancel=None,
                scene=None):
    """The members' records (`dashboard_member`), in order; ``scene``: the run's scene,
    built once here and sent to every member (None: each member builds it).

    ``progress(t, t_total, done, wall)``: t simulated seconds summed over the members of
    t_total = K x t_end, ``done`` members finished, ``wall`` seconds since the start.
    ``cancel()`` true stops every member and raises `Cancelled`."""
    specs = list(specs)
    folder = Path(tempfile.mkdtemp(prefix="mps-ensemble-"))
    done, stop = set(), threading.Event()
    t0 = time.perf_counter()
    total = sum(s.t_end for s in specs)

    def report():
        if progress is not None:
            progress(_simulated(folder, specs, done), total, len(done),
                     time.perf_counter() - t0)

    def watch():
        while not stop.wait(POLL_S):
            if cancel is not None and cancel():
                (folder / "cancel").touch()
            report()

    def landed(spec, rec):
        done.add(spec.index)
        report()

    watcher = threading.Thread(target=watch, daemon=True, name="mps-ensemble-progress")
    watcher.start()
    try:
        recs = execute(specs, workers=workers, backend=backend, on_result=landed,
                       fn=functools.partial(dashboard_member, folder=str(folder),
                                            scene=scene))
    finally:
        stop.set()
        watcher.join()
        shutil.rmtree(folder, ignore_errors=True)
    if (cancel is not None and cancel()) or any(r.get("status") == "cancelled" for r in recs):
        raise Cancelled(f"ensemble of {len(specs)} runs cancelled")
    return recs


def assemble(records, *, seed: int, jitter: float):
    """Member 0's `Result` with the ensemble of ``records`` added (module docstring).

    Member 0 unstable: `SimulationUnstable` (with its partial result; the other members
    are named in the message).  Member 0 not run at all (its worker died twice): a
    RuntimeError.  A run where a member's worker died is marked status 'incomplete' (so
    it is shown but not cached: another try may finish it); an unstable member is a
    result like any other (the engine is deterministic) and is listed as such."""
    first = records[0]
    others = [r for r in records[1:] if r.get("status") != "ok"]
    if first.get("status") == "unstable":
        res = first.get("result")
        raise SimulationUnstable(
            f"{first['message']}\n(run 0 of {len(records)}; "
            f"{len(records) - 1 - len(others)} of the other runs finished)",
            result=res)
    if first.get("status") != "ok" or "result" not in first:
        raise RuntimeError(f"run 0 of the ensemble did not run: {first.get('message')}")
    result = first["result"]
    stats = ensemble_stats([{k: v for k, v in r.items() if k != "result"} for r in records],
                           seed=seed, jitter=jitter)
    ok = [r for r in records if r.get("status") == "ok" and r.get("hydrograph")]
    extra = dict(result.extra)
    if ok:
        extra["ensemble_q"] = np.array([r["hydrograph"]["q"] for r in ok], dtype=float)
        extra["ensemble_t"] = np.array(ok[0]["hydrograph"]["t"], dtype=float)
    meta = dict(result.meta, ensemble=stats)
    if any(r.get("status") == "failed" for r in records):
        meta["status"] = "incomplete"
    return replace(result, meta=meta, extra=extra)


# ----------------------------------------------------------------------------------------
# what the views read
def stats_of(result) -> dict:
    """The ensemble statistics of a dashboard result: ``meta["ensemble"]``, or, for a
    single run, `mps.ensemble.ensemble_stats` of that one run."""
    ens = result.meta.get("ensemble")
    if isinstance(ens, dict):
        return ens
    from mps.driver.hydrograph import peaks
    one = dict(index=0, seed=0, status="ok", **peaks(result.extra)["smooth"])
    return ensemble_stats([one], seed=0, jitter=0.0)


def members_of(result) -> list:
    """Every member's peaks and status (`stats_of`'s ``members``)."""
    return list(stats_of(result)["members"])


def band_of(result, section: float):
    """(t, mean, min, max) over the finished members of the smoothed hydrograph at the
    section nearest ``section`` [m], or None for a single run."""
    ex = result.extra
    if "ensemble_q" not in ex or len(ex["ensemble_q"]) < 2:
        return None
    secs = np.asarray(ex["q_sections"], dtype=float)
    s = int(np.argmin(np.abs(secs - section)))
    q = np.asarray(ex["ensemble_q"], dtype=float)[:, s]
    return np.asarray(ex["ensemble_t"], dtype=float), q.mean(axis=0), q.min(axis=0), \
        q.max(axis=0)


def count_text(stats) -> str:
    """'4 runs', '1 run' or '3 of 4 runs' (finished of count)."""
    n, k = stats.get("finished", 0), stats.get("count", 0)
    return f"{n} of {k} runs" if n != k else f"{k} run{'s' if k != 1 else ''}"


def value_text(d, fmt: str) -> str:
    """'1.43 ± 0.05' (mean ± sd), '1.43' (one value) or '—' (none) of a `describe` dict."""
    if not d or d.get("mean") is None:
        return "—"
    sd = d.get("sd")
    return format(d["mean"], fmt) + ("" if sd is None else f" ± {format(sd, fmt)}")


def ratio_text(stats) -> str:
    """The readout's ratio: 'ratio 1.43 ± 0.05 (4 runs)' (mean ± sd, K runs)."""
    return f"ratio {value_text(stats.get('peak_ratio'), '.2f')} ({count_text(stats)})"


def failures_text(stats) -> str:
    """What the page says about members that did not finish ('' when all did)."""
    bad = stats.get("failed") or []
    if not bad:
        return ""
    lines = [f"{len(bad)} of {stats['count']} runs did not finish; the statistics are over "
             f"the {stats['finished']} that did:"]
    for f in bad:
        msg = str(f.get("message") or "").strip().splitlines()
        lines.append(f"  run {f['index']}: {f['status']}" + (f": {msg[0]}" if msg else ""))
    return "\n".join(lines)


def weir_peaks(result) -> list:
    """The finished members' weir peaks [m^2/s]."""
    return [m["peak_q_weir"] for m in members_of(result)
            if m.get("status") == "ok" and m.get("peak_q_weir") is not None]


def pond_effect_of(with_pond, without_pond, seed: int = 0) -> dict:
    """`mps.ensemble.stats.pond_effect` of two dashboard results (pond on, pond off)."""
    return pond_effect(weir_peaks(with_pond), weir_peaks(without_pond), seed=seed)


def pond_effect_text(effect) -> str:
    """'pond effect on the weir peak: +0.196 m²/s (90% interval +0.170 to +0.220, 4 + 4
    runs); with / without 1.57'."""
    d = effect.get("difference")
    if d is None:
        return "pond effect on the weir peak: — (no weir peak in one of the two)"
    n = f"{effect['n_pond']} + {effect['n_no_pond']} runs"
    if min(effect["n_pond"], effect["n_no_pond"]) < 2:
        interval = f"one run on a side: no interval, {n}"
    else:
        interval = f"90% interval {d['lo90']:+.3f} to {d['hi90']:+.3f}, bootstrap over {n}"
    r = effect.get("ratio")
    return (f"pond effect on the weir peak: {d['value']:+.3f} m²/s ({interval})"
            + ("" if r is None else f"; with / without {r['value']:.2f}"))


__all__ = ["JITTER", "PEAK_KEYS", "assemble", "band_of", "count_text", "dashboard_member",
           "failures_text", "members_of", "pond_effect_of", "pond_effect_text",
           "ratio_text", "run_members", "stats_of", "value_text", "weir_peaks"]
