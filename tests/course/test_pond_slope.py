"""mps.course.pond_slope: the data of lesson 08's slope widget (no simulation runs here).

`entry` keeps, of a `run_pair` result, each case's statistics, members and the band (mean,
min, max over the finished members) of the smoothed hydrographs: checked against numpy on
made-up members.  The shipped file has the slopes and members the lesson reads.
"""
from __future__ import annotations

import numpy as np
import pytest

from mps.course import pond_slope
from mps.ensemble import ensemble_stats


def _member(index, q_in, q_weir, status="ok"):
    t = [0.1 * k for k in range(5)]
    return dict(index=index, seed=0, status=status, message="", peak_q_in=max(q_in),
                peak_q_weir=max(q_weir), t_peak_in=0.2, t_peak_weir=0.3,
                peak_ratio=max(q_weir) / max(q_in),
                hydrograph=dict(t=t, sections=[4.0, 6.02], q=[q_in, q_weir]))


def test_entry_bands_are_the_members_range_and_mean():
    rng = np.random.default_rng(0)
    pair = {}
    for tag in ("pond", "no_pond"):
        recs = [_member(i, list(rng.uniform(0.1, 0.5, 5)), list(rng.uniform(0.1, 0.6, 5)))
                for i in range(3)]
        recs.append(_member(3, [9.0] * 5, [9.0] * 5, status="unstable"))   # left out
        pair[tag] = dict(ensemble_stats(recs, seed=0, jitter=1e-6), records=recs)
    pair["pond_effect"] = {"difference": {"value": 0.1, "lo90": 0.05, "hi90": 0.15}}
    e = pond_slope.entry(pair)
    for tag in ("pond", "no_pond"):
        q = np.array([r["hydrograph"]["q"][1] for r in pair[tag]["records"][:3]])
        band = e[tag]["band"]["weir"]
        np.testing.assert_allclose(band["mean"], q.mean(axis=0), atol=1e-5)   # rounded to 5
        np.testing.assert_allclose(band["min"], q.min(axis=0), atol=1e-5)
        np.testing.assert_allclose(band["max"], q.max(axis=0), atol=1e-5)
        assert e[tag]["finished"] == 3 and len(e[tag]["members"]) == 4
        assert "records" not in e[tag]


def test_shipped_file_has_what_lesson_08_reads():
    data = pond_slope.load()
    assert sorted(float(s) for s in data["slopes"]) == [6.0, 8.0, 10.0, 12.0, 14.0]
    for e in data["slopes"].values():
        for tag in ("pond", "no_pond"):
            assert e[tag]["finished"] == data["count"] == len(e[tag]["members"])
            assert len(e[tag]["band"]["t"]) == len(e[tag]["band"]["weir"]["mean"])
    assert data["provenance"]["engine_hash"]


def test_bad_slope_is_refused_with_exit_2(capsys):
    with pytest.raises(SystemExit) as err:
        pond_slope.main(["--slopes", "45"])
    assert err.value.code == 2 and "--slopes" in capsys.readouterr().err
