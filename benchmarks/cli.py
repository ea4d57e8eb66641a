"""The ``bench`` subcommand of ``python -m mps``, found through the entry point group
``mps.commands`` (pyproject.toml): `add_parser` registers it on the command line's
subparsers, with ``func`` the function the command line calls with the parsed arguments.
"""
from __future__ import annotations


def add_parser(subparsers):
    """Add ``bench [--quick|--full] [--out DIR] [--threads K] [--peers] [--courant]
    [--hog] [--ensemble] [--speedup]`` to
    ``subparsers``."""
    p = subparsers.add_parser("bench", help="benchmark table (time per step)")
    p.add_argument("--quick", action="store_true")
    p.add_argument("--full", action="store_true")
    p.add_argument("--out", default=None)
    p.add_argument("--threads", type=int, default=None,
                   help="threads of the extra target runs on threads (default 2 on a machine "
                        "with 2 CPUs or more; 1: none); every other run is serial")
    p.add_argument("--peers", action="store_true",
                   help="run SPlisHSPlasH's DFSPH beside this engine on Martin & Moyce "
                        "(installed on first use into OUT/peer-venv) instead of the grid")
    p.add_argument("--courant", action="store_true",
                   help="sweep the Courant number of the adaptive step (still tank, Martin "
                        "& Moyce, class weir scene) instead of the grid")
    p.add_argument("--hog", action="store_true",
                   help="the class scene threaded and serial beside a busy-loop subprocess "
                        "(the threads-under-load ratio) instead of the grid")
    p.add_argument("--ensemble", action="store_true",
                   help="a class ensemble K=4 with and without the pond on 2 workers against "
                        "one class run (parallel efficiency, worker start, memory) and through "
                        "a local Dask cluster (its overhead); with --full too")
    p.add_argument("--speedup", action="store_true",
                   help="the class scene against its frozen stepping of issue 21's filing "
                        "(interleaved, best of 3) and each speed lever alone; with --full too")

    p.add_argument("--schemes", nargs="*", metavar="NAME", default=None,
                   help="the pressure-scheme table instead of the grid (benchmarks.schemes: "
                        "still tank, Martin & Moyce, the wet-bed bore, the weir rating and "
                        "the weir scene's ensemble per scheme); names from "
                        "benchmarks.schemes.TABLE_SCHEMES, none = all; writes OUT/schemes.json")
    p.add_argument("--l0", nargs="+", type=float, default=None,
                   help="with --schemes: the weir scene's l0 values (default 0.02)")
    p.add_argument("--members", type=int, default=None, metavar="K",
                   help="with --schemes: members per weir ensemble (default 4)")
    p.add_argument("--weir-only", action="store_true",
                   help="with --schemes: the weir ensembles only (no validation cases)")
    p.add_argument("--workers", type=int, default=None,
                   help="with --schemes: worker processes of the ensembles (default: every core)")
    p.set_defaults(func=run_bench)
    return p


def run_bench(args):
    """Run the benchmark of the parsed ``args`` (`benchmarks.bench.main`)."""
    from benchmarks.bench import main
    from mps.cli.checks import check_bench
    check_bench(args)
    return main(args)
