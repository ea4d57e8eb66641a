"""The command line under bad input and faults (issue 16's command-line findings).

Each test names the finding it pins (1: --out found only after the run; 2: no lower
bounds, no step budget on the adaptive path; 3: exit codes of unstable and interrupted
runs; 4: an output folder not one set; 7: conflicting flags, abbreviations, silent long
runs, meaningless summaries).  Runs are tiny (l0 = 0.05 m, the numpy backend, a few
dozen steps) and the subprocesses of one test run side by side.

Against the code before this change (716f146), each test run alone with a 150 s hang
guard: 23 failed, 6 hung past the guard (the --out cases, --adaptive-dt --dt 1e-9,
--surges 2 --pond, --gap 7, --slo 12 and --x-end 6.05 all simulated instead of refusing);
two cases passed, already refused then and kept as regression cases: --x-end 11 and
--pond --no-pond.
"""
from __future__ import annotations

import errno
import io
import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from mps.cli.main import main as cli_main
from mps.output.result import Result

HERE = Path(__file__).resolve().parent
TINY = ["hydrostatic", "--l0", "0.05", "--t-end", "0.1", "--backend", "numpy", "--quiet"]
#: hang guard for one command-line subprocess on a loaded machine [s]
HANG = 600


def cli(argv, capsys):
    """``python -m mps argv`` in this process: (exit status, stderr)."""
    try:
        code = cli_main(argv)
    except SystemExit as e:              # argparse's own errors
        code = e.code
    return code, capsys.readouterr().err


def spawn(*argv, kill_at=None):
    cmd = [sys.executable, "-m", "mps", *argv] if kill_at is None else \
        [sys.executable, str(HERE / "cli_kill_at.py"), kill_at, *argv]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def set_ids(folder: Path):
    """The run ids of a folder's summary.json, result.npz and PNGs, and its file list."""
    s = json.loads((folder / "summary.json").read_text())
    ids = {"summary.json": s["run_id"],
           "result.npz": Result.load(folder / "result.npz").meta["run_id"]}
    for png in folder.glob("*.png"):
        with Image.open(png) as im:
            ids[png.name] = im.text.get("mps_run_id")
    return s, ids


def assert_one_set(folder: Path):
    """Every file of the folder is whole and carries one run id; return that id."""
    names = sorted(p.name for p in folder.iterdir())
    assert all((folder / n).stat().st_size > 0 for n in names), names
    s, ids = set_ids(folder)
    assert sorted(s["files"]) == names
    assert len(set(ids.values())) == 1, ids
    return s["run_id"]


def leftovers(parent: Path, name: str):
    return sorted(p.name for p in parent.iterdir() if p.name.startswith(f".{name}.tmp-"))


# -- finding 1: --out checked before any work -------------------------------------------
def _out_cases(tmp_path):
    f = tmp_path / "a-file"
    f.write_text("x")
    cases = {"a file": str(f), "under a file": str(f / "sub"), "/dev/null": "/dev/null",
             "empty": ""}
    if os.geteuid() != 0:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        cases["read-only"] = str(ro / "out")
    elif not _can_mkdir("/sys/mps-probe"):
        cases["read-only"] = "/sys/mps-out"          # root writes anywhere but a read-only
    return cases                                      # file system


def _can_mkdir(path):
    try:
        os.mkdir(path)
    except OSError:
        return False
    os.rmdir(path)
    return True


def test_out_is_probed_before_any_work(tmp_path, capsys):
    """Finding 1: each bad --out exits 2 naming --out and why, before the scene is built
    (a paper-size weir run would take minutes: nothing of it starts)."""
    for what, out in _out_cases(tmp_path).items():
        code, err = cli(["weir", "--l0", "0.04", "--t-end", "3", "--out", out], capsys)
        assert code == 2, (what, err)
        assert "--out" in err and "Traceback" not in err, (what, err)
        assert "particles" not in err, (what, err)    # no scene built, no run
    assert os.path.getsize(tmp_path / "a-file") == 1


def test_out_holding_other_files_is_refused(tmp_path, capsys):
    """Finding 1: a folder that is not a run's output is never replaced as a whole."""
    (tmp_path / "notes.txt").write_text("mine")
    code, err = cli([*TINY, "--out", str(tmp_path)], capsys)
    assert code == 2 and "--out" in err and "notes.txt" in err
    assert (tmp_path / "notes.txt").read_text() == "mine"


