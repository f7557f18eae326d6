"""The live page's gate: the Host and Origin checks on Viser's HTTP and websocket, the page's
token in classroom mode, and the share tunnel refused.

Viser serves its page and its websocket on one port through ``websockets``' ``serve``; the
server built by :func:`guarded_viser` hands every opening handshake to
:meth:`ViserGuard.check` first (the guard wraps Viser's ``process_request``; the server does
not start if the wrapping did not take). :func:`refuse_share` replaces Viser's share-URL
handler: a client's ``ShareUrlRequest`` opens no tunnel to Viser's public relay, and
``request_share_url`` on the server object refuses too.
"""

from __future__ import annotations

import contextlib
import dataclasses
import http
import http.cookies
import io
import logging
import sys
import threading
import weakref
from typing import Any

from hule_viz.server.classroom.audit import AuditLog
from hule_viz.server.classroom.hosts import HostPolicy
from hule_viz.server.classroom.roles import Principal

__all__ = ["ViserGuard", "guarded_viser", "refuse_share"]

log = logging.getLogger(__name__)

_PATCH_LOCK = threading.Lock()
PROJECTOR_PATH = "/projector"
PREFIX_HEADERS = ("X-Forwarded-Prefix", "X-ProxyContextPath", "X-Forwarded-Context")
"""Headers a path-prefix proxy adds (jupyter-server-proxy sets all three)."""


def _cookies(header: str | None) -> dict[str, str]:
    jar: http.cookies.SimpleCookie = http.cookies.SimpleCookie()
    with contextlib.suppress(http.cookies.CookieError):
        jar.load(header or "")
    return {k: m.value for k, m in jar.items()}


class ViserGuard:
    """Checks each opening handshake of the Viser server.

    Args:
        hosts: the server's own names.
        room: the classroom (None: no tokens; the checks of names and origins only).
        audit: where refusals are logged.
    """

    def __init__(self, hosts: HostPolicy, room: Any = None, audit: AuditLog | None = None) -> None:
        self.hosts = hosts
        self.room = room
        self.audit = audit if audit is not None else getattr(room, "audit", None)
        self.installed = False
        """Set once Viser's handshakes pass through :meth:`check`."""
        self.refused = 0
        """Handshakes refused (since start)."""
        self.share_refused = 0
        """Share-URL requests refused (since start)."""
        self._principals: weakref.WeakKeyDictionary[Any, Principal] = weakref.WeakKeyDictionary()

    # ------------------------------------------------------------------ handshakes
    def check(self, connection: Any, request: Any) -> Any:
        """A refusal (a websockets ``Response``), or the request to hand to Viser (the
        projector's path served as the page)."""
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        def refuse(status: int, text: str) -> Any:
            self.refused += 1
            body = text.encode()
            hdrs = Headers({"Content-Type": "text/plain; charset=utf-8",
                            "Content-Length": str(len(body))})  # fmt: skip
            return Response(status, http.HTTPStatus(status).phrase, hdrs, body)

        headers = request.headers
        host = headers.get("Host")
        if not self.hosts.host_ok(host):
            return refuse(403, f"Host: {str(host)[:80]!r} is not a name of this server; use "
                          f"one of {self.hosts.describe()}")  # fmt: skip
        path = str(request.path).split("?", 1)[0]
        upgrade = str(headers.get("Upgrade", "")).lower() == "websocket"
        principal = None
        if self.room is not None:
            principal = self.room.page_principal(_cookies(headers.get("Cookie")), path)
        if upgrade:
            origin = headers.get("Origin")
            if not self.hosts.origin_ok(origin):
                self._log("websocket refused", origin=origin)
                return refuse(403, f"Origin: {str(origin)[:80]!r} is another site; open the "
                              "page from this server")  # fmt: skip
            if self.room is not None:
                if principal is None:
                    self._log("websocket refused", reason="no token")
                    return refuse(401, "a token is needed: join the class first")
                self._principals[connection] = principal
            return request
        page = path in ("/", "/index.html", PROJECTOR_PATH)
        if self.room is not None and page and principal is None:
            where = self.room.urls.get("join_url") or "/"
            hdrs = Headers({"Location": where, "Content-Length": "0"})
            return Response(302, "Found", hdrs, b"")
        if path == PROJECTOR_PATH:
            return dataclasses.replace(request, path="/")
        if path == "/" and any(headers.get(h) for h in PREFIX_HEADERS):
            # behind a path-prefix proxy (jupyter-server-proxy: /user/NAME/hule-viz/): Viser's
            # websocket URL is the page's URL without its trailing slash, which the proxy
            # answers with a redirect; from .../index.html it is the page's own path
            hdrs = Headers({"Location": "index.html", "Content-Length": "0"})
            return Response(302, "Found", hdrs, b"")
        return request

    def principal_of(self, server: Any, client_id: int) -> tuple[Principal | None, str]:
        """Who holds Viser client ``client_id`` (checked at its handshake) and the page path."""
        ws = getattr(server, "_websock_server", None)
        conn = getattr(ws, "_live_connections", {}).get(client_id)
        if conn is None:
            return None, "/"
        req = getattr(conn, "request", None)
        return self._principals.get(conn), str(getattr(req, "path", "/"))

    def refuse_share(self, client_id: Any = None, message: Any = None) -> None:
        """Viser's share-URL request: refused, logged."""
        self.share_refused += 1
        log.warning("a share-URL request (client %s) was refused: no public tunnel", client_id)
        self._log("share refused", client=client_id)

    def _log(self, action: str, **fields: Any) -> None:
        if self.audit is not None:
            self.audit.write(action, **fields)


def refuse_share(server: Any, guard: ViserGuard) -> None:
    """Turn off Viser's share tunnel on ``server``: its clients' share-URL requests are refused
    and ``server.request_share_url()`` returns None without opening a tunnel."""
    from viser import _messages

    ws = server._websock_server
    with contextlib.suppress(AssertionError, KeyError):
        ws.unregister_handler(_messages.ShareUrlRequest)
    ws.register_handler(_messages.ShareUrlRequest, guard.refuse_share)

    def no_share(*_: Any, **__: Any) -> None:
        guard.refuse_share("server")
        return None

    server.request_share_url = no_share


def guarded_viser(host: str, port: int, guard: ViserGuard) -> Any:
    """A Viser server on ``host:port`` whose handshakes pass :meth:`ViserGuard.check` first,
    with the share tunnel refused (:func:`refuse_share`).

    Raises:
        RuntimeError: the check could not be put in front of Viser (a Viser version whose
            server is built otherwise): the server is stopped rather than served open.
    """
    import viser
    import websockets.asyncio.server as ws_server
    from websockets.http11 import Response

    original = ws_server.serve

    def serve(*args: Any, **kwargs: Any) -> Any:
        inner = kwargs.get("process_request")

        def process_request(connection: Any, request: Any) -> Any:
            out = guard.check(connection, request)
            if isinstance(out, Response):
                return out
            return inner(connection, out) if inner is not None else None

        kwargs["process_request"] = process_request
        guard.installed = True
        return original(*args, **kwargs)

    with _PATCH_LOCK:
        ws_server.serve = serve  # type: ignore[assignment]
        try:
            # Viser prints a banner on stdout: keep stdout for the server's own (JSON) output
            with contextlib.redirect_stdout(sys.stderr if sys.stderr else io.StringIO()):
                server = viser.ViserServer(host=host, port=port, verbose=False)
        finally:
            ws_server.serve = original  # type: ignore[assignment]
    if not guard.installed:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()
        raise RuntimeError("the live page's Host/Origin check could not be installed in Viser")
    refuse_share(server, guard)
    return server
