"""The real-time runtime: one loop thread owns the Session and steps it against the wall clock.

UI callbacks and API handlers never touch the session. They call :meth:`LiveRuntime.submit`,
which validates the input in the caller's thread (a bad value raises
:class:`~hule_viz.params.ParamError` at once) and puts a command on a queue; the loop drains the
queue between control steps and resolves the command's future with the applied result. Readers
use what the loop publishes: :attr:`LiveRuntime.snapshot` (replaced atomically at ``publish_hz``),
:meth:`LiveRuntime.state` and :meth:`LiveRuntime.trace_window` (a lock-free ring of trace rows
that the loop fills after every step).

Time keeping
------------
Control tick k is due at wall-clock time ``t_anchor + k T`` (T = 1 ms, the session's control
period); the anchor is set when the session starts playing. The loop sleeps (it never spins)
until the next tick is due, wakes, and runs every tick whose due time has passed, one control
step each, back to back. **Lateness** of tick k is ``perf_counter()`` at the start of its
computation minus its due time [ms]: the delay with which the controller "sampled" the device
relative to an ideal real-time controller. Sleep overshoot, waiting for the interpreter lock and
the steps queued ahead of it in a catch-up burst all count. If the loop falls more than
``max_lag`` behind (a long pause of the process), the ticks in between are not computed: the
wall-clock time is dropped, counted in ``dropped_s``, and the anchor moves forward, so simulated
time never races to catch up. The real-time factor is simulated time advanced over wall-clock
time elapsed, over the last second.

Where the loop runs
-------------------
Python threads share one interpreter lock; next to a Viser server and a viewer thread, a 1 kHz
loop waits for that lock and misses its ticks. So by default (``process=None`` with
``realtime=True`` on a system with ``fork``) the loop runs in its own **child process**, forked
at :meth:`LiveRuntime.start` with the session in it: the session then lives only in the child.
Commands go to it through a pipe; the child sends back command results and, at ``publish_hz``,
the snapshot and state; trace rows and per-tick lateness are written into shared memory that the
parent reads without copying through the pipe. With ``process=False`` the loop is a thread of
this process (tests, headless use), and the interpreter's switch interval is lowered
(``sys.setswitchinterval``) so that it gets the lock back quickly.

The loop asks the operating system for real-time scheduling (``SCHED_FIFO`` at ``rt_priority``)
when it runs against the wall clock, and falls back to a raised nice level, or to nothing, when
that is not permitted; ``state()["priority"]`` says which it got. It sleeps between ticks, so it
uses the CPU only for its steps (about a quarter of one core at 1 kHz).
"""

from __future__ import annotations

import atexit
import concurrent.futures
import contextlib
import copy
import logging
import math
import mmap
import multiprocessing as mp
import os
import queue
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hule_viz.params import ParamError, validate_param
from hule_viz.session import Session, Snapshot

__all__ = ["COMMAND_KINDS", "LiveRuntime", "RuntimeStoppedError"]

log = logging.getLogger(__name__)

COMMAND_KINDS = (
    "set_params",
    "play",
    "pause",
    "reset",
    "step",
    "set_hand_target",
    "run_for",
    "set_options",
)
"""Commands :meth:`LiveRuntime.submit` accepts."""

SESSION_PARAMS = (
    "k_e", "b_e", "m_d", "element", "z_e", "f_d", "K_d", "B_d", "gamma", "t_f",
    "controller", "scenario",
)  # fmt: skip

MAX_STEPS_PER_COMMAND = 600_000
"""Largest ``step`` n or ``run_for`` duration / T accepted in one command (10 min at 1 kHz)."""

HAND_STIFFNESS_MAX = 5000.0
"""Largest intent stiffness [N/m] accepted from the page or the API."""

STATS_TICKS = 10_000
"""Ticks over which :meth:`LiveRuntime.state` reports lateness statistics (10 s at 1 kHz)."""

