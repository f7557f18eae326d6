"""How the page's callbacks reach the runtime: submit a command, report a refusal to the client.

Callbacks run in Viser's threads. They never touch the session: :meth:`Actions.submit` builds
a command (:func:`hule_viz.commands.parse_command`: the parameter table's validation, at once)
and sends it to the runtime; a refusal or a failure shows as a notification in the browser that
caused it, naming the parameter and its valid range. A refused command marks the controls
that sent it (``controls``): the panel that owns them puts them back to the session's values at
its next sync (:meth:`Actions.take_refused`, in the viewer thread), so a field never keeps a
value the session did not take. A value out of a slider's range (typed into its box) may be
followed, when the box loses focus before the session's answer arrives, by the browser's own
clamp of it to the slider's end: that echo is not a choice, and :meth:`Actions.is_clamp_echo`
tells the panel to drop it.
"""

from __future__ import annotations

import logging
import threading
import time
from concurrent.futures import Future
from typing import Any

from hule_viz.commands import parse_command
from hule_viz.errors import ParamError
from hule_viz.server.runtime import LiveRuntime

__all__ = ["Actions"]

log = logging.getLogger(__name__)

TOUCH_HOLD_S = 0.5
"""How long a control a page moved is left alone by the sync from the session [s]."""

ECHO_S = 10.0
"""How long after an out-of-range value its clamp to the slider's end is dropped [s]: the
clamp comes when the box loses focus before the session's answer reached the browser (a
loaded browser was measured sending it 4.2 s after the value); a person's own choice of that
end within this time is put back too (choose it again after it)."""


class Actions:
    """Command submission and user messages shared by the page's panels.

    Args:
        runtime: the live runtime the page drives.
    """

    def __init__(self, runtime: LiveRuntime) -> None:
        self.rt = runtime
        self._touched: dict[str, float] = {}  # control key -> last change from a page [perf s]
        self._refused: set[str] = set()  # control keys whose last command was refused
        self._echo: dict[str, tuple[float, float]] = {}  # key -> (clamped value, perf s)
        self._lock = threading.Lock()

    def submit(
        self, event: Any, kind: str, *, controls: tuple[str, ...] = (), **payload: Any
    ) -> Future[Any] | None:
        """Send the command ``kind`` with ``payload``; a refusal or failure is shown to
        ``event``'s client and marks ``controls`` (the keys of the controls that sent it) for
        a revert (:meth:`take_refused`). Returns the command's future (None when refused)."""
        try:
            fut = self.rt.submit_command(parse_command(kind, payload))
        except ParamError as exc:
            self.refuse(*controls)
            self.notify(event, "Not applied", str(exc))
            return None

        def done(f: Future[Any]) -> None:
            exc = f.exception()
            if exc is None:
                return
            self.refuse(*controls)
            self.notify(event, "Not applied" if isinstance(exc, ParamError) else "Failed", str(exc))

        fut.add_done_callback(done)
        return fut

    def refuse(self, *keys: str) -> None:
        """Mark controls ``keys`` as holding a value the session refused: they are no longer
        busy, and :meth:`take_refused` reports them once."""
        with self._lock:
            for k in keys:
                self._refused.add(k)
                self._touched.pop(k, None)

    def expect_clamp(self, key: str, handle: Any, value: float) -> None:
        """``value`` came from slider ``handle`` (control ``key``): if it lies outside the
        slider's range (typed into its box), the browser clamps it to the nearest end when the
        box loses focus before the session's answer arrives; remember that end for
        :data:`ECHO_S`."""
        lo, hi = float(handle.min), float(handle.max)
        if value < lo or value > hi:
            with self._lock:
                self._echo[key] = (lo if value < lo else hi, time.perf_counter())

    def is_clamp_echo(self, key: str, value: float) -> bool:
        """True if ``value`` from control ``key`` is the browser's clamp of an out-of-range
        value it sent in the last :data:`ECHO_S` (:meth:`expect_clamp`; the browser may send
        the clamp more than once), not a person's choice."""
        with self._lock:
            echo = self._echo.get(key)
            if echo is not None and time.perf_counter() - echo[1] >= ECHO_S:
                del self._echo[key]
                echo = None
        return echo is not None and float(value) == echo[0]

    def take_refused(self, *keys: str) -> bool:
        """True if one of ``keys`` was refused since the last call (the caller puts the
        controls back to the session's values); clears them."""
        with self._lock:
            hit = bool(self._refused.intersection(keys))
            self._refused.difference_update(keys)
            return hit

    def notify(self, event: Any, title: str, body: str, *, error: bool = True) -> None:
        """A notification in the browser of ``event`` (logged when there is none)."""
        client = getattr(event, "client", None)
        if client is None:
            log.warning("%s: %s", title, body)
            return
        try:
            client.add_notification(
                title, body, color="red" if error else "blue", auto_close_seconds=6.0
            )
        except Exception:
            log.warning("%s: %s", title, body)

    def touch(self, key: str) -> None:
        """Mark control ``key`` as just moved by a page."""
        self._touched[key] = time.perf_counter()

    def busy(self, *keys: str) -> bool:
        """True if a page moved one of ``keys`` in the last :data:`TOUCH_HOLD_S` (its newer
        values may still be on their way to the session: do not overwrite it yet)."""
        now = time.perf_counter()
        return any(now - self._touched.get(k, -1e9) < TOUCH_HOLD_S for k in keys)
