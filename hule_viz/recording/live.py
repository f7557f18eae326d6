"""Recording a live loop that runs in a child process: rows from its shared ring, state from
what it publishes.

The child steps the session; this process holds only the copy of the session from the fork
(its structure: columns, configuration at the start) and reads the rows the child writes to the
runtime's shared trace ring (:attr:`RuntimeLike.rows_ring`, about a minute at 1 kHz) every
10 ms. A new episode start in the ring is a reset the loop made (``loop_scenario``); commands
come with the ring row they were applied before. The configuration in the header is the
parent's copy with the live parameters the child published after the recording's reset.
"""

from __future__ import annotations

import collections
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from hule_viz.recording.format import RecordingError
from hule_viz.recording.header import config_from_state, make_header
from hule_viz.session import Session

if TYPE_CHECKING:
    from hule_viz.recording.recorder import Recorder

__all__ = ["LAG_S", "LiveSource", "RuntimeLike", "runtime_intent"]

LAG_S = 0.1
"""How long after the child wrote them its rows are read [s] (its commands come first)."""


class RuntimeLike(Protocol):
    """What the recorder needs of a live runtime (:class:`hule_viz.server.runtime.LiveRuntime`)."""

    session: Session

    def submit(self, kind: str, **payload: Any) -> Any: ...

    def add_listener(self, fn: Callable[[dict[str, Any]], None]) -> None: ...

    def state(self) -> dict[str, Any]: ...

    @property
    def status(self) -> dict[str, Any]: ...


def runtime_intent(runtime: Any) -> dict[str, Any]:
    """The runtime's hand intent now: ``{"target": (3,) [m] or None, "stiffness": N/m}``.

    Read from the runtime's public ``hand_intent`` (``.target``, ``.stiffness``) when it has
    one, else from its latest published state.
    """
    it = getattr(runtime, "hand_intent", None)
    if it is not None:
        target, stiffness = it.target, it.stiffness
    else:
        st = runtime.state()
        target, stiffness = st.get("hand_target"), st.get("hand_stiffness", 0.0)
    tgt = None if target is None else [float(v) for v in target]
    return {"target": tgt, "stiffness": float(stiffness)}


class LiveSource:
    """The rows and events of a loop in a child process, fed to ``recorder``."""

    def __init__(self, recorder: Recorder, runtime: Any) -> None:
        self.rec = recorder
        self.runtime = runtime
        ring = getattr(runtime, "rows_ring", None)
        if ring is None:
            raise RecordingError("this runtime does not share its trace rows")
        self.ring = ring
        self.origin = 0  # absolute ring row where the recording begins
        self.read = 0  # next absolute ring row to read
        self.episode = 0  # absolute ring row of the latest reset seen
        self.error = ""
        self._state_at_begin: Any = None
        self._poller: threading.Thread | None = None
        self._stop = threading.Event()
        self._seen: collections.deque[tuple[float, int]] = collections.deque()

    def begin(self, event: dict[str, Any]) -> None:
        """Start reading the ring at the recording's reset (the recorder's lock held)."""
        session = self.runtime.session  # the parent's copy: structure only, its state is stale
        origin = int(event["row"]) if "row" in event else int(self.ring.start)
        self.origin = self.read = self.episode = origin
        self._state_at_begin = self.runtime.published
        header = make_header(session.cfg, session.trace, 0.0, source=self.rec.source,
                             decimate=self.rec.decimate, intent=None, runtime=True)  # fmt: skip
        self.rec.begin_capture(session, header)
        self._stop.clear()
        self._poller = threading.Thread(target=self._poll_loop, name="hule-recorder-poll",
                                        daemon=True)  # fmt: skip
        self._poller.start()

    def complete_header(self, deadline: float) -> None:
        """Configuration and hand intent from the first state the child published after the
        reset (the parent's session object is stale).

        Raises:
            RecordingError: no state was published before ``deadline`` (monotonic clock).
        """
        rt = self.runtime
        while rt.published is self._state_at_begin and time.monotonic() < deadline:
            time.sleep(0.002)
        st = rt.published
        if st is self._state_at_begin:
            raise RecordingError("the live session published no state after the reset")
        cfg = config_from_state(rt.session, st)
        tgt = st.get("hand_target")
        with self.rec.lock:
            model = dict(self.rec.header["model"], name=cfg.model)
            self.rec.update_header(
                config=cfg.to_dict(),
                model=model,
                seeds={"session": int(cfg.seed)},
                hand_intent={
                    "target": None if tgt is None else [float(v) for v in tgt],
                    "stiffness": float(st.get("hand_stiffness", 0.0)),
                },
            )

    def place(self, event: dict[str, Any]) -> tuple[int, float, bool]:
        """(step in the recording, sim time [s], diverged) of a command event (lock held)."""
        self.check_resets()
        row = int(event["row"]) if "row" in event else self.episode + int(event["step"])
        st = self.runtime.published
        diverged = bool(event.get("diverged", st.get("diverged", False)))
        return row - self.origin, float(event.get("t", 0.0)), diverged

    def end_state(self) -> dict[str, Any]:
        """Sim time [s], divergence and its reason at the stop, as last published."""
        st = self.runtime.published
        return {"t": float(st.get("t", 0.0)), "diverged": bool(st.get("diverged")),
                "reason": str(st.get("reason", ""))}  # fmt: skip

    def _poll_loop(self) -> None:
        while not self._stop.wait(0.01):
            with self.rec.lock:
                if not self.rec.active:
                    return
                self.pull()

    def stop(self) -> None:
        """Stop the poller (not from the poller's thread)."""
        self._stop.set()
        if self._poller is not None and self._poller is not threading.current_thread():
            self._poller.join(timeout=5.0)
        self._poller = None

    def check_resets(self) -> None:
        """A new episode start in the ring is a reset at that absolute row (lock held)."""
        start = int(self.ring.start)
        if start != self.episode:
            self.episode = start
            if start > self.origin:
                self.rec.append("reset", {}, source="runtime", provisional=True,
                                step=start - self.origin)  # fmt: skip

    def pull(self, *, everything: bool = False) -> None:
        """Read the rows the child wrote since the last pull (lock held).

        Rows are read :data:`LAG_S` after the child wrote them (``everything``: all of them,
        at the stop), so the commands applied before them have come through the pipe first:
        every block of rows the writer commits then has its events.
        """
        ring, cap = self.ring, self.rec.capture
        if cap is None:
            return
        self.check_resets()
        now = time.monotonic()
        n = int(ring.n)
        self._seen.append((now, n))
        hi = n
        if not everything:
            while len(self._seen) > 1 and self._seen[1][0] <= now - LAG_S:
                self._seen.popleft()
            hi = self._seen[0][1] if self._seen[0][0] <= now - LAG_S else self.read
        lo = self.read
        if hi <= lo:
            return
        if hi - lo >= ring.cap:
            self.error = f"the recorder fell {hi - lo} rows behind the live loop"
            lo = hi - ring.cap + 1
        self.rec.send_events()
        # the ring may be wider than this trace (room for another model's): its columns only
        block = ring.buf[np.arange(lo, hi) % ring.cap, : len(self.rec.header["columns"])]
        if int(ring.n) - lo >= ring.cap:  # lapped while copying
            self.error = "the live loop overwrote rows before they were read"
        cap.add_block(block)
        self.read = hi
