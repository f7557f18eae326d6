"""Replay: re-run a recording headless and compare its trace with the recorded one.

:func:`replay` rebuilds the session from the header's configuration, steps it and applies each
event before the same control step. The check then compares the traces: **bit-for-bit**
(SHA-256 of all rows, and the stored rows) is what the same machine and versions give;
otherwise the stored rows must agree within ``|a - b| <= ATOL + RTOL |b|`` (:data:`RTOL`,
:data:`ATOL`, in each column's unit).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

import numpy as np

from hule_viz.analysis.metrics import summarize
from hule_viz.config import SessionConfig
from hule_viz.control import UnknownController
from hule_viz.errors import ParamError
from hule_viz.jsonable import to_json
from hule_viz.recording.format import ATOL, RTOL, Recording, RecordingError, from_json
from hule_viz.recording.hashing import BlockCheck, RowCapture
from hule_viz.recording.header import model_hash, platform_info, software_versions
from hule_viz.recording.interpret import HandIntent, apply_event, apply_intent, event_command
from hule_viz.recording.store import load
from hule_viz.session import Session

__all__ = ["ReplayResult", "compare", "replay"]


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


def rebuild_session(rec: Recording) -> Session:
    """A fresh session with the recording's configuration at its start.

    Raises:
        RecordingError: the configuration is not valid here, or a haptic device drove the
            recorded hand (its ``/device`` topic, docs/device_port.md): no replay recomputes it.
    """
    if rec.header.get("device_rows"):
        raise RecordingError(f"{rec.path}: a haptic device drove its hand (the /device topic)")
    try:
        cfg = SessionConfig.from_dict(from_json(rec.header["config"]))
        return Session(cfg)
    except (ParamError, UnknownController, KeyError, TypeError, ValueError) as exc:
        raise RecordingError(f"{rec.path}: cannot rebuild its session here: {exc}") from exc


RENAMED: dict[str, str] = {"E_hat": "E_meas"}
"""Trace columns renamed since a recording was made: old name -> name in this version."""


def recorded_columns(columns: list[str], rec: Recording) -> np.ndarray | None:
    """Indices of the recording's columns in this version's trace row (None: the same columns).

    A recording made before a trace channel was added replays on the columns it has: the
    channels added since (e.g. the controller's, appended at the end of the row) are computed
    but neither hashed nor compared.

    A column under its older name (:data:`RENAMED`: ``E_hat`` is now ``E_meas``, the same
    quantity) is compared with the column of its new name.

    Raises:
        RecordingError: the recording has a column this version does not compute.
    """
    if columns == rec.columns:
        return None
    wanted = [RENAMED.get(c, c) for c in rec.columns]
    missing = [c for c in wanted if c not in columns]
    if missing:
        raise RecordingError(
            f"{rec.path}: the trace columns of this version differ (no {', '.join(missing[:5])})"
        )
    index = {c: i for i, c in enumerate(columns)}
    return np.array([index[c] for c in wanted], dtype=np.intp)


def replay(
    source: str | Path | Recording, *, rtol: float = RTOL, atol: float = ATOL
) -> ReplayResult:
    """Re-run a recording headless and compare its trace with the recorded one.

    Raises:
        RecordingError: the file is unreadable, or its configuration is not valid here.
    """
    rec = source if isinstance(source, Recording) else load(source)
    h = rec.header
    session = rebuild_session(rec)
    cfg = session.cfg
    messages: list[str] = []
    pick = recorded_columns(list(session.trace.columns), rec)
    decimate = int(h.get("trace_decimate", 1))
    chunks: list[np.ndarray] = []
    cap = RowCapture(len(rec.columns), decimate, chunks.append)
    intent: HandIntent | None = None
    if h.get("driver") == "runtime":
        hi = h.get("hand_intent") or {}
        intent = [hi.get("target"), float(hi.get("stiffness", 0.0))]
        apply_intent(session, intent)
    total = int(h["rows"])
    blocks = BlockCheck(rec.blocks)
    t0 = time.perf_counter()
    trace = session.trace

    def take(row: np.ndarray) -> None:
        kept = row if pick is None else row[pick]
        cap.add(kept)
        blocks.add(kept)

    def advance(k: int, diverged: bool = False) -> None:
        row = trace.row
        while cap.rows < k:
            if not session.step():
                break
            take(row)
        if diverged and not session.diverged and cap.rows == k:
            session.step()  # the recorded step that diverged (it commits no row)
            if not session.diverged:
                take(row)

    legacy = int(h.get("format_version", 1)) == 1 and intent is None
    applied = 0
    for ev in rec.events:
        advance(int(ev["step"]), bool(ev.get("diverged", False)))
        try:
            cmd = event_command(str(ev["kind"]), ev.get("payload"))
            if cmd is not None:
                apply_event(session, cmd, intent, legacy=legacy)
        except ParamError as exc:
            messages.append(f"event at step {ev['step']} ({ev['kind']}) refused: {exc}")
        applied += 1
    advance(total)
    wall = time.perf_counter() - t0
    cap.flush()
    got = np.concatenate(chunks) if chunks else np.zeros((0, len(rec.columns)))
    want_sha = h.get("trace_sha256")  # None: a recovered, decimated file (blocks only)
    exact = (
        cap.rows == total
        and (want_sha is None or cap.sha.hexdigest() == want_sha)
        and (want_sha is not None or bool(rec.blocks))
        and blocks.ok
        and got.shape == rec.trace.shape
        and bool(np.array_equal(got, rec.trace, equal_nan=True))
    )
    if not blocks.ok:
        messages.append(
            f"{len(rec.blocks) - blocks.matched} of {len(rec.blocks)} blocks differ "
            f"(the first from row {blocks.first_bad_row})"
        )
    if h.get("recovered"):
        messages.append(f"a recovered recording: {h['recovered'].get('ends_at', '')}")
    cmp = compare(got, rec.trace, rec.columns, rtol, atol)
    if cap.rows != total:
        messages.append(f"replay produced {cap.rows} rows, the recording has {total}")
    same = h.get("software") == software_versions() and h.get("platform") == platform_info()
    if not same:
        messages.append("recorded with other software versions or platform")
    want = (h.get("model") or {}).get("sha256")
    have = model_hash(cfg.model)
    model_ok = None if want is None or have is None else want == have
    if model_ok is False:
        messages.append(f"the model file {cfg.model}.xml differs from the recorded one")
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


def compare(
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
