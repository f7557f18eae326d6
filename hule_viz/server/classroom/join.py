"""The classroom's join code and the lockout of an address that keeps guessing it."""

from __future__ import annotations

import hmac
import secrets
import threading
import time

from hule_viz.server.classroom.refusal import Refusal

__all__ = ["CODE_ALPHABET", "CODE_LENGTH", "JoinDesk", "JoinRefused", "new_join_code"]

CODE_ALPHABET = "ABCDEFGHJKLMNPQRSTUVWXYZ23456789"
"""Letters and digits that cannot be misread (no 0/O, 1/I)."""
CODE_LENGTH = 6


def new_join_code() -> str:
    """A random 6-character join code."""
    return "".join(secrets.choice(CODE_ALPHABET) for _ in range(CODE_LENGTH))


class JoinRefused(Refusal):
    """A join refused: a wrong code (403) or a locked-out address (429, ``retry_after`` s)."""


class JoinDesk:
    """Checks join codes; an address that gives ``max_wrong`` wrong codes is locked out.

    Args:
        code: the join code (default: a new random one).
        max_wrong: wrong codes from one address before it is locked out (1-1000).
        lockout_s: how long a lockout lasts [s].
    """

    def __init__(
        self, code: str | None = None, *, max_wrong: int = 10, lockout_s: float = 900.0
    ) -> None:
        self.code = (code or new_join_code()).upper()
        self.max_wrong = int(max_wrong)
        self.lockout_s = float(lockout_s)
        self._wrong: dict[str, int] = {}
        self._locked_until: dict[str, float] = {}
        self._lock = threading.Lock()

    def check(self, code: str, address: str, now: float | None = None) -> None:
        """Accept ``code`` from ``address`` or raise :class:`JoinRefused`."""
        now = time.monotonic() if now is None else now
        with self._lock:
            until = self._locked_until.get(address)
            if until is not None and now < until:
                raise JoinRefused(
                    429,
                    f"code: this address gave {self.max_wrong} wrong codes and is locked out for "
                    f"{until - now:.0f} s more; ask the teacher for the code",
                    until - now,
                )
            if until is not None:
                del self._locked_until[address]
                self._wrong.pop(address, None)
            given = str(code).strip().upper().encode()
            if hmac.compare_digest(given, self.code.encode()):
                self._wrong.pop(address, None)
                return
            n = self._wrong.get(address, 0) + 1
            self._wrong[address] = n
            if n >= self.max_wrong:
                self._locked_until[address] = now + self.lockout_s
                raise JoinRefused(
                    429,
                    f"code: wrong code, the {n}th from this address: it is locked out for "
                    f"{self.lockout_s:.0f} s; ask the teacher for the code",
                    self.lockout_s,
                )
            raise JoinRefused(
                403,
                f"code: wrong join code ({self.max_wrong - n} tries left from this address); "
                "the teacher's screen shows the 6-character code",
            )

    def locked(self, address: str, now: float | None = None) -> bool:
        """Whether ``address`` is locked out now."""
        now = time.monotonic() if now is None else now
        with self._lock:
            return self._locked_until.get(address, -1.0) > now
