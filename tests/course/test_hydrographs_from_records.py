"""Lesson 08b's hydrographs are read back from the convergence ladder's member records
(`mps.driver.hydrograph.arrays_from_raw`, `mps.course.hydrographs`), not rerun.

References: the gauge's own arrays on the hand-made stream of test_hydrograph_forms (a
known discharge), compacted as a member record keeps them, must come back to 1e-12 (the
count forms exactly: whole crossings; the velocity form to the record's 1e-9 rounding);
every committed ladder record's series must give back the smoothed peaks that member
stored when it ran (to 1e-12), and results/hydrographs.json must be what the records give
today (the file is current).
"""
import json
from pathlib import Path

import numpy as np
import pytest

from mps.course import hydrographs
from mps.driver.hydrograph import arrays_from_raw, form_peaks
from mps.ensemble.records import scene_options
from mps.scenes.weir import SECTIONS
from tests.driver.test_hydrograph_forms import L0, N_WIN, depths, gauge_run

ROOT = Path(__file__).resolve().parents[2]
MEMBERS = ROOT / "results" / "ladder" / "members"


def test_the_stream_comes_back_from_what_a_record_keeps():
    ex = gauge_run(depths())
    raw = dict(window=float(ex["q_window"]), sections=[float(v) for v in ex["q_sections"]],
               crossings=np.asarray(ex["q_crossings"]).astype(int).tolist(),
               velocity=[[round(float(v), 9) for v in row] for row in ex["q_velocity"]])
    back = arrays_from_raw(raw, L0)
    for key in ("q_t", "q_count", "q_count_smooth", "q_crossings"):
        np.testing.assert_allclose(back[key], ex[key], rtol=0, atol=1e-12, err_msg=key)
    for key in ("q_velocity", "q_velocity_smooth"):
        np.testing.assert_allclose(back[key], ex[key], rtol=0, atol=1e-9, err_msg=key)
    assert back["q_count"].shape == (1, N_WIN)


def test_a_raw_block_of_mismatched_shapes_is_refused():
    raw = dict(window=0.02, sections=[4.0, 6.02], crossings=[[0, 1, 2]], velocity=[[0.0]])
    with pytest.raises(ValueError, match="raw: crossings and velocity"):
        arrays_from_raw(raw, 0.02)


def test_every_ladder_record_gives_back_its_stored_smoothed_peaks():
    files = sorted(MEMBERS.glob("*.json"))
    assert files
    for f in files:
        d = json.loads(f.read_text())
        rec = d["record"]
        ex = arrays_from_raw(rec["raw"], scene_options(d["spec"])["l0"], gauged=SECTIONS)
        got = form_peaks(ex)
        for form in ("smoothed", "raw_count"):
            for k, v in rec["forms"][form].items():
                assert got[form][k] == pytest.approx(v, rel=1e-12, abs=1e-12), (f.name, form, k)
        for k, v in rec["forms"]["raw_velocity"].items():    # stored rounded to 1e-9
            assert got["raw_velocity"][k] == pytest.approx(v, rel=1e-7), (f.name, k)


def test_a_record_whose_series_do_not_match_its_peaks_is_refused(tmp_path):
    src = sorted(MEMBERS.glob("l0=0.04_pond_*.json"))[0]
    d = json.loads(src.read_text())
    row = d["record"]["raw"]["crossings"][-2]            # the crest section's crossings
    k = int(np.argmax(row))
    row[k] += 3                                           # three particles more at its peak
    (tmp_path / src.name).write_text(json.dumps(d))
    with pytest.raises(ValueError, match="other smoothed peaks than it stored"):
        hydrographs.build(tmp_path, l0s=(0.04,), members=1)


def test_the_shipped_file_is_what_the_records_give():
    shipped = json.loads((ROOT / "results" / "hydrographs.json").read_text())
    fresh = hydrographs.build(MEMBERS, tuple(shipped["l0s"]), shipped["members"])
    assert fresh["runs"] == shipped["runs"]
    assert {r["l0"] for r in shipped["runs"]} == set(shipped["l0s"])


def test_a_missing_member_names_the_l0s_there_are(tmp_path):
    with pytest.raises(ValueError, match="l0=0.003: no pond member 0"):
        hydrographs.build(MEMBERS, l0s=(0.003,), members=1)
