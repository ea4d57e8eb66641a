"""The convergence ladder resumes from its committed member records (issue 28: "the sweep is
resumable: finished members can be committed as small records and the sweep resumed
later"): every record in results/ladder/members/ is taken as done by the ladder's own plan,
including records written before the run spec (``scene`` + ``scene_kwargs``), and a record
of another sweep is still refused."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from benchmarks import ladder
from mps.sweep import load_done, plan

ROOT = Path(__file__).resolve().parents[2]
MEMBERS = ROOT / "results" / "ladder" / "members"


def ladder_specs():
    return [s for l0, k in ladder.RUNGS
            for s in plan([l0], "both", k, seed=ladder.SEED, t_end=ladder.T_END,
                          scene_kwargs=ladder.SCENE_KWARGS)]


def test_every_committed_ladder_record_is_taken_as_done():
    files = sorted(MEMBERS.glob("*.json"))
    assert files, "results/ladder/members holds no record"
    done = load_done(str(MEMBERS.parent), ladder_specs())
    assert len(done) == len(files)


def test_a_record_of_another_sweep_is_refused(tmp_path):
    src = sorted(MEMBERS.glob("*.json"))[0]
    (tmp_path / "members").mkdir()
    d = json.loads(src.read_text())
    d["spec"]["seed"] = 99                       # another sweep's member
    (tmp_path / "members" / src.name).write_text(json.dumps(d))
    with pytest.raises(ValueError, match="another sweep"):
        load_done(str(tmp_path), ladder_specs())


def test_the_sections_option_is_checked():
    from mps.scenes.weir import SECTIONS_OPT
    assert SECTIONS_OPT.check([4.0, 6.02]) == (4.0, 6.02)
    for bad in ("4.0", [], [4.0, -1.0], [float("nan")]):
        with pytest.raises(ValueError, match="sections"):
            SECTIONS_OPT.check(bad)


def test_copied_records_resume_in_a_new_folder(tmp_path):
    # what a later session does: the committed records as the sweep's folder
    shutil.copytree(MEMBERS, tmp_path / "members")
    assert len(load_done(str(tmp_path), ladder_specs())) == len(list(MEMBERS.glob("*.json")))
