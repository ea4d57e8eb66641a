"""Issue 27, findings 5 and 7: every command checks everything before any work, with one
check function per command (`mps.cli.checks`, `app.precompute.check_args`); the sweep
has a dt floor, a step budget and an estimate; an adaptive run whose first steps project
past the step budget stops with exit 3 and writes what it has.

Each bad input must exit 2 naming its flag, with no traceback, and leave the test's
folder empty.  Against the code before this change (ead98e7): --scheduler tcp://127.0.0.1:1
ran and exited 0; --workers 0, --seed -5 and --jitter nan were accepted without
--ensemble; sweep --out /dev/null (or a file), bench --quick --out /dev/null,
report --adopt validation /nonexistent.json and app.web build --out /dev/null ended in
tracebacks (the sweep after computing a member); sweep --dt 1e-12 and --t-end 1e4 were
not refused; app.precompute --slope-range 20 5 1 said "nothing to compute" and exited 0;
the adaptive run at --courant 1e-9 ran on towards its 1,000,000-step budget.
"""
from __future__ import annotations

import json
import time

import pytest

from mps.cli.main import build_parser, main as cli_main

WEIR = ["weir", "--l0", "0.04", "--x-end", "7", "--t-end", "0.05", "--backend", "numpy",
        "--quiet"]


def cli(argv, capsys):
    try:
        code = cli_main(argv)
    except SystemExit as e:
        code = e.code
    c = capsys.readouterr()
    return code, c.err + c.out


def _refused(code, err, flag, tmp_path):
    assert code == 2, err
    assert flag in err and "Traceback" not in err, err
    assert list(tmp_path.iterdir()) == [] or all(
        p.name == "a-file" for p in tmp_path.iterdir()), list(tmp_path.iterdir())


@pytest.mark.parametrize("extra, flag", [
    (["--workers", "0"], "--workers"),
    (["--seed", "-5"], "--seed"),
    (["--jitter", "nan"], "--jitter"),
    (["--scheduler", "tcp://127.0.0.1:1"], "--scheduler"),
    (["--ensemble", "2", "--scheduler", "tcp://127.0.0.1:1"], "--scheduler"),
])
def test_ensemble_flags_are_checked_even_without_ensemble(tmp_path, capsys, extra, flag):
    t0 = time.monotonic()
    code, err = cli([*WEIR, *extra, "--out", str(tmp_path / "w")], capsys)
    _refused(code, err, flag, tmp_path)
    assert time.monotonic() - t0 < 120                   # hang guard: refused at once


def _a_file(tmp_path):
    f = tmp_path / "a-file"
    f.write_text("x")
    return str(f)


@pytest.mark.parametrize("args, flag", [
    (["--out", "/dev/null"], "--out"),
    (["--out", "FILE"], "--out"),
    (["--out", "FILE/under"], "--out"),
    (["--dt", "1e-12", "--out", "OUT"], "--dt"),
    (["--dt", "nan", "--out", "OUT"], "--dt"),
    (["--t-end", "1e4", "--out", "OUT"], "--t-end"),
    (["--t-end", "3", "--max-steps", "100", "--out", "OUT"], "--max-steps"),
    (["--workers", "0", "--out", "OUT"], "--workers"),
    (["--jitter", "nan", "--out", "OUT"], "--jitter"),
], ids=["dev-null", "a-file", "under-a-file", "dt-1e-12", "dt-nan", "t-end-1e4", "budget",
        "workers-0", "jitter-nan"])
def test_sweep_refuses_before_any_member(tmp_path, capsys, args, flag):
    f = _a_file(tmp_path)
    args = [a.replace("FILE", f).replace("OUT", str(tmp_path / "s")) for a in args]
    code, err = cli(["sweep", "--l0", "0.04", "--ensemble", "1", *args], capsys)
    _refused(code, err, flag, tmp_path)


