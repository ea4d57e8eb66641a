"""The analytic references of the validations, checked on their own (no simulation).

- Stoker's (1957) wet-bed dam break (`mps.validation.stoker_wet_bed`): the published
  h1/h0 = 0.1 -> h2/h0 = 0.396; the critical ratio h1/h0 = 0.138 at which the fan's tail
  stands at the gate and h2 = 4 h0/9 (Stoker; Chanson, The Hydraulics of Open Channel
  Flow, 2004, Sec. on dam break over a wet bed); the limits h1 -> h0 (a weak bore: h2 ->
  h0 - (h0 - h1)/2, S -> sqrt(g h0)) and h1 -> 0 (Ritter's dry-bed front 2 sqrt(g h0),
  approached slowly); and, independently of how the root was found, the Rankine-Hugoniot
  mass and momentum jumps and the rarefaction's Riemann invariant satisfied to 1e-10.
- the weir formulas: Rehbock's and the broad-crested values at one head by hand, the
  regime boundaries, and the transition interpolation continuous at both ends.
- the Martin & Moyce clock shift's sign: a simulated front that runs ahead of the
  experiment (reaches Z = 1.44 before T = 1.19) gets a positive shift.
"""
import math

import numpy as np
import pytest

from mps.validation import (stoker_wet_bed, stoker_depth, rehbock_q, broad_crested_q,
                            weir_formula_q, weir_regime, front_errors, martin_moyce_front,
                            BROAD_CD)
from mps.scenes import MM_A

G = 9.81


def test_stoker_published_value_h1_over_h0_0_1():
    s = stoker_wet_bed(1.0, 0.1, G)
    assert s["h2"] == pytest.approx(0.396, abs=5e-4)


@pytest.mark.parametrize("r", [1e-4, 0.01, 0.05, 0.1, 0.1383, 0.3, 0.45, 0.8, 0.999])
def test_stoker_satisfies_jump_conditions_and_riemann_invariant(r):
    h0 = 0.2
    s = stoker_wet_bed(h0, r * h0, G)
    h1, h2, u2, S = s["h1"], s["h2"], s["u2"], s["bore_speed"]
    assert h1 < h2 < h0
    # mass across the bore, in the frame of the ground: S (h2 - h1) = h2 u2 - 0
    assert S * (h2 - h1) - h2 * u2 == pytest.approx(0.0, abs=1e-10)
    # momentum: S (h2 u2 - 0) = (h2 u2^2 + g h2^2/2) - (g h1^2/2)
    assert S * h2 * u2 - (h2 * u2 ** 2 + 0.5 * G * (h2 ** 2 - h1 ** 2)) == \
        pytest.approx(0.0, abs=1e-10)
    # rarefaction: u + 2 sqrt(g h) carried from the still reservoir
    assert u2 + 2 * math.sqrt(G * h2) - 2 * math.sqrt(G * h0) == pytest.approx(0.0, abs=1e-10)
    # an admissible (Lax) bore: faster than the water behind it, slower than its waves
    assert u2 < S < u2 + math.sqrt(G * h2)


def test_stoker_critical_ratio_tail_at_gate():
    # the tail speed u2 - c2 changes sign at h1/h0 = 0.138 (the published ratio), where
    # h2 = 4/9 h0 and u2 = 2/3 sqrt(g h0) (critical flow at the gate)
    assert stoker_wet_bed(1.0, 0.1375, G)["tail_speed"] > 0
    assert stoker_wet_bed(1.0, 0.1390, G)["tail_speed"] < 0
    # where exactly: the bore that h2 = 4/9, u2 = 2/3 (g = h0 = 1) needs, from the mass
    # and momentum jumps alone: u2 = (h2 - h1) sqrt((h2 + h1) / (2 h1 h2))
    h2, u2 = 4 / 9, 2 / 3
    lo, hi = 0.05, 0.4
    for _ in range(100):
        h1 = 0.5 * (lo + hi)
        if (h2 - h1) * math.sqrt((h2 + h1) / (2 * h1 * h2)) > u2:
            lo = h1
        else:
            hi = h1
    s = stoker_wet_bed(1.0, h1, 1.0)
    assert s["h2"] == pytest.approx(4 / 9, abs=1e-9) and abs(s["tail_speed"]) < 1e-9
    assert h1 == pytest.approx(0.138, abs=5e-4)
    below = stoker_wet_bed(1.0, 0.1, G)
    assert below["tail_speed"] > 0 and below["h_gate"] == pytest.approx(4 / 9)
    above = stoker_wet_bed(1.0, 0.45, G)
    assert above["tail_speed"] < 0 and above["h_gate"] == above["h2"]


