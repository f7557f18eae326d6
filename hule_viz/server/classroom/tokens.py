"""Bearer tokens: issued with :func:`secrets.token_urlsafe`, looked up by their hash."""

from __future__ import annotations

import hashlib
import secrets
import threading

from hule_viz.server.classroom.roles import Principal, Role

__all__ = ["TOKEN_BYTES", "TokenStore"]

TOKEN_BYTES = 24
"""Random bytes of a token (32 URL-safe characters)."""


def _digest(token: str) -> str:
    return hashlib.sha256(token.encode("utf-8", "surrogatepass")).hexdigest()


class TokenStore:
    """The tokens of one classroom and whom they stand for (thread-safe)."""

    def __init__(self) -> None:
        self._by_digest: dict[str, Principal] = {}
        self._lock = threading.Lock()

    def issue(
        self, role: Role, name: str, *, sid: str | None = None, address: str = ""
    ) -> Principal:
        """A new principal with a fresh token."""
        p = Principal(secrets.token_urlsafe(TOKEN_BYTES), role, name, sid=sid, address=address)
        with self._lock:
            self._by_digest[_digest(p.token)] = p
        return p

    def get(self, token: str | None) -> Principal | None:
        """The principal of ``token`` (None: missing, unknown or revoked)."""
        if not token or len(token) > 256:
            return None
        with self._lock:
            return self._by_digest.get(_digest(token))

    def revoke(self, principal: Principal) -> None:
        """The token no longer works."""
        with self._lock:
            self._by_digest.pop(_digest(principal.token), None)

    def of_role(self, role: Role) -> list[Principal]:
        """Every principal of ``role``, oldest first."""
        with self._lock:
            found = [p for p in self._by_digest.values() if p.role is role]
        return sorted(found, key=lambda p: p.created)
