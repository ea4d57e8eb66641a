"""One scene command: check everything, run, write the set, say how it ended.

Order: the flags on their own (ranges, lower bounds), the output folder (checked, not
made: a file, a foreign folder), the scene (built: its own checks and the particle
budget), the simulated time and the step budget, the views' own needs; then the output
folder is made and probed for writing, and only then the run.  SIGINT and SIGTERM stop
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
from mps.cli.progress import (LONG_RUN, minutes, describe, progress_printer,
                              newline_if_tty)
from mps.cli.write import base_summary, write_set

EXIT_OK, EXIT_INPUT, EXIT_STOPPED, EXIT_WRITE = 0, 2, 3, 4
EXIT_SIGNAL = {signal.SIGINT: 130, signal.SIGTERM: 143}


#: an adaptive run is projected to t_end from its pace once it has made this many steps
PROJECT_AFTER = 100


class StopRequest:
    """The run's ``cancel()``: True after SIGINT/SIGTERM, once ``max_steps`` steps are
    done (the driver asks once before every step), or, for an adaptive run (`project`),
    as soon as its pace so far projects past the budget: steps x t_end / t >
    ``max_steps`` after `PROJECT_AFTER` steps (``projected`` says how many)."""

    def __init__(self, max_steps: int):
        self.max_steps = max_steps
        self.signal = None
        self.over_budget = False
        self.asked = 0
        self.t_end = None
        self.projected = None
        #: a `mps.ensemble.interrupt.StopFlag` set by the signal (an ensemble's members)
        self.flag = None
        self.aborted = False
        self._old = {}

    def __call__(self) -> bool:
        if self.signal is not None:
            return True
        self.asked += 1
        if self.asked - 1 >= self.max_steps or self.projected is not None:
            self.over_budget = True
            return True
        return False

    def project(self, t_end: float):
        """Watch the pace of an adaptive run to ``t_end`` (see the class docstring)."""
        self.t_end = float(t_end)

    def watch(self, progress=None):
        """A progress callback that projects the run's steps, then calls ``progress``."""
        said = []

        def report(t, t_end, step, wall):
            if self.t_end is not None and step >= PROJECT_AFTER and t > 0:
                steps = step * self.t_end / t
                if steps > self.max_steps:
                    self.projected = int(min(steps, 1e18))
                elif not said and wall * self.t_end / t > LONG_RUN:
                    said.append(True)           # the estimate the start could not give
                    print(f"\nnote: at the pace of its first {step:,} adaptive steps this "
                          f"run needs about {steps:,.0f} steps, about "
                          f"{minutes(wall * self.t_end / t)}; Ctrl-C stops it at the end "
                          f"of a step and writes what it has", file=sys.stderr, flush=True)
            if progress is not None:
                progress(t, t_end, step, wall)
        return report

    def _handle(self, signum, frame):
        if self.flag is not None:
            self.flag.set()                 # the ensemble's members stop at their next step
        if self.signal is not None:
            self.aborted = True             # seen by `check_abort` even if the raise below
            raise KeyboardInterrupt         # lands in a finalizer, which swallows it
        self.signal = signum
        print(f"\n{signal.Signals(signum).name}: stopping at the end of this step and "
              f"writing what was recorded (again to abort)", file=sys.stderr)

    def check_abort(self):
        """Raise KeyboardInterrupt if a second signal came (its own raise may have landed in
        a weakref callback or finalizer, where Python ignores it): before the write."""
        if self.aborted:
            raise KeyboardInterrupt

    def _unraisable(self, info):
        # a KeyboardInterrupt of the second signal swallowed in a finalizer is not an error
        # to print (it is acted on by `check_abort`); anything else is reported as usual
        if info.exc_type is KeyboardInterrupt and self.signal is not None:
            return
        self._old_unraisable(info)

    def __enter__(self):
        self._old_unraisable = sys.unraisablehook
        sys.unraisablehook = self._unraisable
        for s in EXIT_SIGNAL:
            try:
                self._old[s] = signal.signal(s, self._handle)
            except ValueError:               # not the main thread: no handlers
                pass
        return self

    def __exit__(self, *exc):
        for s, h in self._old.items():
            signal.signal(s, h)
        sys.unraisablehook = self._old_unraisable
        return False


