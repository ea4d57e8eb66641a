"""Issue 26 item 4: ``bench --peers`` times this engine at its Courant-limited step as
well as the fixed one (the Courant number from the committed sweep when ``--courant`` did
not run), and says whether its ratio is one at equal aligned error.  No network, no
peer, no timing asserted."""
from __future__ import annotations

import json

import numpy as np
import pytest

from benchmarks import peers
from mps.scenes import MM_A
from mps.validation import martin_moyce_front


def _run(t_shift=0.0, wall_s=9.0):
    T, Z = martin_moyce_front()
    t = np.linspace(0, 0.2, 400)
    front = np.interp(t * np.sqrt(2 * 9.81 / MM_A) + t_shift, T, Z) * MM_A
    return dict(wall_s=wall_s, t_reached=0.2, steps=1750, mean_dt=1.14e-4, t=t, front=front)


def test_adopted_courant_is_the_committed_sweeps_textbook_martin_moyce(tmp_path):
    sweep = dict(courant=dict(largest=[
        dict(case="mm", scheme="mixed+QC", largest_accurate=0.3, largest_target=0.05),
        dict(case="mm", scheme="textbook", largest_accurate=0.4, largest_target=None),
        dict(case="tank", scheme="textbook", largest_accurate=0.5)]))
    (tmp_path / "bench.json").write_text(json.dumps(sweep))
    assert peers.adopted_courant(tmp_path) == 0.4
    # a target Courant number, when the sweep found one, wins over the accurate one
    sweep["courant"]["largest"][1]["largest_target"] = 0.3
    (tmp_path / "bench.json").write_text(json.dumps(sweep))
    assert peers.adopted_courant(tmp_path) == 0.3
    # no file, or no sweep in it: the documented default
    assert peers.adopted_courant(tmp_path / "absent") == peers.DEFAULT_COURANT
    (tmp_path / "bench.json").write_text(json.dumps(dict(peers=[])))
    assert peers.adopted_courant(tmp_path) == peers.DEFAULT_COURANT


def test_the_repositorys_sweep_gives_a_courant_limited_variant():
    c = peers.adopted_courant()
    assert 0 < c <= 1
    names = [n for n, _ in peers.this_variants(c)]
    kws = [kw for _, kw in peers.this_variants(c)]
    assert len(names) == 2 and "fixed" in names[0] and "Courant" in names[1]
    assert kws[0] == {} and kws[1]["adaptive_dt"] is True and kws[1]["courant"] == c


def test_ratio_is_marked_when_not_at_equal_aligned_error():
    peer = dict(_run(0.0), wall_s=18.0, sim_s=0.2, steps=222, mean_dt=9e-4, n_fluid=800)
    good = peers.peer_row("mm fixed", _run(0.0), peer)
    assert good["equal_error"] is True and good["aligned_bound"] == peers.ALIGNED_BOUND
    assert good["ratio"] == pytest.approx(0.5)
    # a front shifted far in T has a raw error far above the bound; the aligned error is
    # read after the best shift, so spoil the front's shape instead: a front that stops
    bad_run = _run(0.0)
    bad_run["front"] = np.minimum(bad_run["front"], 1.5 * MM_A)
    bad = peers.peer_row("mm stalled", bad_run, peer)
    assert bad["this_rms_aligned"] > peers.ALIGNED_BOUND
    assert bad["equal_error"] is False
    md = peers.table([good, bad])
    line_good = [ln for ln in md.splitlines() if ln.startswith("| mm fixed")][0]
    line_bad = [ln for ln in md.splitlines() if ln.startswith("| mm stalled")][0]
    assert "\u2020" not in line_good and "\u2020" in line_bad
