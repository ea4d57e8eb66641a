"""JupyterHub serving the class dashboard as each user's default app (app/README-dashboard.md, "Under JupyterHub").

    python -m app.hub                        # the hub on http://127.0.0.1:8000/ (see --help)
    jupyterhub -f app/hub/jupyterhub_config.py

Each user who logs in gets their own single-user Jupyter server (``jupyterhub-singleuser``,
which checks every request against the hub's login through the hub's OAuth) with Voilà as
a server extension; the hub sends the user to ``/user/NAME/voila/render/dashboard.ipynb``,
rendered with the project's offline ``mps`` template (``app/voila/share``), so the page
makes no request outside this machine.  The proxy is the pure-Python
``configurable-http-proxy`` package (no Node).

Settings come from the environment, so one file serves the test and a class:

| variable | meaning | default |
|---|---|---|
| ``MPS_HUB_IP`` / ``MPS_HUB_PORT`` | where the hub's proxy listens | 127.0.0.1 / 8000 |
| ``MPS_HUB_STATE`` | database, cookie secret, proxy token, users' homes | ``app/hub/state`` |
| ``MPS_HUB_AUTH`` | ``dummy``: any user name, one shared password (tests, a trial) | PAM (system users) |
| ``MPS_HUB_PASSWORD`` | the dummy authenticator's password | required with dummy |
| ``MPS_HUB_SPAWNER`` | ``simple``: every user's server runs as the hub's own user | ``local`` (system users) |
| ``MPS_HUB_MAX_USERS`` | users with a running server at once (the hub's class cap) | 60 |
| ``MPS_CACHE_DIR`` | the dashboard's shared results cache | ``app/cache`` |
| ``MPS_DASHBOARD_RUNS`` / ``_WORKERS`` | runs per click, ensemble workers (as ``app.serve``) | 4 / every core |

Scaling past one machine: the same file with ``c.JupyterHub.spawner_class`` set to
``kubespawner.KubeSpawner`` (Kubernetes, the zero-to-jupyterhub chart) or
``dockerspawner.DockerSpawner``, an image with requirements.txt installed, and the
``Spawner.cmd``/``args``/``default_url`` below unchanged (named, not tested here).
"""
import os
import secrets
import sys
from pathlib import Path

c = get_config()  # noqa: F821 - JupyterHub runs this file with get_config defined
sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from app import setup_assets  # noqa: E402
from app.dashboard import RUNS_ENV, WORKERS_ENV  # noqa: E402

HUB = Path(__file__).resolve().parent
APP = HUB.parent
ROOT = APP.parent
BIN = Path(sys.executable).parent
STATE = Path(os.environ.get("MPS_HUB_STATE", HUB / "state")).resolve()
STATE.mkdir(parents=True, exist_ok=True)
#: the dashboard under each user's server (Voilà as a jupyter_server extension)
DASHBOARD_URL = "/voila/render/dashboard.ipynb"


def _int(name, default, lo, hi):
    raw = os.environ.get(name, str(default))
    try:
        v = int(raw)
    except ValueError:
        raise ValueError(f"{name}={raw!r} must be a whole number in [{lo}, {hi}]") from None
    if not lo <= v <= hi:
        raise ValueError(f"{name}={raw!r} is out of range; it must be in [{lo}, {hi}]")
    return v


# --- the hub and its proxy, on loopback unless told otherwise ------------------------------
c.JupyterHub.ip = os.environ.get("MPS_HUB_IP", "127.0.0.1")
c.JupyterHub.port = _int("MPS_HUB_PORT", 8000, 1, 65535)
c.JupyterHub.hub_ip = "127.0.0.1"
c.JupyterHub.hub_port = _int("MPS_HUB_API_PORT", 8081, 1, 65535)
c.ConfigurableHTTPProxy.api_url = f"http://127.0.0.1:{_int('MPS_HUB_PROXY_API_PORT', 8001, 1, 65535)}"
# the Python proxy gives a request 20 s by default (tornado's request_timeout): that cuts
# the spawn page's progress stream of a server slow to start, and the page never moves on
c.ConfigurableHTTPProxy.command = [str(BIN / "configurable-http-proxy"),
                                   f"--proxy-timeout={3600 * 1000}"]
