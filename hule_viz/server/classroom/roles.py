"""The roles of a classroom and the principal a token stands for."""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass, field

__all__ = ["Principal", "Role"]


class Role(enum.StrEnum):
    """Who holds a token.

    ``teacher``: everything. ``student``: their own sandbox only. ``projector``: a read-only
    view of the one session the teacher chose.
    """

    TEACHER = "teacher"
    STUDENT = "student"
    PROJECTOR = "projector"


@dataclass(eq=False)
class Principal:
    """The holder of one token.

    Args:
        token: the bearer token (``secrets.token_urlsafe``).
        role: its role.
        name: a student's name as typed at the join (the teacher's: "teacher").
        sid: the sandbox a student (or the teacher) drives, once given one.
        address: the client address it joined from.
    """

    token: str
    role: Role
    name: str
    sid: str | None = None
    address: str = ""
    created: float = field(default_factory=time.time)
    """When the token was issued [Unix s]."""
    last_seen: float = field(default_factory=time.time)
    """Its last request or page event [Unix s]."""

    @property
    def key(self) -> str:
        """A short stable key for logs and rate limits (never the token itself)."""
        import hashlib

        return hashlib.sha256(self.token.encode()).hexdigest()[:12]

    def touch(self) -> None:
        """Mark activity now."""
        self.last_seen = time.time()
