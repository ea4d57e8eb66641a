"""The dashboard's builder and logic, without a browser (the browser tests are in
tests/app/test_dashboard_browser.py).

Runs are short (t_end = 1.5 s of the class scene: the surge has passed x = 4.0 m by then)
so that the file takes well under a minute.  The engine is deterministic, so the
dashboard's readout must equal the engine's own numbers exactly.
"""
from __future__ import annotations

import csv
import io
import json
import re
import tarfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from dashboard_html import data_value, link
from app import cache as cache_mod
from app import dashboard as dash_mod
from app import precompute, serve, setup_assets
from app.cache import ResultCache, run_key
from app.dashboard import RunSpec, build
from mps.errors import Cancelled
from mps.driver.hydrograph import peaks
from mps.output.result import Result
from mps.scenes.weir import class_scene

ROOT = Path(__file__).resolve().parents[2]
T_SHORT = 1.5
#: waits for a run: far longer than any run here takes, so only a hang trips them  # hang guard
HANG_S = 300


# --- the run specification -------------------------------------------------------------

def test_spec_rejects_bad_input_naming_the_parameter():
    with pytest.raises(ValueError, match="slope_deg"):
        RunSpec(slope_deg=30.0).scene()
    with pytest.raises(ValueError, match="resolution"):
        RunSpec(resolution="huge").scene()


def test_resolutions_are_the_ones_the_issue_names():
    assert RunSpec().scene().l0 == pytest.approx(0.04)
    fine = RunSpec(resolution="fine").scene()
    assert fine.l0 == pytest.approx(0.025)
    # a ladder rung: the lattice builds the paper's weir and block exactly
    assert fine.info["weir_height_effective"] == pytest.approx(0.2, abs=1e-12)
    assert fine.info["geometry"]["block_area_built"] == pytest.approx(0.5, abs=1e-12)
    paper = RunSpec(resolution="paper").scene()
    assert paper.l0 == pytest.approx(0.02)
    assert paper.info["x_end"] == pytest.approx(10.0)     # the paper's whole channel


# --- the cache ---------------------------------------------------------------------------

def test_cache_key_covers_every_parameter():
    base = RunSpec()
    key = run_key(base.scene(), 3.0, 0.05, "numba")
    assert key == run_key(RunSpec().scene(), 3.0, 0.05, "numba")       # stable
    variants = [RunSpec(pond=False), RunSpec(slope_deg=11.0), RunSpec(dt=0.001),
                RunSpec(resolution="fine")]
    keys = {run_key(s.scene(), 3.0, 0.05, "numba") for s in variants}
    keys |= {run_key(base.scene(), 2.0, 0.05, "numba"), run_key(base.scene(), 3.0, 0.1, "numba"),
             run_key(base.scene(), 3.0, 0.05, "numpy"),
             run_key(base.scene().with_params(beta=0.95), 3.0, 0.05, "numba")}
    assert key not in keys and len(keys) == 8


