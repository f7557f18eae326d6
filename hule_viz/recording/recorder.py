"""The recorder: one session or live loop at a time, every command at its control step.

A recording starts at a reset of the session (so a replay can start from the same state) and
keeps, until :meth:`Recorder.stop`:

- every command applied to the session (parameter changes, resets, hand targets, play/pause,
  runs; from the page, the API or the command line) with the **control step** it was applied
  before (``step`` = rows of trace since the recording began) and its sim time [s];
- the trace at the control rate (every ``decimate``-th row stored; a SHA-256 of all rows);
- a header (:mod:`hule_viz.recording.header`).

The file is written by a container writer (:mod:`hule_viz.recording.writers`: MCAP, or ZIP
for ``.hulerec``); the events' bookkeeping is :mod:`hule_viz.recording.eventlog`, a live loop
in a child process (rows read from its ring) :mod:`hule_viz.recording.live`.
"""

from __future__ import annotations

import logging
import threading
import time
import weakref
from pathlib import Path
from typing import Any

from hule_viz.commands import Command, SetOptions, command_to_dict, parse_command
from hule_viz.errors import ParamError
from hule_viz.jsonable import to_json
from hule_viz.recording.devicestream import attach_device_stream
from hule_viz.recording.eventlog import EventLog
from hule_viz.recording.format import DEFAULT_DIR, RecordingError, utc_now
from hule_viz.recording.hashing import RowCapture
from hule_viz.recording.header import make_header
from hule_viz.recording.interpret import resets_scenario, settle_events
from hule_viz.recording.live import LiveSource, RuntimeLike, runtime_intent
from hule_viz.recording.mcapfmt import McapWriter
from hule_viz.recording.writers import Writer, make_capture, open_writer, resolve_path
from hule_viz.session import Session
from hule_viz.trace import Trace

__all__ = ["Recorder"]

log = logging.getLogger(__name__)

_RECORDED: weakref.WeakSet[Trace] = weakref.WeakSet()
"""Traces being recorded in this process (one recorder per session at a time)."""


