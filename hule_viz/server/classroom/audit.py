"""The audit log: who changed what, one JSON object per line."""

from __future__ import annotations

import collections
import json
import logging
import threading
import time
from pathlib import Path
from typing import Any

__all__ = ["AuditLog"]

log = logging.getLogger(__name__)


class AuditLog:
    """Appends one JSON line per event to ``path`` (None: kept in memory only).

    Each line: ``{"t" [Unix s], "who" (a name), "role", "key" (the token's short hash),
    "action", "target", "status", "address", ...}``.

    Args:
        path: the JSON-lines file (appended to; its folder is created).
        keep: the most recent events kept in memory (:meth:`recent`).
    """

    def __init__(self, path: str | Path | None = None, keep: int = 500) -> None:
        self.path = Path(path) if path is not None else None
        self._recent: collections.deque[dict[str, Any]] = collections.deque(maxlen=keep)
        self._lock = threading.Lock()
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)

    def write(self, action: str, **fields: Any) -> dict[str, Any]:
        """Record one event; returns it."""
        event = {"t": round(time.time(), 3), "action": action, **fields}
        line = json.dumps(event, default=str, separators=(",", ":"))
        with self._lock:
            self._recent.append(event)
            if self.path is not None:
                try:
                    with self.path.open("a", encoding="utf-8") as f:
                        f.write(line + "\n")
                except OSError as exc:
                    log.warning("audit log %s not written: %s", self.path, exc)
        return event

    def recent(self, n: int = 100) -> list[dict[str, Any]]:
        """The last ``n`` events, oldest first."""
        with self._lock:
            return list(self._recent)[-n:]
