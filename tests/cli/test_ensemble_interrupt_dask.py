"""Issue 27, gap 1: ``weir --ensemble K`` on Dask is interrupted like a single run.

SIGINT to the process group (a terminal's Ctrl-C) and SIGTERM with ``--dask local`` (a
LocalCluster of worker processes the command starts: they are in its process group),
and SIGINT to the process with ``--scheduler tcp://...`` of a threads-only cluster this
test starts: the members stop at their next step, the finished member is kept, the
status is "interrupted", exit 130 / 143, and the folder holds exactly its one set.  One
Dask worker, so that when member 0 has landed member 1 is running and member 2 waits.
And `run_dask` itself: a stop request reaches members through the Dask event alone (a
worker elsewhere cannot see this machine's stop file).

Against the code before this change (4311317): the members on Dask ran on to t_end
(status ok for all, exit after the whole ensemble), and a Ctrl-C to the group killed the
local cluster's worker processes.
"""
from __future__ import annotations

import json
import os
import signal
import time

import pytest

from tests.cli.interrupt_support import spawn, wait_for

import distributed  # noqa: E402,F401  (requirements.txt pins it: a missing Dask fails, never skips)

ARGS = ["weir", "--l0", "0.04", "--x-end", "7", "--t-end", "0.4", "--backend", "numpy",
        "--quiet", "--ensemble", "3"]
HANG = 900          # hang guard of one subprocess on a loaded machine [s]


def _spawn(out, extra):
    return spawn(ARGS, out, extra)


def _wait_for(p, words):
    return wait_for(p, words, HANG)


def _check_set(folder, code, how, err):
    assert "Traceback" not in err and "aborted" not in err, (how, err)
    s = json.loads((folder / "summary.json").read_text())
    assert s["status"] == "interrupted" and "SIG" in s["message"], (how, s["message"])
    ens = s["ensemble"]
    status = {m["index"]: m["status"] for m in ens["members"]}
    assert status[0] == "ok" and ens["finished"] >= 1, (how, status)
    assert "interrupted" in status.values(), (how, status)
    assert ens["count"] == 3 and ens["peak_q_weir"]["n"] == ens["finished"]
    for f in ens["failed"]:
        assert f["status"] == "interrupted" and "interrupted" in f["message"], (how, f)
    # the folder is one set: exactly the files its summary names
    assert sorted(os.listdir(folder)) == sorted(s["files"]), (how, os.listdir(folder))
    assert (folder / "result.npz").stat().st_size > 0


@pytest.fixture(scope="module")
def threads_cluster():
    """A Dask cluster of one worker thread in this process (members run here)."""
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                       protocol="tcp://", host="127.0.0.1",
                                       dashboard_address=None)
    yield cluster
    cluster.close()


def test_dask_members_stop_at_their_next_step(tmp_path, threads_cluster):
    cases = {"group": (["--dask", "local", "--workers", "1"], 130),
             "term": (["--dask", "local", "--workers", "1"], 143),
             "process": (["--scheduler", threads_cluster.scheduler_address], 130)}
    for how, (extra, code) in cases.items():     # one at a time: signalled while it runs
        p = _spawn(tmp_path / how, extra)
        seen = _wait_for(p, "(1 of 3)")
        assert any("(1 of 3)" in ln for ln in seen), (how, "".join(seen))
        time.sleep(0.5)                       # member 1 is running
        if how == "group":
            os.killpg(p.pid, signal.SIGINT)
        elif how == "process":
            p.send_signal(signal.SIGINT)
        else:
            p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=HANG)
        err = "".join(seen) + err
        assert p.returncode == code, (how, err)
        _check_set(tmp_path / how, code, how, err)


def _stop_after_first(landed):
    return lambda: len(landed) >= 1


def test_the_stop_reaches_dask_members_through_the_event(threads_cluster, tmp_path):
    """No stop file on this machine (a worker elsewhere could not see it): the event."""
    import functools
    from mps.ensemble.dask_run import run_dask
    from mps.ensemble.interrupt import StopFlag, interruptible_member
    from mps.ensemble.member import member_specs
    from mps.run import make_spec
    run = make_spec("weir", dict(x_end=7.0), dict(l0=0.1), t_end=0.6, backend="numpy",
                    count=3)
    specs = member_specs(run)
    landed = []
    with StopFlag() as flag:
        fn = functools.partial(interruptible_member, flag_path=str(tmp_path / "never"),
                               event=flag.event)
        recs = run_dask(specs, fn, threads_cluster.scheduler_address,
                        on_result=lambda s, r: landed.append(r),
                        stopped=_stop_after_first(landed), stop_event=flag.event,
                        backend="numpy")
        assert not flag.is_set()                  # only the event told them
    assert recs[0]["status"] == "ok"
    assert [r["status"] for r in recs[1:]] == ["interrupted"] * 2, recs


def test_a_second_sigint_aborts_quietly_and_keeps_the_old_set(tmp_path):
    """Two Ctrl-Cs with ``--dask local``: exit 130, the old set kept, no traceback in
    stderr (on 4311317 the cluster's workers died of the first Ctrl-C and their
    KeyboardInterrupt / CancelledError tracebacks were logged there; fixed by the
    workers ignoring the signals)."""
    from mps.cli.main import main as cli_main
    out = tmp_path / "o"
    assert cli_main(["hydrostatic", "--l0", "0.05", "--t-end", "0.05", "--backend",
                     "numpy", "--quiet", "--out", str(out)]) == 0
    old = json.loads((out / "summary.json").read_text())["run_id"]
    p = _spawn(out, ["--dask", "local", "--workers", "1"])
    seen = _wait_for(p, "(1 of 3)")
    assert any("(1 of 3)" in ln for ln in seen), "".join(seen)
    os.killpg(p.pid, signal.SIGINT)
    seen += _wait_for(p, "SIGINT")
    time.sleep(0.2)
    try:
        os.killpg(p.pid, signal.SIGINT)
    except ProcessLookupError:
        pass
    _, err = p.communicate(timeout=HANG)
    err = "".join(seen) + err
    assert p.returncode == 130, err
    assert "Traceback" not in err, err
    s = json.loads((out / "summary.json").read_text())
    assert s["run_id"] == old or s["status"] == "interrupted"
    assert sorted(os.listdir(out)) == sorted(s["files"])
