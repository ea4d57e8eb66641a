"""Command line of the ensembles: ``python -m mps sweep ...`` and the weir's ``--ensemble``.

How the lead wires it into the command line (``mps/cli/``):

- ``sweep``: ``from mps.cli import sweep; sweep.add_parser(subparsers)`` registers the
  subcommand; its handler is ``args.func(args)`` (also set as ``args.handler``), which
  returns the exit status and raises ValueError for bad input (the CLI's main prints it
  and exits 2) before any member starts;
- ``weir --ensemble K``: in the weir command's ``add_parser`` call
  ``sweep.add_ensemble_flags(p)``; in its builder, when ``args.ensemble`` is set, call
  ``sweep.check_ensemble_args(args)`` before the run, then
  ``summary["ensemble"] = sweep.ensemble_summary(args, run)`` with the command's own
  `mps.run.RunSpec` (`mps.cli.flags.spec_of`).
  Member 0 is the unperturbed scene, bitwise the command's own single run.

``--jitter`` is in units of l0 (default 1e-6).  ``--workers`` is the number of worker
processes (default: every core) or, with ``--dask local``, of local Dask workers
(default 2); ``--scheduler tcp://HOST:PORT`` sends the members to a running Dask cluster
(its workers need this package installed, e.g. started by dask-jobqueue on a batch
system or dask-kubernetes on a Kubernetes cluster).
"""
from __future__ import annotations

import argparse
import signal
import sys

# the ensemble flags' checks live with every command's checks
from mps.cli.checks import check_ensemble_args, scheduler_of  # noqa: F401

EXIT_OK, EXIT_INPUT = 0, 2
DEFAULT_L0S = (0.04, 0.03, 0.02, 0.015)


def add_ensemble_flags(p, default_count=None):
    """``--ensemble K [--seed S] [--jitter J] [--workers N] [--scheduler ADDR | --dask
    local]`` on parser ``p`` (``--ensemble`` defaults to ``default_count``: None = no
    ensemble)."""
    from mps.ensemble.member import COUNT_MAX, JITTER, JITTER_MAX
    g = p.add_argument_group("ensemble")
    g.add_argument("--ensemble", type=int, default=default_count, metavar="K",
                   help=f"run K members (1-{COUNT_MAX}) whose initial fluid positions differ "
                        f"by a seeded perturbation; report their spread")
    g.add_argument("--seed", type=int, default=0, help="seed of the perturbations (>= 0)")
    g.add_argument("--jitter", type=float, default=JITTER,
                   help=f"standard deviation of the initial displacement in units of l0 "
                        f"(default {JITTER:g}, at most {JITTER_MAX:g}; member 0 is not moved)")
    g.add_argument("--workers", type=int, default=None,
                   help="worker processes (default: every core; with --dask local: Dask "
                        "workers, default 2)")
    h = g.add_mutually_exclusive_group()
    h.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run the members on the Dask cluster of this scheduler")
    h.add_argument("--dask", choices=["local"], default=None,
                   help="run the members on a local Dask cluster (127.0.0.1)")


def _backend(args):
    b = getattr(args, "backend", "auto") or "auto"
    if b == "auto":
        from mps.driver.simulate import numba_available
        return "numba" if numba_available() else "numpy"
    return b


