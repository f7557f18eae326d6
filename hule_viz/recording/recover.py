"""Interrupted recordings: what state a file is in, and recovering a killed writer's file.

:func:`status` tells a complete recording from one being written, an interrupted one that can
be recovered, and a file that is no recording (for listings, the API and the page).
:func:`recover` turns what a killed MCAP writer left into a valid recording of every row and
event up to its last complete block (at most the last second is lost); its header says it was
recovered and where it ends (``recovered``). A ``.hulerec`` ZIP that was never finished cannot
be recovered: a ZIP archive is unreadable without its end.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import os
from pathlib import Path
from typing import Any

from hule_viz.recording.format import LEGACY_SUFFIX, PARTIAL, RecordingError, utc_now
from hule_viz.recording.hashing import row_bytes
from hule_viz.recording.interpret import settle_events
from hule_viz.recording.mcapfmt import MCAP_VERSION, McapFile
from hule_viz.recording.mcapread import decode_trace, is_mcap, read_mcap_header, scan
from hule_viz.recording.zipfmt import fsync_dir, is_zip, read_zip_header

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None  # type: ignore[assignment]

__all__ = ["STATES", "FileStatus", "RecoverResult", "is_being_written", "recover", "status"]

STATES = ("complete", "in_progress", "recoverable", "unrecoverable", "not_a_recording")
"""What :func:`status` can say of a file."""


@dataclasses.dataclass(frozen=True)
class FileStatus:
    """The state of a file as a recording (:data:`STATES`), and a sentence on it."""

    path: Path
    state: str
    message: str
    rows: int | None = None
    """Control-rate rows it holds (complete) or that recovery would keep (recoverable)."""


@dataclasses.dataclass(frozen=True)
class RecoverResult:
    """What :func:`recover` wrote."""

    path: Path
    source: Path
    rows: int
    rows_stored: int
    events: int
    sim_time_s: float
    """Recorded time kept [s] (rows x control period)."""
    dropped_rows: int
    """Stored rows after the last complete block (not covered by a hash), dropped."""
    read_stopped: str
    """Why reading the source stopped (the cut or corrupt record)."""

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        return {**d, "path": str(self.path), "source": str(self.source)}


def is_being_written(path: Path) -> bool:
    """True while a live writer holds the file's lock (POSIX ``flock``)."""
    if fcntl is None:
        return False
    try:
        with open(path, "rb") as f:
            try:
                fcntl.flock(f.fileno(), fcntl.LOCK_SH | fcntl.LOCK_NB)
            except BlockingIOError:
                return True
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)
    except OSError:
        return False
    return False


def status(path: str | Path) -> FileStatus:
    """Whether ``path`` is a complete recording, one being written, an interrupted one that
    :func:`recover` can save, an interrupted one that cannot be saved, or no recording.

    Never raises for a bad file: the state and message say what it is.
    """
    p = Path(path)
    if not p.is_file():
        return FileStatus(p, "not_a_recording", f"{p}: no such file")
    if is_mcap(p):
        if is_being_written(p):
            return FileStatus(p, "in_progress", f"{p}: being recorded now")
        with contextlib.suppress(RecordingError):
            h = read_mcap_header(p)
            return FileStatus(p, "complete", f"{p}: a complete recording", h.get("rows"))
        try:
            s = scan(p)
        except RecordingError as exc:
            return FileStatus(p, "not_a_recording", str(exc))
        if s.final is not None and s.footer and not s.error:
            return FileStatus(p, "complete", f"{p}: a complete recording", s.rows)
        period = float(s.header.get("control_period_s", 0.0)) if s.header else 0.0
        return FileStatus(
            p, "recoverable",
            f"{p}: an interrupted recording; `hule-viz recover` keeps its first {s.rows} rows "
            f"({s.rows * period:.1f} s)", s.rows,
        )  # fmt: skip
    if is_zip(p) or p.name.endswith(LEGACY_SUFFIX + PARTIAL):
        if p.name.endswith(PARTIAL):
            return FileStatus(p, "unrecoverable", _ZIP_PARTIAL.format(p=p))
        try:
            h = read_zip_header(p)
        except RecordingError as exc:
            return FileStatus(p, "not_a_recording", str(exc))
        if h.get("complete") is True:
            return FileStatus(p, "complete", f"{p}: a complete recording", h.get("rows"))
        return FileStatus(p, "unrecoverable", f"{p}: an incomplete .hulerec recording")
    return FileStatus(p, "not_a_recording", f"{p}: not a recording (neither MCAP nor .hulerec)")


