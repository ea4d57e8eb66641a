"""Issue 27 re-check: a scene option refused by the scene's own checks names the command
line's flag, as every other refusal does (``--slope: slope_deg=-5.0 is out of range``).

Against 4311317 the message named only the option (``slope_deg=-5.0 is out of range``,
``x_end=6.05 m ends inside the weir``): the re-run of the tester's bad-input table found
6 of 96 refusals that did not name the flag given."""
from __future__ import annotations

import pytest

from mps.cli.main import main

WEIR = ["weir", "--l0", "0.04", "--x-end", "7", "--t-end", "0.05", "--backend", "numpy",
        "--quiet"]


@pytest.mark.parametrize("extra, flag", [
    (["--slope", "-5"], "--slope"), (["--slope", "90"], "--slope"),
    (["--slope", "nan"], "--slope"), (["--x-end", "6.05"], "--x-end"),
    (["--x-end", "11"], "--x-end"), (["--x-end", "nan"], "--x-end"),
])
def test_a_refused_scene_option_names_its_flag(extra, flag, tmp_path, capsys):
    out = tmp_path / "a" / "b"
    assert main(WEIR + extra + ["--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"error: {flag}: " in err, err
    assert "Traceback" not in err and not (tmp_path / "a").exists()
