"""Issue 26's targets as `benchmarks.speed26` renders them: the factor still to gain is
today's best row over the target (CPU ms per step for the paper scene, wall seconds for the
K = 4 click), computed from the rows, never typed.  No time is asserted of the machine."""
from __future__ import annotations

import pytest

from benchmarks import speed26


def _sec(cpu_ms, click_s):
    return dict(frozen_commit="ead98e7", lever_peaks=[], steps=[dict(
        variant="paper today", case="paper", l0=0.02, n_particles=3721, steps=3000, runs=2,
        ms_per_step=9.0, cpu_ms_per_step=cpu_ms, cg_per_step=10.9, peak_ratio=0.95,
        load_1min=[2.0, 3.0])],
        clicks=[dict(variant="click today", wall_s=click_s, peak_ratio=1.0,
                     peak_ratio_sd=0.1, peak_q_weir=0.4, peak_q_weir_sd=0.02,
                     load_1min=[2.0, 3.0])])


def test_missed_targets_say_by_how_much():
    sec = _sec(4.0, 150.0)
    got = {w.split(",")[0]: f for w, _, _, f in speed26.targets(sec)}
    assert got["paper scene l0 = 0.02 m"] == pytest.approx(4.0 / 1.6)
    assert got["K = 4 class click at l0 = 0.02 m"] == pytest.approx(15.0)
    md = speed26.table(sec)
    assert "missed by 2.50x" in md and "missed by 15.00x" in md


def test_a_met_target_says_met():
    md = speed26.table(_sec(1.5, 9.0))
    assert md.count(": met") == 2 and "missed" not in md


def test_no_rows_no_targets():
    assert speed26.targets(dict(steps=[], clicks=[])) == []


def test_the_threads_target_is_the_ratio_to_the_serial_runs():
    """2 threads against the serial paper runs: the best runs' ratio against 1.6, and each
    round's pair (the same round's serial run over the threaded one) beside it."""
    run = lambda r, ms: dict(status="ok", ms_per_step=ms, cpu_ms_per_step=ms, cg_per_step=10.0,
                             n_particles=3721, steps=3000, round=r, load_1min=[1.0, 1.0])
    data = dict(runs={"paper today": [run(0, 4.0), run(1, 5.0)],
                      "paper 2 threads": [run(0, 3.2), run(1, 2.5)]})
    sec = speed26.rows(data)
    thr = next(r for r in sec["steps"] if r["variant"] == "paper 2 threads")
    assert thr["x_serial"] == pytest.approx(4.0 / 2.5)
    assert thr["x_serial_rounds"] == pytest.approx([4.0 / 3.2, 5.0 / 2.5])
    (t,) = [t for t in speed26.targets(dict(sec, clicks=[])) if t[0].startswith("2 threads")]
    assert t[1] == pytest.approx(1.6) and t[3] == pytest.approx(1.0)
    md = speed26.table(dict(sec, clicks=[]))
    assert "2 threads on the paper scene" in md and "median 1.62x, 1.25-2.00x" in md
