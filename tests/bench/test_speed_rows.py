"""Issue 26's benchmark machinery (`benchmarks.speed26`, `benchmarks.speed_run`,
`benchmarks.stage_profile`): the frozen tree is the frozen commit's code, the rows are
computed from the runs (best run, ratio to the frozen run, peaks over the ensembles), the
profile wraps the stages without changing a bit.  No time is asserted."""
from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

from benchmarks import speed26


def test_frozen_tree_is_the_commits_code(tmp_path):
    dest = speed26.frozen_tree(tmp_path)
    got = (dest / "mps" / "fast" / "stages.py").read_bytes()
    want = subprocess.run(["git", "-C", str(speed26.ROOT), "show",
                           f"{speed26.FROZEN_COMMIT}:mps/fast/stages.py"],
                          capture_output=True, check=True).stdout
    assert got == want
    assert not (dest / "benchmarks").exists()          # only the engine is frozen
    assert speed26.frozen_tree(tmp_path) == dest          # unpacked once


def _run(ms, cpu, cg=10.0, ratio=1.0, n=100):
    return dict(status="ok", ms_per_step=ms, cpu_ms_per_step=cpu, cg_per_step=cg,
                peak_ratio=ratio, n_particles=n, steps=3000, load_1min=[2.0, 3.0])


def _click(wall, ratios, q):
    return dict(status="ok", wall_s=wall, count=len(ratios), workers=2, ok=len(ratios),
                peak_ratio=ratios, peak_q_weir=q, load_1min=[1.0, 2.0])


def test_rows_take_the_best_run_and_the_ratio_to_the_frozen_one():
    data = dict(runs={
        "paper frozen": [_run(6.0, 5.0), _run(5.0, 4.8)],
        "paper today": [_run(2.5, 2.2, cg=6.0), _run(3.0, 2.0, cg=6.0)],
        "click frozen": [_click(40.0, [1.0, 0.9, 1.1, 1.0], [0.5, 0.5, 0.5, 0.5])],
        "click cg_tol 1e-4": [_click(30.0, [1.2, 1.3, 1.1, 1.2], [0.5, 0.5, 0.5, 0.5])]})
    sec = speed26.rows(data)
    today = next(r for r in sec["steps"] if r["variant"] == "paper today")
    assert today["ms_per_step"] == 2.5 and today["cpu_ms_per_step"] == 2.0
    assert today["speedup_wall"] == pytest.approx(5.0 / 2.5)
    assert today["speedup_cpu"] == pytest.approx(4.8 / 2.0)
    assert today["meets"] is False and today["target_ms"] == 1.6
    frozen = next(r for r in sec["steps"] if r["variant"] == "paper frozen")
    assert frozen["speedup_wall"] == pytest.approx(1.0)
    lever = next(p for p in sec["lever_peaks"] if p["variant"] == "click cg_tol 1e-4")
    sd_a = np.std([1.2, 1.3, 1.1, 1.2], ddof=1)
    sd_b = np.std([1.0, 0.9, 1.1, 1.0], ddof=1)
    assert lever["d_peak_ratio"] == pytest.approx(0.2)
    assert lever["se"] == pytest.approx(np.sqrt(sd_a ** 2 / 4 + sd_b ** 2 / 4))
    assert lever["equal"] is (0.2 <= 2 * lever["se"])
    md = speed26.table(sec)
    assert "| paper today |" in md and "click cg_tol 1e-4" in md and "2.00 / 2.40" in md


def test_failed_runs_are_not_best_and_nan_becomes_none():
    data = dict(runs={"paper frozen": [dict(status="error", error="boom"), _run(6.0, 5.0)]})
    sec = speed26.rows(data)
    assert [r["variant"] for r in sec["steps"]] == ["paper frozen"]
    assert speed26._finite(dict(a=float("nan"), b=[1.0, float("inf")])) == dict(
        a=None, b=[1.0, None])
    json.dumps(speed26._finite(dict(a=float("nan"))), allow_nan=False)


