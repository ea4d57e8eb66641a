"""CPython tests of the web page's Python (app/web): the bundle format, the readouts, the
drawing geometry, the live mode's computation (run here with numpy: no Pyodide numpy can be
had on this machine), the build's pieces and the server.  The browser side is in
tests/app/test_web_browser.py.
"""
from __future__ import annotations

import ast
import dataclasses
import http.client
import os
import random
import subprocess
import sys
import threading
import zipfile
from pathlib import Path

import numpy as np
import pytest

from app.web import page, bundle, build, canvas, explore, live, serve
from mps.driver.hydrograph import peaks
from mps.physics.kinds import FLUID, GHOST
from mps.scenes.weir import class_scene
from mps.driver.simulate import run

WEB = Path(page.__file__).resolve().parent
#: a short numpy-path run (about 50 steps, ~2 s): enough for frames and the encoding
T_SHORT = 0.05


@pytest.fixture(scope="module")
def short_run():
    scene = class_scene(10.0, True)
    result = run(scene, T_SHORT, backend="numpy", snapshot_interval=0.01)
    return scene, result


# ---------------------------------------------------------------------------------------
# the page's Python is plain 3.11 (the desktop) and stdlib only (explore mode in Pyodide)
@pytest.mark.parametrize("name", ["page.py", "canvas.py", "main.py", "__init__.py"])
def test_page_python_parses_as_311_and_imports_stdlib_only(name):
    src = (WEB / name).read_text()
    # (the parser accepts main.py's top-level await; PyScript runs it as async code)
    tree = ast.parse(src, name, feature_version=(3, 11))
    mods = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            mods.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            mods.add(node.module.split(".")[0])
    allowed = set(sys.stdlib_module_names) | {"__future__"}
    if name == "main.py":  # the browser's own modules and the page's modules
        allowed |= {"pyodide", "pyscript", "page", "canvas"}
    assert mods <= allowed, f"{name} imports {sorted(mods - allowed)}"


# ---------------------------------------------------------------------------------------
# container and frame encoding
def test_frames_round_trip_and_numpy_encoder_gives_the_same_bytes():
    rng = random.Random(1)
    n, F = 7, 5
    frames = []
    for f in range(F):
        fr = [rng.randrange(0, page.QMAX + 1) for _ in range(2 * n)]
        if f >= 3:  # particle 2 leaves the computation at frame 3
            fr[4] = fr[5] = page.MISSING
        frames.append(fr)
    blob = page.encode_frames(frames, n)
    assert page.decode_frames(blob, n, F) == frames
    q = np.array(frames, dtype=np.uint16).reshape(F, n, 2)
    assert bundle.encode_positions(q) == blob
    with pytest.raises(ValueError, match="expected"):
        page.decode_frames(blob[:-1], n, F)


def test_container_rejects_other_data():
    data = page.pack({"version": page.FORMAT_VERSION, "x": 1}, b"abc")
    assert page.unpack(data) == ({"version": page.FORMAT_VERSION, "x": 1}, b"abc")
    with pytest.raises(ValueError, match="not an explore bundle"):
        page.unpack(b"hello")
    with pytest.raises(ValueError, match="bad magic"):
        page.unpack(__import__("zlib").compress(b"XXXX\0\0\0\0"))
    with pytest.raises(ValueError, match="version"):
        page.unpack(page.pack({"version": 99}, b""))


