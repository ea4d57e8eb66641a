"""app/hub: the JupyterHub config read as JupyterHub reads it, and `hub_command`'s checks
(the hub itself in a browser is tests/app/test_hub_browser.py)."""
from __future__ import annotations

import runpy
import sys
from pathlib import Path

import pytest
from traitlets.config import Config

from app.hub import CONFIG, hub_command

ROOT = Path(__file__).resolve().parents[2]


def load(monkeypatch, tmp_path, **env):
    monkeypatch.setenv("MPS_HUB_STATE", str(tmp_path / "state"))
    for k in [k for k in __import__("os").environ if k.startswith("MPS_HUB_")]:
        if k != "MPS_HUB_STATE":
            monkeypatch.delenv(k)
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    c = Config()
    runpy.run_path(str(CONFIG), init_globals={"get_config": lambda: c})
    return c


def test_the_dashboard_is_each_users_default_app_behind_the_hubs_login(monkeypatch,
                                                                        tmp_path):
    c = load(monkeypatch, tmp_path, MPS_HUB_AUTH="dummy", MPS_HUB_PASSWORD="pw",
             MPS_HUB_SPAWNER="simple")
    # the single-user server checks the hub's login; plain voila would not
    assert Path(c.Spawner.cmd[0]).name == "jupyterhub-singleuser"
    assert c.Spawner.default_url == "/voila/render/dashboard.ipynb"
    assert (Path(c.Spawner.notebook_dir) / "dashboard.ipynb").exists()
    assert "--VoilaConfiguration.template=mps" in c.Spawner.args
    assert (Path(c.Spawner.environment["JUPYTER_CONFIG_PATH"])
            / "jupyter_server_config.py").exists()
    assert c.JupyterHub.ip == "127.0.0.1" and c.JupyterHub.hub_ip == "127.0.0.1"
    assert Path(c.ConfigurableHTTPProxy.command[0]).name == "configurable-http-proxy"
    assert c.JupyterHub.authenticator_class == "dummy"
    assert c.JupyterHub.spawner_class.endswith("SimpleLocalProcessSpawner")
    assert c.JupyterHub.active_server_limit == 60
    env = c.Spawner.environment
    assert Path(env["JUPYTER_PATH"], "voila/templates/mps").is_dir()
    assert env["PYTHONPATH"] == str(ROOT)
    # the secrets live in the state folder, the proxy token is kept between starts
    token = c.ConfigurableHTTPProxy.auth_token
    assert len(token) == 64 and load(monkeypatch, tmp_path).ConfigurableHTTPProxy.auth_token \
        == token


def test_default_is_system_users(monkeypatch, tmp_path):
    c = load(monkeypatch, tmp_path)
    assert c.JupyterHub.authenticator_class == "pam"
    assert c.JupyterHub.spawner_class == "localprocess"
    assert not any("allow_root" in a for a in c.Spawner.args)


def test_bad_settings_are_refused_naming_them(monkeypatch, tmp_path):
    with pytest.raises(ValueError, match="MPS_HUB_PASSWORD"):
        load(monkeypatch, tmp_path, MPS_HUB_AUTH="dummy")
    with pytest.raises(ValueError, match=r"MPS_HUB_PORT='99999'.*\[1, 65535\]"):
        load(monkeypatch, tmp_path, MPS_HUB_PORT="99999")
    with pytest.raises(ValueError, match=r"MPS_HUB_MAX_USERS='many' must be a whole number"):
        load(monkeypatch, tmp_path, MPS_HUB_MAX_USERS="many")
    with pytest.raises(ValueError, match="auth="):
        hub_command(tmp_path, auth="ldap")
    with pytest.raises(ValueError, match="spawner="):
        hub_command(tmp_path, spawner="docker")
    with pytest.raises(ValueError, match="password"):
        hub_command(tmp_path, auth="dummy")
    with pytest.raises(ValueError, match=r"port=0 must be a whole number in \[1, 65535\]"):
        hub_command(tmp_path, port=0)


def test_hub_command_passes_its_settings_to_the_config(tmp_path):
    cmd, env = hub_command(tmp_path, port=8123, auth="dummy", password="pw",
                           spawner="simple", runs=1, cache=tmp_path / "cache",
                           max_users=5, base_env={})
    assert Path(cmd[0]).name == "jupyterhub" and cmd[1:] == ["-f", str(CONFIG)]
    assert Path(cmd[0]).parent == Path(sys.executable).parent
    assert env["MPS_HUB_PORT"] == "8123" and env["MPS_HUB_AUTH"] == "dummy"
    assert env["MPS_DASHBOARD_RUNS"] == "1" and env["MPS_HUB_MAX_USERS"] == "5"
    assert env["MPS_CACHE_DIR"] == str(tmp_path / "cache")