def test_sweep_says_its_size_before_it_starts(tmp_path, capsys):
    from mps.cli.checks import check_sweep
    import io
    args = build_parser().parse_args(["sweep", "--l0", "0.04", "0.02", "--ensemble", "3",
                                      "--pond", "both", "--out", str(tmp_path / "s")])
    text = io.StringIO()
    check_sweep(args, stream=text)
    assert "12 members" in text.getvalue() and "3,000 steps" in text.getvalue() and \
        "estimated" in text.getvalue(), text.getvalue()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv, flag", [
    (["bench", "--quick", "--out", "/dev/null"], "--out"),
    (["bench", "--quick", "--out", "FILE"], "--out"),
    (["bench", "--quick", "--threads", "0"], "--threads"),
    (["report", "--adopt", "validation", "/nonexistent.json"], "--adopt"),
    (["report", "--adopt", "validation", "FILE"], "--adopt"),      # not JSON
    (["report", "--adopt", "nonsense", "FILE"], "--adopt"),
], ids=["bench-dev-null", "bench-file", "bench-threads", "adopt-missing", "adopt-not-json",
        "adopt-unknown-name"])
def test_bench_and_report_refuse_before_any_work(tmp_path, capsys, argv, flag):
    f = _a_file(tmp_path)
    code, err = cli([a.replace("FILE", f) for a in argv], capsys)
    _refused(code, err, flag, tmp_path)


def test_report_adopt_of_a_json_list_is_refused(tmp_path, capsys):
    p = tmp_path / "a-file"
    p.write_text(json.dumps([1, 2]))
    code, err = cli(["report", "--adopt", "validation", str(p)], capsys)
    assert code == 2 and "--adopt" in err and "list" in err, err


@pytest.mark.parametrize("out", ["/dev/null", "FILE"])
def test_web_build_refuses_a_non_folder_out(tmp_path, capsys, out):
    from app.web.__main__ import main as web_main
    f = _a_file(tmp_path)
    with pytest.raises(SystemExit) as e:
        web_main(["build", "--quick", "--out", out.replace("FILE", f)])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "--out" in err and "Traceback" not in err, err


@pytest.mark.parametrize("argv, flag", [
    (["--slope-range", "20", "5", "1"], "--slope-range"),
    (["--slope-range", "5", "20", "5", "--cache-dir", "/dev/null"], "--cache-dir"),
])
def test_precompute_refuses_an_empty_grid_and_a_bad_cache(tmp_path, capsys, argv, flag):
    from app.precompute import main as pre_main
    with pytest.raises(SystemExit) as e:
        pre_main(argv)
    err = capsys.readouterr().err
    assert e.value.code == 2 and flag in err and "Traceback" not in err, err


def test_adaptive_run_projected_past_its_budget_stops_early(tmp_path, capsys):
    """Finding 7: ``--adaptive-dt --courant 1e-9`` would have run for ~50 minutes to the
    budget; its first steps project past it, so it stops there: exit 3, the partial set
    written with status "step-budget" and the projection in its message."""
    out = tmp_path / "o"
    t0 = time.monotonic()
    code, err = cli(["dam-break", "--l0", "0.05", "--adaptive-dt", "--courant", "1e-9",
                     "--t-end", "1", "--backend", "numpy", "--quiet", "--out", str(out)],
                    capsys)
    assert code == 3, err
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "step-budget" and s["steps"] < 1_000_000
    assert "would need about" in s["message"] and "--max-steps" in s["message"]
    assert time.monotonic() - t0 < 300                   # hang guard


def test_adaptive_pace_gives_the_estimate_the_start_could_not(capsys):
    """The projection itself: at 200 steps for 1 ms of a 1 s run taking 1 s of wall, the
    run needs 200,000 steps (within the budget) and about 17 minutes: said once; a pace
    of 200 steps per microsecond projects past the budget and the next ask stops."""
    from mps.cli.run import StopRequest
    stop = StopRequest(1_000_000)
    stop.project(1.0)
    report = stop.watch()
    report(0.001, 1.0, 200, 1.0)
    report(0.002, 1.0, 400, 2.0)
    err = capsys.readouterr().err
    assert err.count("note:") == 1 and "200,000 steps" in err and "17 minutes" in err, err
    assert stop() is False and stop.projected is None
    report(1e-6 * 3, 1.0, 600, 2.1)
    assert stop() is True and stop.over_budget and stop.projected == 200_000_000
