"""The work-precision benchmark (package ``benchmarks``, outside the engine): a smoke test of
``python -m mps bench --quick``, the small pieces of arithmetic it reports (Pareto front,
fitted exponent), and its backends (timing wrapper, textbook mode), which patch nothing.

The smoke test asserts no timings (they depend on the machine and its load): it checks
that the table, the JSON and both plots are written, that every case of the grid ran,
and that every error of a run that finished is a finite number.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from benchmarks.report import pareto, fit_exponent, primary_error, targets, scaling
from benchmarks.timing import machine_load, cpu_sample


def test_pareto_front_keeps_only_undominated_points():
    # (time, error): (1, 5) (2, 3) (3, 4) (4, 1) (5, 1): (3, 4) is dominated by (2, 3),
    # (5, 1) by (4, 1) (same error, more time)
    pts = [(3, 4), (1, 5), (5, 1), (2, 3), (4, 1)]
    assert [pts[k] for k in pareto(pts)] == [(1, 5), (2, 3), (4, 1)]
    # a non-finite error is never on the front
    assert pareto([(1, float("nan")), (2, 1.0)]) == [1]


def test_fitted_exponent_of_a_power_law():
    n = np.array([500, 1000, 2000, 4000])
    assert fit_exponent(n, 3e-3 * n ** 1.5) == pytest.approx(1.5, rel=1e-12)
    assert math.isnan(fit_exponent([1000], [1.0]))


def test_scaling_exponent_takes_the_fastest_run_of_each_size():
    # three rounds of a ladder with ms/step = 1e-3 N^1.25; one run per size slowed down
    # by the machine (x1.7 at the largest size, x1.3 at the smallest): the exponent is
    # the law's, as if the machine had been quiet
    n = [1473, 2095, 3721, 5596, 10553]
    fluid = [382, 700, 1535, 2800, 6137]
    slow = {(0, 10553): 1.7, (2, 1473): 1.3, (1, 3721): 1.2}
    runs = [dict(case="scaling", variant=f"weir full scene #{k + 1}", backend="numba",
                 l0=l0, n_particles=m, n_fluid=f,
                 engine_cpu_ms_per_step=1e-3 * m ** 1.25 * slow.get((k, m), 1.0),
                 engine_ms_per_step=1.0, errors={})
            for k in range(3) for m, f, l0 in zip(n, fluid, (0.04, 0.03, 0.02, 0.015, 0.01))]
    assert scaling(runs)["scaling/numba"]["exponent"] == pytest.approx(1.25, rel=1e-12)
    t = targets(runs, scaling(runs))
    assert t["time/step exponent l0 0.04->0.01 <= 1.2, fastest of 3 per size"] == \
        pytest.approx(1.25, rel=1e-12)
    # every run counted instead: the slowed runs pull the exponent off
    assert fit_exponent([r["n_particles"] for r in runs],
                        [r["engine_cpu_ms_per_step"] for r in runs]) > 1.27


def test_repeated_target_runs_report_the_best_and_list_every_run():
    def rec(variant, wall, n=3721, steps=3000):
        return dict(case="target", variant=variant, backend="numba", wall_s=wall,
                    particle_steps_per_s=n * steps / wall,
                    engine_particle_steps_per_s=n * steps / (0.9 * wall), errors={})
    runs = [rec("target paper l0=0.02 3 s #1", 11.0), rec("target paper l0=0.02 3 s #2", 9.5),
            rec("target paper l0=0.02 3 s #3", 10.2), rec("target class scene 3 s", 1.3),
            rec("target paper l0=0.02 3 s, 2 threads #1", 8.1),
            rec("target paper l0=0.02 3 s, 2 threads #2", 7.6)]
    # the still-tank accuracy targets read the numba row, not the numpy row of the same size
    runs += [dict(case="tank", variant="textbook H/l0=40", backend=b, wall_s=1.0, l0=0.0125,
                  n_particles=2176, engine_ms_per_step=ms, engine_cpu_ms_per_step=ms,
                  ms_per_step=ms,
                  errors=dict(error_std=e, error_mean=0.01))
             for b, e, ms in (("numba", 0.5, 1.0), ("numpy", 0.4, 4.0))]
    inter = [dict(ratio=6.5), dict(ratio=7.9), dict(ratio=5.0)]
    t = targets(runs, {}, inter)
    # the report's row names (the targets' own wording, which contains their bounds)
    paper_2t = "paper l0=0.02 3 s wall <= 10 s, 2 threads (best of 2: 8.10, 7.60 s)"
    paper = "paper l0=0.02 3 s wall <= 10 s (best of 3: 11.00, 9.50, 10.20 s)"
    rate = "particle-steps/s at >= 3000 particles >= 1.5e6 (wall, same run)"
    expected = {
        "textbook still tank H/l0=40 spread <= 0.05": 0.5,
        # the runs on threads are a target row of their own, never mixed with the serial ones
        paper_2t: 7.6,
        rate + ", 2 threads": pytest.approx(3721 * 3000 / 7.6),
        "numpy/numba interleaved step by step (class scene), max over sizes, <= 8": 7.9,
        paper: 9.5,
        rate: pytest.approx(3721 * 3000 / 9.5),
        "class scene 3 s wall <= 1.5 s": 1.3,
    }
    for name, value in expected.items():
        assert t[name] == value, name


def test_machine_load_takes_the_own_process_out():
    # (machine busy, steal, own CPU, wall) in seconds: over 2 s the machine was busy for
    # 3 CPU-seconds, 1 of them this process's: 1 CPU of other work on average
    load = machine_load((100.0, 5.0, 10.0, 50.0), (103.0, 5.5, 11.0, 52.0))
    assert load == dict(others_cpus=1.0, steal_cpus=0.25)
    assert machine_load(None, (1.0, 0.0, 0.0, 1.0)) == dict(others_cpus=None, steal_cpus=None)
    # jiffy rounding on a quiet machine: clipped at 0, never negative
    assert machine_load((10.0, 0.0, 1.0, 0.0), (10.0, 0.0, 1.01, 1.0))["others_cpus"] == 0.0


def test_machine_load_sees_another_process_burning_cpu():
    # a child burns 0.6 CPU-seconds of its own while this process waits: at least
    # 0.6 CPU-seconds of other work (less 0.1 s for the 10 ms jiffies and the child's
    # start) must show, however busy the rest of the machine is
    if not os.path.exists("/proc/stat"):
        assert cpu_sample() is None        # not Linux: the table says "-"
        return
    burn = "import time\nt = time.process_time()\nwhile time.process_time() - t < 0.6: pass"
    before = cpu_sample()
    subprocess.run([sys.executable, "-c", burn], check=True, timeout=60)
    after = cpu_sample()
    load = machine_load(before, after)
    assert load["others_cpus"] * (after[3] - before[3]) >= 0.5, load
    assert load["steal_cpus"] >= 0.0


def test_bench_rejects_contradictory_flags(tmp_path):
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    for extra in (["--quick", "--full"], ["--quick", "--threads", "0"]):
        p = subprocess.run([sys.executable, "-m", "mps", "bench", *extra, "--out",
                            str(tmp_path)], capture_output=True, text=True, env=env,
                           timeout=60)
        assert p.returncode == 2, p.stderr
        assert ("--quick" in p.stderr) or ("threads" in p.stderr)


def test_quick_bench_writes_table_json_and_plots(tmp_path):
    out = tmp_path / "bench"
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-m", "mps", "bench", "--quick", "--out", str(out)],
                       capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    md = (out / "bench.md").read_text(encoding="utf-8")
    assert "| case | variant | backend |" in md
    report = json.loads((out / "bench.json").read_text(encoding="utf-8"))
    runs = report["runs"]
    cases = {r["case"] for r in runs}
    assert {"tank", "mm", "weir", "speed"} <= cases
    # every run is a row of the table
    assert md.count("\n| ") >= len(runs) + 1
    # the issue-2 table: textbook dam break at three sizes on both backends, and the
    # textbook-mode baseline
    speed = {(r["backend"], round(r["l0"], 6)) for r in runs if r["case"] == "speed"}
    for l0 in (0.025, 0.0125, 0.01):
        assert ("numba", l0) in speed and ("numpy", l0) in speed
    assert any(b == "textbook" for b, _ in speed)
    # errors of the runs that finished are finite numbers
    finished = [r for r in runs if r["case"] in ("tank", "mm", "weir") and r["status"] == "ok"]
    assert len(finished) >= 12
    for r in finished:
        e = primary_error(r)
        assert e is not None and math.isfinite(e), (r["case"], r["variant"], r["errors"])
        for k, v in r["errors"].items():
            if isinstance(v, float):
                assert math.isfinite(v), (r["variant"], k, v)
    for case in ("tank", "mm", "weir"):
        assert report["pareto"][case], case
    # numpy against numba interleaved step by step: a table row per size, a finite ratio
    inter = report["interleaved"]
    assert inter and all(math.isfinite(x["ratio"]) and x["ratio"] > 0 for x in inter)
    assert "## numpy against numba, interleaved step by step" in md
    # the rest of the machine's load beside each run (Linux)
    if os.path.exists("/proc/stat"):
        assert all(r["others_cpus"] >= 0.0 and r["steal_cpus"] >= 0.0 for r in runs)
        assert "| others / steal [CPUs] |" in md
    for v in report["scaling"].values():
        assert math.isfinite(v["exponent"])
    for name in ("work_precision.png", "scaling.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, name


def test_textbook_mode_searches_all_pairs_and_solves_densely(monkeypatch):
    """The baseline must stay the textbook's: every neighbour search by all pairs (not the
    numpy backend's Verlet cache) and a dense direct solve."""
    import mps.physics.neighbors as nb
    import mps.physics.pressure as ppe
    from benchmarks.timing import run_timed
    from mps.scenes.tank import dam_break
    calls = {"pairs": 0, "dense": 0}
    orig_pairs, orig_dense = nb.brute_force_pairs, ppe.solve_dense

    def counted_pairs(*a, **k):
        calls["pairs"] += 1
        return orig_pairs(*a, **k)

    def counted_dense(*a, **k):
        calls["dense"] += 1
        return orig_dense(*a, **k)
    monkeypatch.setattr(nb, "brute_force_pairs", counted_pairs)
    monkeypatch.setattr(ppe, "solve_dense", counted_dense)
    sc = dam_break("textbook", l0=0.05)
    res, (seconds, cpu) = run_timed(sc, 2 * sc.params.dt, "textbook", snapshot_interval=1.0)
    assert calls["pairs"] >= 2 * 3          # three searches a step
    assert calls["dense"] == 2
    assert (res.meta["backend"], res.meta["solver"], res.meta["steps"]) == \
        ("textbook", "dense", 2)
    assert seconds > 0.0


