"""The live runtime: one real-time loop owns the Session; everyone else sends commands.

UI callbacks and API handlers never touch the session. They send commands
(:mod:`hule_viz.commands`): :meth:`LiveRuntime.submit` validates ``kind`` and its payload in the
caller's thread (a bad value raises :class:`~hule_viz.errors.ParamError` at once),
:meth:`LiveRuntime.submit_command` takes a command already built; the loop applies it between
control steps and resolves the command's future with the applied result.
:meth:`LiveRuntime.apply` waits for it: with :meth:`~LiveRuntime.status` and
:meth:`~LiveRuntime.params` the runtime is a :class:`hule_viz.commands.SessionProtocol`, as the
headless session is. Readers use what the loop publishes: :attr:`LiveRuntime.snapshot`
(replaced atomically at ``publish_hz``), :attr:`LiveRuntime.published` (the state dict) and
:meth:`LiveRuntime.trace_window` (a lock-free ring of trace rows that the loop fills after every
step). The loop's time keeping is described in :mod:`hule_viz.server.runtime.loop`.

Where the loop runs
-------------------
By default (``process=None`` with ``realtime=True`` on a system with ``fork``) the loop runs in
its own **child process** (:mod:`hule_viz.server.runtime.child`), forked at :meth:`start` with
the session in it: the session then lives only in the child. With ``process=False`` the loop is
a thread of this process (tests, headless use), and the interpreter's switch interval is
lowered (``sys.setswitchinterval``) so that it gets the lock back quickly.

A runtime may be started from a process that already runs threads (per-client mode,
:mod:`hule_viz.server.clients`, starts one when a browser arrives): the forked child only runs
the loop. The one thing that hangs it is a thread of the parent blocked reading ``sys.stdin``
at that moment (``multiprocessing`` closes the child's stdin, whose lock that reader holds), so
a server process does not read ``sys.stdin``.

The loop asks the operating system for real-time scheduling (``SCHED_FIFO`` at ``rt_priority``)
when it runs against the wall clock, and falls back to a raised nice level, or to nothing, when
that is not permitted; ``state()["priority"]`` says which it got. It sleeps between ticks, so it
uses the CPU only for its steps (about a quarter of one core at 1 kHz).
"""

from __future__ import annotations

import atexit
import concurrent.futures
import contextlib
import logging
import math
import multiprocessing as mp
import sys
import threading
from collections.abc import Callable
from typing import Any

import numpy as np

import hule_viz.server.runtime.layout as lay
from hule_viz.commands import Command, check_time_scale, command_to_dict, parse_command
from hule_viz.config import SessionConfig, apply_params
from hule_viz.errors import ParamError
from hule_viz.server.runtime.child import child_main, receive
from hule_viz.server.runtime.layout import Layout, Layouts
from hule_viz.server.runtime.loop import HandIntent, RuntimeLoop
from hule_viz.server.runtime.ring import Ring
from hule_viz.server.runtime.sched import SWITCH_INTERVAL, fork_available
from hule_viz.session import Session, Snapshot

__all__ = ["STATS_TICKS", "LiveRuntime", "RuntimeStoppedError"]

log = logging.getLogger(__name__)

STATS_TICKS = 10_000
"""Ticks over which :meth:`LiveRuntime.state` reports lateness statistics (10 s at 1 kHz)."""

RING_ROWS = 1 << 16
"""Rows kept in the trace and lateness rings (about 65 s at 1 kHz)."""


class RuntimeStoppedError(RuntimeError):
    """The runtime was stopped before a submitted command could be applied."""


class _LocalSink:
    """The loop's sink when it runs in this process (a thread): straight to the runtime."""

    def __init__(self, runtime: LiveRuntime) -> None:
        self._rt = runtime

    def on_published(
        self, snapshot: Snapshot, state: dict[str, Any], scene: dict[str, Any] | None
    ) -> None:
        self._rt._on_published(snapshot, state, scene)

    def on_resolved(self, cid: int, ok: bool, value: Any, event: dict[str, Any] | None) -> None:
        self._rt._on_resolved(cid, ok, value, event)


