"""The ``.mcap`` container (format version 2): MCAP, chunked, indexed, flushed every 0.5 s.

Topics (see ``docs/recording.md``):

``/trace``
    One protobuf message ``hule_viz.TraceRow`` per stored control step
    (:mod:`hule_viz.recording.rowcodec`): every column a float64, bit for bit. ``log_time`` is
    the row's index times the control period [ns] since the recording began (it does not go
    back at a reset, unlike the sim time ``t``).
``/events``
    One JSON message per command (``{"step", "t", "kind", "payload", "source",
    "diverged"}``), JSON-schema described.
``/device``
    Only when a haptic device was attached (docs/device_port.md): its rows per control step,
    float64 little-endian, one message per block (:mod:`hule_viz.recording.devicestream`).
``/hulerec/blocks``
    One JSON message per flush: ``first_row``, ``rows``, ``sha256`` (of all those rows as
    float64 little-endian, stored or not), ``stored_first``, ``stored``, ``stored_sha256``
    (of the stored ones), ``events`` (events so far), ``t`` [s]. A block commits the rows and
    events before it: what :mod:`hule_viz.recording.recover` keeps of a killed writer.

Metadata: ``hulerec.header`` (the header at the start, key ``header``: JSON), ``hulerec.trace``
(``columns``, ``dtype``: how to read ``/trace`` with numpy alone) and, written at the
stop, ``hulerec.final`` (the complete header) with the attachment ``header.json``.

Chunks are zstd-compressed and closed at every flush (at least every :data:`FLUSH_S`), written
through to the operating system and synced, so a killed writer loses at most the last second.
While it is written, the file is named ``<name>.partial`` and holds an exclusive ``flock``
(released by the kernel when the writer dies: how :func:`hule_viz.recording.recover.status`
tells a recording in progress from an interrupted one).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import queue
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.writer import CompressionType, Writer

from hule_viz.jsonable import to_json
from hule_viz.recording.devicestream import DEVICE_COLUMNS, DEVICE_TOPIC
from hule_viz.recording.format import PARTIAL, RecordingError
from hule_viz.recording.hashing import row_bytes
from hule_viz.recording.rowcodec import SCHEMA_NAME, RowCodec
from hule_viz.recording.zipfmt import fsync_dir

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None  # type: ignore[assignment]

__all__ = [
    "BLOCKS_TOPIC",
    "EVENTS_TOPIC",
    "FLUSH_S",
    "MAGIC",
    "MCAP_VERSION",
    "META_FINAL",
    "META_HEADER",
    "META_TRACE",
    "TRACE_TOPIC",
    "McapFile",
    "McapWriter",
    "lock_file",
]

log = logging.getLogger(__name__)

MAGIC = b"\x89MCAP0\r\n"
MCAP_VERSION = 2
"""``format_version`` of recordings in MCAP."""
TRACE_TOPIC = "/trace"
EVENTS_TOPIC = "/events"
BLOCKS_TOPIC = "/hulerec/blocks"
META_HEADER = "hulerec.header"
META_TRACE = "hulerec.trace"
META_FINAL = "hulerec.final"
FLUSH_S = 0.5
"""Longest wall-clock time between two flushes of a recording being written [s]."""
CHUNK_BYTES = 8 << 20
"""A chunk is also closed when it grows past this (uncompressed) [bytes]."""

_EVENT_SCHEMA = {
    "title": "hule_viz command event",
    "type": "object",
    "properties": {
        "step": {"type": "integer", "description": "trace rows before it since the start"},
        "t": {"type": "number", "description": "sim time [s]"},
        "kind": {"type": "string"},
        "payload": {"type": "object"},
        "source": {"type": "string"},
        "diverged": {"type": "boolean"},
    },
}
_BLOCK_SCHEMA = {
    "title": "hule_viz trace block (committed rows and their SHA-256)",
    "type": "object",
    "properties": {
        k: {"type": t}
        for k, t in (("first_row", "integer"), ("rows", "integer"), ("sha256", "string"),
                     ("stored_first", "integer"), ("stored", "integer"),
                     ("stored_sha256", "string"), ("events", "integer"), ("t", "number"))
    },
}  # fmt: skip


def lock_file(f: IO[bytes]) -> None:
    """Hold an exclusive advisory lock on ``f`` while it is written (POSIX)."""
    if fcntl is not None:
        with contextlib.suppress(OSError):
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)


def _ns(row: int, period: float) -> int:
    return round(row * period * 1e9)


class McapFile:
    """An MCAP recording being written on ``stream``: channels, metadata, rows, blocks.

    Synchronous; :class:`McapWriter` runs one in a thread, recovery writes one directly.
    """

    def __init__(self, stream: IO[bytes], header: dict[str, Any]) -> None:
        self.stream = stream
        self.period = float(header["control_period_s"])
        self.decimate = int(header.get("trace_decimate", 1))
        self.codec = RowCodec(list(header["columns"]))
        if not hasattr(Writer, "flush"):  # added to the mcap package in 1.6
            raise RecordingError("writing recordings needs the mcap package >= 1.6")
        w = self.writer = Writer(stream, chunk_size=CHUNK_BYTES,
                                 compression=CompressionType.ZSTD)  # fmt: skip
        w.start(profile="", library="hule_viz")
        sid = w.register_schema(SCHEMA_NAME, "protobuf", self.codec.schema())
        self.trace_ch = w.register_channel(TRACE_TOPIC, "protobuf", sid)
        sid = w.register_schema("hule_viz.Event", "jsonschema", json.dumps(_EVENT_SCHEMA).encode())
        self.events_ch = w.register_channel(EVENTS_TOPIC, "json", sid)
        sid = w.register_schema("hule_viz.Block", "jsonschema", json.dumps(_BLOCK_SCHEMA).encode())
        self.blocks_ch = w.register_channel(BLOCKS_TOPIC, "json", sid)
        w.add_metadata(META_HEADER, {"header": json.dumps(to_json(header))})
        w.add_metadata(META_TRACE, {
            "columns": json.dumps(self.codec.columns),
            "dtype": json.dumps(self.codec.numpy_dtype()),
            "topic": TRACE_TOPIC,
        })  # fmt: skip
        self.rows = 0  # rows seen (stored or not)
        self.stored = 0
        self.events = 0
        self.sha = hashlib.sha256()
        self._block_first = self._block_stored_first = 0
        self._block_sha = hashlib.sha256()
        self._block_stored_sha = hashlib.sha256()
        self._last_t = 0.0
        self._ev_mark = 0
        self.device_ch: int | None = None
        self.device_rows = 0
        self.flush()

    def add_rows(self, block: np.ndarray, *, hashed: bool = False) -> None:
        """Add consecutive rows (every ``decimate``-th is stored). ``hashed``: ``block`` is
        only the stored rows (recovery), whose block hashes are copied, not computed."""
        k = len(block)
        if not k:
            return
        if hashed:
            keep, first = block, self.stored * self.decimate
        else:
            data = row_bytes(block)
            self.sha.update(data)
            self._block_sha.update(data)
            idx = np.arange(self.rows, self.rows + k)
            sel = idx % self.decimate == 0
            keep, first = block[sel], int(idx[sel][0]) if sel.any() else 0
            self.rows += k
        if len(keep):
            self._block_stored_sha.update(row_bytes(keep))
            enc = self.codec.encode(keep)
            add, ch, period, seq = self.writer.add_message, self.trace_ch, self.period, self.stored
            for j in range(len(keep)):
                ns = _ns(first + j * self.decimate, period)
                add(ch, ns, enc[j].tobytes(), ns, sequence=seq + j)
            self.stored += len(keep)
            self._last_t = float(keep[-1, 0])

    def add_device(self, rows: np.ndarray) -> None:
        """Store device rows (``step`` first, :data:`DEVICE_COLUMNS`) on ``/device``."""
        if not len(rows):
            return
        if self.device_ch is None:  # the topic exists only once a device was attached
            meta = {"columns": json.dumps(DEVICE_COLUMNS), "dtype": "<f8"}
            self.device_ch = self.writer.register_channel(DEVICE_TOPIC, "hulerec.f64", 0, meta)
        ns = _ns(int(rows[0, 0]), self.period)
        data = np.ascontiguousarray(rows, dtype="<f8").tobytes()
        self.writer.add_message(self.device_ch, ns, data, ns, sequence=self.device_rows)
        self.device_rows += len(rows)

    def add_event(self, ev: dict[str, Any]) -> None:
        ns = _ns(int(ev["step"]), self.period)
        data = json.dumps(to_json(ev), allow_nan=False).encode()
        self.writer.add_message(self.events_ch, ns, data, ns, sequence=self.events)
        self.events += 1

    def add_block(self, block: dict[str, Any] | None = None) -> None:
        """Commit the rows and events so far with a block message (``block``: a copied one)."""
        if block is None:
            if self.rows == self._block_first and self.events == self._ev_mark:
                return
            block = {
                "first_row": self._block_first,
                "rows": self.rows - self._block_first,
                "sha256": self._block_sha.hexdigest(),
                "stored_first": self._block_stored_first,
                "stored": self.stored - self._block_stored_first,
                "stored_sha256": self._block_stored_sha.hexdigest(),
                "events": self.events,
                "t": self._last_t,
            }
        else:
            self.rows = int(block["first_row"]) + int(block["rows"])
        self._ev_mark = self.events
        ns = _ns(self.rows, self.period)
        self.writer.add_message(self.blocks_ch, ns, json.dumps(block).encode(), ns)
        self._block_first, self._block_stored_first = self.rows, self.stored
        self._block_sha, self._block_stored_sha = hashlib.sha256(), hashlib.sha256()

    def flush(self) -> None:
        """Close the chunk, write through to the OS and sync to the disk."""
        self.writer.flush()
        self.stream.flush()
        with contextlib.suppress(OSError, AttributeError, ValueError):
            os.fsync(self.stream.fileno())

    def finish(self, header: dict[str, Any]) -> None:
        """Write the complete header (metadata and attachment) and the summary."""
        text = json.dumps(to_json(header), allow_nan=False)
        self.writer.add_metadata(META_FINAL, {"header": text})
        now = time.time_ns()
        self.writer.add_attachment(now, now, "header.json", "application/json", text.encode())
        self.writer.finish()
        self.stream.flush()
        os.fsync(self.stream.fileno())


class McapWriter:
    """Writes one ``.mcap`` recording in a thread; the container writer of the recorder.

    It receives **every** row (it hashes them and keeps every ``trace_decimate``-th), the
    events as they settle, and calls ``poll`` before each flush so the recorder hands over
    what it still buffers.

    Args:
        final: the file's final name (written as ``<final>.partial`` until :meth:`finish`).
    """

    hashes = True
    """The writer hashes and decimates the rows itself (the recorder sends them all)."""

    def __init__(self, final: Path, flush_s: float = FLUSH_S) -> None:
        final.parent.mkdir(parents=True, exist_ok=True)
        self.path = final
        self.partial = final.with_name(final.name + PARTIAL)
        self.flush_s = flush_s
        try:
            self._file = open(self.partial, "wb")  # noqa: SIM115 (closed in finish / abort)
        except OSError as exc:
            raise RecordingError(f"cannot create {self.partial}: {exc}") from exc
        lock_file(self._file)
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None
        self._mcap: McapFile | None = None
        self.poll: Callable[[], None] | None = None
        """Called in the writer thread before each flush (the recorder's hand-over)."""
        self.device: Any = None
        """A :class:`~hule_viz.recording.devicestream.DeviceStream` read before each flush."""

    @property
    def stored(self) -> int:
        return 0 if self._mcap is None else self._mcap.stored

    def begin(self, header: dict[str, Any]) -> None:
        """Write the start of the file (schemas, channels, the header) and start the thread."""
        try:
            self._mcap = McapFile(self._file, {**header, "format_version": MCAP_VERSION})
        except (OSError, ValueError) as exc:
            raise RecordingError(f"cannot write {self.partial}: {exc}") from exc
        self._thread = threading.Thread(target=self._loop, name="hule-recorder-mcap",
                                        daemon=True)  # fmt: skip
        self._thread.start()

    def rows(self, block: np.ndarray) -> None:
        """Queue consecutive rows (k, width), all of them (cheap; any thread)."""
        self._queue.put(block)

    def event(self, event: dict[str, Any]) -> None:
        """Queue a settled event (in its final form)."""
        self._queue.put(dict(event))

    def _handle(self, item: Any) -> None:
        assert self._mcap is not None
        if isinstance(item, dict):
            self._mcap.add_event(item)
        else:
            self._mcap.add_rows(item)

    def _drain(self) -> bool:
        """Handle everything queued; True when the stop mark came."""
        while True:
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                return False
            if item is None:
                return True
            self._handle(item)

    def _loop(self) -> None:
        assert self._mcap is not None
        last = time.monotonic()
        stop = False
        try:
            while not stop:
                try:
                    item = self._queue.get(timeout=0.05)
                except queue.Empty:
                    item = ()
                if item is None:
                    stop = True
                elif len(item):
                    self._handle(item)
                if stop or time.monotonic() - last >= self.flush_s:
                    if self.poll is not None and not stop:
                        self.poll()
                    stop = self._drain() or stop
                    if self.device is not None:  # the device rows of the steps written
                        self._mcap.add_device(self.device.take(self._mcap.rows))
                    self._mcap.add_block()
                    self._mcap.flush()
                    last = time.monotonic()
        except BaseException as exc:  # reported by finish()
            self._error = exc
            log.exception("writing %s failed", self.partial)

    def _join(self) -> None:
        if self._thread is not None and self._thread.is_alive():
            self._queue.put(None)
            self._thread.join(timeout=60.0)

    def finish(self, header: dict[str, Any], events: list[dict[str, Any]]) -> Path:
        """Flush, write the complete header and the summary, rename into place.

        ``header`` gets ``rows_stored``, ``trace_sha256``, ``format_version`` and
        ``event_messages`` (``/events`` messages, provisional resets included; ``events``
        counts those a replay applies) from what was written; ``events`` were sent already.

        Raises:
            RecordingError: the file could not be written (the ``.partial`` file stays: it
                can be recovered).
        """
        self._join()
        m = self._mcap
        if self._error is not None or m is None:
            raise RecordingError(f"writing {self.partial} failed: {self._error}")
        if m.rows != int(header.get("rows", m.rows)):
            raise RecordingError(f"{self.partial}: {m.rows} rows written, {header['rows']} seen")
        header = {
            **header,
            "format_version": MCAP_VERSION,
            "rows_stored": m.stored,
            "trace_sha256": m.sha.hexdigest(),
            "event_messages": m.events,
            **({"device_rows": m.device_rows} if m.device_rows else {}),
        }
        try:
            m.finish(header)
            self._file.close()
            os.replace(self.partial, self.path)
            fsync_dir(self.path.parent)
        except (OSError, ValueError) as exc:
            raise RecordingError(f"cannot write {self.path}: {exc}") from exc
        return self.path

    def abort(self) -> None:
        """Stop writing and drop the partial file."""
        self._join()
        with contextlib.suppress(Exception):
            self._file.close()
        with contextlib.suppress(OSError):
            self.partial.unlink()
