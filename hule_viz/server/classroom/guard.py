"""The API's gate (an ASGI middleware): Host, Origin, body size, token and role, rate limit.

In order, every HTTP request:

1. ``Host`` must be one of the server's own names (:class:`~.hosts.HostPolicy`), else 400;
2. a state-changing request (POST, PUT, PATCH, DELETE) from another site (``Origin`` not the
   server's, or ``Sec-Fetch-Site: cross-site``) is 403;
3. a body longer than ``body_limit`` bytes is 413 (read before the route sees it);
4. in classroom mode, the token (``Authorization: Bearer``) and its role (:mod:`.access`):
   401 missing, 403 wrong role; a student's writes to a locked sandbox are 403;
5. per token (per address without one) a rate limit: 429 with ``Retry-After``.

A 405 answer's ``Allow`` lists every method of the path (``methods_of``), not only those of the
first route that matched it.

Every state-changing request is written to the audit log with its status. The principal is
left in ``request.state.principal`` for the routes' own checks (whose job, which recording).
"""

from __future__ import annotations

import json
import math
import re
from typing import Any

from hule_viz.server.classroom.access import decide
from hule_viz.server.classroom.audit import AuditLog
from hule_viz.server.classroom.hosts import HostPolicy
from hule_viz.server.classroom.limits import BODY_LIMIT, RateLimiter
from hule_viz.server.classroom.roles import Principal, Role

__all__ = ["MUTATING", "ApiGuard", "bearer"]

MUTATING = frozenset({"POST", "PUT", "PATCH", "DELETE"})
_OWN_SESSION = re.compile(r"^/api/sessions/([^/]+)(/.*)?$")


def bearer(value: str | None) -> str | None:
    """The token of an ``Authorization: Bearer <token>`` header (None: none or another scheme)."""
    if not value:
        return None
    scheme, _, token = value.strip().partition(" ")
    return token.strip() or None if scheme.lower() == "bearer" else None


async def _answer(
    send: Any, status: int, message: str, headers: dict[str, str] | None = None
) -> None:
    body = json.dumps({"message": message, "detail": message}).encode()
    raw = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]
    raw += [(k.lower().encode(), v.encode()) for k, v in (headers or {}).items()]
    await send({"type": "http.response.start", "status": status, "headers": raw})
    await send({"type": "http.response.body", "body": body})