class Recorder:
    """Records one session at a time to a file. See the module docstring.

    Two kinds of target:

    - a :class:`~hule_viz.session.Session` that the caller steps (CLI, API workers): call
      :meth:`start`, :meth:`apply` for each command, step or run the session as usual, then
      :meth:`stop`, all from the thread that owns the session;
    - a live runtime (:class:`~hule_viz.recording.live.RuntimeLike`): :meth:`start` queues a
      reset and waits until the loop applies it; from then on the commands the loop applies
      (from the page or the API) and its trace are recorded. With the loop in a thread, rows
      are taken in the loop thread as they are committed; with the loop in a child process, a
      poller reads them from the runtime's shared trace ring (about a minute deep) every
      10 ms, and the configuration is the parent's copy plus the live parameters the child
      publishes. Resets the loop makes on its own (``loop_scenario``) are recorded too.
      :meth:`start` and :meth:`stop` may be called from any thread.

    Args:
        directory: where a bare name or ``None`` passed to :meth:`start` is placed.
        decimate: keep every n-th trace row in the file (1 = the control rate); all rows are
            hashed either way.
    """

    def __init__(self, directory: str | Path = DEFAULT_DIR, *, decimate: int = 1) -> None:
        if (
            isinstance(decimate, bool)
            or not isinstance(decimate, int)
            or not (1 <= decimate <= 10_000)
        ):
            raise ParamError("decimate", f"{decimate!r} out of range [1, 10000] rows")
        self.directory = Path(directory)
        self.decimate = decimate
        self.lock = threading.Lock()
        """Held while the recording's state changes (the live source takes it too)."""
        self._active = False
        self._pending = False
        self._began = threading.Event()
        self._listening: set[int] = set()
        self._reset_state()

    def _reset_state(self) -> None:
        self._session: Session | None = None
        self._runtime: RuntimeLike | None = None
        self._capture: RowCapture | None = None
        self._log_book = EventLog(None)
        self._path: Path | None = None
        self._writer: Writer | None = None
        self._header: dict[str, Any] = {}
        self._source = "api"
        self._scenario = ""
        self._t_wall0 = 0.0
        self._unsubscribe: Any = None
        self._live: LiveSource | None = None  # a loop in a child process

    # ------------------------------------------------------------------ properties
    @property
    def active(self) -> bool:
        """True between :meth:`start` and :meth:`stop`."""
        return self._active or self._pending

    @property
    def path(self) -> Path | None:
        """The final path of the current (or last) recording."""
        return self._path

    @property
    def rows(self) -> int:
        """Trace rows recorded so far."""
        cap = self._capture
        return 0 if cap is None else cap.rows

    @property
    def events(self) -> int:
        """Events recorded so far."""
        return len(self._log_book)

    @property
    def capture(self) -> RowCapture | None:
        """The row capture of the current recording (None before the first start)."""
        return self._capture

    @property
    def source(self) -> str:
        """Who drives the current recording ("page", "api", "cli")."""
        return self._source

    @property
    def header(self) -> dict[str, Any]:
        """The current recording's header so far (do not mutate: :meth:`update_header`)."""
        return self._header

    @property
    def session(self) -> Session | None:
        """The session being recorded (None when not recording)."""
        return self._session

    def resolve(self, path: str | Path | None) -> Path:
        """Where :meth:`start` will write for ``path`` (None: a time-stamped name)."""
        return resolve_path(self.directory, path)

    # ------------------------------------------------------------------ start
    def start(
        self,
        path: str | Path | None,
        target: Session | RuntimeLike,
        *,
        source: str = "page",
        timeout: float = 10.0,
    ) -> Path:
        """Reset ``target`` and start recording it; returns the final path.

        Args:
            path: file to write (a bare name goes into ``directory``; the default suffix is
                added when there is none); None: a time-stamped name in ``directory``.
            target: a Session (stepped by the caller) or a live runtime.
            source: who drives it ("page", "api", "cli"): stored with each event.
            timeout: how long to wait for a runtime to apply the reset [s].

        Raises:
            RecordingError: already recording, the file cannot be created, or the runtime did
                not apply the reset in time.
        """
        with self.lock:
            if self._active or self._pending:
                raise RecordingError(f"already recording to {self._path}")
            self._reset_state()
            self._source = source
            final = self.resolve(path)
            if isinstance(target, Session):
                if target.trace in _RECORDED:
                    raise RecordingError("this session is already being recorded")
                self._writer = open_writer(final)
                self._path = final
                target.reset()
                try:
                    self._begin(target, None)
                except BaseException:
                    self._writer.abort()
                    raise
                return final
            if not (hasattr(target, "submit") and hasattr(target, "add_listener")):
                raise RecordingError(f"cannot record a {type(target).__name__}")
            remote = bool(getattr(target, "process", False))
            if not remote and target.session.trace in _RECORDED:
                raise RecordingError("this session is already being recorded")
            self._writer = open_writer(final)
            self._path = final
            self._runtime = target
            if remote:
                self._live = LiveSource(self, target)
            self._pending = True
            self._began.clear()
            if id(target) not in self._listening:
                target.add_listener(self._on_runtime_event)
                self._listening.add(id(target))
        # outside the lock: the loop thread takes it to begin
        try:
            fut = target.submit("reset")
        except Exception as exc:
            self.cancel()
            raise RecordingError(f"could not reset the live session: {exc}") from exc
        deadline = time.monotonic() + timeout
        while not self._began.wait(0.02):
            failed = fut.done() and fut.exception() is not None
            if failed or time.monotonic() > deadline:
                self.cancel()
                why = fut.exception() if failed else "it did not apply the reset in time"
                raise RecordingError(f"could not start recording the live session: {why}")
        if not self._active:
            raise RecordingError("could not start recording the live session (see the log)")
        if self._live is not None:
            try:
                self._live.complete_header(deadline)
            except RecordingError:
                self.cancel()
                raise
        return final

    def cancel(self) -> None:
        """Stop recording and drop the file (nothing is left under its name)."""
        with self.lock:
            self._pending = False
            self._active = False
            if self._unsubscribe is not None:
                self._unsubscribe()
                self._unsubscribe = None
            if self._session is not None:
                _RECORDED.discard(self._session.trace)
        if self._live is not None:
            self._live.stop()
        if self._writer is not None:
            self._writer.abort()

    def begin_capture(self, session: Session, header: dict[str, Any]) -> RowCapture:
        """Open the file and the row capture with ``header`` (lock held): the common start of
        a session, a thread runtime and a process runtime."""
        assert self._writer is not None
        self._session = session
        self._scenario = session.cfg.scenario
        self._header = header
        w = self._writer
        w.begin(header)
        attach_device_stream(w, self._runtime)  # a device's rows, when one is attached
        self._capture = make_capture(w, session.trace.width, self.decimate, self._hand_over)
        self._log_book = EventLog(w if isinstance(w, McapWriter) else None)
        self._t_wall0 = time.perf_counter()
        self._active = True
        self._pending = False
        self._began.set()
        return self._capture

    def update_header(self, **fields: Any) -> None:
        """Replace header fields known only after the start (lock held)."""
        self._header.update(fields)
        if "config" in fields:
            self._scenario = str(fields["config"]["scenario"])

    def _begin(self, session: Session, runtime: RuntimeLike | None) -> None:
        """Start capturing (lock held; in the thread that steps ``session``)."""
        intent = None if runtime is None else runtime_intent(runtime)
        header = make_header(session.cfg, session.trace, float(session.plant.time),
                             source=self._source, decimate=self.decimate, intent=intent,
                             runtime=runtime is not None)  # fmt: skip
        self.begin_capture(session, header)
        _RECORDED.add(session.trace)
        self._unsubscribe = session.trace.subscribe(self._on_row, self._on_clear)
        log.info("recording to %s", self._path)

    # ------------------------------------------------------------------ capture hooks
    def _on_row(self, row: Any) -> None:
        with self.lock:
            if self._active and self._capture is not None:
                if self._log_book.pending:
                    self._log_book.send()
                self._capture.add(row)

    def _on_clear(self) -> None:
        # A reset the recorder was not told about (the runtime restarting its scenario): a
        # provisional event; a command that explains it replaces it (see _log).
        with self.lock:
            if self._active:
                self.append("reset", {}, source="runtime", provisional=True)

    def _on_runtime_event(self, event: dict[str, Any]) -> None:
        kind = str(event.get("kind", ""))
        payload = event.get("payload") or {}
        with self.lock:
            if self._pending and kind == "reset" and self._runtime is not None:
                try:
                    if self._live is not None:
                        self._live.begin(event)
                    else:
                        self._begin(self._runtime.session, self._runtime)
                except Exception:
                    log.exception("could not start recording")
                    self._pending = False
                    if self._writer is not None:
                        self._writer.abort()
                    self._began.set()
                return
            if not self._active:
                return
            source = str(event.get("source", self._source))
            try:
                cmd: Command | tuple[str, dict[str, Any]] = parse_command(kind, payload)
            except ParamError:  # applied by the loop, so valid there: keep it as it came
                cmd = (kind, dict(payload))
            if self._live is None:
                self._log(cmd, source=source)
                return
            step, t, diverged = self._live.place(event)
            self._log(cmd, source=source, step=step, t=t, diverged=diverged)

    def append(
        self,
        kind: str,
        payload: dict[str, Any],
        *,
        source: str,
        provisional: bool = False,
        step: int | None = None,
        t: float | None = None,
        diverged: bool | None = None,
        explains: bool = False,
    ) -> None:
        """Append an event (lock held); ``provisional``: a reset no command explains yet;
        ``explains``: this command caused the provisional reset logged at its step."""
        s = self._session
        assert s is not None and self._capture is not None
        ev: dict[str, Any] = {
            "step": self._capture.rows if step is None else int(step),
            "t": float(s.plant.time) if t is None else t,
            "kind": kind,
            "payload": to_json(payload),
            "source": source,
            "diverged": bool(s.diverged) if diverged is None else diverged,
        }
        if provisional:
            ev["auto"] = True
        if explains:
            ev["explains"] = True
        self._log_book.add(ev)

    def send_events(self) -> None:
        """Hand the events not written yet to the MCAP writer (lock held; see
        :mod:`hule_viz.recording.eventlog`)."""
        self._log_book.send()

    def _hand_over(self) -> None:
        """Give the MCAP writer the rows buffered so far (its thread, before each flush;
        skipped when the lock is busy)."""
        if not self.lock.acquire(timeout=0.05):
            return
        try:
            if self._active and self._capture is not None:
                if self._live is not None:
                    self._live.pull()
                self.send_events()
                self._capture.flush()
        finally:
            self.lock.release()

    def _log(
        self,
        cmd: Command | tuple[str, dict[str, Any]],
        *,
        source: str,
        step: int | None = None,
        t: float | None = None,
        diverged: bool | None = None,
    ) -> None:
        """Record an applied command (lock held); a (kind, payload) pair when it is none."""
        assert self._session is not None and self._capture is not None
        at = self._capture.rows if step is None else step
        if isinstance(cmd, tuple):
            kind, payload, resets = cmd[0], cmd[1], cmd[0] == "reset"
        else:
            wire = command_to_dict(cmd)
            kind, payload = wire["kind"], wire["payload"]
            resets = resets_scenario(cmd, self._scenario)
            new = payload.get("scenario")
            if new is not None:
                self._scenario = str(new)
        # the command's own reset showed up as a provisional one: it is explained now
        explains = resets and self._log_book.explain(at)
        self.append(kind, payload, source=source, step=step, t=t, diverged=diverged,
                    explains=explains)  # fmt: skip

    # ------------------------------------------------------------------ session target
    def event(
        self,
        cmd: Command | str,
        payload: dict[str, Any] | None = None,
        *,
        source: str = "",
    ) -> None:
        """Record a command already applied to the (Session) target, in its thread.

        ``cmd``: a command, or its wire name with ``payload``.

        Raises:
            RecordingError: not recording.
            ParamError: not a valid command.
        """
        command = cmd if not isinstance(cmd, str) else parse_command(cmd, payload or {})
        with self.lock:
            if not self._active:
                raise RecordingError("not recording")
            self._log(command, source=source or self._source)

    def apply(self, cmd: Command | str, *, source: str = "", **payload: Any) -> Any:
        """Apply a command to the Session target (:meth:`hule_viz.session.Session.apply`) and
        record it; returns its result.

        ``cmd``: a command (:mod:`hule_viz.commands`), or its wire name with the payload as
        keywords (``apply("set_params", k_e=2000.0)``).

        Raises:
            ParamError: an invalid command (nothing applied, nothing recorded).
            RecordingError: not recording, or the command would rebuild the session (a model
                or plant change: stop, change, and start a new recording).
        """
        session = self._session
        if not self._active or session is None:
            raise RecordingError("not recording")
        command = cmd if not isinstance(cmd, str) else parse_command(cmd, payload)
        if isinstance(command, SetOptions) and command.rebuilds():
            raise RecordingError(
                "a model or plant change rebuilds the session: stop this recording first"
            )
        result = session.apply(command)
        self.event(command, source=source)
        return result

    # ------------------------------------------------------------------ stop
    def stop(self) -> Path:
        """Finish the file (atomically renamed into place) and return its path.

        Raises:
            RecordingError: not recording, or the file could not be written.
        """
        with self.lock:
            if not self._active:
                raise RecordingError("not recording")
            session = self._session
            assert session is not None and self._capture is not None
            if self._live is not None:
                self._live.pull(everything=True)
                end = self._live.end_state()
            else:
                if self._unsubscribe is not None:
                    self._unsubscribe()
                    self._unsubscribe = None
                _RECORDED.discard(session.trace)
                end = {"t": float(session.plant.time), "diverged": bool(session.diverged),
                       "reason": session.reason}  # fmt: skip
            self._active = False
            self.send_events()
            self._capture.flush()
        error = ""
        if self._live is not None:
            self._live.stop()
            error = self._live.error
        assert self._writer is not None
        try:
            if error:
                self._writer.abort()
                raise RecordingError(error)
            path = self._finish(end)
        finally:
            self._session = None
            self._runtime = None
        return path

    def _finish(self, end: dict[str, Any]) -> Path:
        assert self._writer is not None and self._capture is not None
        events = settle_events(self._log_book.events)
        cap = self._capture
        header = dict(self._header)
        header.update(
            complete=True,
            rows=cap.rows,
            rows_stored=cap.stored,
            trace_sha256=cap.sha.hexdigest(),
            events=len(events),
            stopped_utc=utc_now(),
            wall_time_s=time.perf_counter() - self._t_wall0,
            end=end,
        )
        path = self._writer.finish(header, events)
        log.info("recorded %d rows and %d events to %s", cap.rows, len(events), path)
        return path
