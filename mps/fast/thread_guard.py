"""Threads that do not collapse: the rule that chooses, step by step, between the threaded
and the serial step of ``NumbaBackend(threads=K)`` from the wall times the steps took.

Why a guard.  A threaded step is some 100 parallel regions (two per CG iteration, one per
row stage), and a region ends when its slowest thread does.  When another process holds
a core, one of the two threads waits behind it at every region: measured on this 2-vCPU
VM (class scene, 100 steps, a busy-loop subprocess beside the run), numba's OpenMP layer
with its default spin-wait took 36-44 s where the serial run took 1.4-2.0 s (20-30x);
with ``OMP_WAIT_POLICY=PASSIVE`` 0.3-1.1 s (the engine now spins briefly first,
`mps.fast.threaded.prefer_short_wait`),
numba's workqueue layer 1.5-3.4 s.  No layer is safe from a machine that is busier than
it has cores, so the backend times its own steps and steps serially while threads lose.

The rule (`ThreadGuard`; no clock of its own: the caller passes each step's seconds, so
the tests drive it with made-up times):

- *probe*: serial and threaded steps in turns, ``pairs`` of each.  The first serial and
  the first threaded step of a run are not counted: they load the compiled kernels,
  build the lists, start the thread pool (the backend waives the threaded one when its
  kernels are loaded already, `warmed`: a threaded step beside a hog is costly).  The ratio
  r = median threaded / median serial decides; sooner if the threaded steps are plainly
  slower: two with a median above ``plain`` times the serial median, or one above
  ``extreme`` times it (a collapse needs no more samples; one step held up by the
  machine's other work, which happens at 3-10x on a loaded VM, does not decide alone).
- r < 1: *threads* for ``hold`` steps (doubling, up to ``max_hold``, while threads keep
  winning).  While they run, the median of the last ``pairs`` threaded steps is watched:
  above ``watch`` times the probe's serial median (a hog started, the host took a vCPU)
  a new probe starts at once.
- r >= 1: *serial* for at least ``hold`` steps (doubling while threads keep losing), and
  long enough that the threaded steps of the probe cost at most ``budget`` of the time:
  (r - 1) x (threaded steps of the probe) / hold <= budget.  Then a new probe.

So a run on a quiet machine loses at most the probe's serial steps to the guard (1 in
``hold`` / ``pairs``), and a run beside a hog that makes threads 30x slower pays for one
threaded step in ``30 / budget`` serial ones.  What it cannot avoid is the first counted
threaded step: with libgomp's spin-wait a collapsed step cost 10-100x a serial one
(40-130 ms on the class scene), which is 1.6-1.7x the serial time of a 250-step run
(`benchmarks.hog`, 2026-12-17, load ~6.5); with the passive wait the engine asks for,
the guarded run took 1.07x the serial one beside the hog and 1.07x without it.
"""
from __future__ import annotations

import statistics