def test_stoker_limits():
    c0 = math.sqrt(G)
    weak = stoker_wet_bed(1.0, 1 - 1e-6, G)
    assert weak["h2"] == pytest.approx(1 - 0.5e-6, abs=1e-9)
    assert weak["bore_speed"] == pytest.approx(c0, rel=1e-5)
    # h1 -> 0: the bore height vanishes and the speed grows towards Ritter's 2 c0
    speeds = [stoker_wet_bed(1.0, r, G)["bore_speed"] / c0 for r in (1e-2, 1e-4, 1e-8, 1e-12)]
    assert all(a < b < 2 for a, b in zip(speeds, speeds[1:]))
    assert speeds[-1] > 1.8
    assert stoker_wet_bed(1.0, 1e-12, G)["h2"] < 1e-3


def test_stoker_scales_with_h0():
    a, b = stoker_wet_bed(1.0, 0.45, G), stoker_wet_bed(0.1, 0.045, G)
    assert b["h2"] == pytest.approx(0.1 * a["h2"], rel=1e-12)
    assert b["bore_speed"] == pytest.approx(math.sqrt(0.1) * a["bore_speed"], rel=1e-12)


def test_stoker_depth_profile_conserves_volume():
    h0, h1, t = 0.1, 0.01, 0.5
    x = np.linspace(-3.0, 3.0, 600001)
    h = stoker_depth(x, t, h0, h1, G)
    initial = np.where(x < 0, h0, h1)
    assert np.trapezoid(h - initial, x) == pytest.approx(0.0, abs=1e-6)
    s = stoker_wet_bed(h0, h1, G)
    assert stoker_depth([s["bore_speed"] * t - 1e-9], t, h0, h1)[0] == pytest.approx(s["h2"])


@pytest.mark.parametrize("h0, h1", [(0.1, 0.1), (0.1, 0.2), (0.1, 0.0), (0.1, -0.01),
                                    (0.1, float("nan"))])
def test_stoker_refuses_impossible_depths(h0, h1):
    with pytest.raises(ValueError, match="h1"):
        stoker_wet_bed(h0, h1)


def test_weir_formulas_by_hand():
    H, P = 0.1, 0.2
    # Rehbock: (0.611 + 0.08 * 0.5) * 2/3 * sqrt(19.62) * 0.1^1.5
    assert float(rehbock_q(H, P)) == pytest.approx(0.651 * 2 / 3 * 4.42945 * 0.0316228,
                                                   rel=1e-5)
    # broad-crested, ideal: 0.385 sqrt(2g) H^1.5 (= (2/3)^1.5 sqrt(g) H^1.5)
    assert float(broad_crested_q(H, cd=1.0)) == pytest.approx(0.3849 * 4.42945 * 0.0316228,
                                                              rel=1e-3)
    assert float(broad_crested_q(H)) == pytest.approx(BROAD_CD * float(broad_crested_q(H, cd=1)))
    assert list(weir_regime([0.01, 0.04, 0.1, 0.15, 0.3], 0.1)) == \
        ["broad", "broad", "transition", "sharp", "sharp"]


def test_weir_transition_joins_both_formulas():
    L, P = 0.1, 0.2
    q, reg = weir_formula_q(np.array([0.04, 0.15]), L, P)
    assert q[0] == pytest.approx(float(broad_crested_q(0.04)), rel=1e-12)
    assert q[1] == pytest.approx(float(rehbock_q(0.15, P)), rel=1e-12)
    H = np.linspace(0.04, 0.15, 201)
    q, reg = weir_formula_q(H, L, P)
    k = q / H ** 1.5
    assert np.all(np.diff(k) > 0) and set(reg[1:-1]) == {"transition"}


def test_clock_shift_is_positive_when_the_simulation_runs_ahead():
    # a synthetic front that follows Table 2 but 0.1 earlier in T (ahead of the experiment)
    T_exp, Z_exp = martin_moyce_front()
    scale = math.sqrt(2 * G / MM_A)
    for lead in (0.1, -0.1):
        T_sim = np.linspace(0.0, 3.5, 701)
        Z_sim = np.interp(T_sim + lead, np.concatenate([[0.0], T_exp]),
                          np.concatenate([[1.0], Z_exp]))
        e = front_errors(T_sim / scale, Z_sim * MM_A, a=MM_A, g=G)
        assert e["time_shift_T"] == pytest.approx(lead, abs=1e-3)
        assert e["time_shift_s"] == pytest.approx(lead / scale, rel=1e-2)
        assert e["rms_aligned"] < 1e-3      # the shift undoes the lead exactly