def test_cache_key_follows_the_engine_source(monkeypatch, tmp_path):
    import shutil
    from mps.output import provenance
    engine_hash = provenance.engine_hash
    # the hash: a physics file changes it, a command-line file does not
    copy = tmp_path / "mps"
    shutil.copytree(provenance.PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    h0 = engine_hash(copy)
    (copy / "cli" / "main.py").write_text("# another command line\n")
    assert engine_hash(copy) == h0
    (copy / "physics" / "kernel.py").write_text("# another Eq. (5)\n")
    assert engine_hash(copy) != h0
    # and the cache key follows the hash
    scene = RunSpec().scene()
    key = run_key(scene, 3.0, 0.05, "numba")
    monkeypatch.setattr(provenance, "engine_hash", lambda: "another engine")
    assert run_key(scene, 3.0, 0.05, "numba") != key


def test_cache_round_trip_and_one_computation(tmp_path, engine_run):
    c = ResultCache(tmp_path)
    calls = []

    def compute(progress, cancel):
        calls.append(1)
        return engine_run

    r1, how1 = c.get_or_compute("k1", compute)
    r2, how2 = c.get_or_compute("k1", compute)
    assert (how1, how2) == ("computed", "cache") and len(calls) == 1
    stored = {k: v for k, v in r2.meta.items() if k != "cache_entry"}
    assert stored == json.loads(json.dumps(engine_run.meta, default=cache_mod._jsonable))
    assert r2.meta["cache_entry"]["key"] == "k1"         # the entry carries its key
    np.testing.assert_array_equal(r2.extra["q_count_smooth"], engine_run.extra["q_count_smooth"])
    assert c.entries()[0][0] == "k1"


def test_cache_does_not_store_failed_or_unfinished_runs(tmp_path):
    c = ResultCache(tmp_path)

    def boom(progress, cancel):
        raise ValueError("bad")

    with pytest.raises(ValueError):
        c.get_or_compute("k", boom)
    cancelled = Result(meta={"status": "cancelled"})
    r, how = c.get_or_compute("k", lambda p, q: cancelled)
    assert how == "computed" and not c.has("k")


def test_cache_drops_a_damaged_entry(tmp_path):
    c = ResultCache(tmp_path)
    c.path("bad").write_bytes(b"not an npz")
    assert c.get("bad") is None and not c.has("bad")
    assert len(list((tmp_path / "rejected").glob("bad.*.npz"))) == 1   # kept aside, not lost


def test_sessions_asking_for_the_same_run_share_one_computation(tmp_path, engine_run):
    """Two callers (as two kernels would be) ask for one key at once: one computes, the
    other waits, sees the first one's progress and gets the same result."""
    c1, c2 = ResultCache(tmp_path), ResultCache(tmp_path)
    release = threading.Event()
    seen = []

    def slow(progress, cancel):
        progress(0.5, 1.0, 10, 0.1)
        release.wait(10)
        return engine_run

    def never(progress, cancel):
        raise AssertionError("the second session computed too")

    out = {}
    t = threading.Thread(target=lambda: out.update(first=c1.get_or_compute("k", slow)))
    t.start()
    time.sleep(0.3)
    w = threading.Thread(target=lambda: out.update(second=c2.get_or_compute(
        "k", never, progress=lambda *a: seen.append(a), poll=0.05)))
    w.start()
    time.sleep(0.5)
    release.set()
    t.join(10)
    w.join(10)
    assert out["first"][1] == "computed" and out["second"][1] == "shared"
    assert seen and seen[0][0] == 0.5
    # a waiter may stop waiting; the computation is not affected
    release.clear()
    t = threading.Thread(target=lambda: c1.get_or_compute("k2", slow))
    t.start()
    time.sleep(0.3)
    with pytest.raises(Cancelled):
        c2.get_or_compute("k2", never, cancel=lambda: True, poll=0.05)
    release.set()
    t.join(10)
    assert c1.has("k2")


# --- the dashboard -----------------------------------------------------------------------

def test_dashboard_run_shows_the_engines_numbers(tmp_path, engine_run):
    d = build(cache_folder=tmp_path, t_end=T_SHORT, runs=1)       # single runs
    assert "expected run time" in d.estimate_html.value
    assert f"{class_scene(10.0, True).n} particles" in d.estimate_html.value
    d.start()
    assert d.wait(HANG_S)
    assert "mps-done" in d.status.value, d.status.value + d.message.value
    assert d.progress.value == 1.0
    want = peaks(engine_run.extra)["smooth"]
    assert want["peak_q_in"] > 0          # the surge has passed x = 4.0 m within 1.5 s
    assert data_value(d.readout_html.value, "mps-peak-in") == want["peak_q_in"]
    assert data_value(d.readout_html.value, "mps-peak-weir") == want["peak_q_weir"]
    assert data_value(d.readout_html.value, "mps-peak-ratio") == want["peak_ratio"]
    # animation: one frame per snapshot, scrubbing draws another picture
    assert d.frame.max == len(engine_run.snapshots["t"]) - 1
    first = d.frame_image.value
    d.frame.value = 0
    assert d.frame_image.value[:8] == b"\x89PNG\r\n\x1a\n" and d.frame_image.value != first
    # downloads: the CSV is the hydrograph; the PNG is the figure
    name, mime, data = link(d.downloads.value, "mps-download-csv")
    assert name.endswith(".csv") and mime == "text/csv"
    rows = list(csv.reader(io.StringIO(data.decode())))
    assert rows[0][0] == "t [s]" and len(rows) - 1 == len(engine_run.extra["q_t"])
    col = rows[0].index("q at x=4 m, smoothed 0.1 s [m^2/s]")
    assert max(float(r[col]) for r in rows[1:]) == pytest.approx(want["peak_q_in"], rel=1e-5)
    name, mime, data = link(d.downloads.value, "mps-download-png")
    assert mime == "image/png" and data[:8] == b"\x89PNG\r\n\x1a\n"
    # asking again answers from the cache, and the estimate says so beforehand
    assert "in the cache" in d.estimate_html.value
    d.start()
    assert d.wait(HANG_S)
    assert "from the cache" in d.status.value


def test_overlay_collects_runs_and_clears(tmp_path, engine_run):
    d = build(cache_folder=tmp_path, t_end=T_SHORT)
    for spec in (RunSpec(t_end=T_SHORT), RunSpec(t_end=T_SHORT, pond=False),
                 RunSpec(t_end=T_SHORT)):       # the repeat moves to the end, no duplicate
        d.start(spec)
        assert d.wait(HANG_S)
    assert d.overlay_html.value.count("mps-overlay-row") == 2
    assert [s.pond for s, _ in d.runs] == [False, True]
    d.clear_overlay()
    assert d.overlay_html.value.count("mps-overlay-row") == 1
    assert d.runs[0][0].pond is True


def test_unstable_run_shows_a_message_and_the_controls_stay_usable(tmp_path):
    d = build(cache_folder=tmp_path, t_end=T_SHORT, runs=1)
    d.adaptive.value = False              # a fixed dt = 0.01 s: Courant number > 1 by
    d.dt.value = 0.01                     # t = 0.7 s (0.4 s of computing)
    d.start()
    assert d.wait(HANG_S)
    assert "mps-failed" in d.status.value
    assert "unstable" in d.message.value and "Courant" in d.message.value
    assert not d.run_button.disabled and d.cancel_button.disabled
    assert not list(tmp_path.glob("*.npz"))          # nothing cached
    assert d.frame.max > 0                            # the particles up to then are shown
    d.start(RunSpec(slope_deg=50.0))                  # bad input from code: a message
    assert d.wait(HANG_S)
    assert "Invalid input" in d.message.value and "slope_deg" in d.message.value
    d.dt.value = dash_mod.DT_SCENE
    d.adaptive.value = True
    d.t_end = 0.2
    d.start()
    assert d.wait(HANG_S) and "mps-done" in d.status.value


def test_cancel_stops_a_run_and_stores_nothing(tmp_path):
    d = build(cache_folder=tmp_path, runs=1)    # the full 3 s run: long enough to cancel
    d.start()
    deadline = time.time() + 60
    while d.progress.value == 0 and time.time() < deadline:
        time.sleep(0.05)
    assert d.running
    d.cancel()
    assert d.wait(HANG_S)
    assert "mps-cancelled" in d.status.value, d.status.value
    assert not list(tmp_path.glob("*.npz"))
    assert not d.run_button.disabled


# --- precompute, assets, serve, the notebook ---------------------------------------------

def test_precompute_grid_flags():
    import argparse
    ns = argparse.Namespace(slopes=[5.0, 20.0], slope_range=None, pond="on",
                            resolution=["class", "fine"], dt=None, t_end=3.0)
    specs = precompute.grid(ns)
    assert [(s.resolution, s.slope_deg, s.pond) for s in specs] == [
        ("class", 5.0, True), ("class", 20.0, True), ("fine", 5.0, True), ("fine", 20.0, True)]
    ns.slope_range, ns.pond = (5.0, 20.0, 5.0), "both"
    assert len(precompute.grid(ns)) == 4 * 2 * 2
    with pytest.raises(SystemExit):          # a slope the slider does not offer
        precompute.main(["--slopes", "30", "--dry-run"])


def test_precompute_fills_the_cache_the_dashboard_reads(tmp_path, capsys):
    # the default: an ensemble of the dashboard's runs per click (real worker processes)
    assert precompute.main(["--slopes", "10", "--pond", "on", "--t-end", "0.2",
                            "--cache-dir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "computed" in out and f"({dash_mod.CLASS_RUNS} runs)" in out
    d = build(cache_folder=tmp_path, t_end=0.2)
    assert "in the cache" in d.estimate_html.value
    assert precompute.main(["--slopes", "10", "--pond", "on", "--t-end", "0.2",
                            "--cache-dir", str(tmp_path)]) == 0
    assert "nothing to compute" in capsys.readouterr().out


def test_setup_assets_refuses_a_tarball_with_the_wrong_digest(tmp_path):
    fake = tmp_path / "fa.tgz"
    with tarfile.open(fake, "w:gz") as tf:
        info = tarfile.TarInfo("package/css/all.min.css")
        info.size = 0
        tf.addfile(info, io.BytesIO(b""))
    with pytest.raises(RuntimeError, match="SHA-256"):
        setup_assets.install(fake, target=tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_template_links_only_what_setup_assets_installs():
    text = (setup_assets.TEMPLATE_DIR / "index.html.j2").read_text()
    linked = re.findall(r'include_url\("static/fontawesome/([^"]+)"\)', text)
    assert linked and all(f in setup_assets.NEEDED for f in linked)
    conf = json.loads((setup_assets.TEMPLATE_DIR / "conf.json").read_text())
    assert conf["base_template"] == "lab"


def test_serve_runs_voila_with_the_offline_template():
    cmd = serve.voila_command(port=1234, no_browser=True)
    assert "--template=mps" in cmd and str(serve.NOTEBOOK) in cmd and "--port=1234" in cmd
    env = serve.voila_env(base={"JUPYTER_PATH": "/elsewhere"})
    first = env["JUPYTER_PATH"].split(":")[0]
    assert (Path(first) / "voila" / "templates" / "mps" / "conf.json").is_file()
    assert env["JUPYTER_PATH"].endswith("/elsewhere") and env["NUMBA_NUM_THREADS"] == "1"


def test_serve_rejects_a_negative_thread_count(capsys):
    with pytest.raises(SystemExit):
        serve.main(["--threads", "-2", "--print"])
    assert "--threads=-2 must be 0" in capsys.readouterr().err


def test_notebook_only_calls_the_builder():
    import nbformat
    nb = nbformat.read(ROOT / "app" / "dashboard.ipynb", as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert not any(c.get("outputs") for c in code), "commit the notebook without outputs"
    lines = [ln.strip() for c in code for ln in c.source.splitlines()
             if ln.strip() and not ln.strip().startswith("#")]
    assert lines == ["from app.dashboard import build", "build()"]


def test_notebook_runs_headless_and_shows_the_dashboard(tmp_path, monkeypatch):
    import nbformat
    from app.nbrun import NotebookRunner
    monkeypatch.setenv("MPS_CACHE_DIR", str(tmp_path))
    nb = nbformat.read(ROOT / "app" / "dashboard.ipynb", as_version=4)
    NotebookRunner(nb, timeout=120, kernel_name="python3",
                   resources={"metadata": {"path": str(ROOT / "app")}}).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    assert any("application/vnd.jupyter.widget-view+json" in o.get("data", {})
               for o in outputs)
