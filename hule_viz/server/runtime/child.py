"""The live loop in its own child process: the pipes between it and the page's process.

Python threads share one interpreter lock; next to a Viser server and a viewer thread, a 1 kHz
loop waits for that lock and misses its ticks. So the loop can run in a child process forked
with the session in it. Commands go to it through one pipe as ``(cid, wire form)``
(:func:`hule_viz.commands.command_to_dict`); it sends back, through a second pipe, command
results (``("res", cid, ok, value, event)``), the published snapshot and state (``("pub",
snapshot, state, scene or None)``; the scene's ``visual`` model only with the first scene of
its layout) and ``("bye",)`` when it ends. Trace rows and lateness
samples do not travel through the pipes: they are in shared memory
(:class:`~hule_viz.server.runtime.ring.Ring`).
"""

from __future__ import annotations

import contextlib
import logging
import signal
import sys
import threading
from collections.abc import Callable
from typing import Any

from hule_viz.errors import HuleVizError, ParamError, Unsupported
from hule_viz.server.runtime.loop import RuntimeLoop
from hule_viz.server.runtime.sched import SWITCH_INTERVAL
from hule_viz.session import Snapshot

__all__ = ["PipeSink", "child_main", "exc_from_wire", "exc_to_wire", "receive"]

log = logging.getLogger(__name__)


def exc_to_wire(exc: BaseException) -> tuple[str, str, str]:
    """An exception as plain data (any exception, picklable or not)."""
    if isinstance(exc, (ParamError, Unsupported)):
        return (type(exc).__name__, exc.name, exc.message)
    if isinstance(exc, HuleVizError):  # another refusal of the tool's own (a device's link)
        return ("HuleVizError", type(exc).__name__, str(exc))
    return (type(exc).__name__, "", str(exc))


def exc_from_wire(wire: tuple[str, str, str]) -> Exception:
    """The exception :func:`exc_to_wire` describes (ParamError and Unsupported kept, the
    tool's other errors as HuleVizError, the rest RuntimeError)."""
    kind, name, message = wire
    if kind == "ParamError":
        return ParamError(name, message)
    if kind == "Unsupported":
        return Unsupported(name, message)
    if kind == "HuleVizError":
        return HuleVizError(message)
    return RuntimeError(f"{kind}: {message}")


class PipeSink:
    """The child's :class:`~hule_viz.server.runtime.loop.Sink`: everything goes to the parent."""

    def __init__(self, conn: Any, stop: threading.Event, layout: int) -> None:
        self._conn = conn
        self._stop = stop
        self._sent_layout = layout  # the parent has this layout's visual model

    def _send(self, msg: tuple[Any, ...]) -> None:
        try:
            self._conn.send(msg)
        except (OSError, ValueError):  # the parent is gone
            self._stop.set()

    def on_published(
        self, snapshot: Snapshot, state: dict[str, Any], scene: dict[str, Any] | None
    ) -> None:
        if scene is not None:
            if scene["layout"] == self._sent_layout:
                scene = {k: v for k, v in scene.items() if k != "visual"}
            else:
                self._sent_layout = int(scene["layout"])
        self._send(("pub", snapshot, state, scene))

    def on_resolved(self, cid: int, ok: bool, value: Any, event: dict[str, Any] | None) -> None:
        self._send(("res", cid, ok, value if ok else exc_to_wire(value), event))


def child_main(loop: RuntimeLoop, cmd_rx: Any, res_tx: Any, parent_ends: list[Any]) -> None:
    """The child process: read commands in a thread, run the loop in the main thread."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when to stop
    for conn in parent_ends:
        conn.close()
    loop.stop_event.clear()
    loop.sink = PipeSink(res_tx, loop.stop_event, loop.layout)
    for ring in (loop.rows, loop.poses, loop.late):
        ring.prefault()  # before the first tick: no page faults in the loop's first lap

    def bridge() -> None:
        while True:
            try:
                msg = cmd_rx.recv()
            except (EOFError, OSError):
                msg = None
            if msg is None:
                loop.stop_event.set()
                loop.queue.put(None)
                return
            loop.queue.put(msg)

    threading.Thread(target=bridge, name="hule-runtime-cmd", daemon=True).start()
    sys.setswitchinterval(SWITCH_INTERVAL)
    try:
        loop.run()
    finally:
        with contextlib.suppress(OSError, ValueError):
            res_tx.send(("bye",))
        res_tx.close()


def receive(
    res_rx: Any,
    on_published: Callable[[Snapshot, dict[str, Any], dict[str, Any] | None], None],
    on_resolved: Callable[[int, bool, Any, dict[str, Any] | None], None],
) -> None:
    """The parent's receiver thread: hand each message of the child to the callbacks until the
    child says goodbye or the pipe closes. Failed results arrive as exceptions."""
    while True:
        try:
            msg = res_rx.recv()
        except (EOFError, OSError):
            return
        tag = msg[0]
        if tag == "pub":
            _, snap, state, scene = msg
            on_published(snap, state, scene)
        elif tag == "res":
            _, cid, ok, value, event = msg
            on_resolved(cid, ok, value if ok else exc_from_wire(value), event)
        elif tag == "bye":
            return
