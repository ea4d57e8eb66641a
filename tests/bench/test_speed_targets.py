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
