"""hule-viz behind jupyter-server-proxy, as each JupyterHub user's server serves it: a
single-user Jupyter server on loopback finds the entry point ``hule-viz`` (no configuration
file), starts the page under ``/hule-viz/``, and in headless Chromium the page loads through
the proxy and its websocket connects (the page's controls arrive over it)."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from importlib.metadata import entry_points
from pathlib import Path

import httpx
import pytest
from _chromium import CHROMIUM, CHROMIUM_ARGS, require_playwright
from _net import free_port, wait_until

from hule_viz.cli.jupyter_proxy import setup_hule_viz, setup_hule_viz_api

pytestmark = pytest.mark.browser

playwright_sync = require_playwright()
if not os.environ.get("CI"):
    pytest.importorskip("jupyter_server_proxy")

TOKEN = "t0k3n-for-the-test"


def test_the_entry_points_describe_loopback_servers_on_the_proxy_s_port(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    names = {ep.name: ep.value for ep in entry_points(group="jupyter_serverproxy_servers")}
    assert names == {
        "hule-viz": "hule_viz.cli.jupyter_proxy:setup_hule_viz",
        "hule-viz-api": "hule_viz.cli.jupyter_proxy:setup_hule_viz_api",
    }
    monkeypatch.setenv("HULE_VIZ_ALLOW_HOST", "hub.example.edu, ")
    page, api = setup_hule_viz(), setup_hule_viz_api()
    cmd = page["command"]
    assert cmd[cmd.index("--port") + 1] == "{port}" and cmd[cmd.index("--host") + 1] == "127.0.0.1"
    assert (
        cmd[cmd.index("--allow-host") + 1] == "hub.example.edu" and cmd.count("--allow-host") == 1
    )
    assert page["absolute_url"] is False and api["command"][3] == "api"


@pytest.fixture(scope="module")
def jupyter(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    root = tmp_path_factory.mktemp("jupyter")
    port = free_port()
    env = {
        **os.environ,
        "JUPYTER_CONFIG_DIR": str(root / "config"),
        "JUPYTER_RUNTIME_DIR": str(root / "runtime"),
        "JUPYTER_DATA_DIR": str(root / "data"),
    }
    cmd = [sys.executable, "-m", "jupyter_server", "--no-browser", f"--port={port}",
           "--ServerApp.ip=127.0.0.1", f"--IdentityProvider.token={TOKEN}",
           f"--ServerApp.root_dir={root}", "--allow-root"]  # fmt: skip
    log = (root / "jupyter.log").open("w")
    proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, cwd=root)
    url = f"http://127.0.0.1:{port}"

    def up() -> bool:
        try:
            return httpx.get(f"{url}/api/status?token={TOKEN}", timeout=2).status_code == 200
        except httpx.HTTPError:
            return False

    try:
        assert wait_until(up, 120, poll=0.3), Path(log.name).read_text()[-2000:]
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()


def test_the_page_loads_through_the_proxy_and_its_websocket_connects(jupyter: str) -> None:
    with playwright_sync.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            page = b.new_page(viewport={"width": 1280, "height": 800})
            page.goto(f"{jupyter}/hule-viz/?token={TOKEN}", timeout=240_000)
            # behind the prefix the page's "/" is redirected to index.html (its websocket path)
            assert page.url == f"{jupyter}/hule-viz/index.html"
            page.wait_for_selector("canvas", timeout=240_000)
            # the controls are sent over the websocket, through the proxy
            page.get_by_text("Apply preset").first.wait_for(timeout=240_000)
            assert page.get_by_text("Connected").count() >= 1
        finally:
            b.close()
    # index.html through the proxy is the page itself, not another redirect
    r = httpx.get(f"{jupyter}/hule-viz/index.html?token={TOKEN}", timeout=30)
    assert r.status_code == 200 and "<html" in r.text.lower()
