"""Issue 27, gap 3: a running step budget for adaptive members (`mps.driver.budget`).

A member whose adaptive step collapses, or whose step count heads past the budget, stops
saying when (time, step), where (the fastest particle), the dt and the limit; it keeps
what it had, and a sweep records it as failed with that message and goes on.  The
default budget is checked against the ladder's committed members (results/ladder): none
of them comes near it.

Against the code before this change (4311317): an adaptive member had no running budget
at all (it ran to t_end however many steps that took), so the member of
``test_a_member_over_its_budget_stops_and_says_why`` ran on to "ok".
"""
from __future__ import annotations

import functools
import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from mps.driver.budget import CAP, LADDER_SPEED, SPEED, STREAK, StepBudget, budget_of
from mps.params import Params

ROOT = Path(__file__).resolve().parents[2]
LADDER = ROOT / "results" / "ladder" / "members"


def _state(n=3, speed=1.0):
    vel = np.zeros((n, 2))
    vel[-1, 0] = speed
    return SimpleNamespace(pos=np.tile([1.0, 0.5], (n, 1)), vel=vel,
                           kind=np.zeros(n, dtype=np.int8))


def _feed(budget, dts, speed=1.0):
    """Record t = 0 and one step per dt; the step at which the budget tripped, or None."""
    t = 0.0
    budget.record(t, _state())
    for k, dt in enumerate(dts, 1):
        t += dt
        budget.record(t, _state(speed=speed))
        if budget():
            return k
    return None


def test_the_default_budget_leaves_every_ladder_member_far_from_it():
    """Every committed ladder member (3 s, the adaptive step at courant 0.2, dt_max 1 ms)
    used at most 26% of its budget (38% at 0.04 m, the fixed 1 ms floor); the speed the
    Courant rule stepped the members at (l0 <= 0.02 m) is the module's LADDER_SPEED."""
    files = sorted(LADDER.glob("*.json"))
    assert files
    worst_speed, worst_share, worst_fixed = 0.0, 0.0, 0.0
    for f in files:
        d = json.loads(f.read_text())
        rec, spec = d["record"], d["spec"]
        l0 = spec["scene_kwargs"]["l0"] if "scene_kwargs" in spec else \
            dict(spec["run"]["params"])["l0"]
        p = Params(l0=l0, dt=0.001, adaptive_dt=True)
        assert rec["status"] == "ok" and math.isclose(rec["t_reached"], 3.0, abs_tol=1e-6)
        share = rec["steps"] / budget_of(3.0, p)
        if l0 <= 0.02:
            worst_speed = max(worst_speed, rec["steps"] * p.courant * l0 / 3.0)
        if l0 < 0.04:
            worst_share = max(worst_share, share)
        else:
            assert rec["steps"] == 3000                  # the 1 ms step all the way
            worst_fixed = max(worst_fixed, share)
    assert LADDER_SPEED - 0.01 <= worst_speed <= LADDER_SPEED + 0.005   # the docstring's
    assert SPEED >= 4 * LADDER_SPEED
    assert worst_share <= 0.26 and worst_fixed <= 0.4
    # the budget of the finest rung yet to run (0.00625 m) against its expected steps
    p = Params(l0=0.00625, dt=0.001, adaptive_dt=True)
    assert budget_of(3.0, p) >= 3.5 * 3.0 * LADDER_SPEED / (p.courant * p.l0)


def test_the_budget_formula_and_its_cap():
    p = Params(l0=0.01, dt=0.001, adaptive_dt=True)
    assert budget_of(3.0, p) == 31_500                   # 3 s x 21 m/s / (0.2 x 0.01 m)
    assert budget_of(3.0, p, cap=1000) == 1000
    assert budget_of(3.0, Params(l0=0.2, dt=0.001, adaptive_dt=True)) == 3000  # t_end / dt
    tiny = Params(l0=0.01, dt=0.001, adaptive_dt=True, courant=1e-9)
    assert budget_of(3.0, tiny) == CAP                   # never more than the cap
    with pytest.raises(ValueError, match="max_steps"):
        StepBudget(3.0, p, cap=0)
    with pytest.raises(ValueError, match="max_steps"):
        StepBudget(3.0, p, cap=10.5)


