"""The weir scene is the paper's at every l0 of the convergence ladder (issue 28, item 1).

One cell test cuts water and walls from the lattice (`mps.scenes.base.in_cell_region`), so
every edge of the scene as built lies within l0/2 of the paper's: the weir's crest, the
block's outline, the pond's horizontal surface.  The references are the paper's own
numbers (Section 3): a 0.2 m weir at 6.0 m, the L-shaped block 0.5 m x 0.4 m + 1.5 m x
0.2 m (area 0.5 m^2 per metre of width), the pond filled to the crest on a 10 degree bed
(a triangle of area h^2 / (2 tan 10 deg) = 0.11343 m^2).
"""
import math

import numpy as np
import pytest

from mps.physics.kinds import DUMMY, WALL
from mps.scenes.weir import weir_surge

LADDER = (0.04, 0.025, 0.02, 0.0125, 0.01, 0.00625)
H, XW, THETA = 0.2, 6.0, math.radians(10.0)
BLOCK = ((0.5, 0.4), (1.5, 0.2))
POND_AREA = 0.5 * H * H / math.tan(THETA)


def _block_area_bound(l0):
    """|built - exact| block area allowed: each edge of the block within l0/2, so the area
    misses at most l0/2 x the length of every edge that does not lie on the lattice."""
    off = 0.0
    x = 0.0
    for a, b in BLOCK:
        x += a
        on = abs(x / l0 - round(x / l0)) < 1e-9
        off += 0.0 if on else b           # a vertical edge off the lattice
        off += 0.0 if abs(b / l0 - round(b / l0)) < 1e-9 else a
    return 0.5 * l0 * off + 1e-12


@pytest.fixture(scope="module", params=LADDER)
def scene(request):
    return weir_surge(l0=request.param)


def test_the_weir_crest_is_the_papers_within_half_a_particle(scene):
    l0 = scene.l0
    g = scene.info["geometry"]
    solid = (scene.kind == WALL) | (scene.kind == DUMMY)
    x, y = scene.pos[:, 0], scene.pos[:, 1]
    weir = solid & (x > XW) & (x < XW + scene.info["weir_thickness"]) & (y > 0)
    crest = float(y[weir].max()) + 0.5 * l0          # the top of the highest particle
    assert abs(crest - H) <= 0.5 * l0 + 1e-12
    assert g["weir_height_effective"] == pytest.approx(crest, abs=1e-12)
    assert scene.info["weir_height_effective"] == pytest.approx(crest, abs=1e-12)


def test_the_pond_surface_is_the_crest_and_its_water_the_papers(scene):
    """The pond's top particles: level with the crest at the weir, every column's top within
    l0/2 of the horizontal surface over its centre; its area within the columns' share."""
    l0 = scene.l0
    g = scene.info["geometry"]
    pond = scene.group == 2
    x, y = scene.pos[pond, 0], scene.pos[pond, 1]
    cols = np.round(x / l0 - 0.5).astype(int)
    for c in np.unique(cols):
        xc = (c + 0.5) * l0
        top = y[cols == c].max() + 0.5 * l0
        surface = H - (XW - xc) * math.tan(THETA)
        assert abs(top - surface) <= 0.5 * l0 + 1e-12, (xc, top, surface)
    assert g["pond_level_effective"] == pytest.approx(g["weir_height_effective"], abs=1e-12)
    area = pond.sum() * l0 * l0
    assert g["pond_area_built"] == pytest.approx(area, abs=1e-12)
    assert g["pond_area"] == pytest.approx(POND_AREA, rel=1e-12)
    # each column's top within l0/2 of the surface: the area within l0/2 x the pond's length
    assert abs(area - POND_AREA) <= 0.5 * l0 * (H / math.tan(THETA)) + l0 * l0


def test_the_block_is_the_papers_within_half_a_particle(scene):
    l0 = scene.l0
    g = scene.info["geometry"]
    blk = scene.pos[scene.group == 1]
    area = len(blk) * l0 * l0
    assert g["block_area"] == pytest.approx(0.5, abs=1e-12)
    assert abs(area - 0.5) <= _block_area_bound(l0)
    parts = g["block_parts_built"]
    assert len(parts) == 2
    x = 0.0
    for built, (a, b) in zip(parts, BLOCK):
        assert abs(built["x_from"] - x) <= 0.5 * l0 + 1e-12
        assert abs(built["x_to"] - (x + a)) <= 0.5 * l0 + 1e-12
        assert abs(built["height"] - b) <= 0.5 * l0 + 1e-12
        x += a


def test_water_and_walls_share_the_lattice_and_never_overlap(scene):
    l0 = scene.l0
    k = scene.pos / l0 - 0.5
    assert np.allclose(k, np.round(k), atol=1e-6)
    keys = {tuple(v) for v in np.round(k).astype(int)}
    assert len(keys) == scene.n


@pytest.mark.parametrize("l0", [0.03, 0.015])
def test_between_the_rungs_water_and_weir_still_agree(l0):
    """Where l0 does not divide 0.2 m the weir and the pond move together (the old cut made
    the weir 0.21 m high and the pond 0.18 m at l0 = 0.03)."""
    g = weir_surge(l0=l0).info["geometry"]
    assert abs(g["weir_height_effective"] - H) <= 0.5 * l0 + 1e-12
    assert g["pond_level_effective"] == pytest.approx(g["weir_height_effective"], abs=1e-12)


def test_an_l0_that_cannot_resolve_the_weir_is_refused_naming_l0_and_the_feature():
    with pytest.raises(ValueError, match=r"l0=0\.15 m does not resolve the weir's height"):
        weir_surge(l0=0.15)
    with pytest.raises(ValueError, match=r"l0=0\.1 m does not resolve block part 1's length"):
        weir_surge(l0=0.1, block=((0.12, 0.4), (1.5, 0.2)))


def test_a_lower_pond_level_is_built_and_checked():
    l0 = 0.02
    g = weir_surge(l0=l0, pond_level=H - l0).info["geometry"]
    assert g["pond_level_effective"] == pytest.approx(H - l0, abs=1e-12)
    with pytest.raises(ValueError, match="pond_level"):
        weir_surge(l0=l0, pond_level=0.3)
