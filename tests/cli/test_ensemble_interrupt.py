"""Issue 27, finding 4: ``weir --ensemble K`` is interrupted like a single run.

SIGINT to the process, SIGINT to its process group (a terminal's Ctrl-C) and SIGTERM
stop the members at their next step; the run's own set is written with the finished and
the partial members and ``status: "interrupted"``, exit 130 / 143.  A second SIGINT
aborts and the folder keeps its old set.  The members run one at a time (``--workers
1``) on the numpy backend, so that when member 0 has landed, member 1 is running and
member 2 has not started; the signal is sent then.

Against the code before this change (ead98e7): SIGINT to the process was ignored (every
member ran on, exit 0, status ok); SIGINT to the group gave 130 "aborted: nothing
written" and threw the finished run away.
"""
from __future__ import annotations

import json
import os
import signal
import time

from tests.cli.interrupt_support import spawn, wait_for


ARGS = ["weir", "--l0", "0.04", "--x-end", "7", "--t-end", "0.4", "--backend", "numpy",
        "--quiet", "--ensemble", "3", "--workers", "1"]
HANG = 600          # hang guard of one subprocess on a loaded machine [s]


def _spawn(out):
    return spawn(ARGS, out)


def _wait_for(p, words):
    return wait_for(p, words, HANG)


def _send(p, how):
    if how == "group":
        os.killpg(p.pid, signal.SIGINT)
    elif how == "process":
        p.send_signal(signal.SIGINT)
    else:
        p.send_signal(signal.SIGTERM)


def test_ensemble_stops_at_the_members_next_step_and_writes_them(tmp_path):
    cases = {"process": 130, "group": 130, "term": 143}
    procs = {how: _spawn(tmp_path / how) for how in cases}
    seen = {how: _wait_for(p, "(1 of 3)") for how, p in procs.items()}
    for how, p in procs.items():
        assert any("(1 of 3)" in ln for ln in seen[how]), (how, "".join(seen[how]))
        time.sleep(0.5)                       # member 1 is running
        _send(p, how)
    for how, p in procs.items():
        _, err = p.communicate(timeout=HANG)
        err = "".join(seen[how]) + err
        assert p.returncode == cases[how], (how, err)
        assert "Traceback" not in err and "aborted" not in err, (how, err)
        s = json.loads((tmp_path / how / "summary.json").read_text())
        assert s["status"] == "interrupted" and "SIG" in s["message"], (how, s["message"])
        ens = s["ensemble"]
        status = {m["index"]: m["status"] for m in ens["members"]}
        assert status[0] == "ok" and ens["finished"] >= 1, (how, status)
        assert "interrupted" in status.values(), (how, status)
        assert ens["count"] == 3 and ens["peak_q_weir"]["n"] == ens["finished"]
        msgs = {f["index"]: f["message"] for f in ens["failed"]}
        assert all("interrupted" in m for m in msgs.values()), msgs
        assert (tmp_path / how / "result.npz").stat().st_size > 0


def test_second_sigint_aborts_and_keeps_the_old_set(tmp_path, capsys):
    """An old set first (a single quick run), then the ensemble, SIGINT twice."""
    from mps.cli.main import main as cli_main
    out = tmp_path / "o"
    assert cli_main(["hydrostatic", "--l0", "0.05", "--t-end", "0.05", "--backend",
                     "numpy", "--quiet", "--out", str(out)]) == 0
    old = json.loads((out / "summary.json").read_text())["run_id"]
    p = _spawn(out)
    seen = _wait_for(p, "(1 of 3)")
    assert any("(1 of 3)" in ln for ln in seen), "".join(seen)
    os.killpg(p.pid, signal.SIGINT)
    _wait_for(p, "SIGINT")
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=HANG)
    assert p.returncode == 130, "".join(seen) + err
    assert "aborted" in err and "Traceback" not in err, err
    assert json.loads((out / "summary.json").read_text())["run_id"] == old


def test_signal_after_the_last_step_is_not_absorbed(tmp_path, capsys, monkeypatch):
    """Finding 4's last case: a SIGINT after the run's last step (here while the run is
    summarised) exited 0 with status ok; now the finished run is written, said to be
    interrupted, exit 130."""
    import mps.output.fields as fields
    from mps.cli.main import main as cli_main
    real = fields.field_warnings

    def signal_then_check(result):
        os.kill(os.getpid(), signal.SIGINT)
        return real(result)
    monkeypatch.setattr(fields, "field_warnings", signal_then_check)
    out = tmp_path / "o"
    code = cli_main(["hydrostatic", "--l0", "0.05", "--t-end", "0.05", "--backend", "numpy",
                     "--quiet", "--out", str(out)])
    assert code == 130, capsys.readouterr().err
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted" and "after the run reached" in s["message"]
    assert s["t_reached"] >= 0.05 - 1e-9