def ensemble_summary(args, run):
    """The ``ensemble`` block of summary.json for ``--ensemble K`` (None without it): the
    statistics of `mps.ensemble.ensemble_stats` of the ensemble of ``run`` (an
    `mps.run.RunSpec`, the command's own run: its count, seed, jitter and backend set
    here from the flags) plus each member's smoothed hydrographs under ``records`` (for
    the band in hydrograph.png)."""
    if args.ensemble is None:
        return None
    check_ensemble_args(args)
    import functools
    from mps.ensemble import ensemble_stats, run_ensemble
    from mps.ensemble.interrupt import StopFlag, interruptible_member, not_started_record
    from mps.ensemble.member import member_specs
    run = run.with_(count=args.ensemble, seed=args.seed, jitter=args.jitter,
                    backend=_backend(args))
    stop = getattr(args, "stop_request", None)        # the command's signal handler
    if stop is not None and stop.signal is not None:  # stopped before the ensemble began
        recs = [not_started_record(s) for s in member_specs(run)]
        return dict(ensemble_stats(recs, seed=args.seed, jitter=args.jitter), records=recs)
    landed = []

    def said(spec, rec):
        landed.append(rec)
        print(f"ensemble: member {spec.index} {rec.get('status')} ({len(landed)} of "
              f"{args.ensemble})", file=sys.stderr, flush=True)
    print(f"ensemble: {args.ensemble} members starting", file=sys.stderr, flush=True)
    with StopFlag() as flag:
        if stop is not None:
            stop.flag = flag
            if stop.signal is not None:           # it came just now
                flag.set()
        try:
            dask = scheduler_of(args) is not None
            out = run_ensemble(run, workers=args.workers, scheduler=scheduler_of(args),
                               fn=functools.partial(interruptible_member,
                                                    flag_path=flag.path,
                                                    event=flag.event if dask else None,
                                                    max_steps=getattr(args, "max_steps",
                                                                      None)),
                               stopped=flag.is_set, stop_event=flag.event, on_result=said)
        finally:
            if stop is not None:
                stop.flag = None
    return out


# ----------------------------------------------------------------------------------------
def add_parser(subparsers):
    """Register ``sweep`` on ``subparsers`` (the handler is ``args.func``)."""
    p = subparsers.add_parser(
        "sweep", help="convergence of the peak ratio: l0 x pond x K members (resumable)",
        description="Run K members per l0 and pond setting of the weir scene (each "
                    "member's result lands as one JSON file under OUT/members; a rerun "
                    "computes only what is missing) and write OUT/convergence.json, "
                    "convergence.md and convergence.png.")
    p.add_argument("--l0", type=float, nargs="+", default=list(DEFAULT_L0S),
                   help="particle sizes [m] (default 0.04 0.03 0.02 0.015)")
    p.add_argument("--pond", choices=["both", "on", "off"], default="both",
                   help="with the pond, without, or both (default; gives the pond effect)")
    add_ensemble_flags(p, default_count=8)
    p.add_argument("--t-end", type=float, default=3.0, help="simulated time [s] (default 3)")
    from mps.schemes import SOURCES
    p.add_argument("--source", choices=list(SOURCES), default=None,
                   help="PPE source, from the scheme table mps/schemes/table.py "
                        "(default: textbook)")
    p.add_argument("--dt", type=float, default=None,
                   help="(largest) time step [s] (default: the scene's; the full scene's is "
                        "the paper's 0.001 s at every l0)")
    p.add_argument("--adaptive-dt", action="store_true",
                   help="dt from the Courant limit, at most --dt (at l0 = 0.015 m the "
                        "fixed 0.001 s exceeded Courant 1 near t = 2.3-2.7 s)")
    from mps.sweep import SCENES
    p.add_argument("--scene", choices=list(SCENES), default="weir_surge",
                   help="full weir scene (default, the paper's fixed dt) or the class scene")
    p.add_argument("--no-plot", dest="plot", action="store_false", help="no convergence.png")
    p.add_argument("--out", required=True, help="output folder (rerun it to resume)")
    from mps.cli.flags import MAX_STEPS
    p.add_argument("--max-steps", type=int, default=MAX_STEPS, dest="max_steps",
                   help=f"refuse a sweep whose finest member needs more steps, and cap "
                        f"each adaptive member's running step budget (mps.driver.budget: "
                        f"the steps of water at 21 m/s under the Courant rule) "
                        f"(default {MAX_STEPS:,})")
    p.set_defaults(func=run_sweep, handler=run_sweep)
    return p


