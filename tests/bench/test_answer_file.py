"""results/answer.json (issue 28, item 6): its schema, its statistics against independent
references (Student's t table, a hand-computed interval, a fit of noise-free data from a
known law), the fit's refusals, and the README block rendered from it."""
import json
from pathlib import Path

import numpy as np
import pytest

from benchmarks import answer as A

ROOT = Path(__file__).resolve().parents[2]
SCHEMA_TOP = {"paper", "form", "rows", "class_l0", "finest_l0", "extrapolated",
              "single_run_raw_ge_1_25", "second_method", "source", "created_utc"}
SCHEMA_ROW = {"l0", "K_pond", "K_no_pond", "ratio_mean", "ratio_sd", "ratio_lo", "ratio_hi",
              "no_pond_ratio_mean", "no_pond_ratio_sd", "pond_effect_mean", "pond_effect_lo",
              "pond_effect_hi", "forms", "wall_seconds_per_member"}


@pytest.mark.parametrize("q, df, table", [(0.95, 1, 6.3138), (0.95, 3, 2.3534),
                                          (0.95, 7, 1.8946), (0.975, 30, 2.0423)])
def test_t_quantile_matches_the_printed_table(q, df, table):
    assert A.t_quantile(q, df) == pytest.approx(table, abs=6e-5)


def _member(l0, pond, i, ratio, weir, raw=None, vel=None, wall=10.0):
    forms = {"smoothed": dict(peak_ratio=ratio, peak_q_weir=weir, peak_q_in=weir / ratio),
             "raw_count": dict(peak_ratio=raw if raw is not None else ratio),
             "raw_velocity": dict(peak_ratio=vel if vel is not None else ratio)}
    spec = dict(scene_kwargs=dict(l0=l0, pond=pond))
    return spec, dict(status="ok", forms=forms, wall_seconds=wall, index=i), "c0ffee" * 7


def test_a_row_is_the_members_mean_sd_and_t_interval():
    pond = [1.0, 1.1, 1.2, 0.9]
    members = [_member(0.02, True, i, r, 0.5 + 0.01 * i, raw=r + 0.3 * (i == 0))
               for i, r in enumerate(pond)]
    members += [_member(0.02, False, i, 0.8, 0.4) for i in range(3)]
    (row,) = A.rows_from_members(members)
    assert set(row) == SCHEMA_ROW
    m, sd = np.mean(pond), np.std(pond, ddof=1)
    h = 2.3534 * sd / 2.0                      # t(0.95, 3) from the table, sqrt(4) = 2
    assert row["ratio_mean"] == pytest.approx(m, abs=1e-12)
    assert row["ratio_sd"] == pytest.approx(sd, abs=1e-12)
    assert row["ratio_lo"] == pytest.approx(m - h, abs=1e-4)
    assert row["ratio_hi"] == pytest.approx(m + h, abs=1e-4)
    assert (row["K_pond"], row["K_no_pond"]) == (4, 3)
    assert row["pond_effect_mean"] == pytest.approx(np.mean([0.5, 0.51, 0.52, 0.53]) - 0.4,
                                                    abs=1e-12)
    assert row["pond_effect_lo"] <= row["pond_effect_mean"] <= row["pond_effect_hi"]
    assert row["forms"]["raw_count"]["ratio_mean"] == pytest.approx(m + 0.3 / 4, abs=1e-12)
    p = A.single_run_probability(members, l0=0.02)
    assert p == dict(probability=0.25, l0=0.02, members=4)     # only 1.0 + 0.3 >= 1.25


def test_the_fit_recovers_a_known_law_from_noise_free_means():
    l0s = [0.04, 0.025, 0.02, 0.0125, 0.01]
    law = [0.9 + 2.0 * h ** 1.5 for h in l0s]
    r_inf, c, p, chi2 = A.fit(l0s, law, [0.01] * 5)
    assert r_inf == pytest.approx(0.9, abs=1e-9)
    assert p == pytest.approx(1.5, abs=1e-9) and c == pytest.approx(2.0, abs=1e-6)