def test_a_steady_step_never_trips_and_a_collapse_trips_within_the_streak():
    p = Params(l0=0.01, dt=0.001, adaptive_dt=True)
    b = StepBudget(3.0, p)
    assert _feed(b, [4e-4] * 7500) is None               # a ladder-like pace to t_end
    assert not b.tripped and b.peak < b.limit / 3
    # a brief dip (a splash particle, a retried step) is not a collapse
    b = StepBudget(3.0, p)
    assert _feed(b, [4e-4] * 100 + [1e-7] * (STREAK - 1) + [4e-4] * 200) is None
    # the step collapses at step 101: stopped STREAK steps later, saying when/where/why
    b = StepBudget(3.0, p)
    k = _feed(b, [4e-4] * 100 + [1e-7] * 10 * STREAK, speed=250.0)
    assert k == 100 + STREAK
    m = b.message
    for words in ("t=0.0400 s of 3 s", f"step {k:,}", "dt=1e-07 s", "31,500 steps",
                  "collapsed", "250 m/s", "x=1 m, y=0.5 m"):
        assert words in m, (words, m)


def test_the_count_itself_is_a_limit():
    """A pace that projects just under the budget all the way still stops at the limit."""
    p = Params(l0=0.01, dt=0.001, adaptive_dt=True)
    b = StepBudget(3.0, p, cap=500)
    k = _feed(b, [3.0 / 1000] * 1000)     # projects 1000 > 500 from the start: collapse
    assert k == STREAK
    b = StepBudget(3.0, p, cap=500, streak=10 ** 9)   # only the count can stop it
    k = _feed(b, [3.0 / 1000] * 1000)
    assert k == 500 and "it has taken 500 steps" in b.message


ADAPTIVE = dict(x_end=7.0)


def _member(t_end=1.0, l0=0.1):
    """A coarse weir member under the adaptive step (about 130 steps at 0.1 m, 280 at
    0.05 m: the Courant rule sets dt, at most 10 ms)."""
    from mps.ensemble.member import member_specs
    from mps.run import make_spec
    run = make_spec("weir", ADAPTIVE, dict(l0=l0, adaptive_dt=True, dt=0.01),
                    t_end=t_end, backend="numpy")
    return member_specs(run)[0]


def test_a_member_over_its_budget_stops_and_says_why():
    from mps.ensemble.member import run_member
    spec = _member(l0=0.05)
    ok = run_member(spec)
    assert ok["status"] == "ok" and ok["step_budget"]["tripped"] is False
    steps = ok["steps"]
    assert steps >= STREAK + 20
    cap = steps - STREAK - 10                   # too few for this member
    rec = run_member(spec, max_steps=cap)
    assert rec["status"] == "step-budget", rec["message"]
    assert "stopped by the step budget" in rec["message"]
    assert f"{cap:,} steps" in rec["message"]
    assert rec["t_reached"] < spec.t_end and rec["steps"] <= cap
    assert rec["peak_ratio"] is None and rec["hydrograph"]["t"]      # kept what it had
    assert rec["step_budget"]["tripped"] is True


def test_a_sweep_records_a_member_stopped_by_its_budget_as_failed_and_goes_on(tmp_path):
    from mps.ensemble.member import run_member
    from mps.sweep import sweep
    kw = dict(adaptive_dt=True, dt=0.01)
    # measure both members' steps, then give them a budget between the two
    coarse, fine = (run_member(_member(l0=l0)) for l0 in (0.1, 0.05))
    assert coarse["steps"] + STREAK < fine["steps"]
    cap = (coarse["steps"] + fine["steps"]) // 2
    table = sweep([0.1, 0.05], "on", 1, str(tmp_path), t_end=1.0, backend="numpy",
                  scene="weir_surge", scene_kwargs=dict(kw, x_end=7.0), plot=False,
                  fn=functools.partial(run_member, max_steps=cap), workers=1)
    rows = {r["l0"]: r["pond"] for r in table["rows"]}
    assert rows[0.1]["finished"] == 1 and not rows[0.1]["failed"]
    assert rows[0.05]["finished"] == 0
    (f,) = rows[0.05]["failed"]
    assert f["status"] == "step-budget" and "stopped by the step budget" in f["message"]
    files = sorted(p.name for p in (tmp_path / "members").glob("*.json"))
    assert files == ["l0=0.1_pond_0000.json"]          # a rerun with a larger budget runs it
    assert (tmp_path / "convergence.json").exists()