_ZIP_PARTIAL = (
    "{p}: an unfinished .hulerec (ZIP) recording; a ZIP archive cannot be read without its "
    "end, so it cannot be recovered (record to .mcap for that)"
)


def _default_out(p: Path) -> Path:
    if p.name.endswith(PARTIAL):
        return p.with_name(p.name.removesuffix(PARTIAL))
    return p.with_name(f"{p.stem}.recovered{p.suffix or '.mcap'}")


def recover(path: str | Path, out: str | Path | None = None) -> RecoverResult:
    """Write a valid recording of what an interrupted MCAP recording holds.

    Args:
        path: the interrupted file (usually ``<name>.mcap.partial``).
        out: where to write (default: the name without ``.partial``, or
            ``<stem>.recovered.mcap``); it must not exist.

    Raises:
        RecordingError: the file is not a recording, is complete, is being written, is an
            unfinished ZIP, holds no complete block, or ``out`` exists.
    """
    p = Path(path)
    if not p.is_file():
        raise RecordingError(f"{p}: no such file")
    if not is_mcap(p):
        if is_zip(p) or p.name.endswith(LEGACY_SUFFIX + PARTIAL):
            raise RecordingError(_ZIP_PARTIAL.format(p=p))
        raise RecordingError(f"{p}: was never a recording (neither MCAP nor .hulerec): "
                             "nothing to recover")  # fmt: skip
    if is_being_written(p):
        raise RecordingError(f"{p}: being recorded now; stop that recording first")
    s = scan(p)
    if s.final is not None and s.footer and not s.error:
        raise RecordingError(f"{p}: a complete recording: nothing to recover")
    assert s.header is not None
    if not s.blocks:
        raise RecordingError(f"{p}: the recording holds no complete block: nothing to recover")
    dest = Path(out) if out is not None else _default_out(p)
    if dest.exists():
        raise RecordingError(f"{dest} exists already; choose another name (--out)")
    h = s.header
    columns = list(h["columns"])
    rows = decode_trace(s, columns)
    n = s.rows
    period = float(h["control_period_s"])
    events = [e for e in s.events if int(e["step"]) < n]  # the messages kept
    last = s.blocks[-1]
    whole = int(h.get("trace_decimate", 1)) == 1 and len(rows) == n
    recovered = {
        "from": p.name,
        "recovered_utc": utc_now(),
        "rows": n,
        "sim_time_s": n * period,
        "ends_at": f"row {n} (recording time {n * period:.3f} s, sim time {last['t']:.3f} s): "
                   "the last complete block; what followed it was lost",
        "read_stopped": s.error or "end of file",
        "dropped_rows": s.uncommitted_rows,
    }  # fmt: skip
    header = {
        **h,
        "format_version": MCAP_VERSION,
        "complete": True,
        "rows": n,
        "rows_stored": len(rows),
        "events": len(settle_events(events)),
        "event_messages": len(events),
        "trace_sha256": hashlib.sha256(row_bytes(rows)).hexdigest() if whole else None,
        "stopped_utc": None,
        "end": {
            "t": float(last["t"]),
            "diverged": bool(events and events[-1].get("diverged")),
            "reason": "recovered",
        },
        "recovered": recovered,
    }
    tmp = dest.with_name(dest.name + ".recovering")
    try:
        with open(tmp, "wb") as f:
            m = McapFile(f, {**h, "recovered": recovered})
            done = 0
            for b in s.blocks:
                lo, k = int(b["stored_first"]), int(b["stored"])
                m.add_rows(rows[lo : lo + k], hashed=True)
                upto = int(b["events"])
                for ev in s.events[done:upto]:
                    if int(ev["step"]) < n:
                        m.add_event(ev)
                done = max(done, upto)
                m.add_block(b)
            m.finish(header)
        os.replace(tmp, dest)
        fsync_dir(dest.parent)
    except (OSError, ValueError) as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise RecordingError(f"cannot write {dest}: {exc}") from exc
    return RecoverResult(dest, p, n, len(rows), len(events), n * period, s.uncommitted_rows,
                         str(recovered["read_stopped"]))  # fmt: skip
