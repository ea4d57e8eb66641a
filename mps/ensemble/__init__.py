"""Ensembles: K runs of one scene that differ only by a seeded perturbation of the initial
fluid positions, run in parallel, and the statistics of their peaks.

    from mps.ensemble import run_ensemble, run_pair
    from mps.run import class_spec
    ens = run_ensemble(class_spec(pond=True, count=4, t_end=3.0))
    ens["peak_ratio"]      # {n, mean, sd, min, max, lo90, hi90}
    pair = run_pair(class_spec(count=4, t_end=3.0))
    pair["pond_effect"]    # difference and ratio of the mean weir peaks, 90% bootstrap

An ensemble is an `mps.run.RunSpec` with ``count`` K (its ``seed`` and ``jitter`` the
perturbation); any registry scene can be one: a scene with hydrograph sections (the weir)
gives peaks and their statistics, any other the series of the gauges it declares (the
dam break's surge front) in each member's record.

- `member`: a member as plain data (`MemberSpec`), its perturbation, `run_member`;
- `stats`: mean, sd, min, max, 90% interval; the pond effect's bootstrap;
- `pool`: worker processes of this machine (default: one per core);
- `dask_run`: the same on a Dask cluster (``scheduler="tcp://HOST:PORT"`` or ``"local"``),
  imported only when asked for (`dask_plugin`: its worker start-up);
- `forkserver_warm`: what the pool's fork server imports once.

Members run one serial numba step each and are bitwise reproducible: the process pool
and a Dask cluster give the same bytes.
"""
from __future__ import annotations

import os

from mps.ensemble.member import (JITTER, MemberSpec, check_count, check_jitter, check_seed,
                                 check_workers, member_specs, run_member)
from mps.run import RunSpec
from mps.ensemble.stats import INTERVAL_NOTE, pond_effect, summarise
from mps.ensemble.forms import form_stats

__all__ = ["run_ensemble", "run_pair", "pair_specs", "execute", "ensemble_stats",
           "MemberSpec", "member_specs", "run_member", "check_options", "check_jitter",
           "check_seed"]


def check_options(count=1, seed=0, jitter=JITTER, workers=None, scheduler=None):
    """Every option checked before any member starts (ValueError naming the option)."""
    check_count(count)
    check_seed(seed)
    check_jitter(jitter)
    if workers is not None:
        check_workers(workers)
    if scheduler is not None:
        from mps.ensemble.dask_run import check_address
        check_address(scheduler)


def execute(specs, *, workers=None, scheduler=None, fn=run_member, on_result=None,
            backend="numba", stopped=None, stop_event=None):
    """Run the members ``specs`` and return their records in order.

    ``workers``: processes (default: every core; with ``scheduler="local"`` the number of
    Dask workers, default 2).  ``scheduler``: None (this machine's process pool),
    ``"local"`` or ``"tcp://HOST:PORT"`` (Dask).  ``fn`` is the member function (a
    module-level function of one `MemberSpec`); ``on_result(spec, record)`` is called in
    this process as each member lands.  ``stopped()``: a stop request
    (`mps.ensemble.interrupt`); on Dask the parent then sets the Dask event named
    ``stop_event`` for members on other machines."""
    if workers is not None:
        check_workers(workers)
    for name, f in (("fn", fn), ("on_result", on_result), ("stopped", stopped)):
        if (f is not None or name == "fn") and not callable(f):
            raise ValueError(f"{name}={f!r} must be a function" +
                             ("" if name == "fn" else " or None"))
    specs = list(specs)
    if not specs:
        return []
    if scheduler is not None:
        from mps.ensemble.dask_run import run_dask
        return run_dask(specs, fn, scheduler, workers=workers, on_result=on_result,
                        backend=backend, stopped=stopped, stop_event=stop_event)
    from mps.ensemble.pool import run_pool
    return run_pool(specs, fn, workers or os.cpu_count() or 1, on_result=on_result,
                    backend=backend, stopped=stopped)


