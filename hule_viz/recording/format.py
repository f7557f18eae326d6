"""The recording format's constants, its error, and the exact text encodings it uses.

A recording keeps every command applied to a session at its control step, the trace at the
control rate and a header (see ``docs/recording.md``). Two containers hold it:

- ``.hulerec`` (format version 1, read and written): a ZIP archive of ``header.json``,
  ``events.jsonl`` and ``trace.csv`` (:mod:`hule_viz.recording.zipfmt`);
- ``.mcap`` (format version 2, the default): MCAP with one message per control step
  (:mod:`hule_viz.recording.mcapfmt`).

JSON carries no NaN or infinity: non-finite numbers are written as the strings ``"inf"``,
``"-inf"`` and ``"nan"`` (``gamma = "inf"``: adaptation frozen) and read back as floats
(:func:`from_json`).
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from hule_viz.errors import HuleVizError
from hule_viz.jsonable import to_json

__all__ = [
    "ATOL",
    "CHANNEL_UNITS",
    "DEFAULT_DIR",
    "FORMAT",
    "FORMAT_VERSION",
    "LEGACY_SUFFIX",
    "LIVE_DECIMATE",
    "PARTIAL",
    "RTOL",
    "SUFFIX",
    "SUFFIXES",
    "Recording",
    "RecordingError",
    "channel_units",
    "csv_text",
    "dumps",
    "from_json",
    "to_json",
    "utc_now",
]

FORMAT = "hulerec"
"""The ``format`` field of every header (both containers)."""
FORMAT_VERSION = 1
"""Version of the ZIP container (``.hulerec``); MCAP recordings are version 2."""
SUFFIX = ".mcap"
"""Suffix of new recordings (MCAP); a path ending in :data:`LEGACY_SUFFIX` is written as ZIP."""
LEGACY_SUFFIX = ".hulerec"
SUFFIXES = (SUFFIX, LEGACY_SUFFIX)
"""Suffixes of the recordings :func:`hule_viz.recording.list_recordings` lists."""
PARTIAL = ".partial"
DEFAULT_DIR = Path("recordings")

LIVE_DECIMATE = 10
"""Rows per stored row of a live session's recording (100 Hz of the 1 kHz trace): every row is
still hashed, so ``replay --check`` verifies all of them; keeps an hour of the live session with
every channel near 2 MB per minute (``python benchmarks/recording.py``, docs/recording.md)."""
"""Where recordings go unless told otherwise (relative to the working directory)."""

RTOL = 1e-6
"""Relative tolerance of a non-bit-for-bit replay check [-]."""
ATOL = 1e-9
"""Absolute tolerance of a non-bit-for-bit replay check [the column's unit]."""

CHANNEL_UNITS = {
    "t": "s", "phase": "- (0 joint regulation, 1 task)", "f_c": "N", "E_c": "J", "E_meas": "J",
    "delta": "m", "delta_true": "m", "v": "m/s", "a": "m/s^2", "f_damp": "N", "x": "m",
    "x_d": "m", "e_o": "rad", "f_h": "N", "tau": "N m (hinge) or N (slide)",
    "q": "rad (hinge) or m (slide)",
}  # fmt: skip
"""Unit of each trace channel (vector channels: every component)."""


class RecordingError(HuleVizError):
    """A recording cannot be written, read, recovered or replayed; the message names the file
    (where there is one) and says what is wrong."""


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


def dumps(x: Any) -> str:
    """Compact JSON of ``x`` (non-finite numbers as strings, see :func:`from_json`)."""
    return json.dumps(to_json(x), allow_nan=False, separators=(",", ":"))


def utc_now() -> str:
    """The current UTC time, ISO 8601 with milliseconds."""
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds")


def csv_text(rows: np.ndarray) -> str:
    """Rows as CSV lines; each number the shortest decimal that reads back to the same float64
    (Python ``repr``), so the text is exact; ``inf``/``nan`` as those words."""
    return "".join(",".join(map(repr, r)) + "\n" for r in rows.tolist())


def channel_units(channels: dict[str, slice]) -> dict[str, str]:
    """Unit of every trace column (``x`` -> ``x0, x1, x2``) from :data:`CHANNEL_UNITS`."""
    units: dict[str, str] = {}
    for name, sl in channels.items():
        unit = CHANNEL_UNITS.get(name, "")
        width = sl.stop - sl.start
        cols = [name] if width == 1 else [f"{name}{i}" for i in range(width)]
        units.update(dict.fromkeys(cols, unit))
    return units


@dataclasses.dataclass
class Recording:
    """A recording read back: header, events, and the stored trace rows."""

    path: Path
    header: dict[str, Any]
    events: list[dict[str, Any]]
    columns: list[str]
    trace: np.ndarray
    """Stored rows (rows_stored, width): every ``trace_decimate``-th control-rate row."""
    blocks: list[dict[str, Any]] = dataclasses.field(default_factory=list)
    """MCAP recordings: the committed blocks (rows, SHA-256 of all of them and of the stored
    ones; see :mod:`hule_viz.recording.mcapfmt`); empty for ``.hulerec``."""
