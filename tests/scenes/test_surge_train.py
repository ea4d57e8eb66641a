"""Beyond the paper: a train of surges that makes its own pond, and a slit check dam."""
import json
import subprocess
import sys

import numpy as np
import pytest

from mps.driver.hydrograph import surge_peaks, moving_average
from mps.physics.kinds import FLUID
from mps.scenes.weir import surge_train, weir_surge, pond_fill
from mps.driver.simulate import run


class BlockGap:
    """Records, after every step, the smallest distance between the later block's particles
    and all other fluid (inf while the block is not released yet)."""

    def __init__(self, start, stop):
        self.idx = np.arange(start, stop)
        self.mins = []

    def record(self, t, state):
        fluid = state.kind == FLUID
        mine = np.zeros(len(fluid), bool)
        mine[self.idx] = True
        a, b = state.pos[fluid & mine], state.pos[fluid & ~mine]
        if len(a) == 0 or len(b) == 0:
            self.mins.append(np.inf)
            return
        d = np.hypot(*(a[:, None, :] - b[None, :, :]).transpose(2, 0, 1))
        self.mins.append(float(d.min()))

    def series(self):
        return {"block_gap": np.asarray(self.mins)}


def test_release_waits_for_its_space_and_never_overlaps_water():
    # the second block is due 0.1 s after the first: the first is still where the second
    # must appear, so the release has to wait
    scene = surge_train(l0=0.05, gap=0.1, x_end=7.0, idle_walls=True)
    rel = scene.info["releases"][0]
    gap = BlockGap(rel["start"], rel["stop"])
    from mps.driver.gauges import default_gauges
    r = run(scene, 4.0, backend="numba", gauges=default_gauges(scene, 4.0) + [gap])
    (done,) = r.meta["releases"]
    assert done["delay"] > 0.05, "the space was occupied at 0.1 s: the release must wait"
    assert any("waited" in w for w in r.meta["warnings"])
    g = r.series["block_gap"]
    first = int(np.argmax(np.isfinite(g)))
    # placed at >= 0.9 l0 from all water; one step later still clear of the collision
    # distance (0.5 l0): it never overlaps water
    assert g[first] >= 0.5 * scene.l0
    # particle count = what has been released - what flowed out, at every step
    # the release happens at the start of the step from t_released; records at t > t_released
    released = np.where(r.series["t"] > done["t_released"] + 1e-12, 2, 1) * (
        rel["stop"] - rel["start"])
    outflow = np.cumsum(r.series["n_outflow"])
    np.testing.assert_array_equal(r.series["n_fluid"], released - outflow)


def test_later_block_overlapping_a_wall_is_refused():
    with pytest.raises(ValueError, match="surges"):
        weir_surge(l0=0.05, pond=False, surges=[(1.0, ((7.0, 0.2),))])


def test_slit_lets_a_still_pond_drain_at_its_height_only():
    l0 = 0.04
    scene = weir_surge(l0=l0, block=(), pond=True, slit_height=2 * l0, x_end=7.0)
    x_face = 6.0 + scene.info["weir_thickness"]

    class Crossings:
        def __init__(self):
            self.prev, self.ys = None, []

        def record(self, t, state):
            x = state.pos[:, 0]
            if self.prev is not None:
                fl = state.kind == FLUID
                hit = fl & (self.prev < x_face) & (x >= x_face)
                self.ys.extend(state.pos[hit, 1].tolist())
            self.prev = x.copy()

        def series(self):
            return {}

    c = Crossings()
    r = run(scene, 2.0, backend="numba", gauges=[c], snapshot_interval=0.5)
    ys = np.asarray(c.ys)
    crest = scene.info["weir_height"]
    through_slit = ys < 2 * l0 + l0          # centres within the opening (+ half a cell)
    over_crest = ys > crest
    assert through_slit.sum() >= 10, "the pond must drain through the slit"
    assert np.all(through_slit | over_crest), f"water crossed the weir body at y={ys}"
    fills = [pond_fill(r, k) for k in range(len(r.snapshots["t"]))]
    assert fills[-1] < fills[0] - 0.1


def test_per_surge_bookkeeping_on_synthetic_hydrographs():
    t = (np.arange(400) + 0.5) * 0.02
    bump = lambda a, t0: a * np.exp(-((t - t0) / 0.25) ** 2)
    q_in = bump(0.4, 1.3) + bump(0.45, 6.3)
    q_out = bump(0.3, 2.0) + bump(0.6, 6.9)
    q = np.vstack([q_in, q_out])
    ex = {"q_t": t, "q_sections": np.array([4.0, 6.02]), "q_count_smooth": moving_average(q, 5)}
    a, b = surge_peaks(ex, [0.0, 5.0])
    assert (a["t_from"], b["t_from"]) == (0.0, 5.0)
    assert a["t_peak_in"] == pytest.approx(1.3, abs=0.02) and b["t_peak_weir"] == pytest.approx(
        6.9, abs=0.02)
    assert a["peak_ratio"] == pytest.approx(0.75, rel=0.02)
    assert b["peak_ratio"] == pytest.approx(0.6 / 0.45, rel=0.02)


def test_cli_two_surges(tmp_path):
    out = subprocess.run([sys.executable, "-m", "mps", "weir", "--l0", "0.05", "--surges", "2",
                          "--gap", "1.5", "--x-end", "7.0", "--idle-walls",
                          "--slit-height", "0.1", "--out", str(tmp_path), "--quiet"],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    s = json.loads((tmp_path / "summary.json").read_text())
    assert [x["surge"] for x in s["surges"]] == [1, 2]
    assert len(s["releases"]) == 1 and len(s["pond_fill_at_release"]) == 1
    assert s["info"]["slit_height"] == 0.1
    assert (tmp_path / "hydrograph.png").exists()
