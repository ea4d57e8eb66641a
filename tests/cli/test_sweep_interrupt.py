"""Issue 27, gap 2: ``python -m mps sweep`` under the signal handler.

SIGINT to the process, SIGINT to its group (a terminal's Ctrl-C) and SIGTERM while the
second of four members runs (one worker): the running member stops at its next step and
gets no file, every finished member keeps its file (the resume contract of `mps.sweep`:
one JSON per member), no table is written, the exit status is 130 / 143 and the message
says how many members are done and how to resume.  Rerunning the same command then runs
exactly the missing members (the finished files are not rewritten) and writes the table.
A second SIGINT aborts and keeps the finished files.

Against the code before this change (4311317): SIGINT to the process raised
KeyboardInterrupt in the parent ("aborted: nothing written", though the members it had
were on disk), and SIGTERM killed it with no message at all (exit -15).
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

from tests.cli.interrupt_support import spawn, wait_for

ARGS = ["sweep", "--scene", "class_scene", "--l0", "0.08", "--pond", "both", "--ensemble",
        "2", "--t-end", "1.5", "--workers", "1", "--no-plot"]
HANG = 900          # hang guard of one subprocess on a loaded machine [s]


def _spawn(out):
    return spawn(ARGS, out)


def _wait_for(p, words):
    return wait_for(p, words, HANG)


def _members(out):
    folder = out / "members"
    return {n: (folder / n).read_bytes() for n in sorted(os.listdir(folder))
            if n.endswith(".json") and not n.startswith(".")}


def test_a_signal_mid_sweep_keeps_the_finished_members_and_resume_runs_the_rest(tmp_path):
    cases = {"process": 130, "group": 130, "term": 143}
    kept = {}
    for how in cases:              # one at a time: each is signalled while it runs
        p = _spawn(tmp_path / how)
        seen = _wait_for(p, "1/4 members done")
        assert any("1/4 members done" in ln for ln in seen), (how, "".join(seen))
        time.sleep(0.3)                        # the second member is running
        if how == "group":
            os.killpg(p.pid, signal.SIGINT)
        elif how == "process":
            p.send_signal(signal.SIGINT)
        else:
            p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=HANG)
        err = "".join(seen) + err
        assert p.returncode == cases[how], (how, err)
        assert "Traceback" not in err and "aborted" not in err, (how, err)
        out = tmp_path / how
        kept[how] = _members(out)
        n = len(kept[how])
        assert 1 <= n < 4, (how, n, err)
        assert f"{n} of 4 members are done" in err and "resume" in err, (how, err)
        assert "python -m mps sweep" in err, err
        assert not (out / "convergence.json").exists()
        for body in kept[how].values():          # each kept file a whole, finished member
            assert json.loads(body)["record"]["status"] == "ok"
    # resume one of them: exactly the missing members run, the kept files stay as they were
    how = "group"
    out = tmp_path / how
    r = subprocess.run([sys.executable, "-m", "mps", *ARGS, "--out", str(out)],
                       capture_output=True, text=True, timeout=HANG)
    assert r.returncode == 0, r.stderr
    n = len(kept[how])
    assert f"4 members ({n} done earlier, {4 - n} to run)" in r.stderr, r.stderr
    now = _members(out)
    assert len(now) == 4 and all(now[k] == v for k, v in kept[how].items())
    table = json.loads((out / "convergence.json").read_text())
    assert table["this_run"]["members_run"] == 4 - n
    row = table["rows"][0]
    assert row["pond"]["finished"] == 2 and row["no_pond"]["finished"] == 2


def test_a_second_sigint_aborts_and_keeps_the_finished_members(tmp_path):
    out = tmp_path / "o"
    p = _spawn(out)
    seen = _wait_for(p, "1/4 members done")
    assert any("1/4 members done" in ln for ln in seen), "".join(seen)
    os.killpg(p.pid, signal.SIGINT)
    seen += _wait_for(p, "SIGINT")
    try:
        os.killpg(p.pid, signal.SIGINT)
        second = True
    except ProcessLookupError:          # the first stop was done already: nothing to abort
        second = False
    _, err = p.communicate(timeout=HANG)
    err = "".join(seen) + err
    assert p.returncode == 130, err
    assert "Traceback" not in err, err
    assert ("aborted" in err or "members are done" in err) if second else \
        "members are done" in err, err
    assert len(_members(out)) >= 1
    assert not (out / "convergence.json").exists()


def _session(pid):
    """Processes still alive in the session the command led (its workers, servers)."""
    out = subprocess.run(["ps", "-eo", "pid=,sid=,stat="], capture_output=True, text=True)
    return [ln for ln in out.stdout.splitlines()
            if ln.split()[1] == str(pid) and not ln.split()[2].startswith("Z")]


def test_a_ctrl_c_while_the_workers_start_stops_cleanly(tmp_path):
    """A Ctrl-C (SIGINT to the group) half a second after the sweep said it starts: the
    fork server was still loading and died of it (EOFError traceback, exit 1, workers
    left behind on 4311317 + this branch's first commit); now it ignores the signal, the
    members stop, nothing is left running."""
    out = tmp_path / "o"
    p = _spawn(out)
    seen = _wait_for(p, "members (0 done earlier")
    assert any("members (0 done earlier" in ln for ln in seen), "".join(seen)
    time.sleep(0.5)
    os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=HANG)
    err = "".join(seen) + err
    assert p.returncode == 130, err
    assert "Traceback" not in err and "members are done" in err, err
    assert not (out / "convergence.json").exists()
    time.sleep(2)
    assert not _session(p.pid), _session(p.pid)
