"""What the signal tests share: a command started in its own process group (as a
terminal starts it, so a Ctrl-C can go to the group) and a wait for a line of its
progress on stderr."""
from __future__ import annotations

import subprocess
import sys
import time


def spawn(args, out, extra=()):
    """``python -m mps ARGS EXTRA --out OUT`` in a new session, stdout/stderr piped."""
    return subprocess.Popen([sys.executable, "-m", "mps", *args, *extra, "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def wait_for(p, words, hang):
    """The stderr lines of ``p`` up to the first holding ``words`` (or its end), read
    for at most ``hang`` s (a hang guard: checked between lines)."""
    lines = []
    deadline = time.monotonic() + hang
    while time.monotonic() < deadline:
        line = p.stderr.readline()
        lines.append(line)
        if not line or words in line:
            return lines
    return lines
