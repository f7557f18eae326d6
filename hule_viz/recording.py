"""Record sessions and replay them: every command at its control step, the trace, a header.

A recording starts at a reset of the session (so a replay can start from the same state) and
keeps, until :meth:`Recorder.stop`:

- every command applied to the session (parameter changes, resets, hand targets, play/pause,
  runs; from the page, the API or the command line) with the **control step** it was applied
  before (``step`` = rows of trace since the recording began) and its sim time [s];
- the trace at the control rate (every ``decimate``-th row stored; a SHA-256 of all rows);
- a header with the software and model versions, the model file's SHA-256, the full
  configuration at the start and the random seed.

File format (``.hulerec``)
--------------------------
A ZIP archive (``zipfile`` in Python, ``unzip``, any language's zip library) of three members:

``header.json``
    One JSON object (keys described in :func:`_header`). ``complete`` is true.
``events.jsonl``
    One JSON object per line: ``{"step", "t", "kind", "payload", "source", "diverged"}``.
``trace.csv``
    A header line of column names, then one row per stored sample. Numbers are written as
    the shortest decimal that reads back to the same float64 (Python ``repr``), so the CSV is
    exact; ``inf``/``nan`` as those words.

Why this format: ZIP, JSON and CSV are read by every language, spreadsheet and data tool without
hule_viz (``pandas.read_csv(zipfile.ZipFile(f).open("trace.csv"))``); deflate makes the CSV
small; the exact decimal text keeps bit-for-bit replay checks possible. And a ZIP archive is only
readable once its central directory, written last, is in place: the file is written as
``<name>.partial`` and renamed to its final name after the archive is closed and synced, so a
crash or kill leaves at most a ``.partial`` file that no reader takes for a recording.

JSON carries no NaN or infinity: non-finite numbers are written as the strings ``"inf"``,
``"-inf"`` and ``"nan"`` (``gamma = "inf"``: adaptation frozen) and read back as floats.

Replay (:func:`replay`) rebuilds the session from the header's configuration, steps it and
applies each event before the same control step. ``check`` then compares the traces:
**bit-for-bit** (SHA-256 of all rows, and the stored rows) is what the same machine and
versions give; otherwise the stored rows must agree within ``|a - b| <= ATOL + RTOL |b|``
(:data:`RTOL`, :data:`ATOL`, in each column's unit).
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import datetime as _dt
import hashlib
import io
import json
import logging
import math
import os
import platform
import queue
import sys
import threading
import time
import zipfile
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from hule_viz import __version__
from hule_viz.config import SessionConfig
from hule_viz.jsonable import to_json
from hule_viz.params import ParamError

if TYPE_CHECKING:
    import argparse

    from hule_viz.session import Session
    from hule_viz.trace import Trace

__all__ = [
    "ATOL",
    "CHANNEL_UNITS",
    "DEFAULT_DIR",
    "FORMAT",
    "FORMAT_VERSION",
    "RTOL",
    "SUFFIX",
    "Recorder",
    "Recording",
    "RecordingError",
    "ReplayResult",
    "cli_record",
    "cli_replay",
    "from_json",
    "list_recordings",
    "load",
    "record_run",
    "replay",
    "to_json",
]

log = logging.getLogger(__name__)

FORMAT = "hulerec"
FORMAT_VERSION = 1
SUFFIX = ".hulerec"
PARTIAL = ".partial"
DEFAULT_DIR = Path("recordings")
"""Where recordings go unless told otherwise (relative to the working directory)."""

RTOL = 1e-6
"""Relative tolerance of a non-bit-for-bit replay check [-]."""
ATOL = 1e-9
"""Absolute tolerance of a non-bit-for-bit replay check [the column's unit]."""

PASSIVE_KINDS = ("play", "pause", "step", "run_for", "run", "set_options", "start")
"""Commands that change no session state (the trace rows already say how far it stepped)."""

CHANNEL_UNITS = {
    "t": "s", "phase": "- (0 joint regulation, 1 task)", "f_c": "N", "E_c": "J", "E_hat": "J",
    "delta": "m", "delta_true": "m", "v": "m/s", "a": "m/s^2", "f_damp": "N", "x": "m",
    "x_d": "m", "e_o": "rad", "f_h": "N", "tau": "N m (hinge) or N (slide)",
    "q": "rad (hinge) or m (slide)",
}  # fmt: skip
"""Unit of each trace channel (vector channels: every component)."""


class RecordingError(Exception):
    """A recording cannot be written, read or replayed; the message says why."""


# ---------------------------------------------------------------------------- JSON helpers
_NONFINITE = {"inf": math.inf, "-inf": -math.inf, "nan": math.nan}


def from_json(x: Any) -> Any:
    """Inverse of :func:`to_json` for numbers: the strings "inf"/"-inf"/"nan" become floats."""
    if isinstance(x, dict):
        return {k: from_json(v) for k, v in x.items()}
    if isinstance(x, list):
        return [from_json(v) for v in x]
    if isinstance(x, str) and x in _NONFINITE:
        return _NONFINITE[x]
    return x


def _dumps(x: Any) -> str:
    return json.dumps(to_json(x), allow_nan=False, separators=(",", ":"))


def _utc_now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds")


# ---------------------------------------------------------------------------- versions
def software_versions() -> dict[str, str]:
    """Versions that decide whether a replay can be bit-for-bit."""
    out = {"hule_viz": __version__, "python": platform.python_version()}
    out["numpy"] = np.__version__
    for name, module in (("mujoco", "mujoco"), ("pinocchio", "pinocchio"), ("scipy", "scipy")):
        try:
            out[name] = str(__import__(module).__version__)
        except (ImportError, AttributeError):
            out[name] = "absent"
    return out


def platform_info() -> dict[str, str]:
    return {"system": platform.system(), "machine": platform.machine(), "byteorder": sys.byteorder}


def _model_hash(name: str) -> str | None:
    try:
        from hule_viz.model import model_file_hash
    except ImportError:
        return None
    try:
        return model_file_hash(name)
    except (OSError, ValueError):
        return None


# ---------------------------------------------------------------------------- capture
class _Capture:
    """Counts and hashes every trace row, keeps every ``decimate``-th one in chunks.

    ``sink`` receives each full chunk (an array (k, width)); :meth:`flush` hands over the rest.
    """

    def __init__(
        self, width: int, decimate: int, sink: Callable[[np.ndarray], None], chunk: int = 2048
    ) -> None:
        self.rows = 0
        self.stored = 0
        self.decimate = decimate
        self.sha = hashlib.sha256()
        self._sink = sink
        self._buf = np.empty((chunk, width))
        self._k = 0

    def add(self, row: np.ndarray) -> None:
        # float64 little-endian bytes, so the hash is the same on every machine that computes
        # the same numbers
        self.sha.update(np.ascontiguousarray(row, dtype="<f8").tobytes())
        if self.rows % self.decimate == 0:
            self._buf[self._k] = row
            self._k += 1
            self.stored += 1
            if self._k == len(self._buf):
                self.flush()
        self.rows += 1

    def add_block(self, block: np.ndarray) -> None:
        """Add consecutive rows (k, width) at once (same result as :meth:`add` per row)."""
        if not len(block):
            return
        self.sha.update(np.ascontiguousarray(block, dtype="<f8").tobytes())
        index = np.arange(self.rows, self.rows + len(block))
        keep = block[index % self.decimate == 0]
        self.flush()
        if len(keep):
            self._sink(np.array(keep))
        self.stored += len(keep)
        self.rows += len(block)

    def flush(self) -> None:
        if self._k:
            self._sink(self._buf[: self._k].copy())
            self._k = 0


def _tap(trace: Trace, name: str, after: Callable[[], None]) -> None:
    """Call ``after()`` each time ``trace.<name>()`` has run (an instance-level wrapper)."""
    if name in vars(trace):
        raise RecordingError("this session is already being recorded")
    base = getattr(trace, name)

    def wrapped() -> None:
        base()
        after()

    setattr(trace, name, wrapped)


def _untap(trace: Trace, name: str) -> None:
    vars(trace).pop(name, None)


def _csv_text(rows: np.ndarray) -> str:
    # repr of a float is the shortest text that reads back to the same float64
    return "".join(",".join(map(repr, r)) + "\n" for r in rows.tolist())


class _RuntimeLike(Protocol):
    session: Session

    def submit(self, kind: str, **payload: Any) -> Any: ...

    def add_listener(self, fn: Callable[[dict[str, Any]], None]) -> None: ...

    def state(self) -> dict[str, Any]: ...

    @property
    def status(self) -> dict[str, Any]: ...


# ---------------------------------------------------------------------------- recorder
class Recorder:
    """Records one session at a time to a ``.hulerec`` file. See the module docstring.

    Two kinds of target:

    - a :class:`~hule_viz.session.Session` that the caller steps (CLI, API workers): call
      :meth:`start`, :meth:`apply` for each command, step or run the session as usual, then
      :meth:`stop`, all from the thread that owns the session;
    - a :class:`~hule_viz.server.runtime.LiveRuntime`: :meth:`start` queues a reset and
      waits until the loop applies it; from then on the commands the loop applies (from the
      page or the API) and its trace are recorded. With the loop in a thread, rows are taken
      in the loop thread as they are committed; with the loop in a child process, a poller
      reads them from the runtime's shared trace ring (about a minute deep) every 10 ms, and
      the configuration is the parent's copy plus the live parameters the child publishes.
      Resets the loop makes on its own (``loop_scenario``) are recorded too. :meth:`start`
      and :meth:`stop` may be called from any thread (a page callback, an API handler).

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
        self._lock = threading.Lock()
        self._active = False
        self._pending = False
        self._began = threading.Event()
        self._listening: set[int] = set()
        self._reset_state()

    def _reset_state(self) -> None:
        self._session: Session | None = None
        self._runtime: _RuntimeLike | None = None
        self._capture: _Capture | None = None
        self._events: list[dict[str, Any]] = []
        self._path: Path | None = None
        self._partial: Path | None = None
        self._file: io.BufferedWriter | None = None
        self._zip: zipfile.ZipFile | None = None
        self._writer: threading.Thread | None = None
        self._queue: queue.SimpleQueue[np.ndarray | None] = queue.SimpleQueue()
        self._csv_sha = hashlib.sha256()
        self._write_error: BaseException | None = None
        self._header: dict[str, Any] = {}
        self._source = "api"
        self._scenario = ""
        self._t_wall0 = 0.0
        # a runtime whose loop is a child process: rows come from its shared ring
        self._remote = False
        self._ring: Any = None
        self._origin = 0  # absolute ring row where the recording begins
        self._read = 0  # next absolute ring row to read
        self._episode = 0  # absolute ring row of the latest reset seen
        self._poller: threading.Thread | None = None
        self._poll_stop = threading.Event()
        self._ring_error = ""
        self._state_at_begin: Any = None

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
        return len(self._events)

    def resolve(self, path: str | Path | None) -> Path:
        """Where :meth:`start` will write for ``path`` (None: a time-stamped name)."""
        if path is None:
            stamp = _dt.datetime.now(_dt.UTC).strftime("%Y%m%d-%H%M%S-%f")
            return self.directory / f"rec-{stamp}{SUFFIX}"
        p = Path(path)
        if p.parent == Path(".") and not str(path).startswith("."):
            p = self.directory / p
        return p if p.suffix else p.with_suffix(SUFFIX)

    # ------------------------------------------------------------------ start
    def start(
        self,
        path: str | Path | None,
        target: Session | _RuntimeLike,
        *,
        source: str = "page",
        timeout: float = 10.0,
    ) -> Path:
        """Reset ``target`` and start recording it; returns the final path.

        Args:
            path: file to write (a bare name goes into ``directory``; ``.hulerec`` is added
                when there is no suffix); None: a time-stamped name in ``directory``.
            target: a Session (stepped by the caller) or a LiveRuntime.
            source: who drives it ("page", "api", "cli"): stored with each event.
            timeout: how long to wait for a runtime to apply the reset [s].

        Raises:
            RecordingError: already recording, the file cannot be created, or the runtime did
                not apply the reset in time.
        """
        from hule_viz.session import Session

        with self._lock:
            if self._active or self._pending:
                raise RecordingError(f"already recording to {self._path}")
            self._reset_state()
            self._source = source
            final = self.resolve(path)
            self._open(final)
            if isinstance(target, Session):
                session = target
                if "commit" in vars(session.trace):
                    self._abort_file()
                    raise RecordingError("this session is already being recorded")
                session.reset()
                try:
                    self._begin(session, None)
                except BaseException:
                    self._abort_file()
                    raise
                return final
            if not (hasattr(target, "submit") and hasattr(target, "add_listener")):
                self._abort_file()
                raise RecordingError(f"cannot record a {type(target).__name__}")
            self._remote = bool(getattr(target, "process", False))
            if not self._remote and "commit" in vars(target.session.trace):
                self._abort_file()
                raise RecordingError("this session is already being recorded")
            self._runtime = target
            self._pending = True
            self._began.clear()
            if id(target) not in self._listening:
                target.add_listener(self._on_runtime_event)
                self._listening.add(id(target))
        # outside the lock: the loop thread takes it to begin
        try:
            fut = target.submit("reset")
        except Exception as exc:
            self._cancel()
            raise RecordingError(f"could not reset the live session: {exc}") from exc
        deadline = time.monotonic() + timeout
        while not self._began.wait(0.02):
            failed = fut.done() and fut.exception() is not None
            if failed or time.monotonic() > deadline:
                self._cancel()
                why = fut.exception() if failed else "it did not apply the reset in time"
                raise RecordingError(f"could not start recording the live session: {why}")
        if not self._active:
            raise RecordingError("could not start recording the live session (see the log)")
        if self._remote:
            self._complete_remote_header(target, deadline)
        return final

    def _cancel(self) -> None:
        with self._lock:
            self._pending = False
            if self._active and self._session is not None and not self._remote:
                self._untap_all(self._session)
            self._active = False
        self._stop_poller()
        with self._lock:
            self._abort_file()

    def _open(self, final: Path) -> None:
        final.parent.mkdir(parents=True, exist_ok=True)
        partial = final.with_name(final.name + PARTIAL)
        try:
            f = open(partial, "wb")  # noqa: SIM115 (closed in _finish / _abort_file)
        except OSError as exc:
            raise RecordingError(f"cannot create {partial}: {exc}") from exc
        self._path, self._partial, self._file = final, partial, f
        self._zip = zipfile.ZipFile(f, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=6)

    def _begin(self, session: Session, runtime: _RuntimeLike | None) -> None:
        """Start capturing (lock held; in the thread that steps ``session``)."""
        trace = session.trace
        self._session = session
        self._scenario = session.cfg.scenario
        intent = None
        if runtime is not None:
            it = getattr(runtime, "_intent", None)
            if it is not None:
                tgt = None if it.target is None else [float(v) for v in it.target]
                intent = {"target": tgt, "stiffness": float(it.stiffness)}
            else:
                st = runtime.state()
                intent = {
                    "target": st.get("hand_target"),
                    "stiffness": float(st.get("hand_stiffness", 0.0)),
                }
        self._header = _header(session.cfg, trace, float(session.plant.time), self, intent,
                               runtime is not None)  # fmt: skip
        self._start_writer(trace)
        _tap(trace, "commit", self._on_row)
        try:
            _tap(trace, "clear", self._on_clear)
        except RecordingError:
            _untap(trace, "commit")
            raise
        self._t_wall0 = time.perf_counter()
        self._active = True
        self._pending = False
        log.info("recording to %s", self._path)
        self._began.set()

    def _start_writer(self, trace: Trace) -> None:
        assert self._zip is not None
        member = self._zip.open("trace.csv", "w", force_zip64=True)
        first = (",".join(trace.columns) + "\n").encode()
        member.write(first)
        self._csv_sha.update(first)
        self._capture = _Capture(trace.width, self.decimate, self._queue.put)
        self._writer = threading.Thread(
            target=self._write_loop, args=(member,), name="hule-recorder", daemon=True
        )
        self._writer.start()

    # ------------------------------------------------------------------ loop in a process
    def _begin_remote(self, runtime: _RuntimeLike, event: dict[str, Any]) -> None:
        """Start reading the child loop's trace ring (lock held; the runtime's receiver)."""
        ring = getattr(runtime, "rows_ring", None) or getattr(runtime, "_rows", None)
        if ring is None:
            raise RecordingError("this runtime does not share its trace rows")
        session = runtime.session  # the parent's copy: structure only, its state is stale
        self._session = session
        self._ring = ring
        origin = int(event["row"]) if "row" in event else int(ring.start)
        self._origin = self._read = self._episode = origin
        self._state_at_begin = runtime.status
        self._header = _header(session.cfg, session.trace, 0.0, self, None, True)
        self._start_writer(session.trace)
        self._poll_stop.clear()
        self._poller = threading.Thread(target=self._poll_loop, name="hule-recorder-poll",
                                        daemon=True)  # fmt: skip
        self._poller.start()
        self._t_wall0 = time.perf_counter()
        self._active = True
        self._pending = False
        log.info("recording the live process to %s", self._path)
        self._began.set()

    def _complete_remote_header(self, runtime: _RuntimeLike, deadline: float) -> None:
        """Configuration and hand intent from the first state the child published after the
        reset (the parent's session object is stale)."""
        while runtime.status is self._state_at_begin and time.monotonic() < deadline:
            time.sleep(0.002)
        st = runtime.status
        if st is self._state_at_begin:
            self._cancel()
            raise RecordingError("the live session published no state after the reset")
        cfg = _config_from_state(runtime.session, st)
        with self._lock:
            self._header["config"] = cfg.to_dict()
            self._header["model"]["name"] = cfg.model
            self._header["seeds"] = {"session": int(cfg.seed)}
            tgt = st.get("hand_target")
            self._header["hand_intent"] = {
                "target": None if tgt is None else [float(v) for v in tgt],
                "stiffness": float(st.get("hand_stiffness", 0.0)),
            }
            self._scenario = cfg.scenario

    def _poll_loop(self) -> None:
        while not self._poll_stop.wait(0.01):
            with self._lock:
                if not self._active:
                    return
                self._pull()

    def _stop_poller(self) -> None:
        self._poll_stop.set()
        if self._poller is not None and self._poller is not threading.current_thread():
            self._poller.join(timeout=5.0)
        self._poller = None

    def _check_resets(self) -> None:
        """A new episode start in the ring is a reset at that absolute row (lock held)."""
        start = int(self._ring.start)
        if start != self._episode:
            self._episode = start
            if start > self._origin:
                self._append("reset", {}, source="runtime", provisional=True,
                             step=start - self._origin)  # fmt: skip

    def _pull(self) -> None:
        """Read the rows the child wrote since the last pull (lock held)."""
        ring, cap = self._ring, self._capture
        if ring is None or cap is None:
            return
        self._check_resets()
        lo, hi = self._read, int(ring.n)
        if hi <= lo:
            return
        if hi - lo >= ring.cap:
            self._ring_error = f"the recorder fell {hi - lo} rows behind the live loop"
            lo = hi - ring.cap + 1
        block = ring.buf[np.arange(lo, hi) % ring.cap]
        if int(ring.n) - lo >= ring.cap:  # lapped while copying
            self._ring_error = "the live loop overwrote rows before they were read"
        cap.add_block(block)
        self._read = hi

    def _write_loop(self, member: Any) -> None:
        try:
            while True:
                chunk = self._queue.get()
                if chunk is None:
                    break
                data = _csv_text(chunk).encode()
                self._csv_sha.update(data)
                member.write(data)
        except BaseException as exc:  # reported by stop()
            self._write_error = exc
        finally:
            with contextlib.suppress(Exception):
                member.close()

    # ------------------------------------------------------------------ capture hooks
    def _on_row(self) -> None:
        with self._lock:
            if self._active and self._session is not None and self._capture is not None:
                self._capture.add(self._session.trace.row)

    def _on_clear(self) -> None:
        # A reset the recorder was not told about (the runtime restarting its scenario): a
        # provisional event; a command that explains it replaces it (see _log).
        with self._lock:
            if self._active:
                self._append("reset", {}, source="runtime", provisional=True)

    def _on_runtime_event(self, event: dict[str, Any]) -> None:
        kind = str(event.get("kind", ""))
        payload = event.get("payload") or {}
        with self._lock:
            if self._pending and kind == "reset" and self._runtime is not None:
                try:
                    if self._remote:
                        self._begin_remote(self._runtime, event)
                    else:
                        self._begin(self._runtime.session, self._runtime)
                except Exception:
                    log.exception("could not start recording")
                    self._pending = False
                    self._abort_file()
                    self._began.set()
                return
            if not self._active:
                return
            source = str(event.get("source", self._source))
            if not self._remote:
                self._log(kind, dict(payload), source=source)
                return
            self._check_resets()
            row = int(event["row"]) if "row" in event else self._episode + int(event["step"])
            st = self._runtime.status if self._runtime is not None else {}
            self._log(kind, dict(payload), source=source, step=row - self._origin,
                      t=float(event.get("t", 0.0)),
                      diverged=bool(event.get("diverged", st.get("diverged", False))))  # fmt: skip

    def _append(
        self,
        kind: str,
        payload: dict[str, Any],
        *,
        source: str,
        provisional: bool = False,
        step: int | None = None,
        t: float | None = None,
        diverged: bool | None = None,
    ) -> None:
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
        self._events.append(ev)

    def _log(
        self,
        kind: str,
        payload: dict[str, Any],
        *,
        source: str,
        step: int | None = None,
        t: float | None = None,
        diverged: bool | None = None,
    ) -> None:
        """Record an applied command (lock held)."""
        assert self._session is not None and self._capture is not None
        at = self._capture.rows if step is None else step
        resets = kind == "reset"
        if kind == "set_params" and "scenario" in payload:
            resets = payload["scenario"] != self._scenario
            self._scenario = str(payload["scenario"])
        if resets:
            # the command's own reset showed up as a provisional one: it is explained now
            for i in range(len(self._events) - 1, max(-1, len(self._events) - 5), -1):
                ev = self._events[i]
                if ev.get("auto") and ev["step"] == at:
                    del self._events[i]
                    break
        self._append(kind, payload, source=source, step=step, t=t, diverged=diverged)

    # ------------------------------------------------------------------ session target
    def event(self, kind: str, payload: dict[str, Any] | None = None, *, source: str = "") -> None:
        """Record a command already applied to the (Session) target, in its thread."""
        with self._lock:
            if not self._active:
                raise RecordingError("not recording")
            self._log(kind, dict(payload or {}), source=source or self._source)

    def apply(self, kind: str, *, source: str = "", **payload: Any) -> Any:
        """Apply a command to the Session target and record it; returns its result.

        Kinds: ``set_params`` (parameters by name), ``reset``, ``set_hand_target``
        (``target`` (x, y, z) [m] or None, ``stiffness`` [N/m]), and the stateless
        ``run_for``/``step``/``play``/``pause`` (recorded only).

        Raises:
            ParamError: invalid parameters (nothing applied, nothing recorded).
        """
        if not self._active or self._session is None:
            raise RecordingError("not recording")
        result = _apply(self._session, kind, payload, None)
        self.event(kind, payload, source=source)
        return result

    # ------------------------------------------------------------------ stop
    def stop(self) -> Path:
        """Finish the file (atomically renamed into place) and return its path.

        Raises:
            RecordingError: not recording, or the file could not be written.
        """
        with self._lock:
            if not self._active:
                raise RecordingError("not recording")
            session = self._session
            assert session is not None and self._capture is not None
            if self._remote:
                self._pull()
            else:
                self._untap_all(session)
            self._active = False
            self._capture.flush()
            if self._remote and self._runtime is not None:
                st = self._runtime.status
                end = {"t": float(st.get("t", 0.0)), "diverged": bool(st.get("diverged")),
                       "reason": str(st.get("reason", ""))}  # fmt: skip
            else:
                end = {"t": float(session.plant.time), "diverged": bool(session.diverged),
                       "reason": session.reason}  # fmt: skip
        self._stop_poller()
        try:
            if self._ring_error:
                self._abort_file()
                raise RecordingError(self._ring_error)
            return self._finish(end)
        finally:
            self._session = None
            self._runtime = None

    def _untap_all(self, session: Session) -> None:
        _untap(session.trace, "commit")
        _untap(session.trace, "clear")

    def _finish(self, end: dict[str, Any]) -> Path:
        assert self._zip is not None and self._file is not None and self._capture is not None
        assert self._path is not None and self._partial is not None
        self._queue.put(None)
        if self._writer is not None:
            self._writer.join()
        try:
            if self._write_error is not None:
                raise RecordingError(f"writing the trace failed: {self._write_error}")
            self._events.sort(key=lambda ev: ev["step"])  # stable: arrival order kept
            for ev in self._events:
                ev.pop("auto", None)
            events = "".join(json.dumps(ev, allow_nan=False) + "\n" for ev in self._events)
            self._zip.writestr("events.jsonl", events)
            cap = self._capture
            header = dict(self._header)
            header.update(
                complete=True,
                rows=cap.rows,
                rows_stored=cap.stored,
                trace_sha256=cap.sha.hexdigest(),
                trace_csv_sha256=self._csv_sha.hexdigest(),
                events=len(self._events),
                stopped_utc=_utc_now(),
                wall_time_s=time.perf_counter() - self._t_wall0,
                end=end,
            )
            self._zip.writestr("header.json", json.dumps(to_json(header), indent=1))
            self._zip.close()
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            os.replace(self._partial, self._path)
            _fsync_dir(self._path.parent)
        except (OSError, ValueError, RecordingError) as exc:
            self._abort_file()
            if isinstance(exc, RecordingError):
                raise
            raise RecordingError(f"cannot write {self._path}: {exc}") from exc
        log.info("recorded %d rows and %d events to %s", cap.rows, len(self._events), self._path)
        return self._path

    def _abort_file(self) -> None:
        """Drop the partial file (nothing is left under the final name)."""
        if self._writer is not None and self._writer.is_alive():
            self._queue.put(None)
            self._writer.join(timeout=5.0)
        for closer in (self._zip, self._file):
            if closer is not None:
                with contextlib.suppress(Exception):
                    closer.close()
        if self._partial is not None:
            with contextlib.suppress(OSError):
                self._partial.unlink()


def _fsync_dir(path: Path) -> None:
    if os.name != "posix":
        return
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _header(
    cfg: SessionConfig,
    trace: Trace,
    t0: float,
    rec: Recorder,
    intent: dict[str, Any] | None,
    runtime: bool,
) -> dict[str, Any]:
    """The header fields known at the start (completed by :meth:`Recorder._finish`).

    ``format``, ``format_version``; ``complete``; ``driver`` ("runtime": the live loop, which
    keeps ``hand_intent`` across resets; "session": stepped by the caller); ``source``;
    ``software`` and ``platform`` (the versions that bit-for-bit replay needs); ``model``
    (name, file, sha256 of the MJCF); ``config`` (the full SessionConfig at the start);
    ``seeds``; ``control_period_s`` [s]; ``columns``, ``units``; ``trace_decimate``; after
    the stop: ``rows`` (all), ``rows_stored``, ``trace_sha256`` (of all rows as float64
    little-endian), ``trace_csv_sha256`` (of the member), ``events``, ``end``; timestamps
    (UTC, ISO 8601) and ``wall_time_s`` [s]; ``tolerance`` of a non-exact check.
    """
    units = {}
    for name, sl in trace.channels.items():
        unit = CHANNEL_UNITS.get(name, "")
        cols = (
            [name] if sl.stop - sl.start == 1 else [f"{name}{i}" for i in range(sl.stop - sl.start)]
        )
        units.update(dict.fromkeys(cols, unit))
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "complete": False,
        "driver": "runtime" if runtime else "session",
        "source": rec._source,
        "software": software_versions(),
        "platform": platform_info(),
        "model": {
            "name": cfg.model,
            "file": f"models/{cfg.model}.xml",
            "sha256": _model_hash(cfg.model),
        },
        "config": cfg.to_dict(),
        "seeds": {"session": int(cfg.seed)},
        "hand_intent": intent,
        "control_period_s": float(cfg.plant.T),
        "columns": list(trace.columns),
        "units": units,
        "trace_decimate": rec.decimate,
        "started_utc": _utc_now(),
        "start_time_s": t0,
        "tolerance": {"rtol": RTOL, "atol": ATOL},
    }


