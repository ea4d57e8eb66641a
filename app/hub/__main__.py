"""``python -m app.hub``: JupyterHub serving the class dashboard (app/README-dashboard.md, "Under JupyterHub")."""
from __future__ import annotations

import argparse
import os
import sys

from . import HERE, hub_command


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m app.hub", description=__doc__)
    ap.add_argument("--port", type=int, default=8000, help="the proxy's port (default 8000)")
    ap.add_argument("--ip", default="127.0.0.1", help="the proxy's address (default loopback)")
    ap.add_argument("--state", default=str(HERE / "state"),
                    help="database, secrets, users' homes (default app/hub/state)")
    ap.add_argument("--auth", choices=("pam", "dummy"), default="pam",
                    help="pam: system users; dummy: any name, the shared $MPS_HUB_PASSWORD")
    ap.add_argument("--spawner", choices=("local", "simple"), default="local",
                    help="local: one system user per student; simple: every server as "
                         "this user (one teacher's machine, a test)")
    ap.add_argument("--runs", type=int, default=None, help="runs per click (app.serve's --runs)")
    ap.add_argument("--max-users", type=int, default=None,
                    help="users with a running server at once (default 60)")
    args = ap.parse_args(argv)
    try:
        cmd, env = hub_command(args.state, port=args.port, ip=args.ip, auth=args.auth,
                               password=os.environ.get("MPS_HUB_PASSWORD"),
                               spawner=args.spawner, runs=args.runs,
                               max_users=args.max_users)
    except ValueError as e:
        ap.exit(2, f"python -m app.hub: error: {e}\n")
    os.makedirs(args.state, exist_ok=True)
    os.chdir(args.state)
    os.execve(cmd[0], cmd, env)


if __name__ == "__main__":
    sys.exit(main())
