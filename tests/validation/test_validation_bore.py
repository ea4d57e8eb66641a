"""The wet-bed dam break against Stoker (1957), textbook scheme, numba.

Scene: `mps.scenes.flume.wet_bed_dam_break`, h0 = 0.1 m at h0/l0 = 20 (l0 = 5 mm, so
h1 = 0.1 h0 is two particles deep, the thinnest the scene accepts), run to
t sqrt(g/h0) = 8.1 (0.82 s, about 4,100 steps of 0.2 ms, 3,900-5,300 particles).
Measured by `mps.validation.bore_measurement`: the front (depth (h1 + h2)/2) fitted over
t sqrt(g/h0) = 3..8, the bore height the mean depth 1 to 2.5 h0 behind it.

Tolerances: bore speed within 5% of Stoker's, bore height within 10%.  Why: Stoker's
solution is the shallow-water (hydrostatic, depth-averaged, frictionless) limit; a 2D
bore departs from it by its non-hydrostatic front: a breaking roller at h1/h0 = 0.1 (bore
Froude number S/sqrt(g h1) = 3.1) and undulations (Favre waves) at 0.45 (Froude number
1.4), and by the early stage after the gate opens, non-hydrostatic for about
2 sqrt(h0/g) (Cooker, J. Fluid Mech. 975, 2023), which is why the fit starts at 3.
Stansby, Chegini & Barnes (J. Fluid Mech. 374, 1998) measured exactly these two depth
ratios and compared the profiles with the shallow-water solution: the bore position
follows it once the initial jet has collapsed, while the depth behind the front carries
the roller or the undulations.  The numbers 5% and 10% are this project's reading of that,
not a published bound: 5% in speed is the few per cent a 2D front sits off the
shallow-water one plus this test's own reading error (the front is read to about a bin,
2 l0, over 0.45 m of travel: about 1%; `tests/validation/test_validation_measures.py` holds the
method to 0.5% on Stoker's own profile); 10% in height is the order of the roller and
undulation amplitude the window averages over.  A wrong gravity-wave speed (a pressure
off by a factor) moves the bore speed by tens of per cent.

Measured (2026-12-17, textbook scheme, depth = free-surface height): h1/h0 = 0.1: speed
-3.6%, height +2.8%; 0.45: speed -1.7%, height +5.9%.  With the depth read as the
particle count instead: 0.1: -4.5%, -4.8%; 0.45: -2.3%, +0.1%.  Resolution: at
h0/l0 = 10 (0.45) -6.9% / +3.4%, at 30 (0.1) -0.9% / +0.5% (10 snapshots, not 100 samples).
"""
import math

import pytest

from mps.driver.simulate import run
from mps.scenes.flume import wet_bed_dam_break
from mps.validation import (bore_measurement, stoker_wet_bed, BORE_SPEED_BOUND as SPEED_TOL,
                            BORE_HEIGHT_BOUND as HEIGHT_TOL)

H0, H0_OVER_L0, TAU_END = 0.1, 20, 8.1


@pytest.fixture(scope="module", params=[0.1, 0.45], ids=["h1/h0=0.1", "h1/h0=0.45"])
def bore(request):
    ratio = request.param
    scene = wet_bed_dam_break(h0=H0, h1=ratio * H0, l0=H0 / H0_OVER_L0)
    result = run(scene, TAU_END * math.sqrt(H0 / 9.81), backend="numba")
    m = bore_measurement(result)
    print(f"\nwet bed h1/h0 = {ratio}: bore speed {m['bore_speed']:.4f} m/s (Stoker "
          f"{m['bore_speed_stoker']:.4f}, {100 * m['bore_speed_error']:+.1f}%), height "
          f"{m['bore_height']:.4f} m (Stoker {m['bore_height_stoker']:.4f}, "
          f"{100 * m['bore_height_error']:+.1f}%), front fit RMS {1000 * m['front_fit_rms']:.1f}"
          f" mm, {result.meta['wall_seconds']:.0f} s wall")
    return ratio, result, m


def test_bore_run_is_clean(bore):
    ratio, result, m = bore
    assert result.ok
    assert result.series["n_ghost"][-1] == 0, "no water may leave the flume"
    assert m["n_samples"] >= 90
    # the front is a straight line in t over the window: within 2 l0 RMS
    assert m["front_fit_rms"] <= 2 * H0 / H0_OVER_L0
    assert m["bore_speed_stoker"] == pytest.approx(
        stoker_wet_bed(H0, ratio * H0)["bore_speed"])


def test_bore_speed_matches_stoker(bore):
    ratio, result, m = bore
    assert abs(m["bore_speed_error"]) <= SPEED_TOL


def test_bore_height_matches_stoker(bore):
    ratio, result, m = bore
    assert abs(m["bore_height_error"]) <= HEIGHT_TOL
