"""hule-viz behind jupyter-server-proxy: each JupyterHub user's server serves its own page.

A class that outgrows one machine runs on JupyterHub: the hub spreads users over machines with
its spawners and authenticates them; each user's single-user Jupyter server starts its own
``hule-viz serve`` through `jupyter-server-proxy <https://jupyter-server-proxy.readthedocs.io>`_
and serves it under the user's path, ``/user/NAME/hule-viz/`` (``pip install
"hule-viz[hub]"``; docs/classroom.md, "JupyterHub").

The two entry points of the group ``jupyter_serverproxy_servers``:

- ``hule-viz``: the live page (Viser), on the port the proxy picks, without the HTTP API.
  Viser's page is one self-contained HTML file whose websocket URL is the page's own URL
  without its trailing slash; the proxy answers ``.../hule-viz`` with a redirect, which a
  websocket cannot follow, so behind a path-prefix proxy the page's ``/`` redirects to
  ``index.html`` (:mod:`hule_viz.server.classroom.viser_guard`), whose websocket URL is the
  page's own path.
- ``hule-viz-api``: the HTTP API (headless sessions, Z-width jobs, recordings) on its own port.

Both bind loopback. The proxy forwards the browser's ``Host`` and ``Origin``: the hub's
public name is allowed with ``HULE_VIZ_ALLOW_HOST`` (comma-separated names, e.g. set in the
spawner's environment); loopback names are always allowed.
"""

from __future__ import annotations

import os
import sys
from typing import Any

__all__ = ["ALLOW_HOST_ENV", "allowed_hosts", "setup_hule_viz", "setup_hule_viz_api"]

ALLOW_HOST_ENV = "HULE_VIZ_ALLOW_HOST"
"""The environment variable of the extra host names (the hub's), comma-separated."""


def allowed_hosts() -> list[str]:
    """The names in ``HULE_VIZ_ALLOW_HOST``, as ``--allow-host`` arguments."""
    out: list[str] = []
    for name in os.environ.get(ALLOW_HOST_ENV, "").split(","):
        if name.strip():
            out += ["--allow-host", name.strip()]
    return out


def setup_hule_viz() -> dict[str, Any]:
    """jupyter-server-proxy's description of the live page: ``hule-viz serve`` on ``{port}``."""
    cmd = [sys.executable, "-m", "hule_viz.cli", "serve", "--host", "127.0.0.1",
           "--port", "{port}", "--api-port", "0", *allowed_hosts()]  # fmt: skip
    return {
        "command": cmd,
        "timeout": 180,  # the first start compiles the kernels
        "absolute_url": False,  # the page is served at "/" behind the user's prefix
        "new_browser_tab": True,
        "launcher_entry": {
            "title": "hule_viz: the exoskeleton's virtual wall",
            "path_info": "hule-viz/index.html",  # see the page's redirect below
        },
    }


def setup_hule_viz_api() -> dict[str, Any]:
    """jupyter-server-proxy's description of the HTTP API: ``hule-viz api`` on ``{port}``."""
    cmd = [sys.executable, "-m", "hule_viz.cli", "api", "--host", "127.0.0.1",
           "--port", "{port}"]  # fmt: skip
    return {
        "command": cmd,
        "timeout": 120,
        "absolute_url": False,
        "launcher_entry": {"enabled": False},
    }