def test_encode_run_keeps_the_engine_positions_groups_and_peaks(short_run):
    scene, result = short_run
    # make one fluid particle a ghost in the last frame: it must read as gone
    snaps = dict(result.snapshots)
    kind = snaps["kind"].copy()
    fluid = np.flatnonzero(scene.kind == FLUID)
    kind[-1, fluid[3]] = GHOST
    snaps["kind"] = kind
    result = dataclasses.replace(result, snapshots=snaps)  # the fixture stays as it was
    info, blob = bundle.encode_run(result, scene)
    data = bundle.pack_runs(scene, [(info, blob)])
    r = page.single_run(data)
    assert r.n == len(fluid) and r.n_frames == len(result.snapshots["t"])
    assert r.groups == list(scene.group[fluid])
    # positions: within half the quantisation step (plus float32 rounding of snapshots)
    tol = bundle.RES / 2 + 1e-6
    for f in (0, r.n_frames - 1):
        got = r.particles(f)
        want = result.snapshots["pos"][f, fluid]
        keep = kind[f, fluid] == FLUID
        assert len(got) == int(keep.sum())
        xy = np.array([(x, y) for x, y, _ in got])
        assert np.max(np.abs(xy - want[keep])) <= tol
    assert r.count(r.n_frames - 1) == {1: int((scene.group[fluid] == 1).sum()) - 1,
                                       2: int((scene.group[fluid] == 2).sum())}
    # peaks are the engine's, and the stored hydrograph is the engine's smoothed series
    assert r.peaks == peaks(result.extra)["smooth"]
    s_in = list(result.extra["q_sections"]).index(4.0)
    assert np.allclose(r.hydro["q_in"], result.extra["q_count_smooth"][s_in], atol=1e-6)
    assert r.hydro["t"] == pytest.approx(list(result.extra["q_t"]))


def test_bundle_lookup_and_nearest_slope(short_run):
    scene, result = short_run
    runs = []
    for s in (8.0, 12.0):
        info, blob = bundle.encode_run(result, scene)
        info = dict(info, key=page.run_key(s, True), slope_deg=s)
        runs.append((info, blob))
    b = page.Bundle(bundle.pack_runs(scene, runs, grid={"slopes": [8.0, 12.0]}))
    assert b.slopes == [8.0, 12.0]
    assert b.get(12, True).slope_deg == 12.0
    assert b.has(8.0, True) and not b.has(8.0, False) and not b.has(9.0, True)
    assert b.nearest_slope(9.9) == 8.0 and b.nearest_slope(10.1) == 12.0
    assert b.nearest_slope(10.0) == 8.0  # ties go to the smaller slope
    with pytest.raises(KeyError, match="no run for slope 9"):
        b.get(9.0, True)


# ---------------------------------------------------------------------------------------
# readouts and geometry
def _fake_run(peaks_, n_frames=3):
    n = 2
    frames = [[10, 20, page.MISSING if f == 2 else 30, page.MISSING if f == 2 else 40]
              for f in range(n_frames)]
    info = {"slope_deg": 7.0, "pond": False, "t": [0.05 * f for f in range(n_frames)],
            "n": n, "res": 0.001, "box": [-0.16, 7.0, -0.16, 2.6],
            "hydro": {"t": [0.01, 0.03, 0.05], "q_in": [0.0, 0.3, 0.1],
                      "q_weir": [0.0, 0.1, 0.45]}, "peaks": peaks_}
    return page.Run(info, bytes([1, 2]) + page.encode_frames(frames, n))


def test_readouts_show_the_stored_numbers():
    pk = {"peak_q_in": 0.4321, "t_peak_in": 1.33, "peak_q_weir": 0.6079,
          "t_peak_weir": 1.85, "peak_ratio": 1.40685}
    r = _fake_run(pk)
    ro = page.readouts(r, 1)
    assert ro["ro-qin"] == "0.432" and ro["ro-qweir"] == "0.608"
    assert ro["ro-tin"] == "1.33" and ro["ro-tweir"] == "1.85"
    assert ro["ro-ratio"] == "1.407" and ro["ro-t"] == "0.05 s"
    assert ro["ro-run"] == "slope 7\u00b0, pond off"
    assert ro["ro-count"] == "1 block + 1 pond"
    assert page.readouts(r, 99)["ro-count"] == "1 block + 0 pond"  # clamped to the last frame
    assert ro["ro-note"] == ""
    r.meta = {"status": "unstable", "t_reached": 2.878, "message": "run unstable at t=2.8780 s"}
    assert page.readouts(r, 0)["ro-note"].startswith(
        "The engine stopped this run at t = 2.88 s: run unstable at t=2.8780 s")
    r.meta = {"status": "ok", "warnings": ["at t=2.6 s every fluid particle is free surface"]}
    assert page.readouts(r, 0)["ro-note"] == ("Engine warning: at t=2.6 s every fluid "
                                              "particle is free surface")
    # no peak at the inflow (run too short): no ratio
    assert page.readouts(_fake_run(dict(pk, peak_q_in=0.0, peak_ratio=None)), 0)["ro-ratio"] == "-"


