"""Issue 27, findings 1 and 6: never delete what the run did not write; nothing created
on refusal; temporary names within the file system's limits.

A run owns a folder only through its marker: the previous set's ``summary.json`` with its
``run_id`` and the ``files`` of the set, exactly those files in the folder.  Every test
puts a user's file beside or inside a run folder and checks it is still there, byte for
byte.  Against the code before this change (ead98e7): the user's files of finding 1 were
deleted (exit 0), a file put into the folder during the run was deleted by the swap, the
250-character name was refused ("File name too long") and ``A/n1/n2/`` was left behind
by a refusal.
"""
from __future__ import annotations

import json
from pathlib import Path

import pytest

import mps.output.result as res
from mps.cli.main import main as cli_main

TINY = ["hydrostatic", "--l0", "0.05", "--t-end", "0.1", "--backend", "numpy", "--quiet"]


def cli(argv, capsys):
    try:
        code = cli_main(argv)
    except SystemExit as e:
        code = e.code
    return code, capsys.readouterr().err


def user_files(folder: Path) -> dict:
    """A user's files, as the issue's tester made them."""
    folder.mkdir(parents=True, exist_ok=True)
    files = {"my-data.json": '{"mine": 1}\n', "thesis.png": "x\n"}
    for n, text in files.items():
        (folder / n).write_text(text)
    return files


def assert_kept(folder: Path, files: dict):
    for n, text in files.items():
        assert (folder / n).read_text() == text, n


def run_id(folder: Path) -> str:
    return json.loads((folder / "summary.json").read_text())["run_id"]


def test_finding1_user_files_in_out_are_refused_before_work(tmp_path, capsys):
    """The issue's case: my-data.json and thesis.png in --out: exit 2 naming --out and
    both files, nothing run, both files kept."""
    out = tmp_path / "f"
    files = user_files(out)
    code, err = cli(["weir", "--l0", "0.04", "--x-end", "7", "--t-end", "0.3",
                     "--out", str(out)], capsys)
    assert code == 2, err
    assert "--out" in err and "my-data.json" in err and "thesis.png" in err, err
    assert "particles" not in err and "Traceback" not in err      # no scene built
    assert_kept(out, files)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f"]     # no temporary folder


def test_user_file_beside_a_previous_set_is_refused(tmp_path, capsys):
    """A run's folder into which the user put a file is no longer a run's set."""
    out = tmp_path / "o"
    assert cli([*TINY, "--out", str(out)], capsys)[0] == 0
    old = run_id(out)
    (out / "notes.json").write_text("mine")
    (out / "sub").mkdir()
    code, err = cli([*TINY, "--out", str(out)], capsys)
    assert code == 2 and "notes.json" in err and "'sub'" in err, err
    assert (out / "notes.json").read_text() == "mine" and (out / "sub").is_dir()
    assert run_id(out) == old


def test_summary_json_of_someone_else_is_no_marker(tmp_path, capsys):
    """A folder of outputs-like names whose summary.json is not a run's (no run_id, or a
    files list that does not match) is refused, not replaced."""
    for k, summary in enumerate([{"mine": 1}, {"run_id": "x", "files": ["summary.json"]},
                                 "not json"]):
        out = tmp_path / f"o{k}"
        out.mkdir()
        (out / "summary.json").write_text(json.dumps(summary) if k < 2 else summary)
        (out / "figure.png").write_text("user's figure")
        code, err = cli([*TINY, "--out", str(out)], capsys)
        assert code == 2 and "figure.png" in err, (k, err)
        assert (out / "figure.png").read_text() == "user's figure"


def test_previous_set_is_replaced_and_user_files_beside_the_folder_kept(tmp_path, capsys):
    """The owned set is replaced as a whole; files beside the run folder are untouched."""
    files = user_files(tmp_path)
    out = tmp_path / "o"
    assert cli([*TINY, "--out", str(out)], capsys)[0] == 0
    first = run_id(out)
    assert cli([*TINY, "--out", str(out)], capsys)[0] == 0
    assert run_id(out) != first
    assert_kept(tmp_path, files)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([*files, "o"])