def test_textbook_mode_is_the_numpy_step_with_a_dense_solve():
    """Textbook mode changes how the pairs are found, not the step: 5 steps of the dam
    break against the numpy backend with the dense solver (cell-list pairs).  The pairs
    come in another order, so the sums round differently: positions to 1e-12 m (the
    particles move ~1e-3 m), pressures to 1e-9 of their largest value (a dense solve of a
    system of condition ~1e3 keeps about 12 digits)."""
    from benchmarks.timing import run_timed
    from mps.driver.simulate import run
    from mps.physics.step import NumpyBackend
    from mps.scenes.tank import dam_break
    sc = dam_break("textbook", l0=0.05)
    t_end = 5 * sc.params.dt
    tb, _ = run_timed(sc, t_end, "textbook", snapshot_interval=t_end)
    dense = run(sc, t_end, backend=NumpyBackend(solver="dense"), snapshot_interval=t_end)
    np.testing.assert_allclose(tb.snapshots["pos"][-1], dense.snapshots["pos"][-1],
                               rtol=0, atol=1e-12)
    p = dense.snapshots["p"][-1]
    assert p.max() > 100.0                  # the column has built its pressure
    np.testing.assert_allclose(tb.snapshots["p"][-1], p, rtol=0, atol=1e-9 * p.max())