def test_particles_are_decoded_in_metres():
    r = _fake_run({"peak_q_in": 0, "t_peak_in": 0, "peak_q_weir": 0, "t_peak_weir": 0,
                   "peak_ratio": None})
    (x, y, g), (x2, y2, g2) = r.particles(0)
    assert (x, y, g) == pytest.approx((-0.16 + 0.010, -0.16 + 0.020, 1))
    assert (x2, y2, g2) == pytest.approx((-0.16 + 0.030, -0.16 + 0.040, 2))
    assert len(r.particles(2)) == 1


def test_view_maps_metres_to_pixels_with_one_scale():
    v = canvas.View(1000, 200, (0.0, 10.0), (0.0, 1.0), margin=0)
    assert v.scale == 100.0  # x limits the scale (1000 px / 10 m); y fits (100 px < 200)
    assert v.px(0.0, 0.0) == (0.0, 200.0) and v.px(10.0, 1.0) == (1000.0, 100.0)
    assert v.rect(1.0, 2.0, 0.0, 0.5) == (100.0, 150.0, 100.0, 50.0)
    r = _fake_run({"peak_q_in": 0, "t_peak_in": 0, "peak_q_weir": 0, "t_peak_weir": 0,
                   "peak_ratio": None})
    sq = canvas.particle_rects(r, 0, v, 0.04)
    assert set(sq) == {1, 2} and sq[1][0][2] == pytest.approx(0.04 * 100 * 0.9)


def test_hydrograph_lines_fit_the_plot():
    r = _fake_run({"peak_q_in": 0.3, "t_peak_in": 0.03, "peak_q_weir": 0.45,
                   "t_peak_weir": 0.05, "peak_ratio": 1.5})
    L = canvas.hydro_lines(r, 200, 100, margin=(0, 0, 0, 0))
    assert L["qmax"] == 0.5 and L["tmax"] == pytest.approx(0.06)
    ys = [y for _, y in L["in"] + L["weir"]]
    assert min(ys) == pytest.approx(100 - 0.45 / 0.5 * 100) and max(ys) == 100.0
    assert [canvas.nice_ceiling(v) for v in (0.0, 0.3, 0.45, 0.61, 1.0, 2.2)] == \
        [0.1, 0.5, 0.5, 1.0, 1.0, 2.5]
    assert [canvas.tick_divisions(v) for v in (0.5, 2.0, 0.25, 1.0)] == [5, 4, 5, 5]


def test_live_request_validates_the_inputs():
    assert page.live_request("12.5", True, "0.5") == {"slope_deg": 12.5, "pond": True,
                                                      "t_end": 0.5}
    assert page.live_request(3, "off", 1)["pond"] is False
    for args, name in [(("50", True, 1), "slope_deg"), (("x", True, 1), "slope_deg"),
                       ((10, True, 0), "t_end"), ((10, True, "nan"), "t_end"),
                       ((10, True, 5), "t_end"), ((10, "maybe", 1), "pond"),
                       ((10, None, 1), "pond")]:
        with pytest.raises(ValueError, match=name):
            page.live_request(*args)


