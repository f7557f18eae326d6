"""The live page's gate (:mod:`hule_viz.server.classroom.viser_guard`) on a real Viser server on
loopback: Host and Origin checked on its HTTP and websocket, a token needed in classroom mode,
and a share-URL request over the websocket opens no tunnel."""

from __future__ import annotations

import asyncio
import contextlib
import http.client
import io
from collections.abc import Iterator
from typing import Any

import msgspec
import pytest
import viser
import websockets
from _net import free_port, wait_until

from hule_viz.server.classroom import Classroom, HostPolicy
from hule_viz.server.classroom.roles import Role
from hule_viz.server.classroom.room import COOKIES
from hule_viz.server.classroom.viser_guard import ViserGuard, guarded_viser

SUBPROTOCOL = f"viser-v{viser.__version__}"


def _serve(guard: ViserGuard) -> Any:
    return guarded_viser("127.0.0.1", free_port(), guard)


def _stop(server: Any) -> None:
    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()


@pytest.fixture
def tunnels(monkeypatch: pytest.MonkeyPatch) -> list[Any]:
    """Every ViserTunnel constructed (none may be)."""
    made: list[Any] = []

    class Recorder:
        def __init__(self, *a: Any, **k: Any) -> None:
            made.append((a, k))
            raise AssertionError("a share tunnel was opened")

    import viser._viser as vv

    monkeypatch.setattr(vv, "ViserTunnel", Recorder)
    return made


@pytest.fixture
def plain() -> Iterator[tuple[Any, ViserGuard]]:
    guard = ViserGuard(HostPolicy.for_bind("127.0.0.1"))
    server = _serve(guard)
    yield server, guard
    _stop(server)


def _get(port: int, path: str = "/", headers: dict[str, str] | None = None) -> Any:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    conn.request("GET", path, headers={"Host": f"127.0.0.1:{port}", **(headers or {})})
    resp = conn.getresponse()
    resp.read()
    conn.close()
    return resp


async def _ws(port: int, origin: str | None, cookie: str | None = None, send: Any = None) -> str:
    headers = {"Cookie": cookie} if cookie else None
    try:
        async with websockets.connect(
            f"ws://127.0.0.1:{port}", origin=origin, subprotocols=[SUBPROTOCOL],
            additional_headers=headers, open_timeout=10, max_size=None,
        ) as ws:  # fmt: skip
            if send is not None:
                await ws.send(send)
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(ws.recv(), 2.0)
            return "open"
    except websockets.exceptions.InvalidStatus as exc:
        return f"refused {exc.response.status_code}"


def test_host_and_origin_are_checked_on_http_and_websocket(plain: Any) -> None:
    server, guard = plain
    port = server.get_port()
    assert guard.installed
    assert _get(port).status == 200
    assert _get(port, headers={"Host": "evil.example"}).status == 403
    assert asyncio.run(_ws(port, "http://evil.example")) == "refused 403"
    assert asyncio.run(_ws(port, None)) == "refused 403"  # a websocket without an Origin
    assert asyncio.run(_ws(port, f"http://127.0.0.1:{port}")) == "open"
    assert asyncio.run(_ws(port, f"http://localhost:{port}")) == "open"


def test_a_share_url_request_over_the_websocket_opens_no_tunnel(
    plain: Any, tunnels: list[Any]
) -> None:
    server, guard = plain
    port = server.get_port()
    request = msgspec.msgpack.encode({"type": "ShareUrlRequest"})
    assert asyncio.run(_ws(port, f"http://127.0.0.1:{port}", send=request)) == "open"
    assert wait_until(lambda: guard.share_refused >= 1, 10)  # the message reached the server
    assert server._share_tunnel is None and tunnels == []
    assert server.request_share_url() is None and tunnels == []
    assert guard.share_refused == 2


def test_classroom_pages_need_a_token() -> None:
    room = Classroom(join_code="ABC234")
    room.urls["join_url"] = "http://127.0.0.1:8000/join?code=ABC234"
    student = room.tokens.issue(Role.STUDENT, "Ada", sid="live-1")
    guard = ViserGuard(HostPolicy.for_bind("127.0.0.1"), room)
    server = _serve(guard)
    try:
        port = server.get_port()
        origin = f"http://127.0.0.1:{port}"
        r = _get(port)
        assert r.status == 302 and r.getheader("Location") == room.urls["join_url"]
        assert asyncio.run(_ws(port, origin)) == "refused 401"
        assert asyncio.run(_ws(port, origin, f"{COOKIES[Role.STUDENT]}=not-a-token")) == (
            "refused 401"
        )
        cookie = f"{COOKIES[Role.STUDENT]}={student.token}"
        assert _get(port, headers={"Cookie": cookie}).status == 200
        assert asyncio.run(_ws(port, origin, cookie)) == "open"
        # the projector's path: its own cookie, served as the page
        pc = f"{COOKIES[Role.PROJECTOR]}={room.projector.token}"
        assert _get(port, "/projector").status == 302
        assert _get(port, "/projector", {"Cookie": pc}).status == 200
        # a student's cookie seats a sandbox, the projector's the read-only view
        ada = room.page_principal({COOKIES[Role.STUDENT]: student.token}, "/")
        assert ada is student and room.seat(ada, "/").kind == "sandbox"
        proj = room.page_principal({COOKIES[Role.PROJECTOR]: room.projector.token}, "/projector")
        assert proj is room.projector and room.seat(proj, "/projector").kind == "projector"
        assert room.seat(None, "/").kind == "refuse"
    finally:
        _stop(server)
