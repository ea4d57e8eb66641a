"""A running step budget for runs under the adaptive step (issue 27, gap 3).

Under the adaptive step the driver takes dt = min(dt_max, courant l0 / (|u|max + g dt)),
so how many steps a run needs is known only as it goes: a run whose step collapses (one
particle shot off at hundreds of m/s, a step retried down to nothing) would run on for
hours.  `StepBudget` watches the run as a gauge (``record(t, state)`` after every step:
the step's dt is the time it advanced) and is the run's ``cancel()``: it stops the run

- when its step count reaches the budget, or
- when, for `STREAK` steps in a row, the current dt kept to t_end would take it past the
  budget (steps so far + (t_end - t) / dt > budget): the step has collapsed.

The budget of a run to ``t_end`` at particle size l0 and Courant number C:

    budget = min(cap, max(ceil(t_end / dt_max), t_end * SPEED / (C * l0)))

the steps a run needs when the fastest water moves at `SPEED` throughout.  Why SPEED =
21 m/s: the ladder's members (results/ladder/members: the paper's weir scene, 3 s, the
adaptive step at C = 0.2, dt_max = 1 ms) whose step the Courant rule set (l0 <= 0.02 m;
at 0.04 m every member took the 1 ms step, exactly 3,000 steps) needed steps * C * l0 /
t_end, the mean speed the rule stepped them at, of at most `LADDER_SPEED` = 5.02 m/s
(l0 = 0.00625 m: 11,602-12,052 steps; 0.01 m: 7,006-7,380; 0.0125 m: at most 5,724;
0.02 m: 3,679), and water falling the scene's whole height (about 1.8 m) reaches
sqrt(2 g 1.8) = 5.9 m/s.  21 m/s is at least 4x the measured pace: every committed ladder
member used at most 26% of its budget (0.025 m: 3,256 of 12,600; 0.00625 m: 12,052 of
50,400; 0.01 m: 7,380 of 31,500), 38% at 0.04 m (3,000 of 7,875, the fixed 1 ms floor), so no healthy member is
stopped, and a member whose step collapses stops within `STREAK` steps of the collapse
instead of after hours.  ``cap`` is the command line's step budget (``--max-steps``,
default `CAP`).
"""
from __future__ import annotations

import math

import numpy as np

from mps.physics.kinds import FLUID

#: the speed whose Courant steps a run is given [m/s] (module docstring)
SPEED = 21.0
#: the measured speed of the ladder's worst Courant-stepped member (l0 <= 0.02 m),
#: steps * courant * l0 / t_end [m/s]
LADDER_SPEED = 5.02
#: a collapsed step is one kept this many steps in a row
STREAK = 100
#: the largest budget (the command line's default --max-steps)
CAP = 1_000_000


def check_cap(cap) -> int:
    """``max_steps``, the budget's cap: a whole number >= 1 (ValueError naming it)."""
    if isinstance(cap, bool) or not isinstance(cap, (int, np.integer)) or cap < 1:
        raise ValueError(f"max_steps={cap!r} must be a whole number of steps >= 1")
    return int(cap)


def budget_of(t_end: float, params, cap: int = CAP) -> int:
    """The step budget of a run to ``t_end`` under ``params`` (module docstring)."""
    from mps.params import Params
    if not isinstance(params, Params):
        raise ValueError(f"params={params!r} must be a mps.params.Params")
    if isinstance(t_end, bool) or not isinstance(t_end, (int, float, np.floating)) or \
            not (math.isfinite(t_end) and t_end > 0):
        raise ValueError(f"t_end={t_end!r} must be a finite time > 0 [s]")
    fixed = math.ceil(t_end / params.dt - 1e-9)
    if not params.adaptive_dt:
        return min(cap, fixed)
    return int(min(cap, max(fixed, math.ceil(t_end * SPEED / (params.courant * params.l0)))))


class StepBudget:
    """The running step budget of one adaptive run: a gauge and its ``cancel()``.

    ``tripped`` is True once the run should stop; ``message`` then says when (time,
    step), where (the fastest fluid particle, which sets the step), the dt and the limit.
    ``peak`` is the largest projected step count seen (steps so far + rest / dt), for the
    record: how close a healthy run came."""

    name = "step_budget"

    def __init__(self, t_end: float, params, cap: int = CAP, streak: int = STREAK):
        self.cap = check_cap(cap)
        self.limit = budget_of(t_end, params, self.cap)
        self.t_end, self.params = float(t_end), params
        self.streak = int(streak)
        self.k = -1
        self.t = None
        self.run_of = 0                   # steps in a row projected past the limit
        self.peak = 0.0
        self.tripped = False
        self.message = ""

    # the gauge side -------------------------------------------------------------------
    def record(self, t, state):
        t = float(t)
        self.k += 1
        if self.t is None or self.tripped:
            self.t = t
            return
        dt = t - self.t
        self.t = t
        rest = max(self.t_end - t, 0.0)
        projected = self.k + (rest / dt if dt > 0 else (math.inf if rest > 0 else 0.0))
        if rest > 0:
            self.peak = max(self.peak, projected)
        self.run_of = self.run_of + 1 if projected > self.limit and rest > 0 else 0
        if self.k >= self.limit and rest > 0:
            self._trip(state, t, dt, f"it has taken {self.k:,} steps, the budget")
        elif self.run_of >= self.streak:
            self._trip(state, t, dt, f"the adaptive step collapsed: for {self.run_of} steps "
                       f"in a row its dt would need about {min(projected, 1e18):,.0f} steps "
                       f"to reach t_end, over the budget")

    def series(self):
        return {}

    # the cancel side ------------------------------------------------------------------
    def __call__(self) -> bool:
        return self.tripped

    def facts(self) -> dict:
        """For a member's record: the limit, the steps and the largest projection."""
        return dict(limit=self.limit, steps=max(self.k, 0), peak_projected=int(
            min(self.peak, 1e18)), speed=SPEED, tripped=self.tripped)

    def _trip(self, state, t, dt, why):
        p = self.params
        where = ""
        fluid = state.kind == FLUID
        if fluid.any():
            speed = np.where(fluid, np.hypot(state.vel[:, 0], state.vel[:, 1]), -1.0)
            i = int(np.argmax(speed))
            x, y = state.pos[i]
            where = (f"; the fastest fluid particle, {i}, moves at {speed[i]:.3g} m/s at "
                     f"x={x:.4g} m, y={y:.4g} m")
        self.tripped = True
        self.message = (
            f"stopped by the step budget at t={t:.4f} s of {self.t_end:g} s, step "
            f"{self.k:,}, dt={dt:.3g} s (at most {p.dt:g} s, courant={p.courant:g}, "
            f"l0={p.l0:g} m){where}: {why} of {self.limit:,} steps (the steps of water "
            f"at {SPEED:g} m/s throughout under the Courant rule, 4x the fastest healthy "
            f"ladder member's {LADDER_SPEED:g} m/s, at most max_steps={self.cap:,})")
