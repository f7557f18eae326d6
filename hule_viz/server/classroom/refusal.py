"""A refusal of the classroom's rules, with the HTTP status it is answered with."""

from __future__ import annotations

from hule_viz.errors import HuleVizError

__all__ = ["Refusal"]


class Refusal(HuleVizError):
    """Refused by the classroom's rules.

    Args:
        status: 401 (no token), 403 (wrong role, not yours, a quota), 409 (a quota on state),
            429 (too many; ``retry_after`` s).
        message: one line saying what is needed (starting with the parameter at fault).
        retry_after: for 429, seconds until trying again may succeed.
    """

    def __init__(self, status: int, message: str, retry_after: float | None = None) -> None:
        super().__init__(message)
        self.status = status
        self.message = message
        self.retry_after = retry_after
