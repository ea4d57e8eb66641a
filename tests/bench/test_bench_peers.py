"""The peer in the benchmark (`benchmarks.peers`): the scene file it writes, the front it
takes from the peer's particle positions (this engine's own gauge and error measure),
the "peer unavailable" path and the ``peers`` rows of bench.json.

No test here needs the network or the peer itself (the real peer run is by hand:
``python -m mps bench --peers``); none asserts a time.
"""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from benchmarks import peers
from mps.scenes import MM_A
from mps.validation import martin_moyce_front

PEER_KEYS = {"case", "peer", "this_wall_per_sim_s", "peer_wall_per_sim_s", "ratio",
             "this_rms_aligned", "this_rms_raw", "peer_rms_aligned", "peer_rms_raw",
             "this_mean_dt", "peer_mean_dt"}


def test_scene_file_is_the_martin_moyce_column(tmp_path):
    # at the experiment's own scale (a = MM_A: s = 1) ...
    path = peers.write_scene(tmp_path, a=MM_A, ratio=20, t_end=0.2)
    d = json.loads(open(path).read())
    c = d["Configuration"]
    l0 = MM_A / 20
    assert c["sim2D"] is True and c["simulationMethod"] == 4          # DFSPH
    assert c["particleRadius"] == pytest.approx(l0 / 2, rel=1e-12)
    assert c["stopAt"] == 0.2 and c["gravitation"] == [0, -9.81, 0]
    # the box maps the unit cube onto the tank [0, 6a] x [0, 3a] grown by l0 (the mesh
    # 1.5 l0 from the first particle centres, l0/2 beyond the faces at x = 0, y = 0)
    rb = d["RigidBodies"][0]
    lo = np.array(rb["translation"][:2]) - 0.5 * np.array(rb["scale"][:2])
    hi = np.array(rb["translation"][:2]) + 0.5 * np.array(rb["scale"][:2])
    assert lo == pytest.approx([-l0, -l0]) and hi == pytest.approx([6 * MM_A + l0, 3 * MM_A + l0])
    assert rb["mapInvert"] is True and rb["isWall"] is True
    # SPlisHSPlasH fills a block with centres from start + l0 to end - l0 (spacing l0):
    # the block gives this engine's lattice, (i + 1/2) l0, 20 x 40 = 800 particles
    fb = d["FluidBlocks"][0]
    for k, width in ((0, MM_A), (1, 2 * MM_A)):
        first, last = fb["start"][k] + l0, fb["end"][k] - l0
        assert first == pytest.approx(0.5 * l0) and last == pytest.approx(width - 0.5 * l0)
        assert round((last - first) / l0) + 1 == (20 if k == 0 else 40)
    # ... and Froude-similar at a = 1 m: lengths x s, time x sqrt(s), nu x s^1.5
    s = 1.0 / MM_A
    big = json.loads(open(peers.write_scene(tmp_path / "big", a=1.0, t_end=0.2)).read())
    assert big["Configuration"]["particleRadius"] == pytest.approx(s * l0 / 2)
    assert big["Configuration"]["stopAt"] == pytest.approx(0.2 * s ** 0.5)
    assert big["Materials"][0]["viscosity"] == pytest.approx(1e-6 * s ** 1.5)
    assert big["FluidBlocks"][0]["end"][1] == pytest.approx(s * (2 * MM_A + 0.5 * l0))


def test_box_mesh_is_closed_with_outward_normals(tmp_path):
    p = peers.box_obj(tmp_path / "box.obj")
    v, f = [], []
    for line in open(p):
        if line.startswith("v "):
            v.append([float(x) for x in line.split()[1:]])
        elif line.startswith("f "):
            f.append([int(x) - 1 for x in line.split()[1:]])
    v = np.array(v)
    assert v.shape == (8, 3) and len(f) == 12
    area = 0.0
    for a, b, c in f:
        n = np.cross(v[b] - v[a], v[c] - v[a])
        assert np.dot(n, (v[a] + v[b] + v[c]) / 3) > 0      # outward (cube about 0)
        area += 0.5 * np.linalg.norm(n)
    assert area == pytest.approx(6.0)                      # unit cube surface


def test_front_of_synthetic_positions_is_the_gauges_front():
    l0 = MM_A / 20
    rng = np.random.default_rng(1)
    samples, expect = [], []
    for xmax in (MM_A - 0.5 * l0, 0.1, 0.2):
        pos = np.column_stack([rng.uniform(0.0, xmax, 50), rng.uniform(0, 0.1, 50)])
        pos[7, 0] = xmax
        samples.append(pos)
        expect.append(xmax + 0.5 * l0)       # FrontGauge: foremost centre + l0/2
    assert peers.front_series(samples, l0) == pytest.approx(expect, rel=1e-12)
    # the peer's runner hands over the foremost x only: the same front
    assert peers.front_series([s[:, 0].max() for s in samples], l0) == \
        pytest.approx(expect, rel=1e-12)


def test_front_measures_of_the_experiment_itself_are_zero():
    # a front that follows Table 2 exactly (linear between its points, as front_errors
    # interpolates) has no error, aligned or raw, and no clock shift
    T, Z = martin_moyce_front()
    t = np.linspace(T[0], T[-1], 4000) / np.sqrt(2 * 9.81 / MM_A)
    front = np.interp(t * np.sqrt(2 * 9.81 / MM_A), T, Z) * MM_A
    m = peers.front_measures(t, front)
    assert m["rms_aligned"] < 1e-3 and m["rms_raw"] < 1e-3 and abs(m["shift_T"]) < 1e-3