c.ConfigurableHTTPProxy.should_start = True
c.JupyterHub.db_url = f"sqlite:///{STATE / 'jupyterhub.sqlite'}"
c.JupyterHub.cookie_secret_file = str(STATE / "jupyterhub_cookie_secret")
c.JupyterHub.pid_file = str(STATE / "jupyterhub.pid")
c.JupyterHub.cleanup_servers = True        # a stopped hub stops its users' servers
c.JupyterHub.cleanup_proxy = True
# the hub's seats: users with a running server at once, and spawns in flight (a class
# arriving at once queues instead of starting 60 kernels together on a small machine)
c.JupyterHub.active_server_limit = _int("MPS_HUB_MAX_USERS", 60, 1, 10_000)
c.JupyterHub.concurrent_spawn_limit = _int("MPS_HUB_SPAWN_LIMIT", 10, 1, 1000)
# the dashboard is every user's default app: after the login the hub starts the user's
# server and sends the browser to /user/NAME/, which redirects to the dashboard
c.Spawner.default_url = DASHBOARD_URL

# --- who may log in --------------------------------------------------------------------
if os.environ.get("MPS_HUB_AUTH", "pam") == "dummy":
    password = os.environ.get("MPS_HUB_PASSWORD", "")
    if not password:
        raise ValueError("MPS_HUB_AUTH=dummy needs MPS_HUB_PASSWORD (the shared password); "
                         "the dummy authenticator is for tests and trials only")
    c.JupyterHub.authenticator_class = "dummy"
    c.DummyAuthenticator.password = password
    c.Authenticator.allow_all = True
else:
    c.JupyterHub.authenticator_class = "pam"  # system users (the hub runs as root)
    c.Authenticator.allow_existing_users = True

# --- each user's server: jupyterhub-singleuser with Voilà, the mps template ------------------
if os.environ.get("MPS_HUB_SPAWNER", "local") == "simple":
    # every user's server runs as the hub's own user, in its own home under STATE: for a
    # test or a single-teacher machine only (no isolation between users)
    c.JupyterHub.spawner_class = "jupyterhub.spawner.SimpleLocalProcessSpawner"
    c.SimpleLocalProcessSpawner.home_dir_template = str(STATE / "home" / "{username}")
    # (when the hub runs as root, as in a container, so do the servers)
    _as_root = ["--ServerApp.allow_root=True"] if os.geteuid() == 0 else []
else:
    c.JupyterHub.spawner_class = "localprocess"  # one system user per student
    _as_root = []
c.Spawner.cmd = [str(BIN / "jupyterhub-singleuser")]
c.Spawner.notebook_dir = str(APP)
c.Spawner.args = [
    f"--VoilaConfiguration.template={setup_assets.TEMPLATE}",
    # many users opening at once: the cell's widget output may reach Voilà late (as in
    # app.serve); a shorter wait drops it and that page never shows the dashboard
    "--VoilaExecutor.iopub_timeout=120",
    # a tab that vanished without saying so frees its kernel after 10 min
    "--MappingKernelManager.cull_idle_timeout=600",
    "--MappingKernelManager.cull_interval=60",
    "--MappingKernelManager.cull_connected=False",
    *_as_root,
]
c.Spawner.environment = {
    # the mps template (local icon font: no CDN request) and the engine's package
    "JUPYTER_PATH": str(setup_assets.JUPYTER_DATA),
    # server_config/jupyter_server_config.py: no MathJax from a CDN
    "JUPYTER_CONFIG_PATH": str(HUB / "server_config"),
    "PYTHONPATH": str(ROOT),
    "NUMBA_NUM_THREADS": os.environ.get("NUMBA_NUM_THREADS", "1"),
    "MPS_CACHE_DIR": os.environ.get("MPS_CACHE_DIR", str(APP / "cache")),
}
for _name in (RUNS_ENV, WORKERS_ENV):   # runs per click, ensemble workers (app.serve's)
    if os.environ.get(_name):
        c.Spawner.environment[_name] = os.environ[_name]
c.Spawner.start_timeout = _int("MPS_HUB_START_TIMEOUT", 300, 10, 3600)
c.Spawner.http_timeout = _int("MPS_HUB_START_TIMEOUT", 300, 10, 3600)
# a server whose user has gone is stopped by the hub (jupyterhub-singleuser reports its
# activity; the server shuts itself down after this long with no kernel and no request)
c.Spawner.args.append("--ServerApp.shutdown_no_activity_timeout=3600")
# the proxy's auth token: one per state folder
token_file = STATE / "proxy_token"
if not token_file.exists():
    token_file.write_text(secrets.token_hex(32))
    token_file.chmod(0o600)
c.ConfigurableHTTPProxy.auth_token = token_file.read_text().strip()