def run_sweep(args):
    """The ``sweep`` command: check everything, run what is missing, print the paths.

    Under the command line's SIGINT/SIGTERM handler (`mps.cli.run.StopRequest`): the
    running members stop at their next step, every finished member's file is kept, and
    the command exits 130 / 143 saying how many members are done and how to resume; a
    second signal aborts at once (the member files are written whole or not at all)."""
    import functools
    import os
    from mps.cli.checks import check_sweep
    from mps.cli.run import EXIT_SIGNAL, StopRequest
    from mps.ensemble.interrupt import StopFlag, interruptible_member
    from mps.sweep import sweep
    with StopRequest(args.max_steps) as stop, StopFlag() as flag:
        stop.flag = flag
        kw = check_sweep(args)
        dask = scheduler_of(args) is not None
        try:
            table = sweep(args.l0, args.pond, args.ensemble, args.out, seed=args.seed,
                          jitter=args.jitter, t_end=args.t_end, workers=args.workers,
                          scheduler=scheduler_of(args), scene=args.scene, scene_kwargs=kw,
                          plot=args.plot, stopped=flag.is_set, stop_event=flag.event,
                          fn=functools.partial(interruptible_member, flag_path=flag.path,
                                               event=flag.event if dask else None,
                                               max_steps=args.max_steps))
        except KeyboardInterrupt:           # the second signal: stop now
            members = os.path.join(args.out, "members")
            kept = len([n for n in os.listdir(members) if n.endswith(".json") and
                        not n.startswith(".")]) if os.path.isdir(members) else 0
            print(f"aborted: the running members were abandoned; the {kept} finished "
                  f"member file(s) in {members} are kept (each written whole); run the "
                  f"same command again to resume", file=sys.stderr)
            return EXIT_SIGNAL[signal.SIGINT]
        finally:
            stop.flag = None
        return _said(args, table, stop)


def _said(args, table, stop) -> int:
    """What the sweep says at its end (under the signal handler still), and its status."""
    import os
    from mps.cli.run import EXIT_SIGNAL

    def signal_name():
        return signal.Signals(stop.signal).name if stop.signal is not None else None
    if "interrupted" in table:
        i = table["interrupted"]
        print(f"error: interrupted by {signal_name() or 'a stop request'}: {i['done']} of "
              f"{i['total']} members are done (kept in {os.path.join(args.out, 'members')}), "
              f"{i['missing']} to run; the table was not written. To resume, run the same "
              f"command again: {i['command']}", file=sys.stderr)
        return EXIT_SIGNAL.get(stop.signal, EXIT_SIGNAL[signal.SIGINT])
    for name in ("convergence.json", "convergence.md") + (("convergence.png",)
                                                           if args.plot else ()):
        print(os.path.join(args.out, name))
    lost = [f["status"] for r in table["rows"] for p in ("pond", "no_pond") if p in r
            for f in r[p]["failed"]]
    if lost.count("failed"):
        print(f"warning: {lost.count('failed')} member(s) failed (see convergence.json); "
              f"rerun the same command to try them again", file=sys.stderr)
    if lost.count("unstable"):
        print(f"warning: {lost.count('unstable')} member(s) went unstable (deterministic: a "
              f"rerun gives the same; see convergence.json for when and why)",
              file=sys.stderr)
    if lost.count("step-budget"):
        print(f"warning: {lost.count('step-budget')} member(s) stopped at their step budget "
              f"(see convergence.json for when and why; a rerun with a larger --max-steps "
              f"runs them again)", file=sys.stderr)
    if stop.signal is not None:             # the signal came after the last member
        print(f"error: interrupted by {signal_name()} after every member was done: the "
              f"table is written", file=sys.stderr)
        return EXIT_SIGNAL[stop.signal]
    return EXIT_OK


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.print_usage(sys.stderr)
        print(f"error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_INPUT)


def main(argv=None):
    """Stand-alone entry (``sweep ...`` only), as the CLI's main runs it: a ValueError
    is printed and gives exit status 2."""
    ap = _Parser(prog="python -m mps")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)
    add_parser(sub)
    args = ap.parse_args(argv)
    try:
        return args.func(args)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_INPUT
