"""``python -m app.web build|serve``: see app/web/README.md."""
from __future__ import annotations

import argparse
import sys


def main(argv=None) -> int:
    from .build import add_build_args, build_from_args
    from .serve import add_serve_args, serve_from_args
    ap = argparse.ArgumentParser(prog="python -m app.web",
                                 description="the PyScript page of the weir scene")
    sub = ap.add_subparsers(dest="command", required=True)
    add_build_args(sub.add_parser("build", help="fetch the runtime, compute the explore "
                                  "bundle, write the page"))
    add_serve_args(sub.add_parser("serve", help="serve the built page on 127.0.0.1"))
    args = ap.parse_args(argv)
    try:
        if args.command == "build":
            return build_from_args(args)
        return serve_from_args(args)
    except ValueError as e:
        ap.exit(2, f"python -m app.web {args.command}: error: {e}\n")


if __name__ == "__main__":
    sys.exit(main())
