"""mps.answer: the one statement of the answer, against hand-made answer dicts (the
expected texts are written out by hand from the numbers below) and against the shipped
results files read independently of mps.answer."""
from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from mps import answer as A

ROOT = Path(__file__).resolve().parents[2]


def _row(l0, mean, sd, lo, hi, effect, elo, ehi, k=4):
    return {"l0": l0, "K_pond": k, "K_no_pond": k, "ratio_mean": mean, "ratio_sd": sd,
            "ratio_lo": lo, "ratio_hi": hi, "no_pond_ratio_mean": 0.8,
            "no_pond_ratio_sd": 0.05, "pond_effect_mean": effect, "pond_effect_lo": elo,
            "pond_effect_hi": ehi,
            "forms": {"smoothed": {"ratio_mean": mean, "ratio_sd": sd},
                      "raw_count": None, "raw_velocity": None},
            "wall_seconds_per_member": 1.0}


@pytest.fixture
def hand():
    """Three l0, the ratio falling from 1.30 to 0.95, the pond effect above zero at each."""
    return {"paper": {"ratio": 1.25, "note": "one run"}, "form": "smoothed",
            "rows": [_row(0.04, 1.30, 0.12, 1.10, 1.45, 0.20, 0.15, 0.25),
                     _row(0.02, 1.00, 0.04, 0.95, 1.05, 0.06, 0.05, 0.07),
                     _row(0.01, 0.95, 0.03, 0.91, 0.99, 0.04, 0.01, 0.06, k=8)],
            "class_l0": 0.04, "finest_l0": 0.01,
            "extrapolated": {"ratio": None, "lo": None, "hi": None, "method": "none",
                             "reason": "not measured"},
            "single_run_raw_ge_1_25": {"probability": None, "l0": None, "members": 0},
            "second_method": None, "source": "hand-made", "created_utc": "2026-12-23T00:00:00Z"}


def test_sentence_of_a_hand_made_answer(hand):
    assert A.sentence(hand) == (
        "class scene, l0 = 0.04 m: ratio 1.30 \u00b1 0.12 (4 runs) \u00b7 "
        "finest (l0 = 0.01 m): ratio 0.95 \u00b1 0.03 (8 runs) \u00b7 "
        "the paper: about 1.25 from one run. Why: the ratio moves with l0 (1.30 at 0.04 m, "
        "0.95 at the finest): the class number is a coarse, unconverged view, not the answer; "
        "the paper's 1.25 lies outside that spread (0.91-0.99): it is one run, read from raw "
        "0.02 s bins.")


def test_a_view_s_own_class_result_replaces_the_class_row(hand):
    mine = {"peak_ratio": {"mean": 1.34, "sd": 0.11}, "count": 4, "finished": 4}
    s = A.sentence(hand, mine)
    assert s.startswith("class scene, l0 = 0.04 m: ratio 1.34 \u00b1 0.11 (4 runs) \u00b7 ")
    assert "(1.34 at 0.04 m, 0.95 at the finest)" in s
    three = {"peak_ratio": {"mean": 1.2, "sd": 0.1}, "count": 4, "finished": 3}
    assert "ratio 1.20 \u00b1 0.10 (3 of 4 runs)" in A.sentence(hand, three)


def test_a_settled_ratio_and_the_paper_inside_are_said_so(hand):
    hand["rows"][0].update(ratio_mean=0.97)
    hand["rows"][2].update(ratio_lo=0.90, ratio_hi=1.30)
    why = A.reason(hand)
    assert why == "the class ratio 0.97 lies within the finest runs' spread: at this resolution it has settled"


def test_an_extrapolation_is_the_converged_statement(hand):
    hand["extrapolated"] = {"ratio": 0.93, "lo": 0.88, "hi": 0.98, "method": "Richardson",
                            "reason": "three l0"}
    s = A.sentence(hand)
    assert "\u00b7 converged (l0 \u2192 0, Richardson): ratio 0.93 [0.88, 0.98] \u00b7" in s
    assert "(1.30 at 0.04 m, 0.93 at the finest)" in s
    assert "outside that spread (0.88-0.98)" in s


def test_single_run_probability_is_stated_when_measured(hand):
    hand["single_run_raw_ge_1_25"] = {"probability": 0.125, "l0": 0.02, "members": 16}
    assert ("a single raw-binned run at l0 = 0.02 m reads >= 1.25 with probability 0.12, "
            "16 runs") in A.reason(hand)


def test_robust_statement_lists_every_l0_with_its_interval(hand):
    assert A.robust(hand) == (
        "the pond raises the weir's peak against no pond at every l0 (90 % intervals; weir "
        "peak with pond minus without): l0 = 0.04 m: +0.20 m\u00b2/s [+0.15, +0.25]; "
        "l0 = 0.02 m: +0.06 m\u00b2/s [+0.05, +0.07]; l0 = 0.01 m: +0.04 m\u00b2/s [+0.01, +0.06].")
    hand["rows"][2].update(pond_effect_lo=-0.01)
    assert A.robust(hand).startswith("the pond does not raise the weir's peak at every l0")