def test_extrapolation_brackets_the_law_and_refuses_what_the_data_cannot_carry():
    rng = np.random.default_rng(3)
    l0s = [0.04, 0.025, 0.02, 0.0125]
    samples = {h: list(0.9 + 40.0 * h ** 2 + 0.002 * rng.standard_normal(8)) for h in l0s}
    e = A.extrapolate(samples, resamples=200)
    assert e["ratio"] is not None, e["reason"]
    assert e["lo"] <= 0.9 + 0.01 and e["hi"] >= 0.9 - 0.01
    few = A.extrapolate({0.04: [1.0, 1.1], 0.02: [0.9, 1.0]})
    assert few["ratio"] is None and "needs four" in few["reason"]
    three = A.extrapolate({0.04: [1.2, 1.3], 0.02: [1.0, 1.1], 0.01: [0.8, 0.9]})
    assert three["ratio"] is None and "needs four" in three["reason"]
    zigzag = A.extrapolate({0.05: [1.5, 1.6], 0.04: [1.2, 1.3], 0.02: [0.9, 1.0],
                            0.01: [1.1, 1.2]})
    assert zigzag["ratio"] is None and "not monotone" in zigzag["reason"]
    flat = A.extrapolate({0.05: [1.5, 1.6], 0.04: [1.2, 1.3], 0.02: [1.0, 1.1],
                          0.01: [0.99, 1.09]})
    assert flat["ratio"] is None and "no trend" in flat["reason"]
    # a law the means do not follow within their (tiny) errors: refused by its chi-square
    bent = {h: list(v + 1e-4 * np.arange(4)) for h, v in
            {0.05: 1.5, 0.04: 1.1, 0.03: 1.05, 0.02: 0.9, 0.01: 0.6}.items()}
    e = A.extrapolate(bent, resamples=50)
    assert e["ratio"] is None and "does not fit" in e["reason"]


@pytest.mark.parametrize("x, dof, table", [(3.841, 1, 0.05), (5.991, 2, 0.05),
                                           (2.706, 1, 0.10), (11.070, 5, 0.05)])
def test_chi2_tail_matches_the_printed_table(x, dof, table):
    assert A.chi2_sf(x, dof) == pytest.approx(table, abs=2e-4)


def test_the_committed_answer_file_has_the_agreed_schema_and_the_readme_renders_it():
    a = json.loads((ROOT / "results" / "answer.json").read_text(encoding="utf-8"))
    assert set(a) == SCHEMA_TOP
    assert a["paper"]["ratio"] == 1.25 and a["form"] == "smoothed" and a["class_l0"] == 0.04
    assert [r["l0"] for r in a["rows"]] == sorted((r["l0"] for r in a["rows"]), reverse=True)
    for r in a["rows"]:
        assert set(r) == SCHEMA_ROW
        assert set(r["forms"]) == {"smoothed", "raw_count", "raw_velocity"}
    assert a["finest_l0"] == min(r["l0"] for r in a["rows"])
    assert set(a["extrapolated"]) == {"ratio", "lo", "hi", "method", "reason"}
    assert set(a["single_run_raw_ge_1_25"]) == {"probability", "l0", "members"}
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "What the engine says about the paper's +25%" in readme
    assert A.render(a) in readme


def test_the_answer_file_is_what_the_committed_records_give():
    """results/answer.json is recomputed from results/ladder (all but its time stamp)."""
    a = json.loads((ROOT / "results" / "answer.json").read_text(encoding="utf-8"))
    b, _ = A.build()
    a.pop("created_utc"), b.pop("created_utc")
    assert json.loads(json.dumps(b)) == a


def test_a_section_ratio_from_the_raw_crossings_is_the_members_own_smoothed_ratio():
    """The sensitivity table reads each member's stored raw 0.02 s crossings again: at the
    paper's sections it must give back the ratio the run itself computed."""
    members = A.load_members(A.LADDER / "members")
    assert members, "results/ladder/members holds the ladder's records"
    for spec, rec, _ in members[:6]:
        l0 = spec["scene_kwargs"]["l0"]
        assert A.section_ratio(rec, l0, 4.0, 6.02) == pytest.approx(
            rec["forms"]["smoothed"]["peak_ratio"], abs=1e-12)
        assert A.section_ratio(rec, l0, 4.0, 6.02, form="raw_count") == pytest.approx(
            rec["forms"]["raw_count"]["peak_ratio"], abs=1e-12)


def test_one_member_a_side_gives_no_pond_effect_interval():
    members = [_member(0.02, True, 0, 1.0, 0.5), _member(0.02, False, 0, 0.8, 0.4)]
    (row,) = A.rows_from_members(members)
    assert row["pond_effect_mean"] == pytest.approx(0.1, abs=1e-12)
    assert row["pond_effect_lo"] is None and row["pond_effect_hi"] is None
    assert row["ratio_sd"] is None and row["ratio_lo"] is None
