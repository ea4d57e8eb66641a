"""Issue 27 re-check, bad API calls beyond last session's list: each a ValueError naming
the argument before any work.

Against 4311317: ``sweep(out=<a file>)``, ``out="/dev/null"`` and ``out=<file>/x`` ran a
member and then raised NotADirectoryError; ``run(..., cancel="x")``, ``progress=5``,
``gauges=5`` and ``gauges=[object()]`` raised TypeError / AttributeError at the first
step; ``execute(..., stopped="x")`` a TypeError (11 of 37 new API cases)."""
from __future__ import annotations

import math

import pytest

from mps.driver.budget import StepBudget, budget_of
from mps.driver.simulate import run
from mps.ensemble import execute
from mps.ensemble.member import member_specs
from mps.run import make_spec
from mps.scenes.weir import weir_surge
from mps.sweep import sweep

SWEEP = dict(l0s=[0.1], pond="on", count=1, t_end=0.05, backend="numpy", plot=False,
             workers=1)


def _never(spec):                      # a member function that must not be reached
    raise AssertionError("a member ran")


@pytest.fixture(scope="module")
def scene():
    return weir_surge(l0=0.1, x_end=7.0)


@pytest.mark.parametrize("where", ["file", "under-file", "dev-null", "members-file"])
def test_sweep_refuses_an_out_that_is_not_a_folder_before_any_member(where, tmp_path):
    f = tmp_path / "a-file"
    f.write_text("x")
    out = {"file": f, "under-file": f / "x", "dev-null": "/dev/null",
           "members-file": tmp_path / "o"}[where]
    if where == "members-file":
        out.mkdir()
        (out / "members").write_text("x")
    with pytest.raises(ValueError, match="out="):
        sweep(out=str(out), fn=_never, **SWEEP)
    assert f.read_text() == "x"


def test_sweep_and_execute_refuse_a_stop_that_is_not_a_function(tmp_path):
    with pytest.raises(ValueError, match="stopped="):
        sweep(out=str(tmp_path / "o"), stopped=5, fn=_never, **SWEEP)
    assert not (tmp_path / "o").exists()
    spec = member_specs(make_spec("weir", dict(x_end=7.0), dict(l0=0.1), t_end=0.05,
                                  backend="numpy"))
    for kw, name in ((dict(stopped="x"), "stopped="), (dict(on_result=3), "on_result="),
                     (dict(fn=None), "fn=")):
        with pytest.raises(ValueError, match=name):
            execute(spec, workers=1, **kw)


@pytest.mark.parametrize("kw, name", [
    (dict(cancel="x"), "cancel="), (dict(progress=5), "progress="),
    (dict(gauges=5), "gauges="), (dict(gauges=[object()]), "gauges: "),
    (dict(gauges="front"), "gauges="),
])
def test_run_refuses_callbacks_that_are_not(kw, name, scene):
    with pytest.raises(ValueError, match=name):
        run(scene, 0.01, backend="numpy", **kw)


def test_the_budget_refuses_nonsense(scene):
    with pytest.raises(ValueError, match="t_end="):
        StepBudget(math.nan, scene.params)
    with pytest.raises(ValueError, match="t_end="):
        budget_of(-1.0, scene.params)
    with pytest.raises(ValueError, match="params="):
        budget_of(1.0, None)
