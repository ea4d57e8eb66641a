"""``python tests/cli/cli_kill_at.py POINT ARGS...``: run ``python -m mps ARGS`` and SIGKILL
this process at one point of writing the output folder (tests/cli/test_cli_faults.py).

POINT: ``npz`` (half-way into result.npz), ``after-npz`` (result.npz written), ``png``
(half-way into the first PNG), ``summary`` (half-way into summary.json), ``before-swap``
(the set complete in its temporary folder), ``after-swap`` (the set in place, the old one
not yet removed).
"""
import os
import signal
import sys


def die():
    os.kill(os.getpid(), signal.SIGKILL)


def main(point, argv):
    import numpy as np
    import matplotlib.figure
    import shutil
    import mps.output.result as res
    import mps.cli.write as write

    if point == "npz":
        def savez(fh, **arrays):
            fh.write(b"PK\x03\x04" + b"\0" * 512)
            fh.flush()
            die()
        np.savez_compressed = savez
    elif point == "after-npz":
        save = res.Result.save

        def save_then_die(self, path):
            save(self, path)
            die()
        res.Result.save = save_then_die
    elif point == "png":
        def savefig(self, path, **kw):
            with open(path, "wb") as fh:
                fh.write(b"\x89PNG\r\n\x1a\n")
                fh.flush()
                die()
        matplotlib.figure.Figure.savefig = savefig
    elif point == "summary":
        def dump(obj, fh, **kw):
            fh.write('{"run_id": ')
            fh.flush()
            die()
        write.json.dump = dump
    elif point == "before-swap":
        def swap(new, target):
            die()
        res.replace_folder = swap
    elif point == "after-swap":
        rmtree = shutil.rmtree

        def rmtree_or_die(path, *a, **k):
            if ".tmp-" in os.path.basename(os.fspath(path)):
                die()
            rmtree(path, *a, **k)
        shutil.rmtree = rmtree_or_die
    else:
        raise SystemExit(f"unknown point {point!r}")
    from mps.cli.main import main as cli_main
    return cli_main(argv)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2:]))