def test_timing_wraps_the_backend_and_patches_nothing():
    """`TimedBackend` times the backend it wraps: the run is the same, bit for bit, as
    without the wrapper, the steps are counted, and no module of the engine is changed."""
    from benchmarks.timing import TimedBackend
    from mps.driver import simulate
    from mps.physics import step as step_mod
    from mps.scenes.tank import dam_break
    before = (simulate.make_backend, step_mod.neighbor_pairs, simulate.run)
    sc = dam_break("textbook", l0=0.05)
    t_end = 6 * sc.params.dt
    timed = TimedBackend("numpy")
    res = simulate.run(sc, t_end, backend=timed, snapshot_interval=t_end)
    plain = simulate.run(sc, t_end, backend="numpy", snapshot_interval=t_end)
    assert (simulate.make_backend, step_mod.neighbor_pairs, simulate.run) == before
    # the time inside the backend is part of the whole run's (a consistency check)
    inside, whole = timed.seconds, res.meta["wall_seconds"]
    assert timed.calls == 6 and 0.0 < inside <= whole
    assert res.meta["backend"] == "numpy" and res.meta["threads"] == 1
    for k in ("pos", "vel", "p"):
        assert np.array_equal(res.snapshots[k], plain.snapshots[k]), k
    assert np.array_equal(res.series["cg_iterations"], plain.series["cg_iterations"])


