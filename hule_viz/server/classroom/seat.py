"""Where a browser that opens the live page is seated: a sandbox, the projector, or nowhere."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

__all__ = ["Seat"]


@dataclass(frozen=True)
class Seat:
    """What the page of one browser shows.

    Args:
        kind: ``"sandbox"`` (drive the sandbox of ``owner``), ``"projector"`` (the read-only view
            of the session the teacher chose), ``"refuse"`` (a message only).
        owner: the sandbox owner's key (a principal's :attr:`~.roles.Principal.key`).
        label: what the page says it drives, or why it is refused.
        viewer_kw: extra keyword arguments of that page's LiveViewer (a student's: one Z-width
            worker).
        locked: for a sandbox, a callable saying whether the teacher locked its controls.
        on_command: for a sandbox, called with each command its page sends.
    """

    kind: Literal["sandbox", "projector", "refuse"]
    owner: str | None = None
    label: str = ""
    viewer_kw: dict[str, Any] = field(default_factory=dict)
    locked: Any = None
    on_command: Any = None
