"""Result format round trip, atomic save, and the command line's outputs and exit codes."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from mps.output.result import Result
from mps.scenes import dam_break
from mps.driver.simulate import run


@pytest.fixture(scope="module")
def small_result():
    return run(dam_break(l0=0.05), 0.05, backend="numba")


def test_save_load_identical(small_result, tmp_path):
    path = small_result.save(tmp_path / "r.npz")
    back = Result.load(path)
    assert back.meta == json.loads(json.dumps(small_result.meta))
    for part in ("series", "snapshots", "static", "extra"):
        a, b = getattr(small_result, part), getattr(back, part)
        assert a.keys() == b.keys()
        for k in a:
            np.testing.assert_array_equal(np.asarray(a[k]), b[k])
    assert not [f for f in os.listdir(tmp_path) if f.startswith(".result-")]


def test_save_failure_leaves_no_partial_file(small_result, tmp_path, monkeypatch):
    target = tmp_path / "r.npz"
    small_result.save(target)
    before = target.read_bytes()

    def boom(*a, **k):
        raise OSError("disk full")
    monkeypatch.setattr(np, "savez_compressed", boom)
    with pytest.raises(OSError):
        small_result.save(target)
    assert target.read_bytes() == before                 # the old file is intact
    assert os.listdir(tmp_path) == ["r.npz"]             # no temporary left behind


def test_meta_records_what_was_run(small_result):
    m = small_result.meta
    assert m["status"] == "ok" and m["steps"] == 25
    # l0 = 0.05: tank 20 cells wide, walls 12 cells high, 2 wall + 2 dummy layers:
    # wall = 2 sides x 2 x 12 + bed 2 x (20 + 2 x 2); dummy = 2 x 2 x (12 + 2) + 2 x (20 + 2 x 4)
    # fluid = column 0.25 x 0.5 m = 5 x 10 cells
    assert m["n_particles"] == {"fluid": 5 * 10, "wall": 2 * 2 * 12 + 2 * 24,
                                "dummy": 2 * 2 * 14 + 2 * 28}
    assert m["params"]["l0"] == 0.05 and m["particle_steps_per_second"] > 0


def _cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "mps", *args], capture_output=True,
                          text=True, timeout=timeout)


def test_cli_dam_break_martin_moyce(tmp_path):
    out = _cli("dam-break", "--geometry", "martin-moyce", "--l0", str(0.05715 / 10),
               "--t-end", "0.15", "--out", str(tmp_path), "--backend", "numba")
    assert out.returncode == 0, out.stderr
    s = json.loads((tmp_path / "summary.json").read_text())
    for key in ("params", "n_particles", "steps", "wall_seconds", "particle_steps_per_second",
                "front", "mm_rms_error_aligned", "mm_rms_error_raw", "mm_time_shift"):
        assert key in s, key
    assert set(s["n_particles"]) == {"fluid", "wall", "dummy"}
    assert (tmp_path / "front.png").stat().st_size > 10_000
    assert Result.load(tmp_path / "result.npz").meta["steps"] == s["steps"]
    assert "step" in out.stderr                       # the progress line


def test_cli_hydrostatic(tmp_path):
    out = _cli("hydrostatic", "--l0", "0.05", "--t-end", "0.2", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    s = json.loads((tmp_path / "summary.json").read_text())
    assert np.isfinite(s["bottom_pressure_error_mean"]) and np.isfinite(
        s["bottom_pressure_error_std"])
    assert (tmp_path / "pressure.png").exists()


def test_cli_unstable_run_exits_3_and_keeps_what_it_had(tmp_path):
    # dt = 0.05 s at l0 = 0.05 m: the water moves more than a particle per step
    out = _cli("dam-break", "--l0", "0.05", "--dt", "0.05", "--t-end", "2", "--out",
               str(tmp_path))
    assert out.returncode == 3, out.stderr
    assert "unstable at t=" in out.stderr and "step" in out.stderr and "particle" in out.stderr
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "unstable" and s["steps"] >= 1
    r = Result.load(tmp_path / "result.npz")
    assert np.all(np.isfinite(r.snapshots["pos"]))
