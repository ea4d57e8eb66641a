"""`benchmarks.levers`: a flow-changing lever judged over its ensemble against the
ladder's members of the same rung.  Synthetic member files (no run): the numbers are
checked against numpy's mean/sd computed here, and the refusals name what is wrong."""
from __future__ import annotations

import json

import numpy as np
import pytest

from benchmarks import levers


def _member(folder, k, ratios, changes):
    rec = dict(forms={f: dict(peak_ratio=r) for f, r in zip(levers.FORMS, ratios)})
    spec = dict(run=dict(scene="weir", changes=changes), index=k, tag="l0=0.02_pond")
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"l0=0.02_pond_{k:04d}.json").write_text(json.dumps(dict(spec=spec, record=rec)))


def _setup(tmp_path, shift=0.0, changes=None):
    rng = np.random.default_rng(1)
    base = rng.normal(1.0, 0.04, (levers.K, 3))
    lev = rng.normal(1.0 + shift, 0.04, (levers.K, 3))
    name, ch = levers.LEVERS[0]
    for k in range(levers.K):
        _member(tmp_path / "default", k, base[k], {})
        _member(levers.folder_of(tmp_path / "out", name) / "members", k, lev[k],
                ch if changes is None else changes)
    return base, lev


def test_difference_and_its_standard_error(tmp_path):
    base, lev = _setup(tmp_path)
    (row,) = levers.judge(tmp_path / "out", levers.LEVERS[:1], tmp_path / "default")
    f = row["forms"]["smoothed"]
    assert f["diff"] == pytest.approx(lev[:, 0].mean() - base[:, 0].mean(), abs=1e-15)
    se = np.sqrt(base[:, 0].var(ddof=1) / 8 + lev[:, 0].var(ddof=1) / 8)
    assert f["se"] == pytest.approx(se, rel=1e-12)
    assert row["within_noise"] is all(abs(v["diff"]) <= 2 * v["se"]
                                      for v in row["forms"].values())
    md = "\n".join(levers.table([row]))
    assert "| cg_tol 1e-6 |" in md and f"{f['diff']:+.3f} +- {f['se']:.3f}" in md


def test_a_lever_that_moves_the_peaks_is_not_within_the_noise(tmp_path):
    _setup(tmp_path, shift=0.2)
    (row,) = levers.judge(tmp_path / "out", levers.LEVERS[:1], tmp_path / "default")
    assert row["within_noise"] is False


def test_members_of_another_lever_are_refused(tmp_path):
    _setup(tmp_path, changes=dict(cg_tol=1e-3))
    with pytest.raises(ValueError, match="not {'cg_tol': 1e-06}"):
        levers.judge(tmp_path / "out", levers.LEVERS[:1], tmp_path / "default")


def test_a_missing_member_says_how_to_finish(tmp_path):
    _setup(tmp_path)
    (levers.folder_of(tmp_path / "out", levers.LEVERS[0][0]) / "members"
     / "l0=0.02_pond_0003.json").unlink()
    with pytest.raises(FileNotFoundError, match="python -m benchmarks.levers"):
        levers.judge(tmp_path / "out", levers.LEVERS[:1], tmp_path / "default")


def test_the_ladders_members_are_the_default():
    """The committed ladder members of the rung exist and ran with the default Params."""
    recs = levers._records(levers.LADDER_MEMBERS)
    assert len(recs) == levers.K and not any(levers._changes(r) for r in recs)
