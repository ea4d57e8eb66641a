"""The flags of a scene command, made from data: `Params`' fields, the scene's options.

Every field of `mps.params.Params` is a flag (``cg_tol`` -> ``--cg-tol``, a True/False
field -> ``--adaptive-dt`` / ``--no-adaptive-dt``), its help and its check taken from the
field's metadata, so a new parameter is a flag without new code here.  A scene's own
parameters (`mps.scenes.registry.SceneOption`) become flags the same way.  A flag left out
is not passed: the scene's factory keeps its own default (said in the help).

`spec_of`, `check_params` and `check_times` are the command line's checks before any work,
each error naming the flag: Params' ranges (once, by `mps.run.make_spec`), plus the lower
bounds below that a run needs to mean anything (`FLOORS`), the simulated time and the step
budget (`mps.run.check_steps`).
"""
from __future__ import annotations

import argparse
from dataclasses import fields, MISSING

from mps.params import Params, check_positive
from mps.run import T_END_MAX, check_steps, steps_needed  # noqa: F401  (one place)

#: lower bounds the command line adds to `Params`' ranges (the engine's API takes any
#: positive value): (bound, unit, why)
FLOORS = {
    "dt": (1.0e-7, "s", "the pressure source of Eq. (8) divides by dt^2: below 0.1 us it "
                        "amplifies round-off past any physics and 1e-300 underflows"),
    "l0": (1.0e-4, "m", "0.1 mm particles are far below the free-surface flows this model "
                        "is for, and past every particle budget"),
}
#: default step budget of one run: fixed or adaptive, a run needs at least t_end / dt steps
MAX_STEPS = 1_000_000
BACKENDS = ("auto", "numpy", "numba")


def flag_of(name: str) -> str:
    return "--" + name.replace("_", "-")


def _range_words(f) -> str:
    md = f.metadata
    if md.get("choices") is not None:
        return "one of " + ", ".join(md["choices"])
    lo, hi = md.get("lo"), md.get("hi")
    if lo is None and hi is None:
        return ""
    floor = FLOORS.get(f.name)
    if floor is not None:
        lo, md = floor[0], dict(md, lo_open=False)
    return f"{'(' if md['lo_open'] else '['}{lo:g}, {hi:g}{')' if md['hi_open'] else ']'}"


def _bool_flag(p, flag, dest, help_on, help_off):
    g = p.add_mutually_exclusive_group()
    g.add_argument(flag, dest=dest, action="store_true", default=None, help=help_on)
    g.add_argument("--no-" + flag[2:], dest=dest, action="store_false", help=help_off)


def _esc(text: str) -> str:
    return text.replace("%", "%%")


def add_param_flags(p: argparse.ArgumentParser, param_defaults: dict) -> None:
    """One flag per `Params` field, help from its metadata; default: the scene's."""
    g = p.add_argument_group("numerical parameters (mps.params.Params)")
    for f in fields(Params):
        md = f.metadata
        default = param_defaults.get(f.name)
        if default is None:
            default = f.default if f.default is not MISSING else ""
            default = f"{default!r}" if isinstance(default, str) else f"{default:g}" \
                if isinstance(default, float) else f"{default}"
        if f.type in ("bool", bool):
            _bool_flag(g, flag_of(f.name), f.name, _esc(f"{md['doc']} (default: {default})"),
                       f"turn {f.name} off")
            continue
        kind = {"int": int, "float": float, "str": str}.get(f.type, f.type)
        rng = _range_words(f)
        g.add_argument(flag_of(f.name), dest=f.name, type=kind, default=None,
                       choices=md.get("choices"), metavar=f.name.upper() if not
                       md.get("choices") else None,
                       help=_esc(f"{md['doc']}; {rng + '; ' if rng else ''}default: "
                                 f"{default}"))


