"""One check function per command, run before any work and shared by every entry.

Each raises ``ValueError`` naming the flag and what is allowed, and touches nothing (no
folder made, no file written): the command line turns it into exit 2.

- `check_out_folder`: an output folder that is kept and added to (``sweep``, ``bench``,
  ``app.web build``): a folder or a name that can become one;
- `check_input_json`: a JSON file to read (``report --adopt NAME FILE``);
- `check_scheduler`: a Dask scheduler address that answers (``--scheduler``);
- `check_sweep`: everything of ``python -m mps sweep`` (ensemble flags, l0, t_end, dt with
  the command line's floor, the step budget) and its size estimate;
- `check_bench`, `check_report`, `check_web_build`: those commands' flags.

Another developer is moving the run specification into ``mps/run.py``: these are plain
functions of values (or of parsed arguments) so that they can be called from there.
"""
from __future__ import annotations

import json
import math
import os
import socket
from urllib.parse import urlparse

#: how long a scheduler may take to accept a connection before it is called unreachable [s]
SCHEDULER_TIMEOUT = 3.0


def check_out_folder(out, flag: str = "--out") -> str:
    """``out`` is a folder or can be made one (not a file, a device, a path under a file,
    or under a folder this user cannot write); its real path.  Nothing is created."""
    if out is None or not str(out).strip():
        raise ValueError(f"{flag}: the output folder is empty: give a folder name")
    real = os.path.realpath(os.path.abspath(os.fspath(out)))
    if os.path.exists(real):
        if not os.path.isdir(real):
            what = "a file" if os.path.isfile(real) else \
                "not a folder (a device or special file)"
            raise ValueError(f"{flag} {out!r}: the output folder is {what}; give a folder")
        if not os.access(real, os.W_OK | os.X_OK):
            raise ValueError(f"{flag} {out!r}: the output folder is read-only for this user")
        return real
    up = os.path.dirname(real)
    while not os.path.exists(up):
        up = os.path.dirname(up)
    if not os.path.isdir(up):
        raise ValueError(f"{flag} {out!r}: the output folder lies under {up!r}, which is "
                         f"a file")
    if not os.access(up, os.W_OK | os.X_OK):
        raise ValueError(f"{flag} {out!r}: the output folder cannot be made: {up!r} is "
                         f"read-only for this user")
    return real


def check_input_json(path, flag: str) -> dict:
    """The JSON object in the file ``path`` (a readable regular file holding an object)."""
    if path is None or not str(path).strip():
        raise ValueError(f"{flag}: give a file name")
    p = os.fspath(path)
    if not os.path.exists(p):
        raise ValueError(f"{flag} {path!r}: no such file")
    if not os.path.isfile(p):
        raise ValueError(f"{flag} {path!r}: not a regular file")
    try:
        with open(p, encoding="utf-8") as fh:
            data = json.load(fh)
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{flag} {path!r}: cannot be read ({e})") from None
    except ValueError as e:
        raise ValueError(f"{flag} {path!r}: not JSON ({e})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{flag} {path!r}: holds a {type(data).__name__}, not a JSON "
                         f"object of results")
    return data


def check_scheduler(address, flag: str = "--scheduler",
                    timeout: float = SCHEDULER_TIMEOUT) -> str:
    """A ``tcp://HOST:PORT`` scheduler that accepts a connection within ``timeout``
    seconds (``"local"`` is started here and always answers)."""
    if address is None or address == "local":
        return address
    from mps.ensemble.dask_run import check_address
    try:
        check_address(address)
    except ValueError as e:
        raise ValueError(f"{flag}: {e}") from None
    u = urlparse(address)
    try:
        with socket.create_connection((u.hostname, u.port), timeout=timeout):
            pass
    except OSError as e:
        raise ValueError(f"{flag} {address}: no scheduler answers there ({e.strerror or e}; "
                         f"waited {timeout:g} s): start one, or leave --scheduler out to "
                         f"run on this machine's processes") from None
    return address


def check_ensemble_values(args) -> None:
    """``--seed``, ``--jitter``, ``--workers`` and ``--scheduler`` checked whether or not
    ``--ensemble`` is given (a value that cannot be used is refused, not ignored)."""
    from mps.ensemble.member import check_jitter, check_seed, check_workers
    for flag, name, fn in (("--seed", "seed", check_seed), ("--jitter", "jitter", check_jitter),
                           ("--workers", "workers", check_workers)):
        value = getattr(args, name, None)
        if value is None:
            continue
        try:
            fn(value, name)
        except ValueError as e:
            raise ValueError(f"{flag} {value}: {e}") from None
    if getattr(args, "scheduler", None):
        check_scheduler(args.scheduler)