SWITCH_INTERVAL = 2e-4
"""Interpreter switch interval [s] while a real-time loop runs (Python's default is 5 ms)."""


class RuntimeStoppedError(RuntimeError):
    """The runtime was stopped before a submitted command could be applied."""


@dataclass(slots=True)
class _Command:
    kind: str
    payload: dict[str, Any]
    future: concurrent.futures.Future[Any] = field(default_factory=concurrent.futures.Future)
    cid: int = 0  # id of the command across the process boundary


def _fork_available() -> bool:
    return sys.platform.startswith("linux") and "fork" in mp.get_all_start_methods()


def _raise_priority(rt_priority: int) -> str:
    """Ask for real-time scheduling for the calling thread; returns what was granted."""
    if rt_priority <= 0:
        return "normal"
    if hasattr(os, "sched_setscheduler"):
        try:
            prio = min(rt_priority, os.sched_get_priority_max(os.SCHED_FIFO))
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
            return f"SCHED_FIFO {prio}"
        except (PermissionError, OSError):
            pass
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), -10)
        return "nice -10"
    except (PermissionError, OSError, AttributeError):
        return "normal"


def _exc_to_wire(exc: BaseException) -> tuple[str, str, str]:
    if isinstance(exc, ParamError):
        return ("ParamError", exc.name, exc.message)
    return (type(exc).__name__, "", str(exc))


def _exc_from_wire(wire: tuple[str, str, str]) -> Exception:
    kind, name, message = wire
    if kind == "ParamError":
        return ParamError(name, message)
    return RuntimeError(f"{kind}: {message}")


class _Ring:
    """Fixed-capacity ring of float64 rows, one writer, lock-free readers.

    The writer fills row ``n % cap`` and then increments ``n`` (a single reference assignment,
    atomic under the interpreter lock). A reader copies a range and then checks that the writer
    has not lapped it; with a capacity well above the longest window read, it never retries.
    """

    def __init__(self, capacity: int, width: int) -> None:
        self.cap = capacity
        # anonymous shared memory: a forked child writes, the parent reads the same pages
        self._mem = mmap.mmap(-1, 16 + 8 * capacity * width)
        self._ctr = np.ndarray((2,), np.int64, self._mem, 0)  # n, start
        self.buf = np.ndarray((capacity, width), np.float64, self._mem, 16)

    @property
    def n(self) -> int:
        """Rows written so far."""
        return int(self._ctr[0])

    @property
    def start(self) -> int:
        """Index of the first row of the current episode (after the last reset)."""
        return int(self._ctr[1])

    def push(self, row: np.ndarray) -> None:
        n = int(self._ctr[0])
        self.buf[n % self.cap] = row
        self._ctr[0] = n + 1

    def push2(self, a: float, b: float) -> None:
        n = int(self._ctr[0])
        row = self.buf[n % self.cap]
        row[0] = a
        row[1] = b
        self._ctr[0] = n + 1

    def mark_start(self) -> None:
        self._ctr[1] = self._ctr[0]

    def last(self, rows: int, stride: int = 1) -> np.ndarray:
        for _ in range(4):
            n, start = self.n, self.start
            lo = max(start, n - rows, n - self.cap + 1)
            # align to the newest row so decimated windows end at the latest sample
            lo += (n - 1 - lo) % stride if n > lo else 0
            idx = np.arange(lo, n, stride) % self.cap
            out = self.buf[idx]
            if self.n - lo < self.cap:
                return out
        return np.zeros((0, self.buf.shape[1]))


@dataclass(slots=True)
class _HandIntent:
    target: tuple[float, float, float] | None = None
    stiffness: float = 0.0