def add_scene_flags(p: argparse.ArgumentParser, entry) -> None:
    """One flag per option of the scene (`SceneOption`)."""
    g = p.add_argument_group(f"scene parameters ({entry.name})")
    for o in entry.options:
        default = o.default_text or (o.default if o.default is not None else "")
        flag = "--" + o.flag_name
        if o.type is bool:
            _bool_flag(g, flag, o.name, _esc(f"{o.help} (default: {default})"),
                       f"no {o.flag_name.replace('-', ' ')}")
            continue
        rng = o.range_text()
        if o.type is tuple:                        # a list of numbers
            g.add_argument(flag, dest=o.name, type=float, nargs="+", default=None,
                           metavar=o.flag_name.upper().replace("-", "_"),
                           help=_esc(f"{o.help}; each in {rng}; default: {default}"))
            continue
        g.add_argument(flag, dest=o.name, type=o.type, default=None, choices=o.choices,
                       metavar=None if o.choices else o.flag_name.upper().replace("-", "_"),
                       help=_esc(f"{o.help}; {rng + '; ' if rng else ''}default: {default}"))


def add_run_flags(p: argparse.ArgumentParser, entry) -> None:
    """Simulated time, backend, threads, budget, output folder, quiet."""
    g = p.add_argument_group("the run")
    g.add_argument("--t-end", type=float, default=None, dest="t_end",
                   help=_esc(f"simulated time [s]; at least one step dt, at most "
                             f"{T_END_MAX:g}; default: {entry.t_end_text}"))
    g.add_argument("--backend", default="auto", choices=BACKENDS,
                   help="numba, numpy or auto (default: numba if installed)")
    g.add_argument("--threads", type=int, default=1,
                   help="numba threads for the step, 1-64 (default 1, serial; on a quiet "
                        "2-core machine 2 threads ran the paper scene 13-24%% faster; on a "
                        "busy one the run times its steps and steps serially while threads "
                        "are slower, and says so at the end)")
    g.add_argument("--max-steps", type=int, default=MAX_STEPS, dest="max_steps",
                   help=f"refuse (or, with --adaptive-dt, stop) a run of more steps "
                        f"(default {MAX_STEPS:,})")
    g.add_argument("--out", required=True, help="output folder (written as one set: "
                                                "replaced as a whole at the end)")
    g.add_argument("--quiet", action="store_true", help="no progress line")


def given(args, names) -> dict:
    """The flags of ``names`` that were given (not None), by name."""
    return {n: getattr(args, n) for n in names if getattr(args, n, None) is not None}


def check_params(values: dict) -> dict:
    """Check each given `Params` field against the command line's own lower bounds
    (`FLOORS`); its range is `Params`' own, checked once by `mps.run.make_spec` (`spec_of`
    names the flag there).  Call it after that check: the values are numbers then."""
    for name, value in values.items():
        floor = FLOORS.get(name)
        if floor is not None and value < floor[0]:
            raise ValueError(f"{flag_of(name)}: {name}={value:g} {floor[1]} is below the "
                             f"lower bound; {name} must be at least {floor[0]:g} {floor[1]} "
                             f"({floor[2]})")
    return values


def check_run_flags(args) -> None:
    """``--t-end`` (when given), ``--threads`` and ``--max-steps`` on their own."""
    if args.t_end is not None:
        try:
            check_positive("t_end", args.t_end, T_END_MAX)
        except ValueError as e:
            raise ValueError(f"--t-end: {e}") from None
    if isinstance(args.threads, int) and not 1 <= args.threads <= 64:
        raise ValueError(f"--threads: threads={args.threads} is out of range; threads must "
                         f"be in [1, 64]")
    if args.max_steps < 1:
        raise ValueError(f"--max-steps: max_steps={args.max_steps} must be at least 1")


def spec_of(entry, args, **spec_fields):
    """The command's run as one `mps.run.RunSpec`: the given `Params` flags (each checked,
    the error naming the flag), the scene's options, ``--t-end`` (default: the scene's),
    ``--backend``; ``spec_fields`` set the spec's other fields (e.g. the ensemble's)."""
    from mps.run import make_spec
    params = given(args, [f.name for f in fields(Params)])
    options = given(args, [o.name for o in entry.options])
    spec = make_spec(entry.name, options, params, label=flag_of,
                     **dict(dict(t_end=args.t_end, backend=args.backend), **spec_fields))
    check_params(params)
    return spec


def check_times(t_end: float, params, max_steps: int) -> int:
    """t_end against the scene's dt (at least one step) and the step budget; the steps
    (`mps.run.check_steps`, the one check, naming the flags)."""
    return check_steps(t_end, params, max_steps, flags=True)
