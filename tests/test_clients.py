"""Per-client mode (:mod:`hule_viz.server.clients`): two browsers get two sessions whose
parameters are independent; beyond the limit a page says so; a session is freed a grace period
after its browser leaves, and a waiting page then gets one."""

from __future__ import annotations

import contextlib
import copy
import io
import time
from collections.abc import Iterator
from typing import Any

import pytest
from _chromium import CHROMIUM, CHROMIUM_ARGS, require_playwright
from _net import free_port, wait_until

from hule_viz.config import SessionConfig
from hule_viz.server.clients import ClientSessions
from hule_viz.session import Session

pytestmark = pytest.mark.browser

playwright_sync = require_playwright()


GRACE_S = 1.0


@pytest.fixture(scope="module")
def clients() -> Iterator[tuple[Any, ClientSessions]]:
    import viser

    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    cfg = SessionConfig().validate()
    # paused thread runtimes: the test's sessions use no CPU until asked; each session on its
    # own copy of the configuration (a Session changes its configuration in place)
    manager = ClientSessions(
        server, lambda: Session(copy.deepcopy(cfg), live=True), max_clients=2, grace_s=GRACE_S,
        start_paused=True, runtime_kw={"process": False},
        viewer_kw={"zwidth_model": "paddle"},
    )  # fmt: skip
    manager.start()
    yield server, manager
    manager.stop()
    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with playwright_sync.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


def _open(browser: Any, url: str, text: str) -> Any:
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    page.goto(url)
    page.get_by_text(text).first.wait_for(timeout=60_000)
    return page


def _slider(page: Any, label: str) -> Any:
    lab = page.locator("label", has_text=label).first
    lab.wait_for(timeout=30_000)
    return page.locator(f'[id="{lab.get_attribute("for")}"] [role="slider"]')


def test_two_browsers_drive_two_independent_sessions(
    clients: tuple[Any, ClientSessions], browser: Any
) -> None:
    server, manager = clients
    url = f"http://127.0.0.1:{server.get_port()}"
    a = _open(browser, url, "You drive your own session")
    b = _open(browser, url, "You drive your own session")
    try:
        listed = manager.sessions()
        assert [s["kind"] for s in listed] == ["live", "live"]
        assert {s["state"] for s in listed} == {"driven"}
        ids = [s["id"] for s in listed]
        assert len(set(ids)) == 2
        # each page says which session it drives
        for page in (a, b):
            shown = [sid for sid in ids if page.get_by_text(sid, exact=True).count() > 0]
            assert len(shown) == 1
        sid_a = next(s for s in ids if a.get_by_text(s, exact=True).count() > 0)
        sid_b = next(s for s in ids if s != sid_a)
        rt_a, rt_b = manager.get(sid_a), manager.get(sid_b)
        assert rt_a is not None and rt_b is not None and rt_a is not rt_b
        # page a's k_e slider moves session a only
        k0 = rt_a.state()["params"]["k_e"]
        assert rt_b.state()["params"]["k_e"] == k0
        thumb = _slider(a, "k_e [N/m]")
        thumb.focus()
        a.keyboard.press("ArrowRight")  # one slider step: 50 N/m
        assert wait_until(lambda: rt_a.state()["params"]["k_e"] == pytest.approx(k0 + 50.0))
        # session b is untouched, and its page still shows the old value
        assert rt_b.state()["params"]["k_e"] == k0
        b_thumb = _slider(b, "k_e [N/m]")
        time.sleep(0.5)
        assert float(b_thumb.get_attribute("aria-valuenow")) == pytest.approx(k0)
        # another route (the API would do this) changes session b alone, and page b follows
        rt_b.submit("set_params", m_d=0.42).result(10)
        assert wait_until(
            lambda: float(_slider(b, "m_d [kg]").get_attribute("aria-valuenow")) == 0.42
        )
        assert rt_a.state()["params"]["m_d"] != 0.42

        # a third browser is over the limit: its page says so, and no third loop starts
        c = _open(browser, url, "Every sandbox on this server is in use")
        try:
            assert len(manager.sessions()) == 2 and manager.waiting == 1
            # browser a leaves: its session waits out the grace, then is freed, and the
            # waiting page gets a new session of its own
            a.close()
            assert wait_until(lambda: any(s["state"] == "leaving" for s in manager.sessions()), 10)
            assert wait_until(lambda: manager.get(sid_a) is None, 10 + GRACE_S)
            # the slot leaves the registry first, then its loop is stopped (ClientSessions.reap)
            assert wait_until(lambda: not rt_a.running, 10)
            c.get_by_text("You drive your own session").first.wait_for(timeout=60_000)
            assert manager.waiting == 0
            new = [s["id"] for s in manager.sessions() if s["id"] not in ids]
            assert len(new) == 1 and c.get_by_text(new[0], exact=True).count() == 1
            rt_c = manager.get(new[0])
            assert rt_c is not None and rt_c.state()["params"]["k_e"] == k0  # a fresh one
        finally:
            c.close()
    finally:
        if not a.is_closed():
            a.close()
        b.close()