def _config_from_state(session: Session, state: dict[str, Any]) -> SessionConfig:
    """The child loop's configuration: the parent's copy from the fork, with the live
    parameters it published (the only ones commands change)."""
    from hule_viz.session import SCENARIO_GEOMETRY

    cfg = copy.deepcopy(session.cfg)
    p = from_json(dict(state.get("params") or {}))
    env, imp = cfg.env, cfg.impedance
    for key in ("k_e", "b_e", "m_d", "element"):
        if key in p:
            setattr(env, key, p[key])
    if "f_d" in p:
        imp.f_d = float(p["f_d"])
    for key in ("K_d", "B_d"):
        if key in p:
            setattr(imp, key, np.asarray(p[key], dtype=float))
    if "gamma" in p:
        cfg.vdc.gamma = float(p["gamma"])
    for key in ("t_f", "controller", "scenario"):
        if key in p:
            setattr(cfg, key, p[key])
    if "z_e" in p:
        # None (the scenario's default) when the published wall is exactly that default
        geo = SCENARIO_GEOMETRY.get(cfg.scenario)
        default = None
        if geo is not None:
            default = float(np.asarray(session.wall.n) @ session.x_start) - geo["wall_below"]
        env.z_e = None if default is not None and float(p["z_e"]) == default else float(p["z_e"])
    return cfg.validate()