class flag_named:
    """A ValueError of the scene's option or parameter checks (``slope_deg=-5.0 is out of
    range...``) names the command line's flag first (``--slope: slope_deg=...``)."""

    def __init__(self, entry):
        from dataclasses import fields
        from mps.params import Params
        self.names = {o.name: "--" + o.flag_name for o in entry.options}
        for f in fields(Params):
            self.names.setdefault(f.name, flags.flag_of(f.name))

    def __enter__(self):
        return self

    def __exit__(self, kind, e, tb):
        if kind is not ValueError or str(e).startswith("--"):
            return False
        head = str(e).split("=", 1)[0]
        if head in self.names:
            raise ValueError(f"{self.names[head]}: {e}") from None
        return False


def run_scene(entry, views, args) -> int:
    """Check, run and write the scene ``entry`` (a `SceneEntry`) with its ``views``."""
    from mps.driver.simulate import run, numba_available
    from mps.errors import SimulationUnstable, Cancelled
    from mps.output.fields import field_warnings
    from mps.output.result import OutputFolder, new_run_id
    flags.check_run_flags(args)
    with flag_named(entry):
        spec = flags.spec_of(entry, args)
    folder = OutputFolder(args.out, open=False, flag="--out")     # checked, not made
    with folder, StopRequest(args.max_steps) as stop:
        args.stop_request = stop                # the ensemble's members stop with the run
        with flag_named(entry):
            scene = spec.build()
        t_end = spec.t_end
        steps = flags.check_times(t_end, scene.params, args.max_steps)
        views.check(scene, t_end, args)
        folder.open()                           # every check passed: now make the folder
        backend = args.backend if args.backend != "auto" else (
            "numba" if numba_available() else "numpy")
        describe(scene, t_end, steps, backend)
        if scene.params.adaptive_dt:
            stop.project(t_end)
        status = EXIT_OK
        try:
            result = run(scene, t_end, backend=args.backend, threads=args.threads,
                         progress=stop.watch(None if args.quiet else progress_printer()),
                         cancel=stop)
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
            elif stop.projected is not None and result.meta["steps"] < args.max_steps:
                text = (f"stopped at t={result.meta['t_reached']:.4g} s of {t_end:g} s: at "
                        f"the pace of its first {result.meta['steps']:,} adaptive steps the "
                        f"run would need about {stop.projected:,} steps, over the budget of "
                        f"{args.max_steps:,} steps (--max-steps); raise --courant or "
                        f"--max-steps, or shorten --t-end")
                result.meta.update(status="step-budget", message=text)
                status = EXIT_STOPPED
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
        empty = field_warnings(result)             # all zero or non-finite: say so
        for w in empty:
            print(f"warning: {w}", file=sys.stderr)
        summary["warnings"] = list(summary["warnings"]) + empty
        try:
            summary.update(views.summary(result, scene, args))
        except Exception as e:                 # a summary must never lose the run
            print(f"warning: could not summarise the run: {e}", file=sys.stderr)
            summary["summary_error"] = str(e)
        if stop.signal is not None and status not in EXIT_SIGNAL.values():
            # the signal came after the last step (during an ensemble, or the summary):
            # what was done is written, said to be interrupted
            name = signal.Signals(stop.signal).name
            text = (f"interrupted by {name} after the run reached t="
                    f"{result.meta['t_reached']:.4f} s"
                    + (" (the ensemble's members stopped at their next step)"
                       if getattr(args, "ensemble", None) is not None else ""))
            result.meta.update(status="interrupted", message=text)
            summary.update(status="interrupted", message=text)
            status = EXIT_SIGNAL[stop.signal]
            print(f"error: {text}", file=sys.stderr)
        stop.check_abort()                     # a second signal: the old set stays
        try:
            paths = write_set(folder, result, summary, views.figures(args))
        except OSError as e:
            print(f"error: could not write the outputs to --out {args.out}: {e}; the folder "
                  f"keeps what it had", file=sys.stderr)
            return EXIT_WRITE
    for p in paths:
        print(p)
    return status
