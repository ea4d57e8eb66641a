"""Ensembles: K runs of one scene that differ only by a seeded perturbation of the initial
fluid positions, run in parallel, and the statistics of their peaks.

    from mps.ensemble import run_ensemble, run_pair
    ens = run_ensemble("class_scene", dict(pond=True), count=4, t_end=3.0)
    ens["peak_ratio"]      # {n, mean, sd, min, max, lo90, hi90}
    pair = run_pair("class_scene", {}, count=4, t_end=3.0)
    pair["pond_effect"]    # difference and ratio of the mean weir peaks, 90% bootstrap

- `member`: a member as plain data (`MemberSpec`), its perturbation, `run_member`;
- `stats`: mean, sd, min, max, 90% interval; the pond effect's bootstrap;
- `pool`: worker processes of this machine (default: one per core);
- `dask_run`: the same on a Dask cluster (``scheduler="tcp://HOST:PORT"`` or ``"local"``),
  imported only when asked for;
- `bench`: the benchmark rows (parallel efficiency, worker start, memory, Dask overhead).

Members run one serial numba step each and are bitwise reproducible: the process pool
and a Dask cluster give the same bytes.
"""
from __future__ import annotations

import os

from mps.ensemble.member import (JITTER, MemberSpec, check_count, check_jitter, check_seed,
                                 check_workers, member_specs, run_member)
from mps.ensemble.stats import INTERVAL_NOTE, pond_effect, summarise
from mps.ensemble.forms import form_stats

__all__ = ["run_ensemble", "run_pair", "execute", "ensemble_stats", "MemberSpec",
           "member_specs", "run_member", "check_options"]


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
            backend="numba"):
    """Run the members ``specs`` and return their records in order.

    ``workers``: processes (default: every core; with ``scheduler="local"`` the number of
    Dask workers, default 2).  ``scheduler``: None (this machine's process pool),
    ``"local"`` or ``"tcp://HOST:PORT"`` (Dask).  ``fn`` is the member function (a
    module-level function of one `MemberSpec`); ``on_result(spec, record)`` is called in
    this process as each member lands."""
    if workers is not None:
        check_workers(workers)
    specs = list(specs)
    if not specs:
        return []
    if scheduler is not None:
        from mps.ensemble.dask_run import run_dask
        return run_dask(specs, fn, scheduler, workers=workers, on_result=on_result,
                        backend=backend)
    from mps.ensemble.pool import run_pool
    return run_pool(specs, fn, workers or os.cpu_count() or 1, on_result=on_result,
                    backend=backend)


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


def run_ensemble(scene="class_scene", scene_kwargs=None, *, count=4, t_end=3.0, seed=0,
                 jitter=JITTER, params=None, workers=None, scheduler=None, fn=run_member,
                 backend="numba", tag="") -> dict:
    """Run ``count`` members of ``scene`` (a name of `mps.ensemble.member.SCENES` or
    ``"module:function"``, called with ``scene_kwargs``) and return `ensemble_stats` plus
    ``records`` (each member's full record: hydrographs, digest, worker facts).
    ``jitter`` is in units of l0 (default 1e-6)."""
    check_options(count, seed, jitter, workers, scheduler)
    specs = member_specs(scene, scene_kwargs, count=count, t_end=t_end, seed=seed,
                         jitter=jitter, params=params, backend=backend, tag=tag)
    recs = execute(specs, workers=workers, scheduler=scheduler, fn=fn, backend=backend)
    out = ensemble_stats(recs, seed=seed, jitter=jitter)
    out["records"] = recs
    return out


def run_pair(scene="class_scene", scene_kwargs=None, *, count=4, t_end=3.0, seed=0,
             jitter=JITTER, params=None, workers=None, scheduler=None, fn=run_member,
             backend="numba", resamples=2000) -> dict:
    """Ensembles with and without the pond (``scene_kwargs`` plus pond=True / False), all
    2 ``count`` members in one pool, and the pond effect on the weir peak with its 90%
    bootstrap interval (`mps.ensemble.stats.pond_effect`, seeded by ``seed``)."""
    check_options(count, seed, jitter, workers, scheduler)
    kw = dict(scene_kwargs or {})
    kw.pop("pond", None)
    specs = {tag: member_specs(scene, dict(kw, pond=pond), count=count, t_end=t_end,
                               seed=seed, jitter=jitter, params=params, backend=backend,
                               tag=tag)
             for tag, pond in (("pond", True), ("no_pond", False))}
    recs = execute(specs["pond"] + specs["no_pond"], workers=workers, scheduler=scheduler,
                   fn=fn, backend=backend)
    out = {}
    for tag, part in (("pond", recs[:count]), ("no_pond", recs[count:])):
        out[tag] = ensemble_stats(part, seed=seed, jitter=jitter)
        out[tag]["records"] = part
    out["pond_effect"] = pond_effect(
        [m["peak_q_weir"] for m in recs[:count] if m.get("status") == "ok"],
        [m["peak_q_weir"] for m in recs[count:] if m.get("status") == "ok"],
        seed=seed, resamples=resamples)
    return out