# ---------------------------------------------------------------------------- commands
def _apply(session: Session, kind: str, payload: dict[str, Any], intent: list[Any] | None) -> Any:
    """Apply one recorded command as the runtime (``intent`` kept) or a caller would.

    ``intent`` is the runtime's hand intent [target, stiffness], re-applied after every reset
    as the live loop does; None for sessions stepped by a caller.
    """
    p = from_json(payload)
    if kind == "set_params":
        before = session.cfg.scenario
        result = session.set_params(**p)
        if intent is not None and session.cfg.scenario != before:
            _apply_intent(session, intent)
        return result
    if kind == "reset":
        session.reset()
        if intent is not None:
            _apply_intent(session, intent)
        return None
    if kind == "set_hand_target":
        target = p.get("target")
        stiffness = float(p.get("stiffness", 0.0))
        if intent is not None:
            intent[:] = [target, stiffness]
        session.plant.set_intent(None if target is None else np.asarray(target, float), stiffness)
        return None
    if kind in PASSIVE_KINDS:
        return None
    raise RecordingError(f"unknown command {kind!r} in the recording")


def _apply_intent(session: Session, intent: list[Any]) -> None:
    target, stiffness = intent
    session.plant.set_intent(None if target is None else np.asarray(target, float), stiffness)