def test_bench_is_a_command_of_the_entry_point_group():
    """``python -m mps bench`` is found through the ``mps.commands`` entry point, not by an
    import in the engine (tests/test_layout.py checks that no mps module imports it)."""
    from importlib.metadata import entry_points
    eps = {ep.name: ep.value for ep in entry_points(group="mps.commands")}
    assert eps.get("bench") == "benchmarks.cli", (eps, "reinstall: pip install -e .")
    p = subprocess.run([sys.executable, "-m", "mps", "bench", "--help"], capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 0 and "--quick" in p.stdout and "--threads" in p.stdout, p.stderr


# ---------------------------------------------------------------------------------------
# the Courant sweep (`benchmarks.courant`): its arithmetic on synthetic rows (the sweep
# itself runs by hand: python -m mps bench --courant)
def test_courant_step_is_courant_l0_over_the_free_fall_speed():
    from benchmarks.courant import courant_params
    from mps.scenes import dam_break, MM_A
    sc = dam_break("martin-moyce", l0=MM_A / 20)
    p = courant_params("mm", 0.2, sc)
    # U = sqrt(2 g 2a) for the column 2a high
    assert p["adaptive_dt"] is True and p["courant"] == 0.2
    assert p["dt"] == pytest.approx(0.2 * (MM_A / 20) / math.sqrt(2 * 9.81 * 2 * MM_A),
                                    rel=1e-9)
    with pytest.raises(ValueError, match="courant"):
        courant_params("mm", 0.0, sc)


def _crow(case, scheme, c, err, stable=True, **errors):
    return dict(case=case, scheme=scheme, courant=c, stable=stable,
                status="ok" if stable else "unstable", error=err, errors=errors,
                wall_per_sim_s=10.0 / (c or 0.05), steps=100, mean_dt=1e-4)


def test_courant_largest_accurate_and_the_weir_reference():
    from benchmarks.courant import accuracy, largest, markdown, WEIR_BOUND
    from mps.validation import MM_RMS_BOUND
    rows = [_crow("mm", "textbook", None, 0.043, rms_aligned=0.043, rms_raw=0.11, shift_T=0.3),
            _crow("mm", "textbook", 0.1, 0.042, rms_aligned=0.042, rms_raw=0.10, shift_T=0.3),
            _crow("mm", "textbook", 0.3, 0.050, rms_aligned=0.050, rms_raw=0.10, shift_T=0.3),
            _crow("mm", "textbook", 0.5, MM_RMS_BOUND * 1.01, rms_aligned=0.0606,
                  rms_raw=0.2, shift_T=0.3),
            _crow("weir", "textbook", 0.05, float("nan"), peak_q_weir=0.100),
            _crow("weir", "textbook", 0.2, float("nan"), peak_q_weir=0.100 * (1 + WEIR_BOUND / 2)),
            _crow("weir", "textbook", 0.5, float("nan"), peak_q_weir=0.100 * (1 + 2 * WEIR_BOUND))]
    rows.append(_crow("weir", "textbook", 0.8, float("nan"), stable=False))
    accuracy(rows)
    big = {(d["case"], d["scheme"]): d for d in largest(rows)}
    # Martin & Moyce: 0.3 is within the validation bound (6 %), 0.5 is not; the issue's
    # target (aligned <= 4.5 %, raw <= 11 %) holds up to 0.1
    assert big["mm", "textbook"]["largest_accurate"] == 0.3
    assert big["mm", "textbook"]["largest_target"] == 0.1
    # the weir against its smallest-Courant run: 0.2 within 5 %, 0.5 not; 0.8 unstable
    assert rows[5]["error"] == pytest.approx(WEIR_BOUND / 2)
    assert big["weir", "textbook"]["largest_accurate"] == 0.2
    assert big["weir", "textbook"]["largest_stable"] == 0.5
    md = markdown(dict(rows=rows, largest=largest(rows)))
    assert "| mm | textbook | 0.3 |" in md and "unstable" in md


# ---------------------------------------------------------------------------------------
# the ensemble rows (`benchmarks.ensemble_rows`, issue 17) and the class scene against its frozen
# stepping (`benchmarks.speedup`, issue 21) in ``bench``: the wiring, on stand-ins and a
# tiny real ensemble (the rows themselves run by hand: python -m mps bench --ensemble
# --speedup); no wall time is asserted, only where the numbers go and how they combine
def _fake_ensemble_rows(count, workers, t_end, seed, dask, probe):
    start, stop = probe
    tok = start()
    load = stop(tok)
    spread = [dict(case="spread of the members with the pond: peak ratio", value=0.05,
                   unit="sd", target=None, meets=None, note="", load=load, key="peak_ratio",
                   tag="pond")]
    return [dict(case=f"class ensemble K={count}", value=1.0, unit="s", target=4.7,
                 meets=True, note="", load=load)] + spread


def _fake_runner(calls):
    """A stand-in for one class run: 'wall' 1.0 s for the frozen stepping and today's, half
    for any run with cg_tol 1e-6, the weir peak moved by 10% by a larger step; which
    (params, backend) ran is recorded in ``calls``."""
    def run(params, backend, t_end):
        calls.append((params, backend))
        p = params or {}
        wall = 0.5 if p.get("cg_tol") == 1e-6 else 1.0
        wall *= 1.0 + 0.1 * (len(calls) % 3)       # the machine's noise only adds time
        q = 0.5 * (0.9 if p.get("dt", 0.002) > 0.002 else 1.0)
        return dict(status="ok", wall_s=wall, cpu_s=0.9 * wall, steps=100, t_reached=t_end,
                    mean_dt=0.002,
                    cg_per_step=10.0, rebuilds=5, load=dict(load_1min=1.0, others_cpus=0.0),
                    peak_q_in=0.4, peak_q_weir=q, peak_ratio=q / 0.4, t_peak_weir=2.0)
    return run


def _fake_members(specs, workers):
    """Stand-in for `mps.ensemble.execute`: member i's weir peak 0.5 + 0.01 i, lowered by
    0.1 with a larger step; the inflow peak 0.4."""
    out = []
    for s in specs:
        q = 0.5 + 0.01 * s.index - (0.1 if s.run.changes_dict.get("dt", 0.002) > 0.002 else 0.0)
        out.append(dict(index=s.index, status="ok", peak_q_weir=q, peak_ratio=q / 0.4,
                        wall_seconds=1.0))
    return out


def test_bench_json_gains_ensemble_and_class_speedup_sections(tmp_path):
    from benchmarks.bench import bench
    from benchmarks.cases import FROZEN_CLASS
    from benchmarks.speedup import TODAY
    calls = []
    levers = [("cg_tol 1e-6", dict(cg_tol=1e-6), {}, "why"),
              ("dt <= 3 ms", dict(dt=0.003), dict(skin=1.0), "why"),
              ("Courant 0.3", dict(courant=0.3, dt=0.003), {}, "why")]
    rep = bench("quick", str(tmp_path), backends=("numpy",), ensemble=True, speedup=True,
                ensemble_kw=dict(rows_fn=_fake_ensemble_rows, dask=False),
                speedup_kw=dict(repeats=2, levers=levers, runner=_fake_runner(calls),
                                check=("dt <= 3 ms", "cg_tol 1e-6", "Courant 0.3"),
                                check_kw=dict(execute=_fake_members, count=3)))
    d = json.loads((tmp_path / "bench.json").read_text())
    assert d["runs"] == []                          # the sections ran instead of the grid
    ens = d["ensemble"]
    assert ens[0]["load"]["load_1min"] is not None and "busy_cpus" in ens[0]["load"]
    assert "not installed" in ens[-1]["note"]      # dask=False: said, not silently dropped
    sp = d["class_speedup"]
    # 2 rounds of (frozen, today, frozen dashboard, 3 levers), the second in reverse order
    assert len(calls) == 12 and calls[0] == calls[-1] and calls[1] == (None, None)
    assert calls[0] == (FROZEN_CLASS["params"], FROZEN_CLASS["backend"])
    assert calls[4] == (dict(FROZEN_CLASS["params"], dt=0.003),
                        dict(FROZEN_CLASS["backend"], skin=1.0))
    by = {v["variant"]: v for v in sp["variants"]}
    frozen, today = by[FROZEN_CLASS["label"]], by[TODAY]
    assert frozen["wall_s"] == min(frozen["walls"]) and len(frozen["walls"]) == 2
    row = sp["row"]
    assert row["ratio"] == pytest.approx(frozen["wall_s"] / today["wall_s"])
    assert row["target"] == 2.0 and row["meets"] == (row["ratio"] >= 2.0)
    assert row["ratio_cpu"] == pytest.approx(min(frozen["cpus"]) / min(today["cpus"]))
    assert row["frozen_peak_ratio"] == frozen["peak_ratio"]
    assert row["today_peak_ratio"] == today["peak_ratio"]
    assert row["spread_sd_peak_ratio"] == 0.05     # from the ensemble rows of the same run
    tol = by["lever: cg_tol 1e-6"]
    assert tol["speedup"] == pytest.approx(frozen["wall_s"] / tol["wall_s"])
    assert tol["within_bound"] and tol["dq_weir"] == 0.0
    step = by["lever: dt <= 3 ms"]
    assert step["dq_weir"] == pytest.approx(-0.1) and not step["within_bound"]
    assert step["within_spread"] is False          # |d ratio| 0.125 > 2 sd
    # the levers judged over ensembles: the frozen set first; the lever that only changed
    # the solve keeps the peaks (equal), the step's lowers them by 0.1 (12 se) (not equal);
    # a lever of the backend (skin) cannot be a member's (members name their backend)
    ens = {e["variant"]: e for e in sp["ensembles"]}
    assert [e["variant"] for e in sp["ensembles"]][0] == FROZEN_CLASS["label"]
    assert set(ens) == {FROZEN_CLASS["label"], "lever: cg_tol 1e-6", "lever: Courant 0.3"}
    same, moved = ens["lever: cg_tol 1e-6"], ens["lever: Courant 0.3"]
    assert same["ok"] == 3 and same["peak_q_weir"] == pytest.approx(0.51)
    assert same["peak_q_weir_sd"] == pytest.approx(0.01) and same["equal"]
    assert moved["d_peak_q_weir"] == pytest.approx(-0.1)
    assert moved["se_peak_q_weir"] == pytest.approx(np.sqrt(2 * 0.01 ** 2 / 3))
    assert not moved["equal"]
    md = (tmp_path / "bench.md").read_text()
    assert "class ensemble K=4" in md and "lever: cg_tol 1e-6" in md
    assert "judged over ensembles" in md
    assert rep["plots"] == []


def test_full_mode_runs_the_ensemble_and_speedup_rows(monkeypatch, tmp_path):
    import benchmarks.bench as B
    import benchmarks.speedup as S
    ran = []
    monkeypatch.setattr(B, "run_grid", lambda *a, **k: ([], 0.0, []))
    monkeypatch.setattr(B, "ensemble_rows", lambda **k: ran.append("ensemble") or [])
    monkeypatch.setattr(S, "class_speedup", lambda **k: ran.append("speedup") or dict(
        row={}, variants=[]))
    monkeypatch.setattr(B, "render", lambda report, out: dict(report, plots=[]))
    rep = B.bench("full", str(tmp_path), backends=("numpy",))
    assert ran == ["ensemble", "speedup"] and "ensemble" in rep and "class_speedup" in rep
    ran.clear()
    B.bench("full", str(tmp_path), backends=("numpy",), ensemble=True)
    assert ran == ["ensemble"]                     # a section named: that section only


def test_bench_flags_reach_the_benchmark(monkeypatch, tmp_path):
    import benchmarks.bench as B
    from benchmarks.cli import add_parser
    import argparse
    seen = {}

    def fake(mode, out, **kw):
        seen.update(kw, mode=mode)
        (tmp_path / "bench.md").write_text("table\n")
        return dict(plots=[])
    monkeypatch.setattr(B, "bench", fake)
    parser = argparse.ArgumentParser()
    add_parser(parser.add_subparsers())
    args = parser.parse_args(["bench", "--ensemble", "--speedup", "--out", str(tmp_path)])
    assert B.main(args) == 0
    assert seen["ensemble"] and seen["speedup"] and not seen["peers"]


def test_tiny_real_ensemble_rows_carry_the_machine_load():
    """benchmark_rows itself at K = 2 of a 0.02 s class run on one worker, then on a local
    Dask cluster of one worker: every row says what the machine did while it was measured,
    and the members' spread is there."""
    from benchmarks.timing import phase_probe
    from benchmarks.ensemble_rows import benchmark_rows
    rows = benchmark_rows(count=2, workers=1, t_end=0.02, dask=True, probe=phase_probe())
    assert all(r["load"] and r["load"]["load_1min"] is not None for r in rows), rows
    cases = [r["case"] for r in rows]
    assert any(c.startswith("parallel efficiency") for c in cases)
    assert any(c.startswith("worker 1: start + cache load") for c in cases)
    over = next(r for r in rows if r["case"].startswith("Dask overhead"))
    assert "bitwise equal to the pool's: True" in over["note"]
    spreads = [r for r in rows if r["case"].startswith("spread of the members")]
    assert {(r["tag"], r["key"]) for r in spreads} <= {
        (t, k) for t in ("pond", "no_pond") for k in ("peak_ratio", "peak_q_weir")}
    for r in spreads:
        assert r["value"] >= 0.0 and "2 members" in r["note"]


def test_frozen_stepping_runs_on_its_own_backend_settings():
    """run_one hands the frozen backend keywords to the numba backend (the skin changes the
    rebuild count, not the result: mps/fast/neighbors.py) and today's scene by name."""
    from benchmarks.cases import FROZEN_CLASS
    from benchmarks.speedup import run_one
    a = run_one(FROZEN_CLASS["params"], dict(FROZEN_CLASS["backend"]), t_end=0.03)
    b = run_one(FROZEN_CLASS["params"], dict(FROZEN_CLASS["backend"], skin=0.1), t_end=0.03)
    assert a["status"] == b["status"] == "ok" and a["steps"] == b["steps"]
    assert b["rebuilds"] > a["rebuilds"]
    t = run_one(None, None, t_end=0.03)
    assert t["status"] == "ok" and t["load"]["load_1min"] is not None


def test_adopt_merges_a_sections_run_into_the_grid_file(tmp_path):
    from benchmarks import readme as R
    grid = json.loads((R.RESULTS / "bench.json").read_text())
    grid.pop("section_provenance", None)
    for k in R.BENCH_SECTIONS:
        grid.pop(k, None)
    (tmp_path / "bench.json").write_text(json.dumps(grid))
    sections = dict(mode="default", machine=dict(grid["machine"], when="later"), runs=[],
                    ratios=[], interleaved=[], ensemble=[dict(
                        case="class ensemble K=4", value=1.5, unit="s", target=2.0,
                        meets=True, note="n", load=dict(load_1min=3.0, busy_cpus=1.9))])
    src = tmp_path / "sections.json"
    src.write_text(json.dumps(sections))
    R.adopt("bench", str(src), "python -m mps bench --ensemble", results=tmp_path)
    d = json.loads((tmp_path / "bench.json").read_text())
    assert d["runs"] == grid["runs"] and d["provenance"] == grid["provenance"]
    assert d["ensemble"] == sections["ensemble"]
    sp = d["section_provenance"]["ensemble"]
    assert sp["machine"]["when"] == "later" and sp["command"] == "python -m mps bench --ensemble"
    text = R.render_bench(d)
    assert "Class ensembles" in text and "| class ensemble K=4 | 1.500 | s | 2 | yes |" in text
    assert text.count("*Computed") == 2            # the grid's and the section's own