class LiveRuntime:
    """Steps one :class:`Session` in real time in its own thread. See the module docstring.

    Args:
        session: the session; from :meth:`start` on, only the loop thread touches it.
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
    ) -> None:
        if not (1.0 <= publish_hz <= 1000.0):
            raise ParamError("publish_hz", f"{publish_hz:g} Hz out of range [1, 1000]")
        if not (0.002 <= max_lag <= 10.0):
            raise ParamError("max_lag", f"{max_lag:g} s out of range [0.002, 10]")
        if process and not _fork_available():
            raise ParamError("process", "a runtime process needs fork (Linux); use process=False")
        self.session = session
        self.realtime = realtime
        self.process = bool(realtime and _fork_available()) if process is None else bool(process)
        self.rt_priority = int(rt_priority)
        self._priority = "normal"
        self.publish_hz = float(publish_hz)
        self.max_lag = float(max_lag)
        self.T = float(session.cfg.plant.T)
        self._paused = bool(start_paused)
        self._loop_scenario = bool(loop_scenario)
        self._queue: queue.SimpleQueue[_Command | None] = queue.SimpleQueue()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._lifecycle = threading.Lock()
        self._listeners: list[Callable[[dict[str, Any]], None]] = []
        self._intent = _HandIntent()
        self._steps = 0  # control steps since the last reset
        self._total_steps = 0
        self._dropped_s = 0.0
        self._old_switch: float | None = None
        # process mode: pipes (parent end, child end), pending futures by id, receiver thread
        self._in_child = False
        self._proc: Any = None
        self._receiver: threading.Thread | None = None
        self._pending: dict[int, concurrent.futures.Future[Any]] = {}
        self._next_cid = 0
        self._send_lock = threading.Lock()
        self._stopped = False
        if self.process:
            ctx = mp.get_context("fork")
            self._cmd_rx, self._cmd_tx = ctx.Pipe(duplex=False)
            self._res_rx, self._res_tx = ctx.Pipe(duplex=False)
        # rings: trace rows (about 65 s at 1 kHz) and per-tick lateness [s] / compute time [s]
        self._rows = _Ring(1 << 16, session.trace.width)
        self._late = _Ring(1 << 16, 2)
        self._columns = list(session.trace.columns)
        self._rtf_hist: list[tuple[float, float]] = []
        self.model = copy.deepcopy(session.plant.m)
        """A copy of the MjModel for readers (static geometry); the session's own stays private."""
        self.wall_geom_id = int(getattr(session.robot, "wall_geom_id", -1))
        self._params: dict[str, Any] = session.params()
        self._scene = self._scene_info()
        self.snapshot: Snapshot = session.snapshot()
        """Latest published snapshot (replaced atomically by the loop)."""
        self._state: dict[str, Any] = self._make_state(0.0)
        self._sent_scene = self._scene["version"]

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
            self._stop.clear()
            if self.realtime:
                self._old_switch = sys.getswitchinterval()
                sys.setswitchinterval(min(self._old_switch, SWITCH_INTERVAL))
            self._thread = threading.Thread(target=self._run, name="hule-runtime", daemon=True)
            self._thread.start()

    def stop(self) -> None:
        """Stop the loop; pending commands fail with RuntimeStoppedError (idempotent)."""
        with self._lifecycle:
            self._stopped = True
            if self.process:
                self._stop_process()
                return
            thread = self._thread
            if thread is None:
                self._fail_pending()
                return
            self._stop.set()
            self._queue.put(None)
            thread.join(timeout=10.0)
            if thread.is_alive():
                log.warning("runtime loop did not stop within 10 s")
            self._thread = None
            if self._old_switch is not None:
                sys.setswitchinterval(self._old_switch)
                self._old_switch = None
            self._fail_pending()

    # ------------------------------------------------------------------ process mode
    def _start_process(self) -> None:
        # stop the child cleanly at exit, before multiprocessing's own handler kills it
        atexit.register(self.stop)
        ctx = mp.get_context("fork")
        self._proc = ctx.Process(target=self._child_main, name="hule-runtime", daemon=True)
        self._proc.start()
        self._cmd_rx.close()
        self._res_tx.close()
        self._receiver = threading.Thread(target=self._receive, name="hule-runtime-rx", daemon=True)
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
        self._fail_pending()

    def _child_main(self) -> None:
        """The child process: read commands in a thread, run the loop in the main thread."""
        self._in_child = True
        self._listeners = []  # the parent calls them
        self._pending = {}
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when to stop
        self._cmd_tx.close()
        self._res_rx.close()
        self._stop.clear()

        def bridge() -> None:
            while True:
                try:
                    msg = self._cmd_rx.recv()
                except (EOFError, OSError):
                    msg = None
                if msg is None:
                    self._stop.set()
                    self._queue.put(None)
                    return
                cid, kind, payload = msg
                self._queue.put(_Command(kind, payload, cid=cid))

        threading.Thread(target=bridge, name="hule-runtime-cmd", daemon=True).start()
        sys.setswitchinterval(SWITCH_INTERVAL)
        try:
            self._run()
        finally:
            with contextlib.suppress(OSError, ValueError):
                self._res_tx.send(("bye",))
            self._res_tx.close()

    def _send(self, msg: tuple[Any, ...]) -> None:
        """Child -> parent (loop thread only)."""
        try:
            self._res_tx.send(msg)
        except (OSError, ValueError):
            self._stop.set()

    def _receive(self) -> None:
        """Parent: resolve futures, call listeners, take published state (receiver thread)."""
        while True:
            try:
                msg = self._res_rx.recv()
            except (EOFError, OSError):
                break
            tag = msg[0]
            if tag == "pub":
                _, snap, state, scene = msg
                if scene is not None:
                    self._scene = scene
                self.snapshot = snap
                self._state = state
            elif tag == "res":
                _, cid, ok, value, event = msg
                fut = self._pending.pop(cid, None)
                if fut is not None and not fut.done():
                    if ok:
                        fut.set_result(value)
                    else:
                        fut.set_exception(_exc_from_wire(value))
                if ok and event is not None:
                    self._notify(event)
            elif tag == "bye":
                break
        if not self._stopped:
            log.error("the runtime process exited unexpectedly")
            self._state = {**self._state, "diverged": True, "reason": "runtime process exited"}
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

    def add_listener(self, fn: Callable[[dict[str, Any]], None]) -> None:
        """Call ``fn`` in the loop thread after each applied command.

        ``fn`` receives ``{"t": sim time [s], "step": control steps since the last reset,
        "row": index in :attr:`rows_ring` of the next trace row, "kind": ..., "payload": ...}``
        (payload as applied, JSON-ready). In a thread runtime it runs in the loop thread between
        control ticks (keep it short); in a process runtime, in this process's receiver thread,
        in the order the commands were applied.
        """
        self._listeners.append(fn)

    # ------------------------------------------------------------------ commands
    def submit(self, kind: str, **payload: Any) -> concurrent.futures.Future[Any]:
        """Queue a command for the loop; returns a future resolved with the applied result.

        Kinds: ``set_params`` (session parameters by name), ``play``, ``pause``, ``reset``,
        ``step`` (``n`` control steps, default 1), ``set_hand_target`` (``target`` (x, y, z)
        [m] or None, ``stiffness`` [N/m]), ``run_for`` (``duration`` [s], fast-forward
        while paused), ``set_options`` (``loop_scenario``: bool).

        Raises:
            ParamError: unknown kind or invalid payload (checked here, in the caller's thread).
        """
        clean = self._validate(kind, payload)
        cmd = _Command(kind, clean)
        if self._stopped:
            cmd.future.set_exception(RuntimeStoppedError("the runtime is stopped"))
            return cmd.future
        if self.process:
            with self._send_lock:
                self._next_cid += 1
                cmd.cid = self._next_cid
                self._pending[cmd.cid] = cmd.future
                try:
                    self._cmd_tx.send((cmd.cid, kind, clean))
                except (OSError, ValueError) as exc:
                    self._pending.pop(cmd.cid, None)
                    cmd.future.set_exception(RuntimeStoppedError(f"the runtime is gone: {exc}"))
            return cmd.future
        self._queue.put(cmd)
        return cmd.future

    def _validate(self, kind: str, payload: dict[str, Any]) -> dict[str, Any]:
        if kind not in COMMAND_KINDS:
            raise ParamError("kind", f"unknown command {kind!r}; valid: {', '.join(COMMAND_KINDS)}")
        if kind == "set_params":
            clean: dict[str, Any] = {}
            for name, value in payload.items():
                if name not in SESSION_PARAMS:
                    raise ParamError(
                        name, f"not a live parameter; valid: {', '.join(SESSION_PARAMS)}"
                    )
                clean[name] = validate_param(name, value)
            if "controller" in clean:
                from hule_viz.control import available_controllers

                avail = available_controllers()
                if clean["controller"] not in avail:
                    raise ParamError(
                        "controller",
                        f"{clean['controller']!r} is not available; available: {', '.join(avail)}",
                    )
            return clean
        if kind in ("play", "pause", "reset"):
            if payload:
                raise ParamError(next(iter(payload)), f"'{kind}' takes no arguments")
            return {}
        if kind == "step":
            n = payload.pop("n", 1)
            _no_extra(kind, payload)
            if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
                raise ParamError("n", f"must be an integer number of steps, got {n!r}")
            if not (1 <= int(n) <= MAX_STEPS_PER_COMMAND):
                raise ParamError("n", f"{n} out of range [1, {MAX_STEPS_PER_COMMAND}] steps")
            return {"n": int(n)}
        if kind == "run_for":
            duration = payload.pop("duration", None)
            _no_extra(kind, payload)
            d = _number("duration", duration)
            if not (0.0 <= d <= MAX_STEPS_PER_COMMAND * self.T):
                raise ParamError(
                    "duration", f"{d:g} s out of range [0, {MAX_STEPS_PER_COMMAND * self.T:g}] s"
                )
            return {"duration": d}
        if kind == "set_hand_target":
            target = payload.pop("target", None)
            stiffness = _number("stiffness", payload.pop("stiffness", self._intent.stiffness))
            _no_extra(kind, payload)
            if not (0.0 <= stiffness <= HAND_STIFFNESS_MAX):
                raise ParamError(
                    "stiffness", f"{stiffness:g} N/m out of range [0, {HAND_STIFFNESS_MAX:g}] N/m"
                )
            tgt: tuple[float, float, float] | None = None
            if target is not None:
                try:
                    arr = np.asarray(target, dtype=float).reshape(-1)
                except (TypeError, ValueError) as exc:
                    raise ParamError("target", f"must be (x, y, z) in m, got {target!r}") from exc
                if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.abs(arr).max() > 5.0:
                    raise ParamError(
                        "target", f"must be finite (x, y, z) within 5 m, got {target!r}"
                    )
                tgt = (float(arr[0]), float(arr[1]), float(arr[2]))
            return {"target": tgt, "stiffness": stiffness}
        # set_options
        loop = payload.pop("loop_scenario", None)
        _no_extra(kind, payload)
        if not isinstance(loop, bool):
            raise ParamError("loop_scenario", f"must be true or false, got {loop!r}")
        return {"loop_scenario": loop}

    # ------------------------------------------------------------------ reading
    def state(self) -> dict[str, Any]:
        """The latest published state (a copy), with timing statistics.

        Keys: ``t`` sim time [s], ``t_end`` [s], ``paused``, ``diverged``, ``reason``,
        ``passive`` (min E_c >= -eps), ``in_contact``, ``E_c`` [J], ``E_min`` [J], ``eps`` [J],
        ``f_c`` [N], ``stable`` (no divergence and passive so far: "stable-ish"),
        ``realtime_factor``, ``lateness_median_ms``, ``lateness_p99_ms``, ``lateness_max_ms``
        (over the last 10 000 ticks), ``step_ms`` (median compute time of one control step),
        ``dropped_s`` (wall-clock time not simulated because the loop fell too far behind),
        ``steps`` (since the last reset), ``loop_scenario``, ``hand_target``,
        ``hand_stiffness`` [N/m], ``params``.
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
    def status(self) -> dict[str, Any]:
        """The latest published state without timing statistics (cheap; do not mutate)."""
        return self._state

    @property
    def ticks(self) -> int:
        """Control ticks stepped by the loop so far (each has a lateness sample)."""
        return self._late.n

    @property
    def rows_ring(self) -> _Ring:
        """The shared ring of trace rows (``buf`` (cap, width), ``n`` rows written, ``start``
        first row of the current episode); columns as in :meth:`trace_window`."""
        return self._rows

    def lateness(self, ticks: int | None = None) -> np.ndarray:
        """Lateness of the last ``ticks`` control ticks [s] (default: all kept, ~65 s)."""
        return self._late.last(self._late.cap if ticks is None else ticks)[:, 0].copy()

    def trace_window(self, seconds: float, decimate: int = 1) -> tuple[list[str], np.ndarray]:
        """The last ``seconds`` [s] of the trace since the last reset: (columns, rows (k, width)).

        ``decimate`` keeps every n-th row (the newest row is always kept).
        """
        rows = max(0, math.ceil(seconds / self.T))
        return self._columns, self._rows.last(rows, max(1, int(decimate)))

    def scene_info(self) -> dict[str, Any]:
        """Static geometry for the viewer, republished after resets and wall changes.

        ``normal`` wall outward normal (3,), ``wall_centre`` (3,) [m], ``wall_half`` (2,) [m],
        ``path`` desired path waypoints (k, 3) [m], ``x_start`` hand start (3,) [m],
        ``version`` (increments on change).
        """
        return self._scene

    # ------------------------------------------------------------------ loop
    def _run(self) -> None:
        if self.realtime:
            self._priority = _raise_priority(self.rt_priority)
            log.info("runtime loop scheduling: %s", self._priority)
        try:
            self._loop()
        except Exception:  # a bug in the loop must not kill the page silently
            log.exception("runtime loop crashed")
            self._state = {**self._state, "diverged": True, "reason": "runtime loop crashed"}
            if self._in_child:
                self._send(("pub", self.snapshot, self._state, None))
        finally:
            self._fail_pending()

    def _loop(self) -> None:
        session, T = self.session, self.T
        perf = time.perf_counter
        publish_dt = 1.0 / self.publish_hz
        next_pub = perf()
        anchor = perf()
        k = 0  # ticks since the anchor
        was_running = False
        self._publish(force=True)
        while not self._stop.is_set():
            applied = self._drain()
            running = not self._paused and not session.diverged
            if applied:
                self._publish(force=True)
                next_pub = perf() + publish_dt
            if not running:
                was_running = False
                try:
                    cmd = self._queue.get(timeout=publish_dt)
                except queue.Empty:
                    cmd = None
                if cmd is None:
                    if not self._stop.is_set():
                        self._publish()
                    continue
                self._apply(cmd)
                self._publish(force=True)
                continue
            if not was_running:  # (re)start the wall clock
                anchor, k = perf(), 0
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
                    self._dropped_s += skip * T
                    log.info("runtime fell behind by %.1f ms; dropped %d ticks", lag * 1e3, skip)
                n_due = int((now - (anchor + k * T)) / T) + 1
            else:
                n_due = 10
            for _ in range(n_due):
                t0 = perf()
                ok = session.step()
                t1 = perf()
                if not ok:
                    break
                self._late.push2(t0 - (anchor + k * T) if self.realtime else 0.0, t1 - t0)
                self._rows.push(session.trace.row)
                k += 1
                self._steps += 1
                self._total_steps += 1
            if session.diverged:
                self._publish(force=True)
                continue
            if self._loop_scenario and session.plant.time >= session.t_end:
                self._reset_session()
                anchor, k = perf(), 0
                self._publish(force=True)
            now = perf()
            if now >= next_pub:
                self._publish()
                next_pub = max(next_pub + publish_dt, now)

    def _drain(self) -> bool:
        applied = False
        while True:
            try:
                cmd = self._queue.get_nowait()
            except queue.Empty:
                return applied
            if cmd is None:
                return applied
            self._apply(cmd)
            applied = True

    def _apply(self, cmd: _Command) -> None:
        if not self._in_child and not cmd.future.set_running_or_notify_cancel():
            return
        try:
            result = self._execute(cmd.kind, cmd.payload)
        except Exception as exc:
            log.warning("command %s failed: %s", cmd.kind, exc)
            if self._in_child:
                self._send(("res", cmd.cid, False, _exc_to_wire(exc), None))
            else:
                cmd.future.set_exception(exc)
            return
        event = {
            "t": float(self.session.plant.time),
            "step": self._steps,
            "row": self._rows.n,
            "kind": cmd.kind,
            "payload": _jsonable(cmd.payload),
        }
        if self._in_child:
            self._send(("res", cmd.cid, True, result, event))
            return
        cmd.future.set_result(result)
        self._notify(event)

    def _notify(self, event: dict[str, Any]) -> None:
        for fn in list(self._listeners):
            try:
                fn(event)
            except Exception:
                log.exception("runtime listener %r failed", fn)

    def _execute(self, kind: str, p: dict[str, Any]) -> Any:
        s = self.session
        if kind == "set_params":
            scenario_before = s.cfg.scenario
            applied = s.set_params(**p)
            if s.cfg.scenario != scenario_before:
                self._after_reset()
            self._params = s.params()
            self._scene = self._scene_info()
            return _jsonable(applied)
        if kind == "play":
            self._paused = False
            return {"paused": False}
        if kind == "pause":
            self._paused = True
            return {"paused": True}
        if kind == "reset":
            self._reset_session()
            return {"t": float(s.plant.time)}
        if kind == "step":
            self._fast_steps(p["n"])
            return {"t": float(s.plant.time), "diverged": s.diverged}
        if kind == "run_for":
            self._fast_steps(round(p["duration"] / self.T))
            return {"t": float(s.plant.time), "diverged": s.diverged}
        if kind == "set_hand_target":
            self._intent = _HandIntent(p["target"], p["stiffness"])
            self._apply_intent()
            return {"target": p["target"], "stiffness": p["stiffness"]}
        if kind == "set_options":
            self._loop_scenario = p["loop_scenario"]
            return dict(p)
        raise ParamError("kind", f"unknown command {kind!r}")  # unreachable: validated

    def _fast_steps(self, n: int) -> None:
        s = self.session
        t0 = time.perf_counter()
        for _ in range(n):
            if not s.step():
                break
            self._rows.push(s.trace.row)
            self._steps += 1
            self._total_steps += 1
        s.wall_time += time.perf_counter() - t0

    def _reset_session(self) -> None:
        self.session.reset()
        self._after_reset()

    def _after_reset(self) -> None:
        self._steps = 0
        self._rows.mark_start()
        self._apply_intent()
        self._params = self.session.params()
        self._scene = self._scene_info()
        self._rtf_hist = [(time.perf_counter(), self.session.plant.time)]

    def _apply_intent(self) -> None:
        it = self._intent
        target = None if it.target is None else np.asarray(it.target, dtype=float)
        self.session.plant.set_intent(target, it.stiffness)

    def _scene_info(self) -> dict[str, Any]:
        s = self.session
        m = s.plant.m
        gid = getattr(s.robot, "wall_geom_id", -1)
        if gid >= 0:
            centre = np.array(m.geom_pos[gid], dtype=float)
            half = np.array(m.geom_size[gid][:2], dtype=float)
        else:
            centre = np.asarray(s.x_start, dtype=float) - 0.03 * np.asarray(s.wall.n)
            half = np.array([0.15, 0.2])
        n = np.asarray(s.wall.n, dtype=float)
        # the drawn plane sits at the wall surface z_e along n, under the hand's start position
        centre = centre - (float(n @ centre) - float(s.wall.z_e)) * n
        version = getattr(self, "_scene", {}).get("version", 0) + 1
        return {
            "normal": n.copy(),
            "z_e": float(s.wall.z_e),
            "wall_centre": centre,
            "wall_half": half,
            "wall_enabled": bool(getattr(s.wall, "enabled", True)),
            "path": np.array(s.path.positions, dtype=float),
            "x_start": np.asarray(s.x_start, dtype=float).copy(),
            "t_end": float(s.t_end),
            "version": version,
        }

    def _publish(self, force: bool = False) -> None:
        s = self.session
        now = time.perf_counter()
        self.snapshot = s.snapshot()
        hist = self._rtf_hist
        hist.append((now, float(s.plant.time)))
        while len(hist) > 2 and now - hist[0][0] > 1.0:
            hist.pop(0)
        self._state = self._make_state(self._rtf(hist))
        if self._in_child:
            scene = self._scene if self._scene["version"] != self._sent_scene else None
            self._sent_scene = self._scene["version"]
            self._send(("pub", self.snapshot, self._state, scene))

    def _rtf(self, hist: list[tuple[float, float]]) -> float:
        if self._paused or self.session.diverged or len(hist) < 2:
            return 0.0
        dw = hist[-1][0] - hist[0][0]
        ds = hist[-1][1] - hist[0][1]
        return ds / dw if dw > 1e-3 and ds >= 0.0 else 0.0

    def _make_state(self, rtf: float) -> dict[str, Any]:
        s = self.session
        w = s.wall
        snap = self.snapshot
        passive = bool(w.passive)
        return {
            "t": float(s.plant.time),
            "t_end": float(s.t_end),
            "paused": self._paused,
            "diverged": bool(s.diverged),
            "reason": s.reason,
            "passive": passive and not s.diverged,
            "stable": passive and not s.diverged,
            "in_contact": bool(snap.in_contact),
            "E_c": float(w.E_c),
            "E_min": float(w.E_min),
            "eps": float(w.eps),
            "f_c": float(snap.f_c),
            "realtime_factor": float(rtf),
            "realtime": self.realtime,
            "process": self.process,
            "priority": self._priority,
            "dropped_s": float(self._dropped_s),
            "steps": self._steps,
            "loop_scenario": self._loop_scenario,
            "hand_target": self._intent.target,
            "hand_stiffness": self._intent.stiffness,
            "params": self._params,
        }

    def _fail_pending(self) -> None:
        for cid in list(self._pending):
            fut = self._pending.pop(cid, None)
            if fut is not None and not fut.done():
                fut.set_exception(RuntimeStoppedError("the runtime stopped before applying it"))
        if self.process and not self._in_child:
            return
        while True:
            try:
                cmd = self._queue.get_nowait()
            except queue.Empty:
                return
            if cmd is not None and not cmd.future.done():
                cmd.future.set_exception(
                    RuntimeStoppedError("the runtime stopped before applying it")
                )


def _no_extra(kind: str, payload: dict[str, Any]) -> None:
    if payload:
        raise ParamError(next(iter(payload)), f"unexpected argument for '{kind}'")


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParamError(name, f"must be a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise ParamError(name, f"must be finite, got {value!r}")
    return x


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return [_jsonable(v) for v in x.tolist()]
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    return x
