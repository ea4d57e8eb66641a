"""Physics validation against independent references.

- still tank (l0 = 0.025 m, 0.5 m deep, 2 s): the time-mean pressure at a probe near the
  bottom over the last second is within 3% of the hydrostatic rho g (H - y).  Why 3%: the
  textbook scheme's pressure is noisy (its temporal spread is tens of percent, reported,
  not asserted), but its time mean must balance gravity; 3% is the issue's bound, about
  the size of a half-particle error in where P = 0 sits (l0/2 over 0.48 m of water is
  2.6%); a wrong factor in Eq. (3), (6) or (8) gives tens of percent.  The probe averages
  the bottom two rows at mid-width; the reference is taken at their mean height.  No
  particle may leave the tank.
- Martin & Moyce (1952) dam break at a/l0 = 20: after the experimenters' own clock alignment
  (Z = 1.44 at T = 1.19), RMS relative front error <= 6% (the issue's bound; the data's own
  run-to-run scatter is 2.6-4.5%, so no pass criterion can be much tighter).
"""
import numpy as np
import pytest

from mps.scenes import hydrostatic_tank, dam_break, MM_A
from mps.driver.simulate import run
from mps.validation import (hydrostatic_errors, front_errors, martin_moyce_front,
                            TANK_MEAN_BOUND, MM_RMS_BOUND)


@pytest.fixture(scope="module")
def tank_result():
    return run(hydrostatic_tank(l0=0.025, height=0.5), 2.0, backend="numba")


def test_still_tank_mean_pressure_is_hydrostatic(tank_result):
    e = hydrostatic_errors(tank_result, t_from=1.0)
    print(f"still tank: mean error {100 * e['error_mean']:+.2f}%, temporal spread "
          f"{100 * e['error_std']:.1f}% of rho g (H - y) = {e['reference_pa']:.0f} Pa")
    assert abs(e["error_mean"]) <= TANK_MEAN_BOUND


def test_still_tank_keeps_its_water(tank_result):
    assert tank_result.series["n_ghost"][-1] == 0
    assert tank_result.series["n_fluid"][-1] == tank_result.meta["n_particles"]["fluid"]
    pos = tank_result.snapshots["pos"][-1][tank_result.snapshots["kind"][-1] == 0]
    w = tank_result.meta["info"]["tank_width"]
    assert pos[:, 0].min() > 0 and pos[:, 0].max() < w and pos[:, 1].min() > 0


def test_martin_moyce_front_after_alignment():
    scene = dam_break("martin-moyce", l0=MM_A / 20)
    r = run(scene, 0.2, backend="numba")
    e = front_errors(r.series["t"], r.series["front"], a=MM_A)
    print(f"Martin & Moyce a/l0=20: aligned RMS {100 * e['rms_aligned']:.1f}%, raw "
          f"{100 * e['rms_raw']:.1f}%, shift dT = {e['time_shift_T']:+.3f}")
    assert e["n_points"] >= 12, "most of Table 2 must be compared"
    assert e["rms_aligned"] <= MM_RMS_BOUND
    assert np.isfinite(e["rms_raw"])


def test_reference_data_is_read_as_published():
    T, Z = martin_moyce_front()
    assert len(T) == 15 and T[2] == pytest.approx(1.19) and Z[2] == pytest.approx(1.44)
