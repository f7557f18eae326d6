"""The live loop: the one thread that owns the Session and steps it against the wall clock.

Time keeping
------------
Control tick k is due at wall-clock time ``t_anchor + k T / s`` (T = 1 ms, the session's
control period; s the time scale, simulated time per wall-clock time, in (0, 1]: 1 is real
time, 0.05 twenty times slower); the anchor is set when the session starts playing and again
when the scale changes. The scale changes only when the steps happen on the wall clock, never
what a step computes: the steps are the same numbers at any scale. The loop sleeps (it never spins)
until the next tick is due, wakes, and runs every tick whose due time has passed, one control
step each, back to back. **Lateness** of tick k is ``perf_counter()`` at the start of its
computation minus its due time [ms]: the delay with which the controller "sampled" the device
relative to an ideal real-time controller. Sleep overshoot, waiting for the interpreter lock and
the steps queued ahead of it in a catch-up burst all count. If the loop falls more than
``max_lag`` behind (a long pause of the process), the ticks in between are not computed: the
wall-clock time is dropped, counted in ``dropped_s``, and the anchor moves forward, so simulated
time never races to catch up. The real-time factor is simulated time advanced over wall-clock
time elapsed, over the last second.

Rings
-----
Every control step leaves one trace row in :attr:`RuntimeLoop.rows` and one pose row
``(t, qpos...)`` in :attr:`RuntimeLoop.poses` (the joint positions the scene is drawn from, for
instant replay); both rings start a new episode at each reset, tagged with the **layout**: a
number that changes when the session is rebuilt on another model or plant (other trace
columns, other bodies). The scene dict (:func:`~.state.scene_info`) carries the layout's
columns and visual model, so a reader knows what the rows of an episode are.

Commands (:mod:`hule_viz.commands`) arrive on :attr:`RuntimeLoop.queue` as ``(cid, command)``
(validated by the caller; in a process runtime as their wire form) and are applied between
control steps: the clock's own (``Play``, ``Pause``, ``SetOptions.loop_scenario`` and
``SetOptions.time_scale``) here, ``DeviceCommand`` by the loop's
:class:`~hule_viz.device.port.DevicePort`, every
other with :meth:`Session.apply`. The trace rows reach the shared ring through the trace's
subscription, whoever steps the session. Results and published state leave through a
:class:`Sink`: directly in a thread runtime, through a pipe in a process runtime.

Device port
-----------
The loop owns one :class:`~hule_viz.device.port.DevicePort` (docs/device_port.md): the
device's step runs right before each control step of the clock, in the tick (its time counts
in the tick's compute time) and leaves a row in :attr:`RuntimeLoop.device_rows` for
recordings; the device is coupled again to the hand after a reset or a rebuild, and
disconnected (force zero, link closed) when the loop ends. Steps a command asks for
(``Step``, ``RunFor``) run without the device.
"""

from __future__ import annotations

import dataclasses
import logging
import queue
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from hule_viz.commands import (
    Command,
    DeviceCommand,
    Pause,
    Play,
    SetOptions,
    check_time_scale,
    command_from_dict,
    command_kind,
    command_payload,
)
from hule_viz.device.port import TRACE_COLUMNS, DevicePort
from hule_viz.errors import ParamError, Unsupported
from hule_viz.jsonable import to_json
from hule_viz.server.runtime.ring import Ring
from hule_viz.server.runtime.sched import raise_priority
from hule_viz.server.runtime.state import base_status, make_state, scene_info
from hule_viz.session import Session, Snapshot

__all__ = ["HandIntent", "QueuedCommand", "RuntimeLoop", "Sink"]

log = logging.getLogger(__name__)

DEVICE_ROWS = 1 << 14
"""Rows kept in the device ring (about 16 s at 1 kHz; a recording reads it every 0.5 s)."""

QueuedCommand = tuple[int, Command | Mapping[str, Any]]
"""``(cid, command)`` on its way to the loop; the command, or its wire form
(:func:`hule_viz.commands.command_to_dict`) when it came through the process pipe."""


@dataclass(frozen=True, slots=True)
class HandIntent:
    """The person's intent the loop keeps across resets: ``target`` (x, y, z) [m] or None,
    ``stiffness`` [N/m]."""

    target: tuple[float, float, float] | None = None
    stiffness: float = 0.0