# -- finding 2: lower bounds, step budget ------------------------------------------------
@pytest.mark.parametrize("args, flag", [
    (["weir", "--adaptive-dt", "--dt", "1e-9"], "--dt"),
    (["weir", "--dt", "1e-300"], "--dt"),
    (["weir", "--l0", "1e-300"], "--l0"),
    (["dam-break", "--l0", "5e-5"], "--l0"),
    (["hydrostatic", "--t-end", "1e-300"], "--t-end"),
    (["hydrostatic", "--t-end", "inf"], "--t-end"),
    (["weir", "--threads", "0"], "--threads"),
])
def test_lower_bounds_name_the_flag(tmp_path, capsys, args, flag):
    code, err = cli([*args, "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and flag in err and "Traceback" not in err, err
    assert not (tmp_path / "o").exists() and leftovers(tmp_path, "o") == []


def test_adaptive_path_has_the_step_budget(tmp_path, capsys):
    """Finding 2: the adaptive path is refused above the budget with the steps it needs
    and the flag that raises the budget; a larger --max-steps lets it pass the check."""
    args = ["dam-break", "--l0", "0.05", "--adaptive-dt", "--dt", "1e-5", "--t-end", "20",
            "--out", str(tmp_path / "o")]
    code, err = cli(args, capsys)
    assert code == 2 and "2,000,000 steps" in err and "--max-steps" in err, err
    assert "at least" in err                          # adaptive: t_end / dt is a floor


def test_adaptive_run_over_its_budget_stops_and_keeps_what_it_had(tmp_path, capsys):
    """Finding 2: when the adaptive step shrinks below dt so that the run would need more
    steps than --max-steps, it stops there (exit 3), writing what it had."""
    out = tmp_path / "o"
    # dt = 0.01 s is the largest step; the falling column's Courant limit
    # 0.2 l0 / |u| falls under it within a few steps, so 30 steps do not reach 0.3 s
    code, err = cli(["dam-break", "--l0", "0.05", "--adaptive-dt", "--dt", "0.01",
                     "--t-end", "0.3", "--max-steps", "30", "--backend", "numpy", "--quiet",
                     "--out", str(out)], capsys)
    assert code == 3, err
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "step-budget" and s["steps"] == 30 and s["t_reached"] < 0.3
    assert "--max-steps" in s["message"]


# -- finding 3: exit codes, signals ------------------------------------------------------
def test_unstable_still_tank_exits_3_with_what_it_had(tmp_path, capsys):
    """Finding 3: ``hydrostatic --dt 0.05 --t-end 1`` exited 2 and wrote nothing."""
    out = tmp_path / "o"
    code, err = cli(["hydrostatic", "--dt", "0.05", "--t-end", "1", "--backend", "numpy",
                     "--out", str(out)], capsys)
    assert code == 3, err
    assert "unstable at t=" in err
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "unstable" and s["bottom_pressure_error_mean"] is None
    assert Result.load(out / "result.npz").meta["status"] == "unstable"
    assert (out / "pressure.png").stat().st_size > 0


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_stops_at_a_step_and_writes_interrupted(tmp_path, sig, code):
    """Finding 3 (and 7: a long run says its size first): the run stops at the end of a
    step and writes what it recorded with status "interrupted"."""
    out = tmp_path / "o"
    # 500,000 steps of 258 particles: estimated at minutes, so it says so before it starts
    p = spawn("dam-break", "--l0", "0.05", "--t-end", "1000", "--backend", "numpy",
              "--out", str(out))
    lines = []
    deadline = time.monotonic() + HANG                # hang guard
    while time.monotonic() < deadline:
        line = p.stderr.readline()
        lines.append(line)
        if line.startswith("t = ") or not line:       # the first progress line: running
            break
    assert any("estimated at about" in ln and "258 particles" in ln for ln in lines), lines
    p.send_signal(sig)
    _, err = p.communicate(timeout=HANG)
    assert p.returncode == code, "".join(lines) + err
    assert "Traceback" not in err
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted" and signal.Signals(sig).name in s["message"]
    assert 0 < s["t_reached"] < 1000 and s["steps"] >= 1
    r = Result.load(out / "result.npz")
    assert r.meta["status"] == "interrupted" and r.meta["steps"] == s["steps"]
    assert np.all(np.isfinite(r.snapshots["pos"]))


# -- finding 4: one set ------------------------------------------------------------------
def test_full_disk_while_plotting_keeps_the_old_set(tmp_path, capsys, monkeypatch):
    """Finding 4: a full disk while plotting exited 0 with 0-byte PNGs.  Now: exit 4, the
    folder keeps its old set whole, no 0-byte file and no temporary folder left."""
    out = tmp_path / "o"
    assert cli([*TINY, "--out", str(out)], capsys)[0] == 0
    old = assert_one_set(out)
    import matplotlib.figure

    def full(self, path, **kw):
        open(path, "wb").close()                      # what a full disk leaves
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", full)
    code, err = cli([*TINY, "--out", str(out)], capsys)
    assert code == 4 and "No space left" in err, err
    assert assert_one_set(out) == old
    assert leftovers(tmp_path, "o") == []


def test_one_file_mode_for_every_file(tmp_path, capsys):
    """Finding 4: result.npz was created 0600, the rest 0644."""
    out = tmp_path / "o"
    old = os.umask(0o022)
    try:
        assert cli([*TINY, "--out", str(out)], capsys)[0] == 0
    finally:
        os.umask(old)
    modes = {p.name: stat.S_IMODE(p.stat().st_mode) for p in out.iterdir()}
    assert set(modes.values()) == {0o644}, modes
    assert stat.S_IMODE(out.stat().st_mode) == 0o755


KILL_POINTS = ("npz", "after-npz", "png", "summary", "before-swap", "after-swap")


def test_sigkill_during_the_write_leaves_the_old_set_or_the_new(tmp_path, capsys):
    """Finding 4: kill -9 at six points of the write; the folder is always one whole set:
    the old one up to the swap, the new one after it.  The next run clears the killed
    runs' temporary folders."""
    template = tmp_path / "template"
    assert cli([*TINY, "--out", str(template)], capsys)[0] == 0
    old = assert_one_set(template)
    procs = {}
    for point in KILL_POINTS:
        shutil.copytree(template, tmp_path / point)
        procs[point] = spawn(*TINY, "--out", str(tmp_path / point), kill_at=point)
    for point, p in procs.items():
        p.communicate(timeout=HANG)
        assert p.returncode == -signal.SIGKILL, (point, p.returncode)
        run_id = assert_one_set(tmp_path / point)
        assert (run_id == old) == (point != "after-swap"), point
        assert leftovers(tmp_path, point), point    # a killed run cannot clean up
    point = KILL_POINTS[0]
    assert cli([*TINY, "--out", str(tmp_path / point)], capsys)[0] == 0
    assert assert_one_set(tmp_path / point) != old
    assert leftovers(tmp_path, point) == []


def test_two_runs_into_one_folder_leave_one_set(tmp_path):
    """Finding 4: two runs into one folder left one run's result beside the other's PNGs.
    Two different runs at once, twice: the folder is one of them, whole."""
    out = tmp_path / "o"
    for _ in range(2):
        procs = [spawn(*TINY, "--out", str(out)),
                 spawn("hydrostatic", "--l0", "0.05", "--t-end", "0.12", "--backend",
                       "numpy", "--quiet", "--out", str(out))]
        for p in procs:
            _, err = p.communicate(timeout=HANG)
            assert p.returncode == 0, err
        assert_one_set(out)
        assert json.loads((out / "summary.json").read_text())["t_end"] in (0.1, 0.12)
        assert leftovers(tmp_path, "o") == []


# -- finding 7: conflicts, abbreviations, long runs, meaningless summaries ---------------
@pytest.mark.parametrize("args, words", [
    (["weir", "--surges", "2", "--pond"], ["pond", "surges=2"]),
    (["weir", "--gap", "7"], ["gap", "surges"]),
    (["weir", "--slo", "12"], ["--slo"]),
    (["weir", "--x-end", "6.05"], ["x_end", "inside the weir"]),
    (["weir", "--x-end", "11"], ["x_end", "channel end"]),
    (["weir", "--pond", "--no-pond"], ["--no-pond", "--pond"]),
    (["hydrostatic", "--t-end", "1e-9"], ["--t-end", "one time step"]),
])
def test_conflicting_or_meaningless_flags_are_refused(tmp_path, capsys, args, words):
    code, err = cli([*args, "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "Traceback" not in err, err
    for w in words:
        assert w in err, (w, err)
    assert not (tmp_path / "o").exists()


def test_a_long_run_says_its_size_before_it_starts(tmp_path, capsys, monkeypatch):
    """Finding 7: ``hydrostatic --height 100`` built 118,512 particles and ran for minutes
    without a word.  It now says particles, steps and the estimated time first."""
    import mps.driver.simulate as sim

    class Started(Exception):
        pass

    def run(*a, **k):
        raise Started
    monkeypatch.setattr(sim, "run", run)
    with pytest.raises(Started):
        cli_main(["hydrostatic", "--height", "100", "--backend", "numpy",
                  "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert "118,512 particles" in err and "2,000 steps" in err and "estimated at about" in err
    assert leftovers(tmp_path, "o") == [] and not (tmp_path / "o").exists()


def test_short_still_tank_reports_no_comparison_instead_of_minus_100(tmp_path, capsys):
    """Finding 7: ``hydrostatic --t-end 0.001`` reported a -100% pressure error, status ok."""
    out = tmp_path / "o"
    code, err = cli(["hydrostatic", "--t-end", "0.001", "--backend", "numpy", "--quiet",
                     "--out", str(out)], capsys)
    assert code == 0, err
    s = json.loads((out / "summary.json").read_text())
    assert s["bottom_pressure_error_mean"] is None and "no comparison" in s["pressure_note"]
    assert "fewer than the 50" in err                 # said before the run too


def test_t_end_not_a_whole_number_of_steps_is_said(tmp_path, capsys):
    """Finding 7: t_reached past t_end is reported, not hidden."""
    out = tmp_path / "o"
    code, err = cli(["dam-break", "--l0", "0.05", "--t-end", "0.005", "--backend", "numpy",
                     "--quiet", "--out", str(out)], capsys)
    assert code == 0, err
    s = json.loads((out / "summary.json").read_text())
    assert s["t_reached"] == pytest.approx(0.006)     # dt = 0.002 s: 3 steps
    assert any("not a whole number of steps" in w for w in s["warnings"])


def test_progress_is_a_bar_on_a_terminal_and_nothing_with_quiet(tmp_path, capsys):
    from mps.cli.progress import progress_printer

    class Tty(io.StringIO):
        def isatty(self):
            return True
    tty = Tty()
    report = progress_printer(tty)
    report(0.5, 1.0, 10, 2.0)
    report(1.0, 1.0, 20, 4.0)
    assert tty.getvalue().startswith("\r 50%|##########") and tty.getvalue().endswith("\n")
    code, err = cli([*TINY, "--out", str(tmp_path / "q")], capsys)
    assert code == 0 and not [ln for ln in err.splitlines() if ln.startswith("t = ")]
    code, err = cli([a for a in TINY if a != "--quiet"] + ["--out", str(tmp_path / "p")],
                    capsys)
    assert code == 0 and [ln for ln in err.splitlines() if ln.startswith("t = ")]


# -- issue 15 step 4: flags from Params, commands from entry points ----------------------
def test_every_params_field_is_a_flag_of_every_scene():
    from dataclasses import fields
    from mps.params import Params
    from mps.cli.main import build_parser
    from mps.scenes.registry import scenes
    ap = build_parser(external=False)
    sub = next(a for a in ap._actions if a.dest == "command")
    for name in scenes():
        p = sub.choices[name]
        opts = {o: a for a in p._actions for o in a.option_strings}
        for f in fields(Params):
            flag = "--" + f.name.replace("_", "-")
            assert flag in opts, (name, flag)
            assert f.metadata["doc"][:30].replace("%", "%%") in opts[flag].help, flag


def test_commands_of_other_packages_come_from_entry_points(monkeypatch, capsys):
    import types
    import mps.cli.main as m

    def add_parser(sub):
        p = sub.add_parser("hello")
        p.add_argument("--name", default="x")
        p.set_defaults(func=lambda args: 7 if args.name == "y" else 1)

    class EP:
        def __init__(self, name, load):
            self.name, self.value, self.load = name, f"pkg.{name}", load

    def broken():
        raise ImportError("no module named pkg.broken")
    good = EP("hello", lambda: types.SimpleNamespace(add_parser=add_parser))
    monkeypatch.setattr(m, "entry_points",
                        lambda group: [good, EP("broken", broken)] if group ==
                        m.COMMANDS_GROUP else [])
    assert m.main(["hello", "--name", "y"]) == 7
    err = capsys.readouterr().err
    assert "'broken'" in err and "ImportError" in err     # said, not swallowed
    with pytest.raises(SystemExit) as e:
        m.main(["hello", "--nam", "y"])                     # no abbreviations here either
    assert e.value.code == 2
