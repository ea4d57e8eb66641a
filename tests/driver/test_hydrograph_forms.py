"""The hydrograph's three forms on a hand-made particle stream with a known discharge
(issue 28, item 3): each form to 1e-12.

The stream: columns of fluid particles l0 apart in x, ``rows`` particles deep, moving
downstream at u = 1 m/s with dt = 1 ms and l0 = 0.02 m, so one column crosses the section
every 0.02 s (every window) and exactly one column lies within l0/2 of it at every record.
Column j has depth d_j particles: the discharge of window w is d_w l0 u (m^2/s).  The
references are that formula (raw forms) and its 0.1 s centred moving average computed
here by direct summation (smoothed form).
"""
import os
from types import SimpleNamespace

import numpy as np
import pytest

from mps.driver import loop_kernels
from mps.driver.hydrograph import FORMS, HydrographGauge, form_peaks
from mps.physics.kinds import FLUID

L0, U, DT, W = 0.02, 1.0, 0.001, 0.02
X = 1.0                   # the section
N_WIN = 40                # 0.8 s


def depths():
    """Particles per column: a triangle hydrograph 1 .. 12 .. 1 with a flat start."""
    d = np.concatenate([np.full(8, 2), np.arange(2, 13), np.arange(11, 0, -1),
                        np.full(N_WIN, 1)])
    return d


def stream(t, d):
    """Positions of the stream at time t: column j at x = X - (j + 0.5) l0 + 0.225 l0 + u t
    (the offset puts every crossing and every slab edge half-way between two records)."""
    pos = []
    for j, n in enumerate(d):
        x = X - (j + 0.5) * L0 + 0.225 * L0 + U * t
        for r in range(n):
            pos.append((x, (r + 0.5) * L0))
    return np.asarray(pos)


def gauge_run(d):
    g = HydrographGauge([X], L0, N_WIN * W, window=W)
    steps = int(round(N_WIN * W / DT))
    for k in range(steps + 1):
        t = k * DT
        pos = stream(t, d)
        n = len(pos)
        state = SimpleNamespace(pos=pos, vel=np.column_stack([np.full(n, U), np.zeros(n)]),
                                kind=np.full(n, FLUID, np.int8))
        g.record(t, state)
    return g.extra()


def expected(d):
    """Window w (from w W to (w + 1) W): the column that crosses is column w (its centre
    passes X at t = (w + 0.275) W).  The slab holds column j from (j - 0.225) W to
    (j + 0.775) W, so the records of window w (end of each 1 ms step) see column w 15
    times out of 20 and column w + 1 5 times."""
    q_count = np.array([d[w] * L0 * U for w in range(N_WIN)], dtype=float)
    q_vel = np.array([(0.75 * d[w] + 0.25 * d[w + 1]) * L0 * U
                      for w in range(N_WIN)], dtype=float)
    k = 5                                  # 0.1 s / 0.02 s
    lo, hi = k // 2, k - k // 2 - 1
    smooth = np.array([np.mean(q_count[max(0, w - lo):min(N_WIN, w + hi + 1)])
                       for w in range(N_WIN)])
    return q_count, q_vel, smooth


@pytest.fixture(params=["numba", "numpy"])
def path(request, monkeypatch):
    if request.param == "numpy":
        monkeypatch.setattr(loop_kernels, "AVAILABLE", False)
    elif not loop_kernels.AVAILABLE:
        msg = "numba is not installed: the compiled crossing count is not there"
        if os.environ.get("CI"):
            pytest.fail(msg + " (requirements.txt pins numba: CI must have it)")
        pytest.skip(msg)
    return request.param


def test_each_form_is_the_known_discharge_to_1e_12(path):
    d = depths()
    ex = gauge_run(d)
    q_count, q_vel, smooth = expected(d)
    np.testing.assert_allclose(ex["q_count"][0], q_count, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ex["q_velocity"][0], q_vel, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ex["q_count_smooth"][0], smooth, rtol=0, atol=1e-12)
    assert ex["q_crossings"][0].tolist() == d[:N_WIN].tolist()


def test_form_peaks_reads_each_form_and_labels_none_the_papers(path):
    d = depths()
    ex = gauge_run(d)
    # the same stream at a second section 1 m upstream is not needed: use one section
    # twice (inflow = outflow), so every ratio is exactly 1 and the peaks are known
    ex2 = dict(ex, q_sections=np.array([4.0, 6.02]),
               **{k: np.vstack([ex[k], ex[k]]) for k in
                  ("q_count", "q_velocity", "q_count_smooth")})
    q_count, q_vel, smooth = expected(d)
    f = form_peaks(ex2)
    assert set(f) == set(FORMS) == {"smoothed", "raw_count", "raw_velocity"}
    assert f["raw_count"]["peak_q_weir"] == pytest.approx(q_count.max(), abs=1e-12)
    assert f["raw_velocity"]["peak_q_weir"] == pytest.approx(q_vel.max(), abs=1e-12)
    assert f["smoothed"]["peak_q_weir"] == pytest.approx(smooth.max(), abs=1e-12)
    for form in f.values():
        assert form["peak_ratio"] == pytest.approx(1.0, abs=1e-12)
    for _, label, why in FORMS.values():
        assert "paper" not in label.lower()
    assert "smoothed" in FORMS["smoothed"][1] and "raw 0.02 s" in FORMS["raw_count"][1]
    assert "raw 0.02 s" in FORMS["raw_velocity"][1]
    # the default's reason is given
    assert "noisy" in FORMS["smoothed"][2]


def test_the_summary_block_names_every_form_with_its_label_and_reason(path):
    from mps.driver.hydrograph import forms_block
    ex = gauge_run(depths())
    assert forms_block(ex) == {}                  # one section: no ratio, no block
    ex2 = dict(ex, q_sections=np.array([4.0, 6.02]),
               **{k: np.vstack([ex[k], ex[k]]) for k in
                  ("q_count", "q_velocity", "q_count_smooth")})
    b = forms_block(ex2)
    assert b["form"] == "smoothed"
    for f, (_, label, why) in FORMS.items():
        assert b["forms"][f]["label"] == label and b["forms"][f]["why"] == why
        assert b["forms"][f]["peak_ratio"] == pytest.approx(1.0, abs=1e-12)