# ---------------------------------------------------------------------------- reading
@dataclasses.dataclass
class Recording:
    """A recording read back: header, events, and the stored trace rows."""

    path: Path
    header: dict[str, Any]
    events: list[dict[str, Any]]
    columns: list[str]
    trace: np.ndarray
    """Stored rows (rows_stored, width): every ``trace_decimate``-th control-rate row."""


def load(path: str | Path) -> Recording:
    """Read and verify a recording (header complete, CRCs, the CSV's SHA-256).

    Raises:
        RecordingError: missing, not a complete recording, or corrupt.
    """
    p = Path(path)
    if p.name.endswith(PARTIAL):
        raise RecordingError(f"{p} is an unfinished recording (its writer did not stop)")
    try:
        with zipfile.ZipFile(p) as zf:
            names = set(zf.namelist())
            missing = {"header.json", "events.jsonl", "trace.csv"} - names
            if missing:
                raise RecordingError(f"{p}: not a recording (missing {', '.join(sorted(missing))})")
            header = json.loads(zf.read("header.json"))
            csv_bytes = zf.read("trace.csv")
            events_text = zf.read("events.jsonl").decode()
    except FileNotFoundError as exc:
        raise RecordingError(f"{p}: no such file") from exc
    except (zipfile.BadZipFile, OSError, ValueError, UnicodeDecodeError) as exc:
        raise RecordingError(f"{p}: not a readable recording ({exc})") from exc
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise RecordingError(f"{p}: not a {FORMAT} file")
    if int(header.get("format_version", 0)) > FORMAT_VERSION:
        raise RecordingError(
            f"{p}: format version {header.get('format_version')} is newer than this "
            f"software's ({FORMAT_VERSION})"
        )
    if header.get("complete") is not True:
        raise RecordingError(f"{p}: the recording is incomplete")
    if hashlib.sha256(csv_bytes).hexdigest() != header.get("trace_csv_sha256"):
        raise RecordingError(f"{p}: trace.csv does not match its SHA-256 in the header")
    text = csv_bytes.decode()
    first, _, body = text.partition("\n")
    columns = first.split(",") if first else []
    if columns != header.get("columns"):
        raise RecordingError(f"{p}: trace.csv columns differ from the header's")
    width = len(columns)
    try:
        trace = (
            np.loadtxt(io.StringIO(body), delimiter=",", ndmin=2, dtype=float)
            if body.strip()
            else np.zeros((0, width))
        )
        events = [json.loads(line) for line in events_text.splitlines() if line.strip()]
    except ValueError as exc:
        raise RecordingError(f"{p}: corrupt trace or events ({exc})") from exc
    if trace.shape != (int(header.get("rows_stored", -1)), width):
        raise RecordingError(f"{p}: trace.csv has {trace.shape[0]} rows, header says otherwise")
    return Recording(p, header, events, columns, trace)


