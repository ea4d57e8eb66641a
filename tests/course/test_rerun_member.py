"""mps.course.rerun: a shipped results file checked by rerunning one of its members."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from mps.course import rerun

ROOT = Path(__file__).resolve().parents[2]


def test_differences_names_the_peaks_that_moved():
    a = {"peak_q_in": 0.4, "peak_q_weir": 0.5, "t_peak_in": 1.3, "t_peak_weir": 1.7,
         "peak_ratio": 1.25}
    assert rerun.differences(a, dict(a)) == {}
    assert rerun.differences(a, dict(a, peak_ratio=1.25 * (1 + 1e-12))) == {}
    assert rerun.differences(a, dict(a, peak_q_weir=0.52)) == {"peak_q_weir": (0.5, 0.52)}
    assert rerun.differences(a, dict(a, peak_ratio=None)) == {"peak_ratio": (1.25, None)}


def test_an_unknown_l0_is_refused():
    conv = json.loads((ROOT / "results" / "convergence.json").read_text())
    with pytest.raises(ValueError, match="l0=0.05: the sweep has rows at l0 = 0.04"):
        rerun.convergence_member(conv, 0.05)


def test_a_pond_slope_member_reruns_bit_for_bit():
    """The shipped pond/slope ensembles are what this engine computes: member 1 at 10° with
    the pond, rerun, has the stored peaks (and a stored value changed by one part in 1e6
    would be caught)."""
    ens = json.loads((ROOT / "results" / "pond-slope.json").read_text())
    stored, fresh = rerun.pond_slope_member(ens, 10.0, True, index=1)
    assert fresh["status"] == "ok"
    assert rerun.differences(stored, fresh) == {}
    bent = dict(stored, peak_q_weir=stored["peak_q_weir"] * (1 + 1e-6))
    assert set(rerun.differences(bent, fresh)) == {"peak_q_weir"}


def test_a_scheme_table_member_reruns_to_a_stored_ratio():
    schemes = json.loads((ROOT / "results" / "schemes.json").read_text())
    stored, fresh = rerun.schemes_member(schemes, "textbook", 0.04, index=1)
    assert fresh["status"] == "ok"
    assert any(abs(fresh["peak_ratio"] - v) < 1e-9 for v in stored.values())