@pytest.mark.parametrize("exchange", [True, False], ids=["exchange", "rename-aside"])
def test_file_put_into_the_folder_during_the_run_is_kept(tmp_path, capsys, monkeypatch,
                                                         exchange):
    """Finding 1's second half: a file created in the run folder while the run goes.
    Exit 4, the file and the old set kept, no temporary folder left; on both swap paths
    (the atomic exchange, and renaming aside where it does not exist)."""
    out = tmp_path / "o"
    assert cli([*TINY, "--out", str(out)], capsys)[0] == 0
    old = run_id(out)
    if not exchange:
        monkeypatch.setattr(res, "_exchange", lambda a, b: False)
    save = res.Result.save

    def save_and_meddle(self, path):
        (out / "late.txt").write_text("written while the run went")
        return save(self, path)
    monkeypatch.setattr(res.Result, "save", save_and_meddle)
    code, err = cli([*TINY, "--out", str(out)], capsys)
    assert code == 4 and "changed during the run" in err and "late.txt" in err, err
    assert (out / "late.txt").read_text() == "written while the run went"
    assert run_id(out) == old
    assert [p.name for p in tmp_path.iterdir()] == ["o"]


def test_file_of_the_set_edited_during_the_run_is_kept(tmp_path, capsys, monkeypatch):
    """The user edits a file of the previous set while the run goes: refused, exit 4."""
    out = tmp_path / "o"
    assert cli([*TINY, "--out", str(out)], capsys)[0] == 0
    save = res.Result.save

    def save_and_edit(self, path):
        (out / "pressure.png").write_bytes(b"the user's edit")
        return save(self, path)
    monkeypatch.setattr(res.Result, "save", save_and_edit)
    code, err = cli([*TINY, "--out", str(out)], capsys)
    assert code == 4 and "pressure.png" in err, err
    assert (out / "pressure.png").read_bytes() == b"the user's edit"


@pytest.mark.parametrize("exchange", [True, False], ids=["exchange", "rename-aside"])
def test_swap_puts_back_a_folder_that_took_a_user_file_at_the_last_instant(
        tmp_path, monkeypatch, exchange):
    """The last instant between the check and the swap: the folder swapped out holds a
    file of no run, so it is put back (or kept aside) and nothing of it is removed."""
    if not exchange:
        monkeypatch.setattr(res, "_exchange", lambda a, b: False)
    target, new = tmp_path / "o", tmp_path / "new"
    for d, rid in ((target, "old"), (new, "new")):
        d.mkdir()
        (d / "summary.json").write_text(json.dumps({"run_id": rid,
                                                    "files": ["summary.json"]}))
    (target / "mine.txt").write_text("mine")
    with pytest.raises(OSError):
        res.replace_folder(str(new), str(target))
    kept = [p for p in tmp_path.rglob("mine.txt")]
    assert len(kept) == 1 and kept[0].read_text() == "mine"
    if exchange:
        assert kept[0] == target / "mine.txt" and run_id(target) == "old"


def test_finding6_long_legal_name_is_written(tmp_path, capsys):
    """A legal 250-character --out: the run is written, the temporary name fits."""
    out = tmp_path / ("n" * 250)
    code, err = cli([*TINY, "--out", str(out)], capsys)
    assert code == 0, err
    assert (out / "summary.json").exists()
    assert [p.name for p in tmp_path.iterdir()] == [out.name]
    folder = res.OutputFolder(out, open=False)
    assert len(folder._prefix()) + 24 <= 255


def test_name_over_the_limit_is_refused_before_work(tmp_path, capsys):
    code, err = cli([*TINY, "--out", str(tmp_path / ("n" * 300))], capsys)
    assert code == 2 and "--out" in err and "limit" in err, err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args", [
    ["weir", "--x-end", "6.05"],                   # a scene option, refused by the build
    ["hydrostatic", "--t-end", "50", "--max-steps", "10"],      # the step budget
    ["weir", "--ensemble", "2", "--surges", "2"],  # an ensemble flag (a view's check)
], ids=["scene", "budget", "ensemble"])
def test_finding6_nothing_created_on_refusal(tmp_path, capsys, args):
    """``weir --x-end 6.05 --out A/n1/n2/out`` exited 2 and left A/n1/n2/."""
    code, err = cli([*args, "--out", str(tmp_path / "A" / "n1" / "n2" / "out")], capsys)
    assert code == 2 and "Traceback" not in err, err
    assert list(tmp_path.iterdir()) == []


def test_open_failure_removes_the_parents_it_made(tmp_path, monkeypatch):
    """A failure while opening (here the space probe) leaves no parent behind."""
    def no_space(*a, **k):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(res.tempfile, "mkdtemp", no_space)
    with pytest.raises(ValueError, match="No space left"):
        res.OutputFolder(tmp_path / "a" / "b" / "out")
    assert list(tmp_path.iterdir()) == []