class ApiGuard:
    """Wraps an ASGI app with the checks of the module's list.

    Args:
        app: the ASGI app (FastAPI).
        hosts: the server's own names.
        room: the classroom (tokens, roles, locks, projector; None: no tokens, loopback use).
        writes: the rate limit of state-changing requests (None: none).
        reads: the rate limit of the other requests (None: none).
        body_limit: largest request body [bytes].
        audit: where state-changing requests are logged (None: the room's, or nowhere).
        methods_of: ``methods_of(path)``, the methods a path answers (for ``Allow`` on 405).
    """

    def __init__(
        self,
        app: Any,
        *,
        hosts: HostPolicy,
        room: Any = None,
        writes: RateLimiter | None = None,
        reads: RateLimiter | None = None,
        body_limit: int = BODY_LIMIT,
        audit: AuditLog | None = None,
        methods_of: Any = None,
    ) -> None:
        self.app = app
        self.hosts = hosts
        self.room = room
        self.writes = writes
        self.reads = reads
        self.body_limit = int(body_limit)
        self.audit = audit if audit is not None else getattr(room, "audit", None)
        self.methods_of = methods_of

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] == "websocket":  # the API serves none
            await send({"type": "websocket.close", "code": 1008})
            return
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers: dict[str, str] = {}
        for k, v in scope.get("headers", []):
            headers[k.decode("latin-1").lower()] = v.decode("latin-1")
        method = str(scope["method"]).upper()
        path = str(scope["path"])
        client = scope.get("client")
        address = str(client[0]) if client else ""
        host = headers.get("host")
        if not self.hosts.host_ok(host):
            await _answer(
                send, 400, f"Host: {str(host)[:80]!r} is not a name of this server; use one of "
                f"{self.hosts.describe()}",
            )  # fmt: skip
            return
        if method in MUTATING:
            origin = headers.get("origin")
            cross = headers.get("sec-fetch-site", "").lower() == "cross-site"
            if cross or (origin is not None and not self.hosts.origin_ok(origin)):
                await _answer(
                    send, 403, f"Origin: {str(origin)[:80]!r} is another site; a page served "
                    "elsewhere cannot change this server (open the page from this server)",
                )  # fmt: skip
                return
        receive, too_big = await self._read_body(headers, receive)
        if too_big:
            await _answer(
                send, 413, f"body: larger than {self.body_limit} bytes, this server's limit"
            )
            return
        principal = self._principal(headers)
        room = self.room
        if room is not None:
            refusal = decide(method, path, principal, room.projected)
            if refusal is None and principal is not None and method in MUTATING:
                refusal = room.lock_refusal(principal, path)
            if refusal is not None:
                if principal is not None or method in MUTATING:
                    self._log(principal, method, path, refusal.status, address)
                await _answer(send, refusal.status, refusal.message)
                return
        if principal is not None:
            principal.touch()
        limiter = self.writes if method in MUTATING else self.reads
        if limiter is not None:
            key = principal.key if principal is not None else f"addr:{address}"
            wait = limiter.hit(key)
            if wait > 0.0:
                retry = max(1, math.ceil(wait))
                who = "token" if principal else "address"
                await _answer(
                    send, 429, f"rate: too many requests from this {who} ({limiter.rate:g}/s, "
                    f"bursts of {limiter.burst:g}); retry in {retry} s",
                    {"Retry-After": str(retry)},
                )  # fmt: skip
                return
        scope.setdefault("state", {})["principal"] = principal
        seen: dict[str, int] = {}

        async def send_seen(message: dict[str, Any]) -> None:
            if message["type"] == "http.response.start":
                seen["status"] = int(message["status"])
                if message["status"] == 405 and self.methods_of is not None:
                    allow = ", ".join(self.methods_of(path))
                    kept = [(k, v) for k, v in message.get("headers", []) if k.lower() != b"allow"]
                    message = {**message, "headers": [*kept, (b"allow", allow.encode())]}
            await send(message)

        if method not in MUTATING:
            await self.app(scope, receive, send_seen)
            return

        try:
            await self.app(scope, receive, send_seen)
        finally:
            self._log(principal, method, path, seen.get("status", 500), address)

    def _principal(self, headers: dict[str, str]) -> Principal | None:
        if self.room is None:
            return None
        p: Principal | None = self.room.tokens.get(bearer(headers.get("authorization")))
        return p

    async def _read_body(self, headers: dict[str, str], receive: Any) -> tuple[Any, bool]:
        """The body read up to the limit, replayed to the app; (receive, too big)."""
        try:
            declared = int(headers.get("content-length", "0") or 0)
        except ValueError:
            declared = 0
        if declared > self.body_limit:
            return receive, True
        if declared == 0 and "chunked" not in headers.get("transfer-encoding", ""):
            return receive, False
        chunks: list[bytes] = []
        size = 0
        more = True
        while more:
            message = await receive()
            if message["type"] != "http.request":
                break
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > self.body_limit:
                return receive, True
            chunks.append(chunk)
            more = bool(message.get("more_body", False))
        body = b"".join(chunks)
        sent = False

        async def replay() -> dict[str, Any]:
            nonlocal sent
            if not sent:
                sent = True
                return {"type": "http.request", "body": body, "more_body": False}
            return dict(await receive())

        return replay, False

    def _log(
        self, principal: Principal | None, method: str, path: str, status: int, address: str
    ) -> None:
        if self.audit is None:
            return
        self.audit.write(
            f"{method} {path}",
            who=principal.name if principal else None,
            role=str(principal.role) if principal else None,
            key=principal.key if principal else None,
            status=status,
            address=address,
        )


def is_student(principal: Principal | None) -> bool:
    """Whether ``principal`` is a student's."""
    return principal is not None and principal.role is Role.STUDENT
