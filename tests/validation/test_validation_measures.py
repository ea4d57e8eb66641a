"""The measuring functions of the two validations, on synthetic runs with a known answer.

`mps.validation.bore_measurement` is fed Stoker's own depth profile, binned as the depth
gauge bins it (volume per bin), and must give back Stoker's bore speed and height: to
0.5% in speed (the front is read from 2 l0 bins, a line fitted through 100 samples) and
1% in height.  `mps.validation.rating_measurement` is fed a reservoir draining exactly
along the weir formula and must report an RMS error below 1% (what differs is only the 0.1 s smoothing of H and of
q, one-sided at the run's end: 0.3% here, against the 10-25% the test of the simulation
allows), and the regimes it passed through.
"""
import math

import numpy as np
import pytest

from mps.output.result import Result
from mps.validation import (bore_measurement, stoker_depth, stoker_wet_bed,
                            rating_measurement, weir_formula_q)

G = 9.81


def _fake_bore_run(h0, h1, l0, tau_end=8.1):
    tau = math.sqrt(h0 / G)
    edges = np.arange(-5 * h0, 10 * h0 + l0, 2 * l0)
    xc = 0.5 * (edges[1:] + edges[:-1])
    fine = np.linspace(0, 1, 41)[:, None]
    t = np.arange(0.0, tau_end * tau, 0.05 * tau)
    depth = []
    for tk in t:
        # the mean of Stoker's depth over each bin (as the count form sees it)
        xs = edges[:-1] + (edges[1:] - edges[:-1]) * fine
        depth.append(stoker_depth(xs, tk, h0, h1, G).mean(axis=0))
    return Result(meta=dict(info=dict(h0=h0, h1=h1), params=dict(g=G, l0=l0)),
                  extra=dict(depth_t=t, depth_x=xc, depth=np.array(depth),
                             depth_surface=np.array(depth)))


@pytest.mark.parametrize("ratio", [0.1, 0.45])
def test_bore_measurement_recovers_stoker(ratio):
    h0 = 0.1
    m = bore_measurement(_fake_bore_run(h0, ratio * h0, h0 / 20))
    assert m["n_samples"] >= 90
    assert abs(m["bore_speed_error"]) < 0.005
    assert abs(m["bore_height_error"]) < 0.01
    assert m["bore_speed_stoker"] == pytest.approx(stoker_wet_bed(h0, ratio * h0)["bore_speed"])


def test_bore_measurement_refuses_a_short_run():
    r = _fake_bore_run(0.1, 0.01, 0.005, tau_end=2.0)
    with pytest.raises(ValueError, match="t_end"):
        bore_measurement(r)
    with pytest.raises(ValueError, match="measure"):
        bore_measurement(_fake_bore_run(0.1, 0.01, 0.005), measure="volume")


def _fake_rating_run(H0=0.08, L=0.1, P=0.2, R=0.8, l0=0.01, t_end=2.0):
    # dH/dt = -q(H)/R, integrated finely; then sampled as the gauges sample
    dt = 1e-3
    ts = np.arange(0.0, t_end + dt, dt)
    H = np.empty_like(ts)
    H[0] = H0
    for k in range(1, len(ts)):
        q, _ = weir_formula_q(H[k - 1], L, P, G)
        H[k] = H[k - 1] - dt * float(q) / R
    q_f, _ = weir_formula_q(H, L, P, G)
    win = 0.02
    tq = (np.arange(int(round(t_end / win))) + 0.5) * win
    q_w = np.array([q_f[(ts >= a - win / 2) & (ts < a + win / 2)].mean() for a in tq])
    from mps.driver.hydrograph import moving_average
    td = np.arange(0.0, t_end, 0.01)
    xs = np.arange(-R, 0.0, 2 * l0) + l0
    depth = np.repeat((np.interp(td, ts, H) + P)[:, None], len(xs), axis=1)
    info = dict(weir_thickness=L, weir_height=P, head=H0, station_x=-5 * H0)
    return Result(meta=dict(info=info, params=dict(g=G, l0=l0), t_reached=t_end),
                  extra=dict(q_t=tq, q_count_smooth=moving_average(q_w, 5),
                             depth_t=td, depth_x=xs, depth=depth,
                             depth_surface=depth))


def test_rating_measurement_of_an_exact_drain():
    m = rating_measurement(_fake_rating_run())
    assert m["rating_rms_error"] < 0.01
    assert m["n_quasi_steady"] > 50
    assert set(m["regimes"]) <= {"transition", "broad"}
    t, H, q, qf, reg = m["rating"][10]
    assert reg in ("broad", "transition", "sharp") and q > 0 and H > 0


def test_column_surface_stops_at_a_gap_and_ignores_spray():
    from mps.driver.gauges import column_surface
    l0 = 0.01
    # bin 0: two columns, 3 and 1 particles deep; bin 1: a column 5 deep and a drop 0.2 m
    # up (above a gap > 2 l0); bin 2: empty
    x = np.array([0.005, 0.005, 0.005, 0.015, 0.025, 0.025, 0.025, 0.025, 0.025, 0.025])
    y = np.array([0.005, 0.015, 0.025, 0.005, 0.005, 0.015, 0.025, 0.035, 0.045, 0.2])
    s = column_surface(x, y, np.array([0.0, 0.02, 0.04, 0.06]), l0)
    assert s == pytest.approx([0.03, 0.05, 0.0])