# ---------------------------------------------------------------------------------------
# the live mode's computation, in CPython with numpy
def test_run_live_is_the_engine_numpy_path(short_run):
    scene, result = short_run
    data = live.run_live(10.0, True, T_SHORT, frame_interval=0.01)
    r = page.single_run(data)
    assert r.meta["live"] is True and r.meta["backend"] == "numpy"
    assert r.meta["status"] == "ok" and r.meta["t_end"] == T_SHORT
    # the same numpy path, run directly, encodes to the same run
    info, blob = bundle.encode_run(result, scene, live=True)
    direct = page.single_run(bundle.pack_runs(scene, [(info, blob)]))
    assert r.frames == direct.frames and r.peaks == direct.peaks
    with pytest.raises(ValueError, match="slope_deg"):
        live.run_live(46, True, 0.1)


def test_run_live_reports_progress_and_unstable_runs(monkeypatch):
    calls = []
    live.run_live(5.0, False, 0.01, progress=lambda *a: calls.append(a))
    assert calls and calls[-1][0] == pytest.approx(0.01) and calls[-1][1] == 0.01
    # an unstable run returns what was recorded, with the engine's message
    from mps.errors import SimulationUnstable
    import mps.driver.simulate

    def unstable(scene, t_end, **kw):
        res = run(scene, 0.002, backend="numpy", snapshot_interval=kw["snapshot_interval"])
        raise SimulationUnstable("run unstable at t=0.0020 s: test", t=0.002, step=2,
                                 particle=0, reason="nan", result=res)
    monkeypatch.setattr(mps.driver.simulate, "run", unstable)
    r = page.single_run(live.run_live(5.0, False, 0.5))
    assert r.meta["status"] == "unstable" and "test" in r.meta["message"]


def test_modules_needing_numba_or_matplotlib_stay_out_of_the_browser(tmp_path):
    cases = {"a.py": "import numba\n", "b.py": "from matplotlib import pyplot\n",
             "c.py": "import numpy as np\ndef f():\n    import numba\n",
             "d.py": "from . import fast\n", "e.py": "def (:\n"}
    for name, src in cases.items():
        (tmp_path / name).write_text(src)
    got = {name: build.needs_native(tmp_path / name) for name in cases}
    assert got == {"a.py": True, "b.py": True, "c.py": False, "d.py": False, "e.py": True}
    assert build.needs_native(Path(bundle.__file__).parents[2] / "mps" / "fast" / "stages.py")


