"""The paper's weir scene: geometry and particle counts, outflow, the command line."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from mps.output.result import Result
from mps.physics.kinds import FLUID, WALL, DUMMY
from mps.scenes.weir import weir_surge, class_scene, BLOCK, POND
from mps.driver.simulate import run


@pytest.fixture(scope="module")
def paper_scene():
    return weir_surge()          # l0 = 0.02, 10 degrees, pond


def test_block_count_follows_from_its_area(paper_scene):
    # 0.5 x 0.4 + 1.5 x 0.2 = 0.5 m^2 at l0^2 = 4e-4 m^2: exactly 1,250 particles
    assert np.sum(paper_scene.group == BLOCK) == round((0.5 * 0.4 + 1.5 * 0.2) / 0.02 ** 2) == 1250


def test_pond_count_follows_from_its_area(paper_scene):
    # a triangle 0.2 m high reaching 0.2 / tan(10 deg) = 1.134 m upstream: 0.1134 m^2, i.e.
    # 283.6 particles.  The sloping surface is a staircase on the lattice: each of its ~57
    # columns is off by a fraction of a cell (uniform in +-0.5), a sum with sigma ~ 2.2
    # particles, so 2% (5.7 particles) is a 2.6 sigma bound.
    area = 0.5 * 0.2 * 0.2 / math.tan(math.radians(10))
    n = np.sum(paper_scene.group == POND)
    assert n == pytest.approx(area / 0.02 ** 2, rel=0.02)
    pond = paper_scene.pos[paper_scene.group == POND]
    # a truly horizontal surface: depth 0.2 - (6.0 - x) tan(10 deg), nowhere above it
    depth = 0.2 - (6.0 - pond[:, 0]) * math.tan(math.radians(10))
    assert np.all(pond[:, 1] < depth) and pond[:, 0].min() > 6.0 - 0.2 / math.tan(
        math.radians(10)) - 0.02
    assert pond[:, 0].max() < 6.0


def test_walls_bed_and_weir(paper_scene):
    s = paper_scene
    wall = s.pos[s.kind == WALL]
    # two wall layers under the bed along its length (500 cells), except under the middle
    # of the weir, where the bed is more than two cells from open water (it is dummy there:
    # the weir's 5 columns at l0 = 0.02 leave the central one 3 cells from the open faces)
    bed = wall[(wall[:, 1] < 0) & (wall[:, 0] > 0) & (wall[:, 0] < 10)]
    assert len(bed) == 2 * (500 - 1)
    # the weir: wall particles on its faces and crest, dummies inside, crest at 0.2 m
    weir = (s.pos[:, 0] > 6.0) & (s.pos[:, 0] < 6.1) & (s.pos[:, 1] > 0)
    assert s.pos[weir & (s.kind == WALL), 1].max() == pytest.approx(0.19)
    # 5 columns (2 wall + 1 dummy + 2 wall) x 10 rows; the central column is dummy below
    # the two wall layers of the crest: 10 - 2 = 8 dummies
    assert np.sum(weir & (s.kind == DUMMY)) == 8
    # gravity along the bed: (g sin 10, -g cos 10)
    assert s.gravity_dir == pytest.approx((math.sin(math.radians(10)), -math.cos(math.radians(10))))
    assert s.counts()["fluid"] == np.sum(s.group > 0)


def test_no_pond_and_slope_switches():
    a = weir_surge(l0=0.04, pond=False)
    # at l0 = 0.04 the 0.5 m part is 12.5 cells long: the lattice gives it 12 columns (the
    # cell whose centre is on the joint belongs to the lower part), so the count is the
    # area's 312.5 within one column of the tall part (10 particles)
    assert np.sum(a.group == POND) == 0
    assert abs(np.sum(a.group == BLOCK) - 0.5 / 0.04 ** 2) <= 0.4 / 0.04
    xs = np.unique(np.round(a.pos[a.group == BLOCK, 0] / 0.04 - 0.5, 9))
    assert np.all(xs == np.arange(len(xs)))                     # one lattice, no gap
    b = weir_surge(l0=0.04, slope_deg=20.0)
    # a steeper bed: the horizontal pond surface reaches less far upstream
    assert np.sum(b.group == POND) < np.sum(weir_surge(l0=0.04).group == POND)


def test_water_past_the_end_leaves_the_computation():
    scene = weir_surge(l0=0.05, x_end=2.5, pond=False, weir_height=0.0, sections=(1.0, 2.0))
    r = run(scene, 1.5, backend="numba")
    n_ghost = r.series["n_ghost"]
    assert n_ghost[-1] > 0
    assert np.all(np.diff(n_ghost) >= 0)
    assert np.all(r.series["n_fluid"] + n_ghost == scene.counts()["fluid"])
    last = r.snapshots["pos"][-1][r.snapshots["kind"][-1] == FLUID]
    assert last[:, 0].max() <= 2.5


def test_cli_weir_writes_everything(tmp_path):
    out = subprocess.run([sys.executable, "-m", "mps", "weir", "--l0", "0.05", "--t-end", "1.2",
                          "--x-end", "7.0", "--animate", "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    s = json.loads((tmp_path / "summary.json").read_text())
    for key in ("peak_q_in", "peak_q_weir", "t_peak_in", "t_peak_weir", "peak_ratio", "raw",
                "params", "n_particles", "steps", "wall_seconds", "particle_steps_per_second"):
        assert key in s, key
    assert set(s["raw"]) >= {"peak_q_in", "peak_q_weir", "peak_ratio"}
    for f in ("hydrograph.png", "snapshots.png", "animation.gif", "result.npz"):
        assert (tmp_path / f).stat().st_size > 1000, f
    r = Result.load(tmp_path / "result.npz")
    assert r.extra["q_count"].shape == (2, 60)
    # volume closure: what crossed 4.0 m is what the crossing counts say, in m^2
    assert s["volume_crossed_m2"]["4.0"] == pytest.approx(
        r.extra["q_crossings"][0].sum() * 0.05 ** 2)


def test_class_scene_keeps_the_weir_hydrograph_of_the_full_scene():
    """The class scene (l0 = 0.04, computed only to x = 7.0 m, idle walls, adaptive dt
    under 0.002 s) against the full 10 m scene at the same l0, both 3 s: (a) the full
    scene with the same time-step rule, which isolates the domain cut and the idle walls;
    (b) the full scene at the paper's fixed dt = 0.001 s, which adds the time step.

    Tolerances come from the full scene's own chaotic spread, measured by perturbing
    nothing but the solver tolerance (cg_tol 1e-6 ... 1e-10, five runs): at fixed
    dt = 0.001 s its 6.02 m hydrograph moved by 6.4-7.2% RMS (of its peak), its peak by up
    to 16%, the volume over the weir in 3 s by up to 6%; with the adaptive step under
    0.002 s by 5.3-6.1%, 9% and 2%.  The bounds below are 1.5 times the larger spread
    (measured 2026-12-15: (a) 7.2%, 3.0%, 3.7%; (b) 8.6%, 0.0%, 3.9% for the full scene
    with the class step rule against the fixed step); a switch that changed the physics
    at the weir (say, a domain cut upstream of the nappe) fails them.
    """
    def compare(a, b):
        qa, qb = a.extra["q_count_smooth"][1], b.extra["q_count_smooth"][1]
        rms = float(np.sqrt(np.mean((qa - qb) ** 2)) / qb.max())
        peak = abs(qa.max() / qb.max() - 1)
        vol = abs(a.extra["q_crossings"][1].sum() / b.extra["q_crossings"][1].sum() - 1)
        return rms, peak, vol

    cls = run(class_scene(), 3.0, backend="numba")
    same_rule = run(weir_surge(l0=0.04, adaptive_dt=True, dt=0.002), 3.0, backend="numba")
    paper_dt = run(weir_surge(l0=0.04), 3.0, backend="numba")
    for label, (a, b) in (("class vs full, same step rule", (cls, same_rule)),
                          ("full, class step rule vs fixed 0.001 s", (same_rule, paper_dt)),
                          ("class vs full at fixed 0.001 s", (cls, paper_dt))):
        rms, peak, vol = compare(a, b)
        print(f"{label}: RMS {100 * rms:.1f}% of peak, peak {100 * peak:.1f}%, "
              f"volume {100 * vol:.1f}%")
        assert rms <= 0.11 and peak <= 0.24 and vol <= 0.09, label
    print(f"wall: class {cls.meta['wall_seconds']:.1f} s ({cls.meta['steps']} steps), full "
          f"{paper_dt.meta['wall_seconds']:.1f} s ({paper_dt.meta['steps']} steps)")
    assert cls.meta["steps"] < 0.6 * paper_dt.meta["steps"]
    solid_cls, solid_paper = (r.meta["n_particles"]["wall"] for r in (cls, paper_dt))
    assert solid_cls < solid_paper           # fewer wall particles: the channel ends at 7 m
