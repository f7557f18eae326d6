"""Trace answers of the HTTP API: channel selection, size limit, JSON and CSV bodies."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
from fastapi.responses import PlainTextResponse, Response

from hule_viz.jsonable import to_json
from hule_viz.recording import CHANNEL_UNITS
from hule_viz.server.api.errors import ApiError
from hule_viz.server.api.schemas import MAX_TRACE_VALUES

__all__ = ["check_size", "select", "trace_response", "units"]


def select(columns: list[str], channels: str | None) -> list[int] | None:
    """Column indices for a comma-separated list of channel or column names (None: all).

    A channel name (``x``) selects its components (``x0``, ``x1``, ``x2``).

    Raises:
        ApiError: 404 for a channel this session's trace does not have (listing the ones it
            has: the optional channels depend on the controller), 422 for an empty list.
    """
    if channels is None:
        return None
    idx: list[int] = []
    for name in (c.strip() for c in channels.split(",")):
        if not name:
            continue
        if name in columns:
            idx.append(columns.index(name))
            continue
        comp = [i for i, c in enumerate(columns) if c.rstrip("0123456789") == name and c != name]
        if not comp:
            chans = sorted({c.rstrip("0123456789") for c in columns} | set(columns))
            raise ApiError(
                404,
                f"channels: this trace has no channel {name!r}; it has: {', '.join(chans)}",
                ("query", "channels"),
            )
        idx.extend(comp)
    if not idx:
        raise ApiError(422, "channels: name at least one channel", ("query", "channels"))
    return list(dict.fromkeys(idx))


def units(columns: list[str]) -> dict[str, str]:
    """The unit of each column (a component has its channel's unit)."""
    out = {}
    for c in columns:
        base = c if c in CHANNEL_UNITS else c.rstrip("0123456789")
        out[c] = CHANNEL_UNITS.get(base, "")
    return out


def trace_response(columns: list[str], data: np.ndarray, fmt: str, decimate: int) -> Response:
    """``data`` (rows, columns) as CSV or as a :class:`TraceJSON` body (non-finite as strings)."""
    if fmt == "csv":
        head = ",".join(columns) + "\n"
        body = "".join(",".join(map(repr, r)) + "\n" for r in data.tolist())
        return PlainTextResponse(head + body, media_type="text/csv")
    rows: Any = data.tolist() if np.isfinite(data).all() else to_json(data)
    content = {
        "columns": columns,
        "units": units(columns),
        "decimate": decimate,
        "rows": len(data),
        "data": rows,
    }
    return Response(json.dumps(content, allow_nan=False), media_type="application/json")


def check_size(rows: int, cols: int, decimate: int) -> None:
    """Refuse (422, naming ``decimate``) an answer of more than MAX_TRACE_VALUES numbers."""
    values = math.ceil(rows / decimate) * cols
    if values > MAX_TRACE_VALUES:
        need = math.ceil(rows * cols / MAX_TRACE_VALUES)
        raise ApiError(
            422,
            f"decimate: {decimate} would return {values} values (max {MAX_TRACE_VALUES}); "
            f"use decimate >= {need}, fewer seconds or fewer channels",
            ("query", "decimate"),
        )
