"""``python -m mps weir --ensemble K``: the members' statistics in summary.json (member 0
is the command's own run, bitwise), their hydrographs in result.npz for the band, and
the flags it cannot combine with refused before anything runs."""
import json

import numpy as np
import pytest

from mps.cli.main import main
from mps.output.result import Result

FLAGS = ["weir", "--l0", "0.08", "--x-end", "7", "--idle-walls", "--adaptive-dt",
         "--t-end", "1.8", "--quiet"]


def test_weir_ensemble_summary_and_band(tmp_path):
    out = tmp_path / "ens"
    assert main(FLAGS + ["--ensemble", "2", "--workers", "1", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    e = s["ensemble"]
    assert e["count"] == 2 and e["finished"] == 2 and len(e["members"]) == 2
    for key in ("peak_ratio", "peak_q_in", "peak_q_weir", "t_peak_in", "t_peak_weir"):
        assert set(e[key]) >= {"mean", "sd", "min", "max", "lo90", "hi90"}
    m0 = e["members"][0]
    assert m0["peak_q_weir"] == s["peak_q_weir"] and m0["peak_q_in"] == s["peak_q_in"]
    r = Result.load(out / "result.npz")
    assert r.extra["ensemble_q"].shape[0] == 2
    # member 0's smoothed hydrograph is the run's own
    np.testing.assert_array_equal(r.extra["ensemble_q"][0], r.extra["q_count_smooth"])


@pytest.mark.parametrize("extra, words", [
    (["--ensemble", "0"], ["--ensemble", "[1, 1024]"]),
    (["--ensemble", "2000"], ["--ensemble"]),
    (["--ensemble", "2", "--jitter", "-1"], ["--jitter"]),
    (["--ensemble", "2", "--jitter", "0.5"], ["--jitter"]),
    (["--ensemble", "2", "--workers", "0"], ["--workers"]),
    (["--ensemble", "2", "--surges", "2"], ["--surges"]),
    (["--ensemble", "2", "--threads", "2"], ["--threads"]),
])
def test_weir_ensemble_bad_input(tmp_path, capsys, extra, words):
    out = tmp_path / "o"
    assert main(FLAGS + extra + ["--out", str(out)]) == 2
    err = capsys.readouterr().err
    for w in words:
        assert w in err
    assert not out.exists()


def test_max_steps_reaches_the_members_budget(tmp_path):
    """``--max-steps`` caps every run of the command, the ensemble's members too: with a
    largest step of 20 ms the surge's Courant limit (0.2 l0 / |u|) takes the adaptive step
    under it, so 25 steps do not reach 0.4 s; the command's run and both members stop at
    the budget, each saying so (before, the members ran on under the 1,000,000 cap and
    counted as finished)."""
    import subprocess
    import sys
    out = tmp_path / "o"
    p = subprocess.run([sys.executable, "-m", "mps", "weir", "--l0", "0.08", "--x-end", "7",
                        "--idle-walls", "--adaptive-dt", "--dt", "0.02", "--t-end", "0.4",
                        "--max-steps", "25", "--ensemble", "2", "--workers", "1", "--quiet",
                        "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert p.returncode == 3, p.stderr                     # the command's run: the budget
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "step-budget" and s["steps"] == 25
    e = s["ensemble"]
    assert e["finished"] == 0 and [m["status"] for m in e["members"]] == ["step-budget"] * 2
    assert all("max_steps=25" in f["message"] for f in e["failed"])