def ensemble_stats(members, *, seed, jitter) -> dict:
    """The ensemble's summary (the ``ensemble`` block of summary.json): count, seed,
    jitter, the statistics of each peak quantity over the finished members, and every
    member's peaks."""
    keep = ("index", "seed", "status", "peak_q_in", "peak_q_weir", "t_peak_in",
            "t_peak_weir", "peak_ratio")
    out = dict(count=len(members), seed=seed, jitter=jitter, jitter_units="l0",
               finished=sum(m.get("status") == "ok" for m in members),
               failed=[dict(index=m["index"], status=m["status"], message=m["message"],
                            **_kept_peaks(m))
                       for m in members if m.get("status") != "ok"],
               interval=INTERVAL_NOTE)
    out.update(summarise(members))
    out.update(form_stats(members))
    out["members"] = [{k: m.get(k) for k in keep} for m in members]
    return out


def _kept_peaks(m) -> dict:
    """A stopped member's peaks when it stopped after both (`member.form_record`)."""
    if "after_both_peaks" not in m:
        return {}
    out = dict(after_both_peaks=m["after_both_peaks"])
    if m["after_both_peaks"]:
        out["peaks"] = m["forms"]
    return out


def _checked_run(run) -> RunSpec:
    if not isinstance(run, RunSpec):
        raise ValueError(f"run={run!r} must be an mps.run.RunSpec (mps.run.make_spec, "
                         f"mps.run.class_spec)")
    return run


def run_ensemble(run: RunSpec, *, workers=None, scheduler=None, fn=run_member,
                 tag="", stopped=None, on_result=None, stop_event=None) -> dict:
    """Run the ``run.count`` members of the ensemble ``run`` (an `mps.run.RunSpec`) and
    return `ensemble_stats` plus ``records`` (each member's full record: hydrographs or
    gauges, digest, worker facts).  ``stopped``, ``stop_event`` and ``on_result`` go to
    `execute`."""
    run = _checked_run(run)
    check_options(run.count, run.seed, run.jitter, workers, scheduler)
    specs = member_specs(run, tag=tag)
    recs = execute(specs, workers=workers, scheduler=scheduler, fn=fn, backend=run.backend,
                   stopped=stopped, on_result=on_result, stop_event=stop_event)
    out = ensemble_stats(recs, seed=run.seed, jitter=run.jitter)
    out["records"] = recs
    return out


def pair_specs(run: RunSpec) -> dict:
    """The two ensembles of `run_pair`: ``run`` with pond=True and with pond=False."""
    run = _checked_run(run)
    return {tag: run.with_(options=dict(run.options_dict, pond=pond))
            for tag, pond in (("pond", True), ("no_pond", False))}


def run_pair(run: RunSpec, *, workers=None, scheduler=None, fn=run_member,
             resamples=2000) -> dict:
    """Ensembles of ``run`` with and without the pond (its ``pond`` option set to True /
    False), all 2 ``run.count`` members in one pool, and the pond effect on the weir peak
    with its 90% bootstrap interval (`mps.ensemble.stats.pond_effect`, seeded by the
    spec's seed)."""
    runs = pair_specs(run)
    count, seed, jitter = run.count, run.seed, run.jitter
    check_options(count, seed, jitter, workers, scheduler)
    specs = {tag: member_specs(r, tag=tag) for tag, r in runs.items()}
    recs = execute(specs["pond"] + specs["no_pond"], workers=workers, scheduler=scheduler,
                   fn=fn, backend=run.backend)
    out = {}
    for tag, part in (("pond", recs[:count]), ("no_pond", recs[count:])):
        out[tag] = ensemble_stats(part, seed=seed, jitter=jitter)
        out[tag]["records"] = part
    out["pond_effect"] = pond_effect(
        [m["peak_q_weir"] for m in recs[:count] if m.get("status") == "ok"],
        [m["peak_q_weir"] for m in recs[count:] if m.get("status") == "ok"],
        seed=seed, resamples=resamples)
    return out
