"""The scene registry (issue 15 step 4): scenes as data, found by the command line."""
import json

import pytest

import mps.scenes.registry as registry
from mps.scenes import dam_break
from mps.scenes.registry import SceneEntry, SceneOption


def test_the_registry_finds_every_scene_module():
    found = registry.scenes()
    assert sorted(found) == ["dam-break", "hydrostatic", "weir", "weir-rating"]
    for entry in found.values():
        for o in entry.options:
            assert o.check(o.default) == o.default, (entry.name, o.name)
        assert entry.t_end({}) > 0


def test_options_are_checked_by_their_data():
    weir = registry.get("weir")
    with pytest.raises(ValueError, match=r"slope_deg=50.0 is out of range.*\[0, 45\]"):
        weir.build({"slope_deg": 50.0}, {})
    with pytest.raises(ValueError, match="surges=4"):
        weir.build({"surges": 4}, {})
    with pytest.raises(ValueError, match="no parameter.*'bogus'"):
        weir.build({"bogus": 1}, {})
    with pytest.raises(ValueError, match="scene='tsunami' is not known"):
        registry.get("tsunami")


def test_a_new_scene_is_a_command_without_command_line_code(tmp_path, monkeypatch, capsys):
    """A scene declared only as registry data runs from ``python -m mps`` with its own
    option as a flag and every Params field as flags (no views: the common summary)."""
    column = SceneOption("geometry", "textbook", "which tank", type=str,
                         choices=("textbook",))
    entry = SceneEntry("little-tank", "a test scene", dam_break, options=(column,),
                       t_end=lambda o: 0.01, t_end_text="0.01 s")
    known = registry.scenes()
    monkeypatch.setattr(registry, "scenes", lambda: dict(known, **{entry.name: entry}))
    from mps.cli.main import main
    out = tmp_path / "o"
    code = main(["little-tank", "--geometry", "textbook", "--l0", "0.05", "--beta", "0.9",
                 "--backend", "numpy", "--quiet", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    s = json.loads((out / "summary.json").read_text())
    assert s["params"]["beta"] == 0.9 and s["params"]["l0"] == 0.05
    assert s["files"] == ["result.npz", "summary.json"]
