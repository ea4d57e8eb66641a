"""Each user's server under the hub: found through ``JUPYTER_CONFIG_PATH`` (the hub config
sets it to this folder; ``jupyterhub-singleuser`` ignores ``--config``).

Voilà as a jupyter_server extension hands the page a MathJax configuration
(``voila.utils.get_page_config``: the server's ``mathjax_url``/``mathjax_config``
settings, else a default), and the page's script then loads MathJax from a CDN unless
both are null; the standalone server that ``app.serve`` runs gives both as None.  The same here, so that the dashboard under the hub
makes no request outside this machine (it shows no formula).
"""


def no_cdn_mathjax(page_config, **kwargs):
    """`VoilaConfiguration.page_config_hook`: no MathJax, as the standalone server."""
    page_config["fullMathjaxUrl"] = None
    page_config["mathjaxConfig"] = None
    return page_config


c = get_config()  # noqa: F821 - jupyter_server runs this file with get_config defined
c.ServerApp.tornado_settings = {"mathjax_url": None, "mathjax_config": None}
c.VoilaConfiguration.page_config_hook = no_cdn_mathjax