def test_check_refuses_broken_answers(hand):
    for broken, word in (({k: v for k, v in hand.items() if k != "rows"}, "rows"),
                         (dict(hand, rows=[]), "at least one"),
                         (dict(hand, rows=hand["rows"][::-1]), "coarsest l0 first"),
                         (dict(hand, class_l0=0.05), "l0 = 0.05 m")):
        with pytest.raises(ValueError, match=word):
            A.check(copy.deepcopy(broken))
    bad = copy.deepcopy(hand)
    del bad["rows"][1]["pond_effect_lo"]
    with pytest.raises(ValueError, match="pond_effect_lo"):
        A.check(bad)


def _mini_sweep():
    def side(mean, sd, lo, hi, n=2):
        return {"peak_ratio": {"n": n, "mean": mean, "sd": sd, "lo90": lo, "hi90": hi},
                "wall_seconds_per_member": 3.0}
    return {"rows": [
        {"l0": 0.02, "pond": side(1.0, 0.05, 0.95, 1.05), "no_pond": side(0.8, 0.04, 0.76, 0.84),
         "pond_effect": {"difference": {"value": 0.06, "lo90": 0.05, "hi90": 0.07}}},
        {"l0": 0.04, "pond": side(1.3, 0.1, 1.2, 1.4), "no_pond": side(0.75, 0.08, 0.7, 0.8),
         "pond_effect": {"difference": {"value": 0.2, "lo90": 0.17, "hi90": 0.25}}}],
        "provenance": {"engine_hash": "abc", "utc": "then"}, "created_utc": "2026"}


def test_from_convergence_and_load_fall_back_to_the_sweep(tmp_path):
    conv = tmp_path / "convergence.json"
    conv.write_text(json.dumps(_mini_sweep()))
    a = A.load(tmp_path / "answer.json", conv)
    assert [r["l0"] for r in a["rows"]] == [0.04, 0.02]  # coarsest first
    r = a["rows"][0]
    assert (r["ratio_mean"], r["ratio_sd"], r["ratio_lo"], r["ratio_hi"]) == (1.3, 0.1, 1.2, 1.4)
    assert (r["pond_effect_mean"], r["pond_effect_lo"], r["pond_effect_hi"]) == (0.2, 0.17, 0.25)
    assert r["forms"] == {"smoothed": {"ratio_mean": 1.3, "ratio_sd": 0.1},
                          "raw_count": None, "raw_velocity": None}
    assert a["finest_l0"] == 0.02 and a["extrapolated"]["ratio"] is None
    assert "convergence.json" in a["source"] and "answer.json is not there" in a["source"]
    assert set(a) == set(A.TOP_KEYS)


def test_load_prefers_the_answer_file(tmp_path, hand):
    (tmp_path / "answer.json").write_text(json.dumps(hand))
    assert A.load(tmp_path / "answer.json", tmp_path / "absent.json")["source"] == "hand-made"


def test_the_shipped_answer_matches_the_results_files():
    """Whatever file the answer comes from, its class and finest rows are the numbers of
    results/convergence.json (read here without mps.answer) unless answer.json is there."""
    a = A.load()
    if (ROOT / "results" / "answer.json").exists():
        raw = json.loads((ROOT / "results" / "answer.json").read_text())
        assert A.class_row(a)["ratio_mean"] == raw["rows"][0]["ratio_mean"] or \
            raw["class_l0"] != raw["rows"][0]["l0"]
        return
    conv = json.loads((ROOT / "results" / "convergence.json").read_text())
    by_l0 = {r["l0"]: r for r in conv["rows"]}
    c = A.class_row(a)
    assert c["ratio_mean"] == by_l0[0.04]["pond"]["peak_ratio"]["mean"]
    assert c["pond_effect_lo"] == by_l0[0.04]["pond_effect"]["difference"]["lo90"]
    f = A.finest_row(a)
    assert f["l0"] == min(by_l0)
    assert f["ratio_sd"] == by_l0[min(by_l0)]["pond"]["peak_ratio"]["sd"]


def test_the_readme_states_the_rendered_answer():
    """README.md's answer block is `readme_block` of the shipped answer: its sentence cannot
    be typed in or go stale (`python -m mps.answer --readme` re-renders it)."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert A.render_readme(text, A.load()) == text, \
        "README.md's answer block is stale: run `python -m mps.answer --readme`"
    assert A.sentence(A.load()) in text


def test_readme_render_catches_an_edit_and_a_missing_block(hand):
    text = "intro\n<!-- answer -->\nratio 1.43 ± 0.05\n<!-- /answer -->\nrest\n"
    new = A.render_readme(text, hand)
    assert new != text and A.sentence(hand) in new and new.endswith("rest\n")
    assert A.render_readme(new, hand) == new
    with pytest.raises(ValueError, match="no <!-- answer -->"):
        A.render_readme("no block here", hand)
