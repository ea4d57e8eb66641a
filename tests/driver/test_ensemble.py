"""Ensembles (issue 17): seeded perturbations, determinism, statistics, the pond effect's
bootstrap, the process pool against Dask (bitwise), a dying worker, bad input, the sweep.

The runs use a coarse weir scene (l0 = 0.08 m, computed to x = 7 m, dt = 5 ms, 2 s):
85 fluid particles with the pond, 68 without, enough for water to cross both gauged sections.
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import free_port
from mps.ensemble import (check_options, ensemble_stats, execute, member_specs, run_member,
                          run_pair)
from mps.ensemble.member import build, perturb, JITTER
from mps.run import weir_spec
from mps.ensemble.stats import describe, pond_effect
from mps.physics.kinds import FLUID

ROOT = Path(__file__).resolve().parents[2]
TINY = dict(l0=0.08, x_end=7.0, dt=0.005)
T_END = 2.0


def tiny_specs(count=2, pond=True, tag="t", seed=3, jitter=JITTER, **kw):
    return member_specs(weir_spec(**TINY, pond=pond, count=count, t_end=T_END, seed=seed,
                                  jitter=jitter, backend="numba", **kw), tag=tag)


def comparable(rec):
    """A member's record without what depends on where and when it ran."""
    return {k: v for k, v in rec.items() if k not in ("worker", "wall_seconds", "attempts")}