class Sink(Protocol):
    """Where the loop sends what it produces (called from the loop thread only)."""

    def on_published(
        self, snapshot: Snapshot, state: dict[str, Any], scene: dict[str, Any] | None
    ) -> None:
        """A new snapshot and state; ``scene`` when the static geometry changed, else None."""

    def on_resolved(self, cid: int, ok: bool, value: Any, event: dict[str, Any] | None) -> None:
        """Command ``cid`` applied (``value`` its result, ``event`` for the listeners) or failed
        (``value`` the exception)."""


class RuntimeLoop:
    """Steps ``session`` in real time (or as fast as possible) and applies queued commands.

    Args:
        session: the session; from :meth:`run` on, only the loop thread touches it.
        rows: ring for the trace rows (one per control step).
        poses: ring for ``(t [s], qpos...)`` (one per control step).
        late: ring for (lateness [s], compute time [s]) per real-time tick.
        sink: receiver of published state and command results.
        realtime: step against the wall clock (False: as fast as possible).
        publish_hz: rate of the published snapshot and state [Hz].
        max_lag: largest lag caught up by running late ticks [s]; beyond it, time is dropped.
        paused: start paused.
        loop_scenario: restart the scenario when simulated time passes ``t_end``.
        rt_priority: SCHED_FIFO priority asked for when ``realtime`` (0: do not ask).
        process: the loop runs in a child process (reported in the state).
        time_scale: simulated time per wall-clock time when ``realtime``
            (:data:`hule_viz.commands.TIME_SCALE_RANGE`).
    """

    def __init__(
        self,
        session: Session,
        rows: Ring,
        poses: Ring,
        late: Ring,
        sink: Sink,
        *,
        realtime: bool,
        publish_hz: float,
        max_lag: float,
        paused: bool,
        loop_scenario: bool,
        rt_priority: int,
        process: bool,
        time_scale: float = 1.0,
    ) -> None:
        self.session = session
        self.device_port = DevicePort()
        """The device attached to the session's hand, if any (``device`` commands)."""
        self._reattach = False  # a reset or rebuild since the device was coupled
        self.device_rows = Ring(DEVICE_ROWS, 1 + len(TRACE_COLUMNS))
        """A row per control step of the clock with a device attached: the trace ring's row
        of that step, then :meth:`DevicePort.row` (:mod:`hule_viz.recording.devicestream`)."""
        self._device_row = np.zeros(1 + len(TRACE_COLUMNS))
        self.rows = rows
        self.poses = poses
        self.late = late
        self.sink = sink
        self.realtime = realtime
        self.process = process
        self.T = float(session.cfg.plant.T)
        self.publish_dt = 1.0 / publish_hz
        self.max_lag = max_lag
        self.rt_priority = rt_priority
        self.priority = "normal"
        self.paused = paused
        self.loop_scenario = loop_scenario
        self.time_scale = check_time_scale(time_scale)
        self._rescaled = False  # the time scale changed: anchor the clock again
        self.steps = 0  # control steps since the last reset
        self.total_steps = 0
        self.dropped_s = 0.0
        self.queue: queue.SimpleQueue[QueuedCommand | None] = queue.SimpleQueue()
        self.stop_event = threading.Event()
        self.width = rows.buf.shape[1]
        self.layout = 0
        """The layout of the rows (changes when a rebuild changes the columns or bodies)."""
        self._pose = np.zeros(poses.buf.shape[1])
        self._check_fits(session)
        self._unsubscribe: Callable[[], None] = lambda: None  # observing the trace while running
        self.base_status: dict[str, Any] = base_status(session)
        """:func:`~.state.base_status` as of the last change (commands, resets); its dynamic keys
        are refreshed at every publish (:func:`~.state.make_state`)."""
        self._dirty = False
        self._new_episode = False  # a reset since the clock was anchored
        self.scene = scene_info(session, 1, self.layout)
        self._sent_scene = -1
        self._rtf_hist: list[tuple[float, float]] = []
        self.snapshot: Snapshot = session.snapshot()
        self.state: dict[str, Any] = make_state(self, 0.0)

    @property
    def intent(self) -> HandIntent:
        """The person's intent the session applies (kept across resets in its configuration)."""
        h = self.session.cfg.human
        target = None if h.intent_target is None else tuple(float(v) for v in h.intent_target)
        return HandIntent(target, float(h.intent_stiffness))  # type: ignore[arg-type]

    # ------------------------------------------------------------------ trace observer
    def _on_row(self, row: np.ndarray) -> None:
        self.rows.push(row)
        qpos = self.session.plant.d.qpos
        pose = self._pose
        pose[0] = row[0]
        pose[1 : 1 + qpos.shape[0]] = qpos
        self.poses.push(pose)
        self.steps += 1
        self.total_steps += 1

    def _on_clear(self) -> None:  # a reset: a new episode of the rings
        self.rows.mark_start(self.layout)
        self.poses.mark_start(self.layout)
        self.steps = 0
        self._dirty = True
        self._new_episode = True
        self._reattach = True

    # ------------------------------------------------------------------ running
    def run(self) -> None:
        """Run until :attr:`stop_event` is set or a ``None`` arrives on the queue."""
        if self.realtime:
            self.priority = raise_priority(self.rt_priority)
            log.info("runtime loop scheduling: %s", self.priority)
        # the rows of every step reach the ring, whoever steps (the clock, Step, RunFor)
        self._unsubscribe = self.session.trace.subscribe(self._on_row, self._on_clear)
        try:
            self._loop()
        except Exception:  # a bug in the loop must not kill the page silently
            log.exception("runtime loop crashed")
            self.state = {**self.state, "diverged": True, "reason": "runtime loop crashed"}
            self.sink.on_published(self.snapshot, self.state, None)
        finally:
            self._unsubscribe()
            self._unsubscribe = lambda: None
            try:
                self.device_port.disconnect(self.session)
            except Exception:  # the device's close must not hide the loop's end
                log.exception("device disconnect at the loop's end failed")

    def _loop(self) -> None:
        session = self.session
        device = self.device_port
        T = self.T / self.time_scale  # wall-clock time per control tick [s]
        perf = time.perf_counter
        publish_dt = self.publish_dt
        next_pub = perf()
        anchor = perf()
        k = 0  # ticks since the anchor
        was_running = False
        self.publish()
        while not self.stop_event.is_set():
            applied = self._drain()
            running = not self.paused and not session.diverged
            if applied:
                self.publish()
                next_pub = perf() + publish_dt
                if self._new_episode or self._rescaled:
                    # a reset or a rebuilt plant starts at t = 0, a new scale ticks at another
                    # rate: the clock starts again (the time a rebuild took is not lateness,
                    # nor time to catch up)
                    was_running = False
            if not running:
                was_running = False
                try:
                    cmd = self.queue.get(timeout=publish_dt)
                except queue.Empty:
                    cmd = None
                if cmd is None:
                    if not self.stop_event.is_set():
                        self.publish()
                    continue
                self._apply(cmd)
                self.publish()
                continue
            if not was_running:  # (re)start the wall clock
                anchor, k = perf(), 0
                T = self.T / self.time_scale
                self._new_episode = self._rescaled = False
                self._rtf_hist = [(anchor, session.plant.time)]
                was_running = True
            if self.realtime:
                due = anchor + k * T
                wait = due - perf()
                if wait > 0.0:
                    time.sleep(wait)
                now = perf()
                lag = now - due
                if lag > self.max_lag:
                    skip = int(lag / T)
                    k += skip
                    self.dropped_s += skip * T
                    log.info("runtime fell behind by %.1f ms; dropped %d ticks", lag * 1e3, skip)
                n_due = int((now - (anchor + k * T)) / T) + 1
            else:
                n_due = 10
            for _ in range(n_due):
                t0 = perf()
                if device.link is not None:
                    self._device_step()
                ok = session.step()
                t1 = perf()
                if not ok:
                    break
                self.late.push2(t0 - (anchor + k * T) if self.realtime else 0.0, t1 - t0)
                k += 1
            if session.diverged:
                self.publish()
                continue
            if self.loop_scenario and session.plant.time >= session.t_end:
                session.reset()
                self._refresh()
                anchor, k = perf(), 0
                self.publish()
            now = perf()
            if now >= next_pub:
                self.publish()
                next_pub = max(next_pub + publish_dt, now)

    def _device_step(self) -> None:
        """The device's period before a control step, and its row in :attr:`device_rows`."""
        port = self.device_port
        port.step(self.session)
        row = self._device_row
        row[0] = self.rows.n  # the row this step's trace row will be
        row[1:] = port.row()
        self.device_rows.push(row)

    def _drain(self) -> bool:
        applied = False
        while True:
            try:
                cmd = self.queue.get_nowait()
            except queue.Empty:
                return applied
            if cmd is None:
                return applied
            self._apply(cmd)
            applied = True

    def _apply(self, item: QueuedCommand) -> None:
        cid, raw = item
        kind = "?"
        try:
            cmd = command_from_dict(raw) if isinstance(raw, Mapping) else raw
            kind = command_kind(cmd)
            result = self.execute(cmd)
        except Exception as exc:
            log.warning("command %s failed: %s", kind, exc)
            self.sink.on_resolved(cid, False, exc, None)
            return
        event = {
            "t": float(self.session.plant.time),
            "step": self.steps,
            "row": self.rows.n,
            "kind": kind,
            "payload": command_payload(cmd),
        }
        self.sink.on_resolved(cid, True, result, event)

    # ------------------------------------------------------------------ commands
    def execute(self, cmd: Command) -> dict[str, Any]:
        """Apply one validated command (loop thread); returns its JSON-ready result."""
        if isinstance(cmd, Play):
            self.paused = False
            return {"paused": False}
        if isinstance(cmd, Pause):
            self.paused = True
            return {"paused": True}
        if isinstance(cmd, SetOptions):
            return self._set_options(cmd)
        if isinstance(cmd, DeviceCommand):
            payload = {"action": cmd.action, "url": cmd.url, "mode": cmd.mode}
            payload = {k: v for k, v in payload.items() if v is not None}
            return to_json(self.device_port.apply(payload, self.session))  # type: ignore[no-any-return]
        result = self.session.apply(cmd)  # rows reach the ring through the trace observer
        self._refresh()
        return result

    def _check_fits(self, s: Session) -> None:
        """Refuse a session whose rows do not fit the rings (raises ParamError)."""
        if s.trace.width > self.width:
            raise ParamError(
                "model", f"{s.cfg.model!r} has {s.trace.width} trace columns; the live rings "
                f"hold {self.width}",
            )  # fmt: skip
        if 1 + s.plant.m.nq > self.poses.buf.shape[1]:
            raise ParamError(
                "model", f"{s.cfg.model!r} has {s.plant.m.nq} joint positions; the pose ring "
                f"holds {self.poses.buf.shape[1] - 1}",
            )  # fmt: skip

    def _set_options(self, cmd: SetOptions) -> dict[str, Any]:
        s = self.session
        if cmd.plant_set is not None and float(cmd.plant_set.get("T", self.T)) != self.T:
            raise Unsupported(
                "T", f"the live loop's control period is fixed at {self.T:g} s while it runs"
            )
        out: dict[str, Any] = {}
        if cmd.model == s.cfg.model:
            cmd = dataclasses.replace(cmd, model=None)
        rest = dataclasses.replace(cmd, loop_scenario=None, time_scale=None)
        if rest != SetOptions():
            trace = s.trace
            out = s.apply(rest)
            if s.trace is not trace:  # rebuilt: observe the new trace, a new layout
                self._unsubscribe()
                self._check_fits(s)
                self.layout += 1
                self._unsubscribe = s.trace.subscribe(self._on_row, self._on_clear)
                self._on_clear()
            self._refresh()
        if cmd.loop_scenario is not None:
            self.loop_scenario = cmd.loop_scenario
            out = {**out, "loop_scenario": cmd.loop_scenario}
        if cmd.time_scale is not None:
            if cmd.time_scale != self.time_scale:
                self.time_scale = cmd.time_scale
                self._rescaled = True
                self._rtf_hist = [(time.perf_counter(), float(s.plant.time))]
            out = {**out, "time_scale": self.time_scale}
        return out

    def _refresh(self) -> None:
        """After a change: the status's static part, the scene, the real-time factor's origin."""
        s = self.session
        if self._reattach:  # a reset or rebuild: couple the device to the new hand pose
            self._reattach = False
            self.device_port.reattach(s)
        self.base_status = base_status(s)
        self._dirty = False
        self.scene = scene_info(s, self.scene["version"] + 1, self.layout)
        self._rtf_hist = [(time.perf_counter(), s.plant.time)]

    # ------------------------------------------------------------------ publishing
    def publish(self) -> None:
        """Take a snapshot and the state and hand them to the sink."""
        s = self.session
        now = time.perf_counter()
        self.snapshot = s.snapshot()
        if self._dirty:  # a reset the loop did not ask for (a scenario's own end, a divergence)
            self._refresh()
        hist = self._rtf_hist
        hist.append((now, float(s.plant.time)))
        while len(hist) > 2 and now - hist[0][0] > 1.0:
            hist.pop(0)
        self.state = make_state(self, self._rtf(hist))
        scene = self.scene if self.scene["version"] != self._sent_scene else None
        self._sent_scene = self.scene["version"]
        self.sink.on_published(self.snapshot, self.state, scene)

    def _rtf(self, hist: list[tuple[float, float]]) -> float:
        if self.paused or self.session.diverged or len(hist) < 2:
            return 0.0
        dw = hist[-1][0] - hist[0][0]
        ds = hist[-1][1] - hist[0][1]
        return ds / dw if dw > 1e-3 and ds >= 0.0 else 0.0