class ThreadGuard:
    """Chooses threaded or serial for each step (see the module docstring).

    Call `threaded_next` before a step and `record` after it with what was run and the
    step's wall seconds.  ``events`` lists the decisions (dicts: ``step``, ``threads``
    (the mode chosen), ``ratio`` (threaded / serial of the probe), ``hold`` (steps until
    the next probe)); `summary` says them in one line."""

    def __init__(self, pairs=3, hold=100, max_hold=3200, budget=0.05, plain=3.0,
                 extreme=10.0, watch=1.5):
        if not (isinstance(pairs, int) and pairs >= 1):
            raise ValueError(f"pairs={pairs!r}: must be an integer >= 1")
        if not (isinstance(hold, int) and hold >= 1 and max_hold >= hold):
            raise ValueError(f"hold={hold!r}, max_hold={max_hold!r}: need 1 <= hold <= "
                             f"max_hold")
        if not 0.0 < budget < 1.0:
            raise ValueError(f"budget={budget!r}: must be in (0, 1)")
        if not (plain > 1.0 and watch > 1.0 and extreme >= plain):
            raise ValueError(f"plain={plain!r}, extreme={extreme!r}, watch={watch!r}: "
                             f"need plain > 1, extreme >= plain, watch > 1")
        self.pairs, self.hold0, self.max_hold = pairs, hold, max_hold
        self.budget, self.plain, self.extreme, self.watch = budget, plain, extreme, watch
        self.step = 0                    # steps recorded so far
        self.mode = "probe"
        self.left = 0                    # steps left in a threads/serial hold
        self._serial, self._threaded = [], []   # the probe's samples [s]
        self._recent = []                # threaded steps of a threads hold [s]
        self._ref = None                 # the last probe's serial median [s]
        self._hold = {"threads": hold, "serial": hold}
        self._warm = {False: False, True: False}
        self.events = []
        self.threaded_steps = 0
        self.serial_steps = 0

    def warmed(self, threaded: bool) -> None:
        """Say that the first step of this kind needs no warm-up (its kernels are loaded,
        the thread pool runs): it is counted like any other."""
        self._warm[bool(threaded)] = True

    def threaded_next(self) -> bool:
        """True if the next step should run on threads."""
        if self.mode == "probe":
            if not self._warm[False]:
                return False                        # the warm-up steps, not counted
            if not self._warm[True]:
                return True
            return len(self._threaded) < len(self._serial)    # S, T, S, T, ...
        return self.mode == "threads"

    def record(self, threaded: bool, seconds: float) -> None:
        """The step just taken ran threaded (or not) and took ``seconds`` of wall time."""
        self.step += 1
        if threaded:
            self.threaded_steps += 1
        else:
            self.serial_steps += 1
        if not self._warm[bool(threaded)]:
            self._warm[bool(threaded)] = True       # warm-up, not counted
            return
        if self.mode == "probe":
            (self._threaded if threaded else self._serial).append(float(seconds))
            self._after_probe_sample(threaded, float(seconds))
        elif self.mode == "threads":
            if threaded:
                self._recent.append(float(seconds))
                self._recent = self._recent[-self.pairs:]
                if len(self._recent) == self.pairs and \
                        statistics.median(self._recent) > self.watch * self._ref:
                    self._start_probe()
                    return
            self._count_down()
        else:
            self._count_down()

    def _after_probe_sample(self, threaded, seconds):
        # a threaded sample always follows a serial one (S, T, S, T, ...)
        if not (threaded and self._serial):
            return
        s, t = statistics.median(self._serial), self._threaded
        if len(t) >= self.pairs or seconds > self.extreme * s or \
                (len(t) >= 2 and statistics.median(t) > self.plain * s):
            self._decide()

    def _decide(self):
        s = statistics.median(self._serial)
        t = statistics.median(self._threaded)
        r = t / s if s > 0 else float("inf")
        self._ref = s
        if r < 1.0:
            mode = "threads"
            hold = self._hold["threads"]
            self._hold = {"threads": min(2 * hold, self.max_hold), "serial": self.hold0}
        else:
            mode = "serial"
            # what the probe's threaded steps cost (median: one held-up step is no cost
            # of threads)
            spent = len(self._threaded) * (t - s)
            pay = int(spent / (self.budget * s)) + 1 if s > 0 else self.max_hold
            hold = max(self._hold["serial"], min(pay, self.max_hold))
            self._hold = {"threads": self.hold0,
                          "serial": min(2 * self._hold["serial"], self.max_hold)}
        self.mode, self.left = mode, hold
        self._recent = []
        self.events.append(dict(step=self.step, threads=mode == "threads", ratio=r,
                                hold=hold))

    def _start_probe(self):
        self.mode = "probe"
        self._serial, self._threaded, self._recent = [], [], []
        self.events.append(dict(step=self.step, threads=None, ratio=None, hold=0))

    def _count_down(self):
        self.left -= 1
        if self.left <= 0:
            self._start_probe()

    def summary(self) -> str:
        """What the guard did, in one line: each change of mode with its step and ratio."""
        parts, last = [], None
        for e in self.events:
            if e["threads"] is None:
                continue
            if e["threads"] == last:
                continue
            last = e["threads"]
            verb = "stayed on threads" if e["threads"] else "fell back to serial"
            if parts and e["threads"]:
                verb = "back on threads"
            how = "faster" if e["ratio"] < 1.0 else "slower"
            fac = 1.0 / e["ratio"] if e["ratio"] < 1.0 else e["ratio"]
            parts.append(f"{verb} at step {e['step']} (threaded steps {fac:.1f}x {how} "
                         f"than serial)")
        if not parts:
            parts.append("no decision yet (still probing)")
        return (f"threads: {'; '.join(parts)}; {self.threaded_steps} threaded and "
                f"{self.serial_steps} serial steps")

    def report(self) -> dict:
        """The guard's record for a run's metadata."""
        return dict(summary=self.summary(), threaded_steps=self.threaded_steps,
                    serial_steps=self.serial_steps,
                    decisions=[dict(e) for e in self.events if e["threads"] is not None])
