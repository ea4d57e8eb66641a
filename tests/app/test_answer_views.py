"""The one statement of the answer beside every class result: the dashboard's readout and
the web page's bundle show `mps.answer.sentence`, the class scene's own ensemble as its
class result.  Engine-free: fake results and bundles (the browser tests read the pages)."""
from __future__ import annotations

import html
import re
from types import SimpleNamespace

import pytest

from app import dashboard as dash
from app.web import page
from app.web.answer import bundle_answer
from mps import answer as A
from mps.ensemble import ensemble_stats


def _stats(ratios):
    members = [dict(index=i, seed=0, status="ok", peak_q_in=0.4, t_peak_in=1.0,
                    peak_q_weir=0.4 * r, t_peak_weir=1.5, peak_ratio=r)
               for i, r in enumerate(ratios)]
    return ensemble_stats(members, seed=0, jitter=1e-6)


def _text(value):
    return html.unescape(re.sub(r"<[^>]+>", "", value))


@pytest.fixture
def result():
    return SimpleNamespace(meta={"ensemble": _stats([1.2, 1.3, 1.4, 1.5])})


def test_dashboard_class_run_states_its_own_ensemble_beside_the_answer(result):
    a = A.load()
    got = dash.answer_html(dash.RunSpec(ensemble=4), result)
    assert "data-class-run='1'" in got
    assert _text(got) == A.sentence(a, result.meta["ensemble"])
    assert _text(got).startswith("class scene, l0 = 0.04 m: ratio 1.35 \u00b1 0.13 (4 runs) \u00b7 ")
    assert A.converged_text(a) in _text(got) and "the paper: about 1.25 from one run" in _text(got)


@pytest.mark.parametrize("spec", [dash.RunSpec(slope_deg=12.0), dash.RunSpec(pond=False),
                                  dash.RunSpec(resolution="fine"),
                                  dash.RunSpec(scheme="hs")])
def test_dashboard_other_runs_show_the_answer_file_s_class_row(result, spec):
    got = dash.answer_html(spec, result)
    assert "data-class-run='0'" in got
    assert _text(got) == A.sentence(A.load())


def _bundle(runs, answer_block):
    infos = []
    for info in runs:
        infos.append(dict(info, offset=0, length=0))
    return page.Bundle(page.pack({"version": page.FORMAT_VERSION, "scene": {}, "runs": infos,
                                  "answer": answer_block}, b""))


def _info(slope, pond, ratios=None):
    return {"key": page.run_key(slope, pond), "slope_deg": slope, "pond": pond,
            "t": [0.0], "n": 0, "res": 0.001, "box": [0, 1, 0, 1],
            "hydro": {"t": [0.0], "q_in": [0.0], "q_weir": [0.0]},
            "peaks": {"peak_q_in": 0.4, "t_peak_in": 1.0, "peak_q_weir": 0.5,
                      "t_peak_weir": 1.5, "peak_ratio": 1.25},
            "ensemble": _stats(ratios) if ratios else None}


def test_web_bundle_carries_the_sentence_of_each_run_and_the_page_shows_it():
    infos = [_info(10.0, True, [1.2, 1.3, 1.4, 1.5]), _info(10.0, False, [0.7, 0.8]),
             _info(12.0, True, [1.0, 1.1])]
    block = bundle_answer([(i, b"") for i in infos])
    a = A.load()
    assert block["by_run"]["s10.0-pond"] == A.sentence(a, infos[0]["ensemble"])
    assert block["by_run"]["s10.0-dry"] == A.sentence(a)
    assert block["by_run"]["s12.0-pond"] == A.sentence(a)
    assert block["text"] == A.sentence(a) and block["robust"] == A.robust(a)
    b = _bundle(infos, block)
    assert page.readouts(b.get(10.0, True), 0, b)["ro-answer"] == block["by_run"]["s10.0-pond"]
    assert page.readouts(b.get(12.0, True), 0, b)["ro-answer"] == A.sentence(a)
    live = page.Run(dict(_info(10.0, True), meta={"live": True}), b"")
    assert page.answer_text(live, b) == A.sentence(a)  # a live run is not the ensemble
    assert page.readouts(b.get(10.0, True), 0)["ro-answer"] == ""  # no bundle, no answer