def load_cli_sweep():
    """mps/cli/sweep.py by its path: the command-line package mps/cli/ is being built on
    another branch, and on this one mps/cli.py (a module) shadows the folder."""
    spec = importlib.util.spec_from_file_location("mps_cli_sweep",
                                                  ROOT / "mps" / "cli" / "sweep.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


# ---------------------------------------------------------------------------------------
# member functions for the tests (module level: they are pickled to the workers)
def kill_once(spec):
    """Member 1 kills its own process the first time (a marker file remembers)."""
    marker = Path(spec.tag.split("|", 1)[1]) / f"killed-{spec.index}"
    if spec.index == 1 and not marker.exists():
        marker.write_text("x")
        os.kill(os.getpid(), signal.SIGKILL)
    return run_member(spec)


def kill_always(spec):
    """Member 1 kills its own process every time."""
    if spec.index == 1:
        os.kill(os.getpid(), signal.SIGKILL)
    return run_member(spec)


def raise_for_one(spec):
    if spec.index == 1:
        raise RuntimeError("member 1 is broken")
    return run_member(spec)


# ---------------------------------------------------------------------------------------
def test_member_zero_is_the_scene_and_the_jitter_has_the_asked_size():
    from mps.scenes.weir import weir_surge
    base = weir_surge(**dict(TINY, pond=True))
    specs = tiny_specs(count=3, jitter=0.05)
    s0, s1, s2 = (build(s) for s in specs)
    assert np.array_equal(s0.pos, base.pos)
    fluid = base.kind == FLUID
    d1 = (s1.pos - base.pos)[fluid] / base.l0
    d2 = (s2.pos - base.pos)[fluid] / base.l0
    assert np.array_equal(s1.pos[~fluid], base.pos[~fluid])      # walls never move
    assert not np.allclose(d1, d2)
    # ~150 fluid particles x 2 coordinates: the sample sd of 300 normal draws lies within
    # 20% of the true 0.05 with probability > 0.999 (its relative sd is 1/sqrt(600) = 4%)
    assert abs(d1.std() - 0.05) < 0.2 * 0.05
    assert abs(d1.mean()) < 0.05 * 4 / np.sqrt(d1.size)


def test_prefix_property_member_i_depends_only_on_seed_and_index():
    small, big = tiny_specs(count=3), tiny_specs(count=6)
    # the same run but for K, the same indices
    assert [(s.index, s.run.with_(count=6)) for s in small] == [(b.index, b.run)
                                                                for b in big[:3]]
    for a, b in zip(small, big):
        assert np.array_equal(build(a).pos, build(b).pos)
    other = tiny_specs(count=3, seed=4)
    assert not np.array_equal(build(other[1]).pos, build(small[1]).pos)
    # the perturbation is the i-th child of SeedSequence(seed).spawn
    base = build(small[0])
    child = np.random.SeedSequence(3).spawn(3)[2]
    fluid = base.kind == FLUID
    d = np.random.default_rng(child).standard_normal((int(fluid.sum()), 2)) * JITTER * base.l0
    assert np.array_equal(perturb(base, 3, 2, JITTER).pos[fluid], base.pos[fluid] + d)


def test_a_member_is_bitwise_deterministic_and_has_the_cli_peaks():
    spec = tiny_specs(count=2)[1]
    a, b = run_member(spec), run_member(spec)
    assert comparable(a) == comparable(b)
    assert a["status"] == "ok" and a["peak_q_in"] > 0 and a["peak_q_weir"] > 0
    # the peaks are those `python -m mps weir` writes: hydrograph.peaks, smoothed form
    from mps.driver.hydrograph import peaks
    from mps.driver.simulate import run
    r = run(build(spec), T_END, backend="numba")
    want = peaks(r.extra)["smooth"]
    assert {k: a[k] for k in want} == want


def test_statistics_against_numpy_by_hand():
    v = [0.91, 1.02, 0.87, 1.10, 0.95, 0.99, 1.05, 0.93]
    d = describe(v + [None])
    x = np.sort(np.array(v))
    assert d["n"] == 8
    assert d["mean"] == pytest.approx(sum(v) / 8, rel=1e-15)
    assert d["sd"] == pytest.approx(np.sqrt(((x - x.mean()) ** 2).sum() / 7), rel=1e-14)
    assert (d["min"], d["max"]) == (x[0], x[-1])
    # 5th percentile by hand: position 0.05 (n - 1) = 0.35 between order statistics 0, 1
    assert d["lo90"] == pytest.approx(x[0] + 0.35 * (x[1] - x[0]), rel=1e-14)
    assert d["hi90"] == pytest.approx(x[6] + 0.65 * (x[7] - x[6]), rel=1e-14)
    one = describe([1.5])
    assert one["sd"] is None and one["lo90"] == one["hi90"] == 1.5
    assert describe([])["mean"] is None


def test_ensemble_stats_use_only_finished_members():
    members = [dict(index=i, seed=0, status="ok", peak_q_in=1.0, peak_q_weir=q,
                    t_peak_in=1.0, t_peak_weir=2.0, peak_ratio=q) for i, q in
               enumerate((0.5, 0.7))]
    members.append(dict(index=2, seed=0, status="failed", message="died"))
    st = ensemble_stats(members, seed=0, jitter=1e-6)
    assert st["count"] == 3 and st["finished"] == 2
    assert st["peak_ratio"]["mean"] == pytest.approx(0.6)
    assert st["failed"] == [dict(index=2, status="failed", message="died")]
    assert len(st["members"]) == 3


def test_pond_effect_bootstrap_is_seeded_and_matches_the_normal_theory():
    rng = np.random.default_rng(1)
    a, b = rng.normal(0.54, 0.05, 200), rng.normal(0.34, 0.07, 200)
    e1, e2 = pond_effect(a, b, seed=5), pond_effect(a, b, seed=5)
    assert e1 == e2
    assert pond_effect(a, b, seed=6)["difference"] != e1["difference"]
    d = e1["difference"]
    assert d["value"] == pytest.approx(a.mean() - b.mean(), rel=1e-14)
    assert e1["ratio"]["value"] == pytest.approx(a.mean() / b.mean(), rel=1e-14)
    # the mean difference of two samples of 200 is close to normal: its 90% interval is
    # +-1.645 standard errors.  The percentile bootstrap's half-width agrees within 15%
    # (Monte Carlo error of a 5th percentile from 2000 resamples ~4%, the bootstrap's
    # (n-1)/n shrinkage 0.25%)
    se = np.sqrt(a.var(ddof=1) / 200 + b.var(ddof=1) / 200)
    half = 0.5 * (d["hi90"] - d["lo90"])
    assert half == pytest.approx(1.645 * se, rel=0.15)
    assert d["lo90"] < d["value"] < d["hi90"]
    const = pond_effect([0.5] * 4, [0.25] * 4, seed=0)
    assert const["difference"] == dict(value=0.25, lo90=0.25, hi90=0.25)
    assert const["ratio"]["value"] == 2.0


@pytest.mark.parametrize("kw, name", [
    (dict(count=0), "count"), (dict(count=1025), "count"), (dict(count=2.5), "count"),
    (dict(count=True), "count"), (dict(jitter=-1e-6), "jitter"),
    (dict(jitter=float("nan")), "jitter"), (dict(jitter=float("inf")), "jitter"),
    (dict(jitter=0.11), "jitter"), (dict(jitter="1e-6"), "jitter"), (dict(seed=1.5), "seed"), (dict(seed="1"), "seed"),
    (dict(seed=-1), "seed"), (dict(workers=0), "workers"),
    (dict(scheduler="http://x:1"), "scheduler"), (dict(scheduler="tcp://x"), "scheduler"),
])
def test_bad_input_names_the_parameter(kw, name):
    with pytest.raises(ValueError, match=name):
        check_options(**kw)
    with pytest.raises(ValueError, match=name):     # the run spec or the pool refuses it
        spec_kw = {k: v for k, v in kw.items() if k in ("count", "seed", "jitter")}
        run_pair(weir_spec(**TINY, t_end=T_END, **spec_kw),
                 **{k: v for k, v in kw.items() if k not in spec_kw})


def test_unreachable_scheduler_is_refused_within_10_s_naming_the_address():
    address = f"tcp://127.0.0.1:{free_port()}"
    t = time.monotonic()
    with pytest.raises(ValueError, match=address):
        execute(tiny_specs(count=1), scheduler=address)
    assert time.monotonic() - t < 10.0   # hang guard: the issue bounds the refusal at 10 s


def test_pool_runs_members_in_order_and_equal_to_in_process_runs():
    specs = tiny_specs(count=3)
    recs = execute(specs, workers=2)
    assert [r["index"] for r in recs] == [0, 1, 2]
    assert all(r["status"] == "ok" and r["attempts"] == 1 for r in recs)
    assert comparable(recs[2]) == comparable(run_member(specs[2]))
    w = recs[0]["worker"]
    assert w["pid"] != os.getpid() and w["warm_seconds"] is not None and w["maxrss_mb"] > 0
    assert len({r["digest"] for r in recs}) == 3           # the members do differ


def test_dask_local_cluster_equals_the_process_pool_bitwise():
    specs = tiny_specs(count=2)
    pool = execute(specs, workers=2)
    dask = execute(specs, workers=2, scheduler="local")
    assert [comparable(r) for r in dask] == [comparable(r) for r in pool]
    assert {r["worker"]["pid"] for r in dask}.isdisjoint({os.getpid()})


@pytest.fixture(scope="module")
def cluster():
    """One local Dask cluster (2 worker processes on loopback, no scheduler retries, as
    ``scheduler="local"`` makes) reached by its address, as a remote cluster is."""
    from mps.ensemble.dask_run import local_cluster
    c = local_cluster(2)
    yield c.scheduler_address
    c.close()


@pytest.fixture(params=["pool", "dask"])
def scheduler(request):
    return None if request.param == "pool" else request.getfixturevalue("cluster")


def test_a_member_whose_worker_dies_is_retried_once_the_others_kept(tmp_path, scheduler):
    specs = tiny_specs(count=3, tag=f"kill|{tmp_path}")
    recs = execute(specs, workers=None if scheduler else 2, scheduler=scheduler,
                   fn=kill_once)
    assert (tmp_path / "killed-1").exists()
    assert [r["status"] for r in recs] == ["ok", "ok", "ok"]
    assert [r["attempts"] for r in recs] == [1, 2, 1]
    # the retried member is the same member: bitwise its normal result
    assert comparable(recs[1]) == comparable(run_member(specs[1]))


def test_a_member_that_dies_twice_is_reported_failed(scheduler):
    specs = tiny_specs(count=3)
    recs = execute(specs, workers=None if scheduler else 2, scheduler=scheduler,
                   fn=kill_always)
    assert [r["status"] for r in recs] == ["ok", "failed", "ok"]
    assert recs[1]["attempts"] == 2 and "died" in recs[1]["message"]


def test_a_member_that_raises_is_failed_without_retry():
    recs = execute(tiny_specs(count=2), workers=2, fn=raise_for_one)
    assert recs[0]["status"] == "ok"
    assert recs[1]["status"] == "failed" and recs[1]["attempts"] == 1
    assert "member 1 is broken" in recs[1]["message"]


def test_pair_gives_both_ensembles_and_the_pond_effect():
    out = run_pair(weir_spec(**TINY, count=2, t_end=T_END, seed=3), workers=2)
    assert out["pond"]["finished"] == out["no_pond"]["finished"] == 2
    qp = [m["peak_q_weir"] for m in out["pond"]["members"]]
    qn = [m["peak_q_weir"] for m in out["no_pond"]["members"]]
    assert out["pond_effect"]["difference"]["value"] == pytest.approx(
        np.mean(qp) - np.mean(qn), rel=1e-14)
    assert out["pond"]["peak_ratio"]["n"] == 2


# ---------------------------------------------------------------------------------------
def test_sweep_is_resumable_and_writes_the_table(tmp_path, capsys):
    from mps.sweep import sweep, member_path, plan
    out = tmp_path / "sw"
    kw = dict(scene_kwargs=dict(x_end=7.0, dt=0.005), t_end=T_END, workers=2, seed=1)
    t1 = sweep([0.1], "both", 2, out, **kw)
    specs = plan([0.1], "both", 2, seed=1, t_end=T_END, scene_kwargs=kw["scene_kwargs"])
    files = [Path(member_path(out, s)) for s in specs]
    assert all(f.exists() for f in files)
    err = capsys.readouterr().err
    assert "4/4 members done" in err and "left ~" in err
    stamps = [f.stat().st_mtime_ns for f in files]
    files[3].unlink()                                   # as if the sweep had stopped
    t2 = sweep([0.1], "both", 2, out, **kw)
    err = capsys.readouterr().err
    assert "(3 done earlier, 1 to run)" in err
    assert [f.stat().st_mtime_ns for f in files[:3]] == stamps[:3]   # never recomputed
    for a, b in zip(t1["rows"], t2["rows"]):            # and the same member again
        assert a["pond"]["members"] == b["pond"]["members"]
        assert a["no_pond"]["members"] == b["no_pond"]["members"]
        assert a["pond_effect"] == b["pond_effect"]
    table = json.loads((out / "convergence.json").read_text())
    row = table["rows"][0]
    assert row["l0"] == 0.1 and row["pond"]["count"] == 2 and "pond_effect" in row
    from mps.sweep import read_members, convergence
    specs_read, recs_read = read_members(out)
    assert specs_read == specs
    again = convergence(specs_read, recs_read, seed=1, jitter=JITTER)
    assert again["rows"][0]["pond_effect"] == row["pond_effect"]
    md = (out / "convergence.md").read_text()
    assert "| 0.1 | 2/2 + 2/2 |" in md
    assert (out / "convergence.png").stat().st_size > 1000
    # another seed into the same folder is refused before anything runs
    with pytest.raises(ValueError, match="out="):
        sweep([0.1], "both", 2, out, **dict(kw, seed=2))


@pytest.mark.parametrize("argv, flag", [
    (["--ensemble", "0"], "--ensemble"), (["--ensemble", "1025"], "--ensemble"),
    (["--jitter", "-1"], "--jitter"), (["--jitter", "nan"], "--jitter"),
    (["--jitter", "0.5"], "--jitter"), (["--seed", "-3"], "--seed"),
    (["--workers", "0"], "--workers"), (["--l0", "0"], "l0"),
    (["--scheduler", "tcp://127.0.0.1:1", "--workers", "2"], "--workers"),
    (["--scheduler", "nowhere"], "scheduler"), (["--dt", "0"], "--dt"),
])
def test_sweep_command_refuses_bad_input_with_exit_2(tmp_path, capsys, argv, flag):
    cli = load_cli_sweep()
    code = cli.main(["sweep", "--l0", "0.1", "--out", str(tmp_path / "o")] + argv)
    assert code == 2
    assert flag in capsys.readouterr().err
    assert not (tmp_path / "o" / "members").exists()     # before any member started


@pytest.mark.parametrize("argv", [["--seed", "1.5"], ["--pond", "maybe"],
                                  ["--ensemble", "two"]])
def test_sweep_command_parse_errors_exit_2(tmp_path, argv):
    cli = load_cli_sweep()
    with pytest.raises(SystemExit) as e:
        cli.main(["sweep", "--out", str(tmp_path)] + argv)
    assert e.value.code == 2


def test_sweep_command_runs(tmp_path, capsys):
    cli = load_cli_sweep()
    out = tmp_path / "o"
    code = cli.main(["sweep", "--l0", "0.1", "--pond", "on", "--ensemble", "2",
                     "--t-end", "0.3", "--workers", "2", "--no-plot", "--adaptive-dt",
                     "--dt", "0.004", "--out", str(out)])
    assert code == 0
    assert str(out / "convergence.md") in capsys.readouterr().out
    table = json.loads((out / "convergence.json").read_text())
    assert table["pond"] == "on" and "no_pond" not in table["rows"][0]
    assert table["scene_kwargs"] == dict(dt=0.004, adaptive_dt=True)


def test_weir_ensemble_flags_and_summary():
    cli = load_cli_sweep()
    p = argparse.ArgumentParser()
    p.add_argument("--surges", type=int, default=1)
    p.add_argument("--threads", type=int, default=1)
    cli.add_ensemble_flags(p)
    args = p.parse_args(["--ensemble", "2", "--workers", "2", "--seed", "3"])
    s = cli.ensemble_summary(args, weir_spec(**TINY, pond=True, t_end=T_END))
    assert s["count"] == 2 and s["seed"] == 3 and len(s["members"]) == 2
    assert set(s["peak_ratio"]) == {"n", "mean", "sd", "min", "max", "lo90", "hi90"}
    assert cli.ensemble_summary(p.parse_args([]), weir_spec(**TINY, t_end=T_END)) is None
    for argv, flag in ((["--ensemble", "2", "--surges", "2"], "--surges"),
                       (["--ensemble", "2", "--threads", "2"], "--threads")):
        with pytest.raises(ValueError, match=flag):
            cli.check_ensemble_args(p.parse_args(argv))