def test_peer_unavailable_when_the_venv_cannot_import_it(tmp_path):
    venv = tmp_path / "no-peer-venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True,
                   timeout=300)                                      # hang guard
    py, why = peers.ensure_peer(venv, install=False)
    assert py is None and "does not import" in why and "pysplishsplash" in why
    py, why = peers.ensure_peer(tmp_path / "absent", install=False)
    assert py is None and "no virtual environment" in why


def _this(t_shift=0.0):
    T, Z = martin_moyce_front()
    t = np.linspace(0, 0.2, 400)
    front = np.interp(t * np.sqrt(2 * 9.81 / MM_A) + t_shift, T, Z) * MM_A
    return dict(wall_s=9.0, t_reached=0.2, steps=1750, mean_dt=1.14e-4, t=t, front=front)


def test_peer_rows_in_bench_json(tmp_path):
    from benchmarks.report import render
    peer = dict(_this(0.1), wall_s=0.8, sim_s=0.2, steps=222, mean_dt=9e-4, n_fluid=800)
    ok = peers.peer_row("mm a/l0=20", _this(), peer)
    gone = peers.peer_row("mm a/l0=20", _this(), dict(error="pip install failed: offline"))
    assert ok["ratio"] == pytest.approx((9.0 / 0.2) / (0.8 / 0.2))
    assert gone["peer_unavailable"] == "pip install failed: offline" and gone["ratio"] is None
    report = dict(mode="peers", machine=dict(when="now", cpus=2, numba_threads=2,
                                             target_threads=1, python="3", load_before=0,
                                             load_after=0, peak_rss_mb=1),
                  compile_seconds=0.0, total_seconds=1.0, runs=[], interleaved=[],
                  peers=[ok, gone])
    render(report, str(tmp_path))
    d = json.loads((tmp_path / "bench.json").read_text())
    assert len(d["peers"]) == 2
    for row in d["peers"]:
        assert PEER_KEYS <= set(row)
    md = (tmp_path / "bench.md").read_text()
    assert "peer unavailable" in md and "pip install failed: offline" in md


def test_peer_run_that_leaves_the_tank_is_refused():
    l0 = MM_A / 20
    good = dict(x_max=[0.05, 0.3], x_min=0.5 * l0, y_min=0.5 * l0)
    assert peers.check_inside(good, MM_A, l0) is None
    bad = dict(good, x_min=-0.2)
    assert "left the tank" in peers.check_inside(bad, MM_A, l0)


def _fake_python(tmp_path, body):
    """An executable standing in for the peer's interpreter: run as
    ``fake peer_run.py SCENE OUT``, it runs ``body`` with ``scene`` and ``out`` set."""
    p = tmp_path / "fake-python"
    p.write_text(f"#!{sys.executable}\nimport json, sys\nscene, out = sys.argv[2], sys.argv[3]\n"
                 + body, encoding="utf-8")
    p.chmod(0o755)
    return str(p)


def test_a_crashing_peer_is_a_reason_not_a_crash(tmp_path):
    py = _fake_python(tmp_path, "import os, signal\nos.kill(os.getpid(), signal.SIGSEGV)\n")
    r = peers.run_peer(py, tmp_path / "run", ratio=20, timeout=120)       # hang guard
    assert "error" in r and "signal 11" in r["error"]
    row = peers.peer_row("mm", _this(), r)
    assert row["ratio"] is None and "signal 11" in row["peer_unavailable"]


def test_peer_result_is_scaled_back_to_the_experiment(tmp_path):
    # the peer runs Froude-similar at a = PEER_A: a front moving at Z = 1 + T (model
    # units) must come back as the same Z(T) at the experiment's scale
    s = peers.froude_scale()
    a, g = peers.PEER_A, 9.81
    body = (f"import math\na, g = {a!r}, {g!r}\n"
            "T = [0.0] + [0.01 * k for k in range(1, 401)]\n"
            "t = [x / math.sqrt(2 * g / a) for x in T]\n"
            "x = [a * (1 + x) - a / 40 for x in T]\n"          # centre l0/2 behind the front
            "dt = [0.0] + [t[k] - t[k - 1] for k in range(1, len(t))]\n"
            "json.dump(dict(t=t, dt=dt, x_max=x, x_min=a / 40, y_min=a / 40, n_fluid=800,"
            " wall_s=2.0, timed_from_t=t[1], timed_to_t=t[-1], steps=400, callback_s=0.0),"
            " open(out, 'w'))\n")
    r = peers.run_peer(_fake_python(tmp_path, body), tmp_path / "run", ratio=20, timeout=120)
    assert "error" not in r, r
    T = r["t"] * np.sqrt(2 * 9.81 / MM_A)
    assert r["front"] / MM_A == pytest.approx(1 + T, rel=1e-6)
    assert r["sim_s"] == pytest.approx((r["t"][-1] - r["t"][1]), rel=1e-9)
    assert r["mean_dt"] == pytest.approx(r["t"][-1] / 400, rel=1e-9)
    assert r["t"][-1] == pytest.approx(4.0 / np.sqrt(2 * 9.81 / a) / s ** 0.5, rel=1e-9)
