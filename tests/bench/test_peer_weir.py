"""The second method's weir scene (issue 28, item 4): a single-member smoke run of
SPlisHSPlasH DFSPH on the weir scene where the peer is installed.

The peer lives in its own virtual environment (``MPS_PEER_VENV``, default runs/peer-venv:
``python -m benchmarks.peer_weir --out runs/peer-weir`` or ``python -m mps bench --peers``
makes it).  Without it the test skips with the reason; with ``MPS_PEER_EXPECTED=1`` (a CI
that installs the peer) a missing peer fails instead."""
import os
from pathlib import Path

import numpy as np
import pytest

from benchmarks import peer_weir as PW
from benchmarks.peers import ensure_peer

ROOT = Path(__file__).resolve().parents[2]
VENV = Path(os.environ.get("MPS_PEER_VENV", ROOT / "runs" / "peer-venv"))


@pytest.fixture(scope="module")
def peer_python():
    py, why = ensure_peer(VENV, install=False)
    if py is None:
        if os.environ.get("MPS_PEER_EXPECTED") == "1":
            pytest.fail(f"the peer was expected (MPS_PEER_EXPECTED=1) but: {why}")
        pytest.skip(f"the peer is not installed: {why}")
    return py


def test_the_peers_solids_are_the_scenes_set_back_one_l0():
    l0 = 0.02
    _, info = PW.engine_water(l0, True)
    boxes = PW.solids(l0, info)
    bed, wall, _catch, weir = boxes
    assert bed[3] == pytest.approx(-l0) and wall[1] == pytest.approx(-l0)
    assert weir[0] == pytest.approx(info["weir_x"] + l0)
    assert weir[1] == pytest.approx(info["weir_x"] + info["weir_thickness"] - l0)
    assert weir[3] == pytest.approx(info["weir_height"] - l0)


def test_one_peer_member_runs_the_weir_scene_from_this_engines_water(peer_python, tmp_path):
    l0, t_end = 0.08, 0.3
    water, info = PW.engine_water(l0, True)
    rec = PW.run_member(peer_python, tmp_path, l0, True, 0, t_end=t_end)
    assert "error" not in rec, rec.get("error")
    assert rec["status"] == "ok" and rec["n_fluid"] == len(water)
    assert rec["t_reached"] == pytest.approx(t_end, abs=2e-3)
    cross = np.asarray(rec["raw"]["crossings"])
    assert cross.shape[0] == 2
    # in 0.3 s the surge (front at 2.0 m, a few m/s) cannot reach the 4.0 m section: a
    # crossing there would be a particle mixed up by the peer's re-sorting
    assert np.all(cross[0] == 0)
    assert set(rec["forms"]) == {"smoothed", "raw_count", "raw_velocity"}
