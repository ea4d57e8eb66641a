"""``python -m mps <command> ...``: the parser and the dispatch.

The scene commands come from the scene registry (`mps.scenes.registry.scenes`), each with
the flags of its own options, of every `mps.params.Params` field and of the run
(`mps.cli.flags`), and the views the command line has for it (`VIEWS`).  Other commands
come from installed packages: every entry point of the group ``mps.commands`` names a
module whose ``add_parser(subparsers)`` adds its subcommand and sets ``func`` (called with
the parsed arguments; it returns the exit status).

Exit status: see `mps.cli.run` (0 done, 2 invalid input, 3 stopped before t_end, 4 not
written, 130/143 interrupted).
"""
from __future__ import annotations

import argparse
import functools
import signal
import sys
from importlib.metadata import entry_points

from mps.cli import flags
from mps.cli.run import run_scene, EXIT_INPUT, EXIT_SIGNAL
from mps.cli.views import DEFAULT
from mps.cli.tanks import DAM_BREAK, HYDROSTATIC
from mps.cli.weir import WEIR
from mps.cli.validations import WEIR_RATING

#: the command line's views of the registry's scenes, by scene name
VIEWS = {"dam-break": DAM_BREAK, "hydrostatic": HYDROSTATIC, "weir": WEIR,
         "weir-rating": WEIR_RATING}
#: entry-point group of the commands other packages add (e.g. the benchmark)
COMMANDS_GROUP = "mps.commands"


class Parser(argparse.ArgumentParser):
    """argparse with no abbreviations (``--slo`` is not ``--slope``) and exit 2 with a
    one-line message on a bad flag."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message):
        self.print_usage(sys.stderr)
        print(f"error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_INPUT)


def add_external_commands(sub) -> None:
    """Every entry point of ``mps.commands``: its module's ``add_parser(sub)``.  One that
    fails to load is reported (with why) and left out; the others still work."""
    for ep in sorted(entry_points(group=COMMANDS_GROUP), key=lambda e: e.name):
        try:
            ep.load().add_parser(sub)
        except Exception as e:
            print(f"warning: command {ep.name!r} ({ep.value}) could not be loaded: "
                  f"{type(e).__name__}: {e}", file=sys.stderr)


def build_parser(external: bool = True) -> Parser:
    from mps.scenes.registry import scenes
    ap = Parser(prog="python -m mps", description="2D semi-implicit MPS engine")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=Parser)
    for entry in scenes().values():
        views = VIEWS.get(entry.name, DEFAULT)
        p = sub.add_parser(entry.name, help=entry.help, description=entry.help)
        flags.add_scene_flags(p, entry)
        flags.add_param_flags(p, entry.param_defaults)
        flags.add_run_flags(p, entry)
        views.add_arguments(p)
        p.set_defaults(func=functools.partial(run_scene, entry, views))
    from mps.cli import sweep
    sweep.add_parser(sub)
    if external:
        add_external_commands(sub)
    return ap


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("aborted: nothing written (the output folder keeps what it had)",
              file=sys.stderr)
        return EXIT_SIGNAL[signal.SIGINT]
