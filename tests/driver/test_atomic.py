"""The one atomic write (`mps.output.atomic.write_atomic`): all or nothing, no leftovers."""
from __future__ import annotations

import os

import pytest

from mps.output.atomic import file_mode, write_atomic


def test_bytes_text_and_a_writer_land_whole(tmp_path):
    p = tmp_path / "sub" / "a.bin"
    assert write_atomic(p, b"\x00\x01") == str(p) and p.read_bytes() == b"\x00\x01"
    write_atomic(p, "héllo", text=True)
    assert p.read_text(encoding="utf-8") == "héllo"
    write_atomic(p, lambda fh: fh.write(b"abc"))
    assert p.read_bytes() == b"abc"
    assert sorted(os.listdir(p.parent)) == ["a.bin"]


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    p = tmp_path / "a.json"
    p.write_text("old")

    def broken(fh):
        fh.write("half of the new")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        write_atomic(p, broken, text=True, suffix=".json")
    assert p.read_text() == "old" and os.listdir(tmp_path) == ["a.json"]


def test_the_mode_is_mkstemps_unless_asked(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    write_atomic(a, b"x")
    write_atomic(b, b"x", mode=file_mode())
    assert a.stat().st_mode & 0o777 == 0o600
    assert b.stat().st_mode & 0o777 == file_mode()
