"""The validations on the command line (`python -m mps dam-break --geometry wet-bed`,
`python -m mps weir-rating`): bad input exits 2 naming the parameter and what is allowed,
before anything runs; a short run writes result.npz and summary.json with the
validation's keys."""
import json

import pytest

from mps.cli.main import main
from mps.output.result import Result


@pytest.mark.parametrize("argv, words", [
    (["--h0", "0.1", "--h1", "0.1"], ["h1", "h0"]),
    (["--h0", "0.1", "--h1", "0.2"], ["h1", "h0"]),
    (["--h0", "0.1", "--h1", "0"], ["h1"]),
    (["--h0", "0.1", "--h1", "-0.01"], ["h1"]),
    (["--h0", "0.1", "--h1", "0.005", "--l0", "0.005"], ["h1", "2 l0"]),
])
def test_wet_bed_bad_input(tmp_path, capsys, argv, words):
    out = tmp_path / "out"
    assert main(["dam-break", "--geometry", "wet-bed", "--out", str(out)] + argv) == 2
    err = capsys.readouterr().err
    for w in words:
        assert w in err
    assert not out.exists()


def test_depths_refused_with_a_dry_bed(tmp_path, capsys):
    assert main(["dam-break", "--h0", "0.1", "--out", str(tmp_path / "o")]) == 2
    assert "wet-bed" in capsys.readouterr().err


@pytest.mark.parametrize("argv, words", [
    (["--head", "0.3"], ["head", "wall_height", "must be in"]),
    (["--weir-thickness", "0.015", "--l0", "0.01"], ["weir_thickness", "at least 2 l0"]),
    (["--head", "0.01", "--l0", "0.01"], ["head", "2 l0"]),
    (["--head", "-0.1"], ["head"]),
])
def test_weir_rating_bad_input(tmp_path, capsys, argv, words):
    out = tmp_path / "out"
    assert main(["weir-rating", "--out", str(out)] + argv) == 2
    err = capsys.readouterr().err
    for w in words:
        assert w in err
    assert not out.exists()


def test_weir_rating_short_run_writes_its_outputs(tmp_path):
    out = tmp_path / "out"
    assert main(["weir-rating", "--l0", "0.02", "--head", "0.08", "--t-end", "0.1",
                 "--quiet", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "ok" and s["t_reached"] == pytest.approx(0.1)
    # 0.1 s is inside the first wave: no quasi-steady point yet, said so
    assert s["rating_rms_error"] is None and "quasi-steady" in s["rating_note"]
    r = Result.load(out / "result.npz")
    assert "q_count" in r.extra and "depth" in r.extra
    assert (out / "rating.png").stat().st_size > 0


def test_wet_bed_short_run_writes_its_outputs(tmp_path):
    out = tmp_path / "out"
    assert main(["dam-break", "--geometry", "wet-bed", "--h0", "0.1", "--h1", "0.045",
                 "--l0", "0.01", "--t-end", "0.05", "--quiet", "--out", str(out)]) == 0
    saved = json.loads((out / "summary.json").read_text())
    for key in ("bore_speed", "bore_height", "bore_speed_stoker", "bore_height_stoker",
                "bore_speed_error", "bore_height_error"):
        assert key in saved
    # Stoker at h1/h0 = 0.45: h2/h0 = 0.695 (mps.validation.stoker_wet_bed, unit-tested)
    assert saved["bore_height_stoker"] == pytest.approx(0.0695, abs=1e-3)
    assert saved["bore_speed"] is None and "t_end" in saved["bore_note"]
    assert (out / "result.npz").exists() and (out / "bore.png").stat().st_size > 0
