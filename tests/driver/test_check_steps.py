"""t_end against dt is checked in one place (`mps.run.check_steps`): the command line's
check before any work (`mps.cli.flags.check_times`) and the driver's before a run
(`mps.driver.simulate.run`) are that one function, so they cannot disagree."""
from __future__ import annotations

import math

import pytest

from mps.cli import flags
from mps.driver.simulate import run
from mps.params import Params
from mps.run import STEPS_MAX, check_steps
from mps.scenes.tank import hydrostatic_tank


def test_the_steps_are_t_end_over_dt_rounded_up():
    p = Params(dt=0.001)
    for t_end in (0.001, 0.3, 0.3005, 2.0):
        assert check_steps(t_end, p) == math.ceil(round(t_end / 0.001, 9))


def test_shorter_than_one_step_and_over_the_budget_are_refused_naming_them():
    p = Params(dt=0.01)
    with pytest.raises(ValueError, match=r"t_end=0.005 s is shorter than one time step "
                                         r"\(dt=0.01 s\)"):
        check_steps(0.005, p)
    assert check_steps(0.005, p, one_step=False) == 1
    with pytest.raises(ValueError, match=r"needs 300 steps, over the step budget of 100: "
                                         r"raise max_steps, raise dt or shorten t_end"):
        check_steps(3.0, p, 100)
    with pytest.raises(ValueError, match="needs at least 300 steps"):
        check_steps(3.0, p.replace(adaptive_dt=True), 100)


def test_the_command_line_check_is_the_same_check_naming_its_flags():
    p = Params(dt=0.01)
    for args in ((0.005, p, 10), (3.0, p, 100)):
        with pytest.raises(ValueError) as cli:
            flags.check_times(*args)
        with pytest.raises(ValueError) as one:
            check_steps(*args, flags=True)
        assert str(cli.value) == str(one.value)
        assert "--t-end" in str(cli.value)
    assert flags.check_times(3.0, p, 300) == 300


def test_the_driver_refuses_a_fixed_step_run_past_its_budget_before_stepping():
    scene = hydrostatic_tank(l0=0.05)
    dt = 1e-5
    t_end = 2 * STEPS_MAX * dt                      # twice the budget: 2e8 steps
    with pytest.raises(ValueError, match="200,000,000 steps, over the step budget of "
                                         "100,000,000"):
        run(scene, t_end, params=scene.params.replace(dt=dt), backend="numpy")


def test_the_command_line_checks_a_params_range_once_naming_the_flag(monkeypatch):
    """dt's range is `Params`' own, checked once on the command line's path (by
    `mps.run.make_spec`, the error naming the flag), then the command line's floor."""
    import argparse

    import mps.run as run_mod
    from mps.scenes.registry import get
    seen = []

    class Counting(run_mod.Params):            # Params, each construction noted
        def __init__(self, **kw):
            seen.append(kw)
            super().__init__(**kw)
    monkeypatch.setattr(run_mod, "Params", Counting)
    monkeypatch.setattr(flags, "Params", Counting)   # the command line's own checks too
    spec = flags.spec_of(get("hydrostatic"), argparse.Namespace(dt=0.002, t_end=None,
                                                                backend="numpy"))
    assert spec.params_dict == {"dt": 0.002}
    assert [kw for kw in seen if "dt" in kw] == [{"dt": 0.002}]
    with pytest.raises(ValueError, match=r"^--dt: dt=-1"):
        flags.spec_of(get("hydrostatic"), argparse.Namespace(dt=-1.0, t_end=None,
                                                             backend="numpy"))
    with pytest.raises(ValueError, match=r"^--dt: dt=1e-09 s is below the lower bound"):
        flags.spec_of(get("hydrostatic"), argparse.Namespace(dt=1e-9, t_end=None,
                                                             backend="numpy"))
