"""Every command's --help prints: argparse formats help strings with %, so a bare "%" in
a help text (e.g. "+25% (") crashed `python -m mps --help` with a ValueError from deep
inside argparse instead of printing the commands.  The parser is the command line's own
(`mps.cli.main.build_parser`, the entry-point commands included); one subprocess checks
the real `python -m mps --help`."""
import argparse
import subprocess
import sys
from pathlib import Path

from mps.cli.main import build_parser

ROOT = Path(__file__).resolve().parents[2]


def _subparsers(parser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def test_every_command_formats_its_help():
    parser = build_parser()
    text = parser.format_help()
    subs = _subparsers(parser)
    assert {"weir", "sweep", "answer", "bench", "report"} <= set(subs)
    for name, sub in subs.items():
        assert name in text
        assert f"python -m mps {name}" in sub.format_help()


def test_python_m_mps_help_exits_0():
    r = subprocess.run([sys.executable, "-m", "mps", "--help"], cwd=ROOT, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-800:]
    assert "answer" in r.stdout and "weir" in r.stdout