def test_one_run_in_its_own_interpreter(tmp_path):
    rec = speed26.run_spec(dict(case="class", l0=0.08, t_end=0.02, params={}, backend={}),
                           "today", tmp_path)
    assert rec["status"] == "ok", rec
    assert rec["steps"] >= 4 and rec["cg_per_step"] > 0 and rec["ms_per_step"] > 0


def test_stage_profile_changes_no_bit_and_restores_the_stages():
    from benchmarks.stage_profile import profile, timed_stages
    from mps.driver.simulate import run
    from mps.fast import backend
    from mps.scenes.weir import class_scene
    sc = class_scene(l0=0.08)
    before = backend.assemble
    prof = profile(sc, 0.05)
    assert backend.assemble is before
    assert prof["steps"] > 0
    assert sum(prof["share"].values()) == pytest.approx(1.0, abs=0.02)
    assert prof["stages"]["9 pressure solve (CG)"] > 0
    plain = run(sc, 0.05, backend="numba", snapshot_interval=0.05)
    totals = {}
    with timed_stages(totals):
        timed = run(sc, 0.05, backend="numba", snapshot_interval=0.05)
    assert totals["7-8 assembly"] > 0
    for k in ("pos", "vel", "p"):
        assert np.array_equal(plain.snapshots[k], timed.snapshots[k])


def test_measure_caps_the_member_rounds_and_passes_a_variants_environment(tmp_path,
                                                                          monkeypatch):
    """The finest rung's member runs once however many rounds the others get
    (`speed26.MAX_ROUNDS`), its row is set against its own frozen run (case "member", not
    "paper"), and the passive-wait variant's runs get its environment
    (`speed26.VARIANT_ENV`)."""
    calls = []

    def fake(spec, tree, out, timeout=3600):
        calls.append((spec, tree))
        return _run(10.0 if spec["case"] == "member" else 2.0, 1.0)

    monkeypatch.setattr(speed26, "run_spec", fake)
    keys = ["member frozen", "member today", "paper 2 threads passive", "paper today"]
    data = speed26.measure(tmp_path, repeats=3, clicks=False, log=lambda m: None, only=keys)
    n = {k: len(data["runs"][k]) for k in keys}
    assert n == {"member frozen": 1, "member today": 1, "paper 2 threads passive": 3,
                 "paper today": 3}
    envs = [s.get("env") for s, _ in calls]
    assert envs.count({"OMP_WAIT_POLICY": "PASSIVE"}) == 3 and envs.count(None) == 5
    member = [s for s, _ in calls if s["case"] == "member"]
    assert all(s["l0"] == 0.00625 and s["params"] == {"adaptive_dt": True} for s in member)
    sec = speed26.rows(data)
    row = next(r for r in sec["steps"] if r["variant"] == "member today")
    assert row["speedup_wall"] == pytest.approx(1.0)        # its own frozen run, not paper's


def test_a_variants_environment_reaches_its_interpreter(tmp_path):
    """`speed26.run_spec` puts the spec's ``env`` into the run's process environment: a
    threaded run says the wait policy its threads started with (`speed_run` records it);
    without one it is the engine's short spin, unless this process chose a policy."""
    import os
    spec = dict(case="class", l0=0.08, t_end=0.01, params={},
                backend=dict(threads=2, guard=False))
    rec = speed26.run_spec(dict(spec, env={"OMP_WAIT_POLICY": "PASSIVE"}), "today", tmp_path)
    assert rec["status"] == "ok" and rec["wait_policy"] == "PASSIVE", rec
    rec = speed26.run_spec(spec, "today", tmp_path)
    from mps.fast.threaded import SPIN_COUNT
    want = (os.environ["OMP_WAIT_POLICY"] if "OMP_WAIT_POLICY" in os.environ
            else f"spin {os.environ.get('GOMP_SPINCOUNT', SPIN_COUNT)}")
    assert rec["wait_policy"] == want, rec