def test_live_zip_runs_without_numba_or_matplotlib(tmp_path):
    """What the worker gets (live.zip) imports and runs with numba and matplotlib absent."""
    zpath = build.write_live_zip(tmp_path)
    names = zipfile.ZipFile(zpath).namelist()
    assert not any(n.startswith("mps/fast/") for n in names)
    assert "mps/driver/simulate.py" in names and "mps/physics/step.py" in names
    assert "app/web/live.py" in names and "mps/scenes/weir.py" in names
    ext = tmp_path / "x"
    zipfile.ZipFile(zpath).extractall(ext)
    code = f"""
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ('numba', 'matplotlib'):
            raise ImportError('blocked: ' + name)
sys.meta_path.insert(0, Block())
sys.path.insert(0, {str(ext)!r})
from app.web.live import run_live
from app.web import page
import mps
assert mps.__file__.startswith({str(ext)!r}), mps.__file__
r = page.single_run(run_live(10.0, True, 0.02, frame_interval=0.01))
assert 'numba' not in sys.modules
print(r.meta['backend'], r.n_frames)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["numpy", "3"]  # frames at t = 0, 0.01, 0.02 s


# ---------------------------------------------------------------------------------------
# build pieces and the server
def test_parse_slopes():
    assert build.parse_slopes("5:20:1") == tuple(float(s) for s in range(5, 21))
    assert build.parse_slopes("12, 8") == (8.0, 12.0)
    assert build.parse_slopes("5:6:0.5") == (5.0, 5.5, 6.0)
    for bad in ("", "a", "5:1", "5:6:0", "50", "-1,3"):
        with pytest.raises(ValueError, match="slopes"):
            build.parse_slopes(bad)


def test_run_cache_is_keyed_and_reused(tmp_path):
    args = (6.0, False, 0.01, 0.01, "numpy", tmp_path, "engine-x")
    info, blob, sec, cached = build.compute_run(*args)
    assert not cached and sec > 0
    info2, blob2, sec2, cached2 = build.compute_run(*args)
    assert cached2 and blob2 == blob and info2["peaks"] == info["peaks"]
    # another engine hash is another run
    assert not build.compute_run(*args[:-1], "engine-y")[3]
    # the runs are entries of the results cache (app.cache, the dashboard's)
    assert len(list(tmp_path.glob("*.npz"))) == 2
    # a damaged cache file is recomputed, not trusted (moved aside into rejected/)
    for f in tmp_path.glob("*.npz"):
        f.write_bytes(b"garbage")
    info3, blob3, _, cached3 = build.compute_run(*args)
    assert not cached3 and blob3 == blob
    assert len(list((tmp_path / "rejected").glob("*.npz"))) == 1


def test_build_rejects_bad_options(tmp_path):
    with pytest.raises(ValueError, match="t_end"):
        build.build(out=tmp_path, slopes=(8.0,), t_end=-1)
    with pytest.raises(ValueError, match="live_timeout"):
        build.build(out=tmp_path, slopes=(8.0,), live_timeout=30)
    with pytest.raises(ValueError, match="pyodide-url"):
        build.resolve_pyodide_url(str(tmp_path), tmp_path)
    assert build.resolve_pyodide_url(None, tmp_path) == "./pyodide/"
    assert build.resolve_pyodide_url("https://x.org/full", tmp_path) == "https://x.org/full/"


def test_server_serves_module_and_wasm_types_on_localhost(tmp_path):
    with pytest.raises(ValueError, match="app.web build"):
        serve.make_server(tmp_path, 0)
    for name, body in [("index.html", b"<html>"), ("explore.bin", b"x"), ("a.mjs", b"1"),
                       ("a.wasm", b"\0asm")]:
        (tmp_path / name).write_bytes(body)
    srv = serve.make_server(tmp_path, 0, quiet=True)
    assert srv.server_address[0] == "127.0.0.1"
    th = threading.Thread(target=srv.serve_forever, daemon=True)
    th.start()
    try:
        types = {}
        for name in ("a.mjs", "a.wasm", "index.html"):
            c = http.client.HTTPConnection("127.0.0.1", srv.server_address[1], timeout=10)
            c.request("GET", "/" + name)
            resp = c.getresponse()
            resp.read()
            types[name] = resp.getheader("Content-Type")
            c.close()
        assert types["a.mjs"] == "text/javascript"
        assert types["a.wasm"] == "application/wasm"
        assert types["index.html"].startswith("text/html")
    finally:
        srv.shutdown()
        srv.server_close()
    with pytest.raises(ValueError, match="port"):
        serve.make_server(tmp_path, 70000)


def test_command_line_reports_bad_input():
    out = subprocess.run([sys.executable, "-m", "app.web", "build", "--slopes", "50",
                          "--out", os.devnull], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "slopes" in out.stderr


# --- the server under bad requests (raw sockets, 127.0.0.1 only) -----------------------

@pytest.fixture
def small_site(tmp_path):
    for name, body in [("index.html", b"<html>"), ("explore.bin", b"x"), ("a.mjs", b"1")]:
        (tmp_path / name).write_bytes(body)
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "b.js").write_bytes(b"2")
    (tmp_path.parent / "secret.txt").write_bytes(b"outside the site")
    return tmp_path


@pytest.fixture
def running(small_site, capfd):
    """A served small site with 4 threads and a 2 s idle timeout; yields (port, server)."""
    srv = serve.make_server(small_site, 0, quiet=True, max_threads=4, idle_timeout=2.0)
    th = threading.Thread(target=srv.serve_forever, daemon=True)
    th.start()
    yield srv.server_address[1], srv
    srv.shutdown()
    srv.server_close()
    err = capfd.readouterr().err
    assert "Traceback" not in err, err      # nothing a client sent printed a traceback


def raw_request(port, target, timeout=10):
    """Send ``GET target`` as raw bytes; the status code and the body."""
    import socket
    with socket.create_connection(("127.0.0.1", port), timeout=timeout) as s:
        s.sendall(b"GET " + target + b" HTTP/1.0\r\nHost: 127.0.0.1\r\n\r\n")
        data = b""
        while chunk := s.recv(65536):
            data += chunk
    head, _, body = data.partition(b"\r\n\r\n")
    return int(head.split()[1]), body


@pytest.mark.parametrize("target", [b"/index.html%00.txt", b"/%00", b"/a.mjs%0a",
                                    b"/../secret.txt", b"/sub/../../secret.txt",
                                    b"/%2e%2e/secret.txt", b"/sub/%2E%2E/%2e%2e/secret.txt",
                                    b"/..%5csecret.txt", b"/%ff%fe", b"/" + b"a" * 5000,
                                    b"/./index.html"])
def test_server_answers_bad_paths_400_without_a_traceback(running, target):
    port, _ = running
    code, body = raw_request(port, target)
    assert code == 400, (target, code)
    assert b"outside the site" not in body


def test_server_lists_no_directories(running):
    port, _ = running
    assert raw_request(port, b"/sub/")[0] == 404
    code, body = raw_request(port, b"/sub/b.js")
    assert (code, body) == (200, b"2")
    assert raw_request(port, b"/")[0] == 200           # the folder's index.html, not a list


def test_idle_connections_cannot_take_more_than_the_thread_cap(running):
    """8 connections that send nothing against a cap of 4: the server never runs more than
    4 connection threads, the extra ones get 503 at once, and once the idle ones time out
    (2 s here) a request is served again."""
    import socket
    port, srv = running
    before = threading.active_count()
    idle = [socket.create_connection(("127.0.0.1", port), timeout=10) for _ in range(8)]
    try:
        answered_503 = 0
        for s in idle[4:]:
            # the server answers a connection past the cap with 503 and closes it
            data = s.recv(1024)
            answered_503 += data.startswith(b"HTTP/1.0 503")
        assert answered_503 == 4
        assert threading.active_count() - before <= 4
    finally:
        for s in idle:
            s.close()
    for attempt in range(100):        # the idle threads end within the 2 s timeout
        code, _ = raw_request(port, b"/a.mjs")
        if code == 200:
            break
        threading.Event().wait(0.1)
    assert code == 200


# ---------------------------------------------------------------------------------------
# ensembles in the bundle and on the page (issue 17, item 5): the build's aggregation runs
# on made-up members (the engine is replaced; the real build is the browser session's)
from mps.ensemble import ensemble_stats
from mps.ensemble.stats import describe


def _fake_ensemble(ratios, weir_hi=0.6, failed=()):
    members = [dict(index=i, seed=0, status="ok", peak_q_in=0.4, t_peak_in=1.0,
                    peak_q_weir=0.4 * r, t_peak_weir=1.5, peak_ratio=r)
               for i, r in enumerate(ratios)]
    for i in failed:
        members[i] = dict(index=i, seed=0, status="unstable", message="went unstable",
                          peak_q_in=None, t_peak_in=None, peak_q_weir=None,
                          t_peak_weir=None, peak_ratio=None)
    e = ensemble_stats(members, seed=0, jitter=1e-6)
    e["band"] = {"t": [0.01, 0.03, 0.05], "runs": len(ratios) - len(failed),
                 "in": {"mean": [0.0, 0.3, 0.1], "lo": [0.0, 0.25, 0.05],
                        "hi": [0.0, 0.35, 0.15]},
                 "weir": {"mean": [0.0, 0.1, 0.45], "lo": [0.0, 0.05, 0.4],
                          "hi": [0.0, 0.15, weir_hi]}}
    return e


def test_bundle_stores_ensemble_statistics_equal_to_its_members(tmp_path, short_run,
                                                                 monkeypatch):
    import mps.ensemble
    import mps.ensemble.member as member_mod
    scene, result = short_run
    t = [round(float(v), 4) for v in result.extra["q_t"]]
    ran = []

    def execute(specs, *, workers, backend, on_result, fn):      # in-process stand-in
        out = []
        for s in specs:
            out.append(fn(s))
            on_result(s, out[-1])
        return out

    def compute_run(slope, pond, t_end, frame_interval, backend_, cache, ehash):
        info, blob = bundle.encode_run(result, scene)
        info = dict(info, key=page.run_key(slope, pond), slope_deg=slope, pond=pond,
                    peaks=dict(peak_q_in=0.4, t_peak_in=1.0, peak_q_weir=0.56,
                               t_peak_weir=1.5, peak_ratio=1.4))
        return info, blob, 0.1, False

    def run_member(spec):          # run i: weir peak 0.4 (1.4 + 0.03 i); run 2 unstable
        ran.append(spec.key)
        r = 1.4 + 0.03 * spec.index
        q = [[0.01 * spec.index * k for k in range(len(t))] for _ in (4.0, 6.02)]
        rec = dict(index=spec.index, seed=spec.seed, jitter=spec.jitter, tag=spec.tag,
                   status="ok", message="", peak_q_in=0.4, t_peak_in=1.0,
                   peak_q_weir=0.4 * r, t_peak_weir=1.5, peak_ratio=r,
                   hydrograph=dict(t=t, sections=[4.0, 6.02], q=q))
        if spec.index == 2 and not spec.run.options_dict["pond"]:
            rec.update(status="unstable", message="run unstable at t=1.2 s",
                       peak_q_in=None, peak_q_weir=None, peak_ratio=None)
        return rec

    monkeypatch.setattr(mps.ensemble, "execute", execute)
    monkeypatch.setattr(explore, "compute_run", compute_run)   # bundle_member's run 0
    monkeypatch.setattr(member_mod, "run_member", run_member)
    summary = build.build_bundle(tmp_path, (10.0,), t_end=T_SHORT, backend="numpy",
                                 cache=tmp_path / "cache", ensemble=4)
    assert summary["runs"] == 2 and summary["members"] == 8
    assert summary["members_not_finished"] == ["s10.0-dry run 2"]
    b = page.Bundle((tmp_path / "explore.bin").read_bytes())
    assert b.header["grid"]["ensemble"] == 4
    for run_ in b.runs.values():
        e = run_.ensemble
        assert e["count"] == 4 and len(e["members"]) == 4
        ok = [m for m in e["members"] if m["status"] == "ok"]
        assert e["finished"] == len(ok) == (4 if run_.pond else 3)
        # the stored statistics are the statistics of the stored members
        for key in ("peak_q_in", "peak_q_weir", "t_peak_in", "t_peak_weir", "peak_ratio"):
            assert e[key] == describe([m[key] for m in ok]), key
        assert e["members"][0]["peak_ratio"] == run_.peaks["peak_ratio"] == 1.4
        # the band: lowest and highest of the finished runs' hydrographs, per window
        q0 = run_.hydro["q_weir"]
        qs = [q0] + [[0.01 * i * k for k in range(len(t))] for i in (1, 2, 3)
                     if run_.pond or i != 2]
        assert e["band"]["weir"]["hi"] == [round(max(c), 5) for c in zip(*qs)]
        assert e["band"]["weir"]["lo"] == [round(min(c), 5) for c in zip(*qs)]
        assert e["band"]["runs"] == len(ok)
        ro = page.readouts(run_, 0, b)
        want = describe([m["peak_ratio"] for m in ok])
        assert ro["ro-ens-ratio"] == (f"ratio {want['mean']:.2f} \u00b1 {want['sd']:.2f} "
                                      f"({'4 runs' if run_.pond else '3 of 4 runs'})")
    assert "Run 2 did not finish (unstable: run unstable at t=1.2 s)" in \
        page.readouts(b.get(10.0, False), 0)["ro-ens-note"]
    # a rebuild reads the runs from the cache: none runs again
    n = len(ran)
    build.build_bundle(tmp_path, (10.0,), t_end=T_SHORT, backend="numpy",
                       cache=tmp_path / "cache", ensemble=4)
    assert len(ran) == n == 6


def test_page_shows_the_spread_and_places_a_live_run_against_it(short_run):
    scene, result = short_run
    runs = []
    for s, ratios in ((8.0, [1.30, 1.34, 1.36, 1.38]), (12.0, [1.44, 1.46, 1.50, 1.52])):
        info, blob = bundle.encode_run(result, scene)
        runs.append((dict(info, key=page.run_key(s, True), slope_deg=s,
                          ensemble=_fake_ensemble(ratios)), blob))
    b = page.Bundle(bundle.pack_runs(scene, runs, grid={"slopes": [8.0, 12.0], "t_end": 3.0}))
    r8 = b.get(8.0, True)
    ro = page.readouts(r8, 0, b)
    assert ro["ro-ens-ratio"] == "ratio 1.34 \u00b1 0.03 (4 runs)"
    assert ro["ro-ens-head"] == "all 4 runs: mean \u00b1 sd"
    assert ro["ro-ens-range"].startswith("90% of the runs between 1.31 and 1.38")
    assert ro["ro-ens-qin"] == "0.400 \u00b1 0.000"
    # the plot shades the band (and fits it)
    band, label = page.band_of(r8, b)
    assert label == "4 runs"
    L = canvas.hydro_lines(r8, 200, 100, margin=(0, 0, 0, 0), band=band)
    assert L["qmax"] == canvas.nice_ceiling(max(0.6, *r8.hydro["q_in"], *r8.hydro["q_weir"]))
    assert len(L["band_weir"]) == 2 * len(band["t"]) and len(L["mean_in"]) == len(band["t"])
    # a live run: one run, placed against the ensembles of the grid slopes next to it
    live = _fake_run({"peak_q_in": 0.4, "t_peak_in": 1.0, "peak_q_weir": 0.57,
                      "t_peak_weir": 1.5, "peak_ratio": 1.425})
    live.slope_deg, live.pond, live.ensemble = 10.0, True, None
    live.meta = {"live": True, "t_end": 3.0, "status": "ok"}
    ro = page.readouts(live, 0, b)
    assert ro["ro-ens-ratio"] == "ratio 1.43 (1 run)" and ro["ro-ens-head"] == "one run"
    assert ro["ro-ens-note"] == (
        "This live run is one run (unperturbed): ratio 1.43. The bundle's ensembles next to "
        "10\u00b0, pond on: 8\u00b0: ratio 1.34 \u00b1 0.03 (4 runs); 12\u00b0: ratio "
        "1.48 \u00b1 0.04 (4 runs). It lies within the range of their runs.")
    live.peaks = dict(live.peaks, peak_ratio=1.6)
    assert page.live_comparison(live, b).endswith("It lies above the highest of their runs.")
    assert page.band_of(live, b)[1] == "the bundle's 4 runs at 8\u00b0"
    live.meta["t_end"] = 0.5                     # a shorter run: not comparable
    assert "cannot be set against their spread" in page.live_comparison(live, b)
    assert page.band_of(live, b) == (None, "")