class LiveRuntime:
    """Steps one :class:`Session` in real time in its own thread or process.

    Args:
        session: the session; from :meth:`start` on, only the loop touches it.
        realtime: step against the wall clock (True) or as fast as the CPU allows (False,
            for tests and headless use; commands and publishing work the same).
        publish_hz: rate at which the snapshot and state are published [Hz].
        start_paused: start paused (True) or playing (False).
        loop_scenario: restart the scenario when simulated time passes its end ``t_end``.
        max_lag: largest lag behind the wall clock caught up by running late ticks [s]; past
            it, the wall-clock time in between is dropped and counted.
        process: run the loop in a child process (True), in a thread (False), or decide
            (None: a process when ``realtime`` and ``fork`` is available). In a process, the
            ``session`` object left in this process is its state at :meth:`start`; the live
            one is in the child. A stopped process runtime cannot be started again.
        rt_priority: SCHED_FIFO priority asked for the loop when ``realtime`` (0 = do not ask).
        time_scale: simulated time per wall-clock time when ``realtime``, in
            :data:`hule_viz.commands.TIME_SCALE_RANGE` (1: real time; 0.05: twenty times
            slower); ``set_options`` changes it live.
    """

    def __init__(
        self,
        session: Session,
        *,
        realtime: bool = True,
        publish_hz: float = 60.0,
        start_paused: bool = False,
        loop_scenario: bool = False,
        max_lag: float = 0.05,
        process: bool | None = None,
        rt_priority: int = 10,
        time_scale: float = 1.0,
    ) -> None:
        if not (1.0 <= publish_hz <= 1000.0):
            raise ParamError("publish_hz", f"{publish_hz:g} Hz out of range [1, 1000]")
        if not (0.002 <= max_lag <= 10.0):
            raise ParamError("max_lag", f"{max_lag:g} s out of range [0.002, 10]")
        if process and not fork_available():
            raise ParamError("process", "a runtime process needs fork (Linux); use process=False")
        self.session = session
        self.realtime = realtime
        self.process = bool(realtime and fork_available()) if process is None else bool(process)
        self.rt_priority = int(rt_priority)
        self.publish_hz = float(publish_hz)
        self.max_lag = float(max_lag)
        self.T = float(session.cfg.plant.T)
        self._rows = Ring(RING_ROWS, max(lay.ROW_WIDTH, session.trace.width))
        self._poses = Ring(lay.POSE_ROWS, lay.POSE_WIDTH)
        self._late = Ring(RING_ROWS, 2)
        self._layouts = Layouts()
        self._loop = RuntimeLoop(
            session, self._rows, self._poses, self._late, _LocalSink(self),
            realtime=realtime, publish_hz=self.publish_hz, max_lag=self.max_lag,
            paused=bool(start_paused), loop_scenario=bool(loop_scenario),
            rt_priority=self.rt_priority, process=self.process,
            time_scale=check_time_scale(time_scale),
        )  # fmt: skip
        self.snapshot: Snapshot = self._loop.snapshot
        """Latest published snapshot (replaced atomically by the loop)."""
        self._state: dict[str, Any] = self._loop.state
        self._scene: dict[str, Any] = {}
        self._take_scene(self._loop.scene)
        self._listeners: list[Callable[[dict[str, Any]], None]] = []
        self._pending: dict[int, concurrent.futures.Future[Any]] = {}
        self._next_cid = 0
        self._send_lock = threading.Lock()
        self._lifecycle = threading.Lock()
        self._stopped = False
        self._thread: threading.Thread | None = None
        self._old_switch: float | None = None
        self._proc: Any = None
        self._receiver: threading.Thread | None = None
        if self.process:
            ctx = mp.get_context("fork")
            self._cmd_rx, self._cmd_tx = ctx.Pipe(duplex=False)
            self._res_rx, self._res_tx = ctx.Pipe(duplex=False)

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        """Start the loop (thread or child process); idempotent.

        Raises:
            RuntimeStoppedError: a stopped process runtime cannot be restarted.
        """
        with self._lifecycle:
            if self.running:
                return
            if self.process:
                if self._stopped:
                    raise RuntimeStoppedError("a stopped runtime process cannot be restarted")
                self._start_process()
                return
            self._stopped = False
            self._loop.stop_event.clear()
            if self.realtime:
                self._old_switch = sys.getswitchinterval()
                sys.setswitchinterval(min(self._old_switch, SWITCH_INTERVAL))
            self._thread = threading.Thread(target=self._run_thread, name="hule-runtime",
                                            daemon=True)  # fmt: skip
            self._thread.start()

    def stop(self) -> None:
        """Stop the loop; pending commands fail with RuntimeStoppedError (idempotent)."""
        with self._lifecycle:
            self._stopped = True
            if self.process:
                self._stop_process()
            elif self._thread is not None:
                self._loop.stop_event.set()
                self._loop.queue.put(None)
                self._thread.join(timeout=10.0)
                if self._thread.is_alive():
                    log.warning("runtime loop did not stop within 10 s")
                self._thread = None
                if self._old_switch is not None:
                    sys.setswitchinterval(self._old_switch)
                    self._old_switch = None
            self._fail_pending()

    @property
    def running(self) -> bool:
        """True while the loop (thread or process) is alive."""
        if self.process:
            return self._proc is not None and self._proc.is_alive()
        return self._thread is not None and self._thread.is_alive()

    def __enter__(self) -> LiveRuntime:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run_thread(self) -> None:
        try:
            self._loop.run()
        finally:
            self._fail_pending()

    def _start_process(self) -> None:
        # stop the child cleanly at exit, before multiprocessing's own handler kills it
        atexit.register(self.stop)
        ctx = mp.get_context("fork")
        self._proc = ctx.Process(
            target=child_main,
            args=(self._loop, self._cmd_rx, self._res_tx, [self._cmd_tx, self._res_rx]),
            name="hule-runtime",
            daemon=True,
        )
        self._proc.start()
        self._cmd_rx.close()
        self._res_tx.close()
        self._receiver = threading.Thread(target=self._receive, name="hule-runtime-rx",
                                          daemon=True)  # fmt: skip
        self._receiver.start()

    def _stop_process(self) -> None:
        atexit.unregister(self.stop)
        proc = self._proc
        if proc is not None:
            with self._send_lock, contextlib.suppress(OSError, ValueError):
                self._cmd_tx.send(None)
            proc.join(timeout=10.0)
            if proc.is_alive():
                log.warning("runtime process did not stop within 10 s; terminating it")
                proc.terminate()
                proc.join(timeout=2.0)
            self._proc = None
        if self._receiver is not None:
            self._receiver.join(timeout=5.0)
            self._receiver = None
        for conn in (self._cmd_tx, self._res_rx):
            conn.close()

    def _receive(self) -> None:
        receive(self._res_rx, self._on_published, self._on_resolved)
        if not self._stopped:
            log.error("the runtime process exited unexpectedly")
            lost = {**self._state, "diverged": True, "reason": "runtime process exited"}
            self._state = lost
        self._fail_pending()

    # ------------------------------------------------------------------ from the loop
    def _on_published(
        self, snapshot: Snapshot, state: dict[str, Any], scene: dict[str, Any] | None
    ) -> None:
        """Take what the loop published (its thread, or the receiver of a process runtime)."""
        if scene is not None:
            self._take_scene(scene)
        self.snapshot = snapshot
        self._state = state

    def _take_scene(self, scene: dict[str, Any]) -> None:
        """Keep ``scene`` (without its visual model) and its layout."""
        self._layouts.take(scene)
        self._scene = {k: v for k, v in scene.items() if k != "visual"}

    def _on_resolved(self, cid: int, ok: bool, value: Any, event: dict[str, Any] | None) -> None:
        """Resolve command ``cid``'s future and tell the listeners (loop or receiver thread)."""
        fut = self._pending.pop(cid, None)
        if fut is not None and not fut.done():
            if ok:
                fut.set_result(value)
            else:
                fut.set_exception(value)
        if ok and event is not None:
            for fn in list(self._listeners):
                try:
                    fn(event)
                except Exception:
                    log.exception("runtime listener %r failed", fn)

    def _fail_pending(self) -> None:
        for cid in list(self._pending):
            fut = self._pending.pop(cid, None)
            if fut is not None and not fut.done():
                fut.set_exception(RuntimeStoppedError("the runtime stopped before applying it"))

    # ------------------------------------------------------------------ commands
    def add_listener(self, fn: Callable[[dict[str, Any]], None]) -> None:
        """Call ``fn`` after each applied command.

        ``fn`` receives ``{"t": sim time [s], "step": control steps since the last reset,
        "row": index in :attr:`rows_ring` of the next trace row, "kind": ..., "payload": ...}``
        (payload as applied, JSON-ready). In a thread runtime it runs in the loop thread between
        control ticks (keep it short); in a process runtime, in this process's receiver thread,
        in the order the commands were applied.
        """
        self._listeners.append(fn)

    def submit(self, kind: str, **payload: Any) -> concurrent.futures.Future[Any]:
        """Queue the command ``kind`` with ``payload`` (:func:`hule_viz.commands.parse_command`);
        returns a future resolved with the applied result.

        Kinds: ``set_params`` (live parameters by name), ``play``, ``pause``, ``reset``,
        ``step`` (``n`` control steps, default 1), ``set_hand_target`` (``target`` (x, y, z)
        [m] or None, ``stiffness`` [N/m]), ``run_for`` (``duration`` [s], fast-forward),
        ``set_options`` (``loop_scenario``: bool; ``time_scale``: simulated time per
        wall-clock time; ``scenario``, ``controller``; ``model``, ``plant``, ``plant_set``: a
        new model or plant, the session rebuilt).

        Raises:
            ParamError: unknown kind or invalid payload (checked here, in the caller's thread).
        """
        return self.submit_command(parse_command(kind, payload))

    def submit_command(self, cmd: Command) -> concurrent.futures.Future[Any]:
        """Queue ``cmd`` (built by :func:`~hule_viz.commands.parse_command`, so validated);
        returns a future resolved with the applied result, or failed with the loop's error
        (:class:`ParamError` for a refusal, :class:`RuntimeStoppedError` once stopped)."""
        fut: concurrent.futures.Future[Any] = concurrent.futures.Future()
        if self._stopped:
            fut.set_exception(RuntimeStoppedError("the runtime is stopped"))
            return fut
        with self._send_lock:
            self._next_cid += 1
            cid = self._next_cid
            self._pending[cid] = fut
            if not self.process:
                self._loop.queue.put((cid, cmd))
                return fut
            try:
                self._cmd_tx.send((cid, command_to_dict(cmd)))  # the wire form
            except (OSError, ValueError) as exc:
                self._pending.pop(cid, None)
                fut.set_exception(RuntimeStoppedError(f"the runtime is gone: {exc}"))
        return fut

    def apply(self, cmd: Command, timeout: float | None = None) -> dict[str, Any]:
        """Apply ``cmd`` and return its result (:class:`~hule_viz.commands.SessionProtocol`):
        waits for the loop, up to ``timeout`` [s] (None: as long as it takes).

        Raises:
            ParamError: the loop refused it.
            RuntimeStoppedError: the runtime is not running or stopped before applying it.
            TimeoutError: not applied within ``timeout``.
        """
        if not self.running:
            raise RuntimeStoppedError("the runtime is not running")
        return dict(self.submit_command(cmd).result(timeout))

    def params(self) -> dict[str, Any]:
        """The live parameters by name, as last published (a copy)."""
        return dict(self._state["params"])

    # ------------------------------------------------------------------ reading
    def state(self) -> dict[str, Any]:
        """The latest published state (a copy), with timing statistics: the status of
        :class:`~hule_viz.commands.SessionProtocol` (also ``status()``).

        Keys: those of :func:`hule_viz.session.session_status` (``t``, ``t_end`` [s],
        ``diverged``, ``reason``, ``passive`` (min E_c >= -eps), ``in_contact``, ``E_c``,
        ``E_min``, ``eps`` [J], ``f_c`` [N], ``trace_rows``, ``wall_time_s``, ``model``,
        ``scenario``, ``controller``, ``params``) and the loop's: ``paused``, ``stable``
        (no divergence and passive so far), ``realtime_factor``, ``realtime``, ``process``,
        ``priority``, ``lateness_median_ms``, ``lateness_p99_ms``, ``lateness_max_ms`` (over
        the last 10 000 ticks), ``step_ms`` (median compute time of one control step),
        ``dropped_s`` (wall-clock time not simulated because the loop fell too far behind),
        ``steps`` (since the last reset), ``loop_scenario``, ``time_scale``, ``hand_target`` [m],
        ``hand_stiffness`` [N/m].
        """
        st = dict(self._state)
        lat = self._late.last(STATS_TICKS)
        if len(lat):
            late_ms = lat[:, 0] * 1e3
            st["lateness_median_ms"] = float(np.median(late_ms))
            st["lateness_p99_ms"] = float(np.percentile(late_ms, 99))
            st["lateness_max_ms"] = float(late_ms.max())
            st["step_ms"] = float(np.median(lat[:, 1]) * 1e3)
        else:
            st.update(lateness_median_ms=0.0, lateness_p99_ms=0.0, lateness_max_ms=0.0, step_ms=0.0)
        st["params"] = dict(st["params"])
        return st

    @property
    def published(self) -> dict[str, Any]:
        """The latest published state without timing statistics (cheap: no copy; do not
        mutate). A new object at every publish."""
        return self._state

    def status(self) -> dict[str, Any]:
        """:meth:`state` (the :class:`~hule_viz.commands.SessionProtocol`'s status)."""
        return self.state()

    @property
    def hand_intent(self) -> HandIntent:
        """The person's intent the loop applies (kept across resets)."""
        if not self.process:
            return self._loop.intent  # the session's own (read in its thread by listeners)
        st = self._state
        target = st["hand_target"]
        return HandIntent(None if target is None else tuple(target), st["hand_stiffness"])

    @property
    def ticks(self) -> int:
        """Control ticks stepped by the loop so far (each has a lateness sample)."""
        return self._late.n

    device_ring = property(lambda self: self._loop.device_rows, doc="A row per step with a "
                           "device attached (:mod:`hule_viz.recording.devicestream`).")

    @property
    def rows_ring(self) -> Ring:
        """The shared ring of trace rows (``buf`` (cap, width), ``n`` rows written, ``start``
        first row of the current episode); columns as in :attr:`columns`."""
        return self._rows

    def lateness(self, ticks: int | None = None) -> np.ndarray:
        """Lateness of the last ``ticks`` control ticks [s] (default: all kept, ~65 s)."""
        return self._late.last(self._late.cap if ticks is None else ticks)[:, 0].copy()

    # ------------------------------------------------------------------ layouts
    @property
    def layout(self) -> Layout:
        """The layout of the session as last published (model, columns, visual model)."""
        return self._layouts.current

    @property
    def columns(self) -> list[str]:
        """Names of the trace columns of the session as last published."""
        return list(self.layout.columns)

    @property
    def model(self) -> Any:
        """A copy of the plant's visual MjModel for readers (static geometry: geoms, lights;
        the physics model has none); the session's own stays private. A new object when the
        session is rebuilt on another model or plant."""
        return self.layout.visual

    @property
    def wall_geom_id(self) -> int:
        """The wall's geom in :attr:`model` (-1: none)."""
        return self.layout.wall_geom_id

    def trace_window(self, seconds: float, decimate: int = 1) -> tuple[list[str], np.ndarray]:
        """The last ``seconds`` [s] of the trace since the last reset: (columns, rows (k,
        len(columns))), the columns those rows have.

        ``decimate`` keeps every n-th row (the newest row is always kept). Just after a
        rebuild, before its layout is published, the window is empty.
        """
        rows = max(0, math.ceil(seconds / self.T))
        return lay.tagged_window(self._rows, self._layouts, rows, max(1, int(decimate)))

    def replay_window(self, seconds: float) -> tuple[Layout, np.ndarray, np.ndarray] | None:
        """The last ``seconds`` [s] since the last reset with the poses to draw them:
        (layout, trace rows (k, columns), joint positions (k, nq)) at every control step, the
        rows whose pose is kept (the pose ring holds about 16 s); None when there is none."""
        return lay.replay_window(self._rows, self._poses, self._layouts, seconds, self.T)

    def episode_columns(self, names: list[str]) -> tuple[Layout, np.ndarray] | None:
        """Columns ``names`` of every trace row since the last reset (the ring keeps ~65 s):
        (layout, values (k, len(names))); None when the episode's trace lacks one."""
        return lay.episode_columns(self._rows, self._layouts, names)

    def config(self) -> SessionConfig:
        """The :class:`~hule_viz.config.SessionConfig` of the live session as last published:
        the configuration at :meth:`start` with the model, plant and live parameters the
        state shows (in a process runtime the session object here is the one at start)."""
        st = self._state
        cfg = apply_params(self.session.cfg, {"model": st["model"]})
        cfg = apply_params(cfg, {"plant": st["plant"], "plant_set": dict(st["plant_set"])})
        return apply_params(cfg, dict(st["params"]))

    def scene_info(self) -> dict[str, Any]:
        """Static geometry for the viewer, republished after resets and wall changes: the
        keys of :func:`~hule_viz.server.runtime.state.scene_info` but ``visual``."""
        return self._scene