def check_sweep(args, stream=None) -> dict:
    """Everything ``sweep`` needs, before any member starts or any folder is made: the
    ensemble flags, the l0 list, ``--t-end``, ``--dt`` (with the command line's floor),
    ``--out`` and the step budget of the finest member; prints the sweep's size and
    estimate.  Returns the scene keyword arguments of ``--source/--dt/--adaptive-dt``."""
    import sys
    from mps.cli import flags
    from mps.cli.progress import RATES, minutes
    from mps.sweep import PONDS, SCENES, check_l0s
    stream = sys.stderr if stream is None else stream
    check_ensemble_args(args)
    check_ensemble_values(args)
    l0s = check_l0s(args.l0)
    t_end = args.t_end
    if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and
            0 < t_end <= flags.T_END_MAX):
        raise ValueError(f"--t-end {t_end}: must be in (0, {flags.T_END_MAX:g}] s")
    kw = {} if args.source is None else {"source": args.source}
    if args.dt is not None:
        floor = flags.FLOORS["dt"][0]
        if not (math.isfinite(args.dt) and floor <= args.dt <= 0.1):
            raise ValueError(f"--dt {args.dt:g}: must be in [{floor:g}, 0.1] s "
                             f"({flags.FLOORS['dt'][2]})")
        kw["dt"] = args.dt
    if args.adaptive_dt:
        kw["adaptive_dt"] = True
    max_steps = getattr(args, "max_steps", flags.MAX_STEPS)
    if not isinstance(max_steps, int) or max_steps < 1:
        raise ValueError(f"--max-steps {max_steps}: must be a whole number >= 1")
    check_out_folder(args.out, "--out")
    # the finest member fixes the budget: its dt (the scene's, or --dt) and its size
    if args.scene not in SCENES:
        raise ValueError(f"--scene {args.scene}: must be one of {', '.join(SCENES)}")
    scene = SCENES[args.scene](**dict(kw, l0=min(l0s), pond=True)).build()
    steps = flags.steps_needed(t_end, scene.params)
    if steps > max_steps:
        least = " at least" if scene.params.adaptive_dt else ""
        raise ValueError(f"--t-end {t_end:g} s at dt {scene.params.dt:g} s needs{least} "
                         f"{steps:,} steps per member, over the step budget of "
                         f"{max_steps:,}: raise --max-steps, raise --dt or shorten --t-end")
    members = len(l0s) * len(PONDS[args.pond]) * args.ensemble
    n = scene.n
    est = n * steps * members / RATES["numba"] / max(1, args.workers or os.cpu_count() or 1)
    stream.write(f"sweep: {members} members, the finest {n:,} particles x "
                 f"{'at least ' if scene.params.adaptive_dt else ''}{steps:,} steps; "
                 f"estimated at up to about {minutes(est)} on a quiet machine\n")
    return kw


def check_bench(args) -> None:
    """``bench``: ``--out`` a folder (or none), ``--threads``, ``--members``, ``--workers``
    and ``--l0`` in range."""
    if getattr(args, "out", None) is not None:
        check_out_folder(args.out, "--out")
    threads = getattr(args, "threads", None)
    if threads is not None and not 1 <= threads <= 64:
        raise ValueError(f"--threads {threads}: must be a whole number in [1, 64]")
    for flag, name in (("--members", "members"), ("--workers", "workers")):
        v = getattr(args, name, None)
        if v is not None and not 1 <= v <= 1024:
            raise ValueError(f"{flag} {v}: must be a whole number in [1, 1024]")
    if getattr(args, "l0", None) is not None:
        from mps.sweep import check_l0s
        try:
            check_l0s(args.l0)
        except ValueError as e:
            raise ValueError(f"--l0: {e}") from None


def check_report(args, names=()) -> None:
    """``report --adopt NAME FILE``: NAME one of ``names`` (when given), FILE a JSON object."""
    adopt = getattr(args, "adopt", None)
    if not adopt:
        return
    name, path = adopt
    if names and name not in names:
        raise ValueError(f"--adopt {name}: not one of {', '.join(sorted(names))}")
    check_input_json(path, f"--adopt {name}")


def check_web_build(args) -> None:
    """``app.web build``: ``--out`` and ``--cache`` folders, ``--jobs``."""
    check_out_folder(args.out, "--out")
    if getattr(args, "cache", None):
        check_out_folder(args.cache, "--cache")
    jobs = getattr(args, "jobs", None)
    if jobs is not None and not 1 <= jobs <= 1024:
        raise ValueError(f"--jobs {jobs}: must be a whole number in [1, 1024]")


# ----------------------------------------------------------------------------------------
# the ensemble flags (``--ensemble K --seed --jitter --workers --scheduler | --dask``)
def scheduler_of(args):
    """None (process pool), 'local' or the scheduler address given on the command line."""
    if getattr(args, "scheduler", None):
        return args.scheduler
    return "local" if getattr(args, "dask", None) == "local" else None


def check_ensemble_args(args):
    """Refuse what ``--ensemble`` cannot combine with, and bad ensemble values, before any
    member starts (ValueError naming the flag and what is allowed)."""
    from mps.ensemble import check_options
    from mps.ensemble.member import COUNT_MAX, JITTER_MAX
    k = args.ensemble
    if isinstance(k, int) and not 1 <= k <= COUNT_MAX:
        raise ValueError(f"--ensemble {k}: K must be a whole number in [1, {COUNT_MAX}]")
    if args.seed is not None and args.seed < 0:
        raise ValueError(f"--seed {args.seed}: the seed must be a whole number >= 0")
    j = args.jitter
    if not (j == j and abs(j) != float("inf") and 0 <= j <= JITTER_MAX):
        raise ValueError(f"--jitter {j}: the jitter must be a finite number in "
                         f"[0, {JITTER_MAX:g}] (units of l0)")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers {args.workers}: must be a whole number >= 1")
    if args.workers is not None and getattr(args, "scheduler", None):
        raise ValueError("--workers cannot be combined with --scheduler (the cluster "
                         "has its own workers); allowed: --workers with the process pool "
                         "or with --dask local")
    if getattr(args, "surges", None) not in (None, 1):
        raise ValueError(f"--ensemble cannot be combined with --surges {args.surges}: "
                         f"ensembles are of a single surge (--surges 1)")
    if getattr(args, "threads", 1) not in (1, None):
        raise ValueError(f"--ensemble cannot be combined with --threads {args.threads}: "
                         f"each member runs serially (--threads 1); use --workers")
    check_options(k if k is not None else 1, args.seed, j, args.workers, scheduler_of(args))