def list_recordings(directory: str | Path = DEFAULT_DIR) -> list[dict[str, Any]]:
    """Finished recordings in ``directory``, newest first: id, file, size, and header facts.

    ``.partial`` files (unfinished) are not listed; unreadable files are listed with ``error``.
    """
    d = Path(directory)
    if not d.is_dir():
        return []
    out: list[dict[str, Any]] = []
    for f in d.glob(f"*{SUFFIX}"):
        if not f.is_file():
            continue
        st = f.stat()
        item: dict[str, Any] = {
            "id": f.name[: -len(SUFFIX)],
            "file": f.name,
            "size_bytes": st.st_size,
            "modified_utc": _dt.datetime.fromtimestamp(st.st_mtime, _dt.UTC).isoformat(
                timespec="seconds"
            ),
        }
        try:
            with zipfile.ZipFile(f) as zf:
                h = json.loads(zf.read("header.json"))
            cfg = h.get("config", {})
            item.update(
                scenario=cfg.get("scenario"),
                controller=cfg.get("controller"),
                model=cfg.get("model"),
                rows=h.get("rows"),
                events=h.get("events"),
                duration_s=(h.get("rows") or 0) * float(h.get("control_period_s", 0.0)),
                source=h.get("source"),
                started_utc=h.get("started_utc"),
            )
        except (zipfile.BadZipFile, OSError, KeyError, ValueError) as exc:
            item["error"] = f"unreadable: {exc}"
        out.append(item)
    out.sort(key=lambda i: i["modified_utc"], reverse=True)
    return out


