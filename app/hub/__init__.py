"""The class dashboard under JupyterHub: `jupyterhub_config.py` (see app/README-dashboard.md, "Under JupyterHub").

`hub_command` gives the command line and environment that start the hub with this
repository's config; ``python -m app.hub`` runs it.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
CONFIG = HERE / "jupyterhub_config.py"


def _port(name, value):
    if not isinstance(value, int) or isinstance(value, bool) or not 1 <= value <= 65535:
        raise ValueError(f"{name}={value!r} must be a whole number in [1, 65535]")
    return value


def hub_command(state, port=8000, api_port=8081, proxy_api_port=8001, ip="127.0.0.1",
                auth="pam", password=None, spawner="local", runs=None, cache=None,
                max_users=None, base_env=None):
    """(argv, env) that run ``jupyterhub -f app/hub/jupyterhub_config.py`` with these
    settings (the config reads them from the environment)."""
    if auth not in ("pam", "dummy"):
        raise ValueError(f"auth={auth!r} must be pam or dummy")
    if spawner not in ("local", "simple"):
        raise ValueError(f"spawner={spawner!r} must be local or simple")
    if auth == "dummy" and not password:
        raise ValueError("password: the dummy authenticator needs a shared password")
    env = dict(os.environ if base_env is None else base_env)
    env.update(MPS_HUB_STATE=str(Path(state).resolve()), MPS_HUB_IP=ip,
               MPS_HUB_PORT=str(_port("port", port)),
               MPS_HUB_API_PORT=str(_port("api_port", api_port)),
               MPS_HUB_PROXY_API_PORT=str(_port("proxy_api_port", proxy_api_port)),
               MPS_HUB_AUTH=auth, MPS_HUB_SPAWNER=spawner)
    if password:
        env["MPS_HUB_PASSWORD"] = password
    if runs is not None:
        from app.dashboard import RUNS_ENV
        env[RUNS_ENV] = str(runs)
    if cache is not None:
        env["MPS_CACHE_DIR"] = str(cache)
    if max_users is not None:
        env["MPS_HUB_MAX_USERS"] = str(max_users)
    exe = Path(sys.executable).parent / "jupyterhub"
    return [str(exe), "-f", str(CONFIG)], env
