"""Start the class dashboard: ``python -m app.serve`` (the README's main command).

It fetches the local icon font if it is missing (`app.setup_assets`), then runs

    voila app/dashboard.ipynb --template=mps ...

with ``JUPYTER_PATH`` pointing at ``app/voila/share`` (where the ``mps`` template lives) so
that the page makes no request outside this server, and ``NUMBA_NUM_THREADS`` = 1 per
kernel unless set (each browser tab gets its own kernel, and one thread pool each).  The
dashboard's runs are serial whatever this says: on the class scene 2 threads measured no
gain (``python -m mps bench --full``, 2026-12-15: best of 3, 1.26 s against 1.22 s
serial; 1.06 s against 1.05 s in a quieter phase), so ``--threads`` only sizes numba's
pool (0: numba's default of every core).

    python -m app.serve                       # opens http://localhost:8866 in a browser
    python -m app.serve --port 9000 --no-browser
    python -m app.serve --ip 0.0.0.0          # students connect to this machine
    python -m app.serve -- --theme=dark       # anything after -- goes to voila

The results cache is ``app/cache/`` or ``$MPS_CACHE_DIR``; fill it with
``python -m app.precompute`` before a lecture.
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from . import setup_assets

HERE = Path(__file__).resolve().parent
NOTEBOOK = HERE / "dashboard.ipynb"


def voila_command(port=8866, ip="localhost", no_browser=False, extra=(), cull_idle=600):
    """The voila command line that serve runs (a list)."""
    cmd = [sys.executable, "-m", "voila", str(NOTEBOOK), f"--template={setup_assets.TEMPLATE}",
           f"--port={port}", f"--Voila.ip={ip}",
           # a tab that went away frees its kernel after cull_idle s (10 min); kernels
           # with a page still connected are never culled (a run may be going in a thread)
           f"--MappingKernelManager.cull_idle_timeout={cull_idle}",
           f"--MappingKernelManager.cull_interval={max(1, min(60, cull_idle // 4))}",
           # when many tabs open at once (a class) the cell's widget output can reach
           # Voila more than nbclient's default 4 s after the cell finished; Voila then
           # drops it and that tab never shows the dashboard
           "--VoilaExecutor.iopub_timeout=120"]
    if no_browser:
        cmd.append("--no-browser")
    return cmd + list(extra)


def voila_env(threads=1, base=None):
    env = dict(os.environ if base is None else base)
    paths = [str(setup_assets.JUPYTER_DATA)]
    if env.get("JUPYTER_PATH"):
        paths.append(env["JUPYTER_PATH"])
    env["JUPYTER_PATH"] = os.pathsep.join(paths)
    if threads and "NUMBA_NUM_THREADS" not in env:
        env["NUMBA_NUM_THREADS"] = str(threads)
    return env


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    extra = []
    if "--" in argv:
        k = argv.index("--")
        argv, extra = argv[:k], argv[k + 1:]
    ap = argparse.ArgumentParser(prog="python -m app.serve", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--port", type=int, default=8866)
    ap.add_argument("--ip", default="localhost",
                    help="address to listen on (0.0.0.0: reachable from other machines)")
    ap.add_argument("--no-browser", action="store_true", help="do not open a browser")
    ap.add_argument("--threads", type=int, default=1,
                    help="NUMBA_NUM_THREADS per kernel, the size of numba's thread pool (0: "
                         "numba's default); ignored if NUMBA_NUM_THREADS is already set. "
                         "The dashboard's runs are serial either way")
    ap.add_argument("--cull-idle", type=int, default=600, metavar="SECONDS",
                    help="shut down the kernel of a tab that went away after this long "
                         "(default 600)")
    ap.add_argument("--print", action="store_true",
                    help="print the voila command and environment instead of running it")
    args = ap.parse_args(argv)
    if args.threads < 0:
        ap.error(f"--threads={args.threads} must be 0 (numba's default) or a positive count")
    if args.cull_idle < 1:
        ap.error(f"--cull-idle={args.cull_idle} must be at least 1 second")
    if not setup_assets.assets_ready():
        try:
            setup_assets.install()
        except RuntimeError as e:
            print(f"app.serve: the local icon font is missing and could not be fetched: {e}\n"
                  "Run `python -m app.setup_assets` once while npm can reach its registry.",
                  file=sys.stderr)
            return 1
    cmd = voila_command(args.port, args.ip, args.no_browser, extra, args.cull_idle)
    env = voila_env(args.threads)
    if args.print:
        print(f"JUPYTER_PATH={env['JUPYTER_PATH']} NUMBA_NUM_THREADS="
              f"{env.get('NUMBA_NUM_THREADS', '')} " + " ".join(cmd))
        return 0
    sys.stdout.flush()
    os.execvpe(cmd[0], cmd, env)


if __name__ == "__main__":
    sys.exit(main())