# ---------------------------------------------------------------------------- replay
@dataclasses.dataclass
class ReplayResult:
    """Outcome of :func:`replay`. ``passed``: bit-for-bit, or within the tolerance."""

    path: str
    rows: int
    rows_expected: int
    events_applied: int
    exact: bool
    """SHA-256 of all rows and the stored rows equal the recording's (bit-for-bit)."""
    within_tolerance: bool
    """Stored rows agree within |a - b| <= atol + rtol |b| (and as many rows)."""
    max_abs_err: float
    max_rel_err: float
    worst_column: str
    first_mismatch_t: float | None
    """Sim time [s] of the first stored row out of tolerance (None: none)."""
    same_versions: bool
    model_hash_matches: bool | None
    wall_time_s: float
    rtol: float = RTOL
    atol: float = ATOL
    messages: list[str] = dataclasses.field(default_factory=list)
    summary: dict[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return self.exact or self.within_tolerance

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["passed"] = self.passed
        return to_json(d)


def replay(
    source: str | Path | Recording, *, rtol: float = RTOL, atol: float = ATOL
) -> ReplayResult:
    """Re-run a recording headless and compare its trace with the recorded one.

    Raises:
        RecordingError: the file is unreadable, or its configuration is not valid here.
    """
    from hule_viz.control import UnknownController
    from hule_viz.session import Session

    rec = source if isinstance(source, Recording) else load(source)
    h = rec.header
    try:
        cfg = SessionConfig.from_dict(from_json(h["config"]))
        session = Session(cfg)
    except (ParamError, UnknownController, KeyError, TypeError, ValueError) as exc:
        raise RecordingError(f"{rec.path}: cannot rebuild its session here: {exc}") from exc
    messages: list[str] = []
    if list(session.trace.columns) != rec.columns:
        raise RecordingError(f"{rec.path}: the trace columns of this version differ")
    decimate = int(h.get("trace_decimate", 1))
    chunks: list[np.ndarray] = []
    cap = _Capture(session.trace.width, decimate, chunks.append)
    intent: list[Any] | None = None
    if h.get("driver") == "runtime":
        hi = h.get("hand_intent") or {}
        intent = [hi.get("target"), float(hi.get("stiffness", 0.0))]
        _apply_intent(session, intent)
    total = int(h["rows"])
    t0 = time.perf_counter()
    trace = session.trace

    def advance(k: int, diverged: bool = False) -> None:
        row = trace.row
        while cap.rows < k:
            if not session.step():
                break
            cap.add(row)
        if diverged and not session.diverged and cap.rows == k:
            session.step()  # the recorded step that diverged (it commits no row)
            if not session.diverged:
                cap.add(row)

    applied = 0
    for ev in rec.events:
        advance(int(ev["step"]), bool(ev.get("diverged", False)))
        try:
            _apply(session, str(ev["kind"]), dict(ev.get("payload") or {}), intent)
        except ParamError as exc:
            messages.append(f"event at step {ev['step']} ({ev['kind']}) refused: {exc}")
        applied += 1
    advance(total)
    wall = time.perf_counter() - t0
    cap.flush()
    got = np.concatenate(chunks) if chunks else np.zeros((0, len(rec.columns)))
    exact = (
        cap.rows == total
        and cap.sha.hexdigest() == h.get("trace_sha256")
        and got.shape == rec.trace.shape
        and bool(np.array_equal(got, rec.trace, equal_nan=True))
    )
    cmp = _compare(got, rec.trace, rec.columns, rtol, atol)
    if cap.rows != total:
        messages.append(f"replay produced {cap.rows} rows, the recording has {total}")
    same = h.get("software") == software_versions() and h.get("platform") == platform_info()
    if not same:
        messages.append("recorded with other software versions or platform")
    want = (h.get("model") or {}).get("sha256")
    have = _model_hash(cfg.model)
    model_ok = None if want is None or have is None else want == have
    if model_ok is False:
        messages.append(f"the model file {cfg.model}.xml differs from the recorded one")
    from hule_viz.analysis.metrics import summarize

    return ReplayResult(
        path=str(rec.path),
        rows=cap.rows,
        rows_expected=total,
        events_applied=applied,
        exact=exact,
        within_tolerance=cmp[0] and cap.rows == total,
        max_abs_err=cmp[1],
        max_rel_err=cmp[2],
        worst_column=cmp[3],
        first_mismatch_t=cmp[4],
        same_versions=same,
        model_hash_matches=model_ok,
        wall_time_s=wall,
        rtol=rtol,
        atol=atol,
        messages=messages,
        summary=to_json(summarize(session)),
    )


def _compare(
    got: np.ndarray, want: np.ndarray, columns: list[str], rtol: float, atol: float
) -> tuple[bool, float, float, str, float | None]:
    """(within, max abs err, max rel err, worst column, t of first bad row) over common rows."""
    n = min(len(got), len(want))
    if n == 0:
        return len(got) == len(want), 0.0, 0.0, "", None
    a, b = got[:n], want[:n]
    both_nan = np.isnan(a) & np.isnan(b)
    same_inf = np.isinf(a) & np.isinf(b) & (np.sign(a) == np.sign(b))
    with np.errstate(invalid="ignore", over="ignore"):
        err = np.where(both_nan | same_inf, 0.0, np.abs(a - b))
        err = np.where(np.isnan(err), np.inf, err)
        rel = err / np.maximum(np.abs(b), 1e-300)
    bad = err > atol + rtol * np.abs(np.where(np.isfinite(b), b, 0.0))
    worst = int(np.argmax(err.max(axis=0))) if err.size else 0
    first_t: float | None = None
    if bad.any():
        r = int(np.argmax(bad.any(axis=1)))
        first_t = float(b[r, 0]) if columns and columns[0] == "t" else float(r)
    within = (not bad.any()) and len(got) == len(want)
    return within, float(err.max()), float(rel.max()), columns[worst], first_t


# ---------------------------------------------------------------------------- convenience
def record_run(
    cfg: SessionConfig,
    path: str | Path,
    *,
    duration: float | None = None,
    events: Iterable[tuple[float, str, dict[str, Any]]] = (),
    decimate: int = 1,
    source: str = "cli",
) -> tuple[Path, dict[str, Any]]:
    """Run ``cfg`` headless while recording it to ``path``; returns (path, summary).

    Args:
        duration: recorded time [s] (None: to the end of the scenario).
        events: (time since the start [s], kind, payload): commands applied when the
            recording reaches that time (resets do not restart this clock).
        decimate: store every n-th trace row.
    """
    from hule_viz.session import Session

    if duration is not None and not (math.isfinite(duration) and 0.0 <= duration <= 3600.0):
        raise ParamError("duration", f"{duration!r} s out of range [0, 3600]")
    session = Session(cfg)
    T = cfg.plant.T
    rec = Recorder(Path(path).parent, decimate=decimate)
    rec.start(path, session, source=source)
    t0 = time.perf_counter()

    def run_to(rows: int) -> None:
        while rec.rows < rows and session.step():
            pass

    try:
        rec.event("run_for", {} if duration is None else {"duration": duration})
        for t_ev, kind, payload in sorted(events, key=lambda e: e[0]):
            run_to(round(t_ev / T))
            rec.apply(kind, **payload)
        if duration is None:
            while session.plant.time < session.t_end - 0.5 * T and session.step():
                pass
        else:
            run_to(round(duration / T))
    except BaseException:
        rec._cancel()
        raise
    session.wall_time += time.perf_counter() - t0
    return rec.stop(), session.summary()


def cli_record(args: argparse.Namespace) -> int:
    """``hule-viz record``: run a scenario headless and record it to ``--out``."""
    from hule_viz.cli import session_config

    cfg = session_config(args)
    path, summary = record_run(
        cfg, args.out, duration=args.duration, decimate=int(getattr(args, "decimate", 1) or 1)
    )
    rec = load(path)
    result = {
        **summary,
        "recording": str(path),
        "rows": rec.header["rows"],
        "events": rec.header["events"],
        "trace_sha256": rec.header["trace_sha256"],
        "size_bytes": path.stat().st_size,
    }
    if args.json:
        print(json.dumps(to_json(result)))
    else:
        print(
            f"recorded {result['rows']} rows ({summary['sim_time_s']:.2f} s), "
            f"{result['events']} events to {path} ({result['size_bytes'] / 1024:.0f} KiB)"
        )
    return 0


def cli_replay(args: argparse.Namespace) -> int:
    """``hule-viz replay FILE [--check]``: 0 if it ran (and with --check, matched), else 1.

    An unreadable file exits 2.
    """
    try:
        res = replay(args.file)
    except RecordingError as exc:
        if args.json:
            print(json.dumps({"error": str(exc)}))
        print(f"hule-viz replay: error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(res.to_dict()))
    else:
        verdict = (
            "bit-for-bit"
            if res.exact
            else (
                f"within tolerance (rtol {res.rtol:g}, atol {res.atol:g})"
                if res.within_tolerance
                else "MISMATCH"
            )
        )
        print(
            f"replayed {res.rows}/{res.rows_expected} rows, {res.events_applied} events in "
            f"{res.wall_time_s:.2f} s: {verdict}"
        )
        if not res.exact:
            print(
                f"  max |err| {res.max_abs_err:.3g} (column {res.worst_column}), "
                f"max rel {res.max_rel_err:.3g}, first mismatch at t = {res.first_mismatch_t}"
            )
        for m in res.messages:
            print(f"  note: {m}")
    return 0 if (res.passed or not args.check) else 1
