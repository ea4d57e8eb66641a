"""One scene command: check everything, run, write the set, say how it ended.

Order: the flags on their own (ranges, lower bounds), the output folder (probed for
writing), the scene (built: its own checks and the particle budget), the simulated time
and the step budget, the views' own needs; only then the run.  SIGINT and SIGTERM stop
the run at the end of the current step (`mps.driver.simulate.run`'s ``cancel``) and what
was recorded is written with ``status: "interrupted"``; a second signal aborts at once
(the output folder keeps its old set).

Exit status: 0 done; 2 invalid input (nothing run, nothing written); 3 the run stopped
before t_end (unstable, or over the step budget with --adaptive-dt; what was recorded is
written); 4 the outputs could not be written (the folder keeps its old set);
130 / 143 interrupted by SIGINT / SIGTERM (what was recorded is written).
"""
from __future__ import annotations

import signal
import sys

from mps.cli import flags
from mps.cli.progress import describe, progress_printer, newline_if_tty
from mps.cli.write import base_summary, write_set

EXIT_OK, EXIT_INPUT, EXIT_STOPPED, EXIT_WRITE = 0, 2, 3, 4
EXIT_SIGNAL = {signal.SIGINT: 130, signal.SIGTERM: 143}


class StopRequest:
    """The run's ``cancel()``: True after SIGINT/SIGTERM, or once ``max_steps`` steps are
    done (the driver asks once before every step)."""

    def __init__(self, max_steps: int):
        self.max_steps = max_steps
        self.signal = None
        self.over_budget = False
        self.asked = 0
        self._old = {}

    def __call__(self) -> bool:
        if self.signal is not None:
            return True
        self.asked += 1
        if self.asked - 1 >= self.max_steps:
            self.over_budget = True
            return True
        return False

    def _handle(self, signum, frame):
        if self.signal is not None:
            raise KeyboardInterrupt         # the second one: stop now
        self.signal = signum
        print(f"\n{signal.Signals(signum).name}: stopping at the end of this step and "
              f"writing what was recorded (again to abort)", file=sys.stderr)

    def __enter__(self):
        for s in EXIT_SIGNAL:
            try:
                self._old[s] = signal.signal(s, self._handle)
            except ValueError:               # not the main thread: no handlers
                pass
        return self

    def __exit__(self, *exc):
        for s, h in self._old.items():
            signal.signal(s, h)
        return False


def run_scene(entry, views, args) -> int:
    """Check, run and write the scene ``entry`` (a `SceneEntry`) with its ``views``."""
    from mps.driver.simulate import run, numba_available
    from mps.errors import SimulationUnstable, Cancelled
    from mps.output.result import OutputFolder, new_run_id
    flags.check_run_flags(args)
    spec = flags.spec_of(entry, args)
    try:
        folder = OutputFolder(args.out)
    except ValueError as e:
        raise ValueError(f"--out: {e}") from None
    with folder, StopRequest(args.max_steps) as stop:
        scene = spec.build()
        t_end = spec.t_end
        steps = flags.check_times(t_end, scene.params, args.max_steps)
        views.check(scene, t_end, args)
        backend = args.backend if args.backend != "auto" else (
            "numba" if numba_available() else "numpy")
        describe(scene, t_end, steps, backend)
        status = EXIT_OK
        try:
            result = run(scene, t_end, backend=args.backend, threads=args.threads,
                         progress=None if args.quiet else progress_printer(), cancel=stop)
        except SimulationUnstable as e:
            newline_if_tty()
            print(f"error: {e}", file=sys.stderr)
            result, status = e.result, EXIT_STOPPED
        except Cancelled as e:
            newline_if_tty()
            result = e.result
            if stop.signal is not None:
                name = signal.Signals(stop.signal).name
                text = (f"interrupted by {name} at t={result.meta['t_reached']:.4f} s, step "
                        f"{result.meta['steps']}")
                result.meta.update(status="interrupted", message=text)
                status = EXIT_SIGNAL[stop.signal]
            else:
                text = (f"stopped at t={result.meta['t_reached']:.4f} s of {t_end:g} s: the "
                        f"adaptive step needed more than the budget of {args.max_steps:,} "
                        f"steps (--max-steps)")
                result.meta.update(status="step-budget", message=text)
                status = EXIT_STOPPED
            print(f"error: {text}", file=sys.stderr)
        result.meta["run_id"] = new_run_id()
        summary = base_summary(result)
        if summary["threads_guard"]:            # what the threads did (serial steps?)
            print(f"note: {summary['threads_guard']['summary']}", file=sys.stderr)
        overshoot = result.meta["t_reached"] - t_end
        if not scene.params.adaptive_dt and overshoot > 1e-9 * scene.params.dt:
            summary["warnings"] = list(summary["warnings"]) + [
                f"t_end={t_end:g} s is not a whole number of steps of dt="
                f"{scene.params.dt:g} s: the run ended at the next step, "
                f"t={result.meta['t_reached']:.6g} s"]
        try:
            summary.update(views.summary(result, scene, args))
        except Exception as e:                 # a summary must never lose the run
            print(f"warning: could not summarise the run: {e}", file=sys.stderr)
            summary["summary_error"] = str(e)
        try:
            paths = write_set(folder, result, summary, views.figures(args))
        except OSError as e:
            print(f"error: could not write the outputs to --out {args.out}: {e}; the folder "
                  f"keeps what it had", file=sys.stderr)
            return EXIT_WRITE
    for p in paths:
        print(p)
    return status
