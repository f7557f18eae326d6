"""The device stream of a live recording: what a haptic device on the device port did, per
control step (docs/device_port.md, docs/recording.md).

The live loop writes one row per control step while a device is attached to its **device
ring** (:attr:`hule_viz.server.runtime.LiveRuntime.device_ring`, shared memory like the trace
ring): the absolute trace-ring row of the step it precedes, then
:data:`hule_viz.device.port.TRACE_COLUMNS` (device time [s], position [m], velocity [m/s],
force held [N], its E_c [J], force sent [N], coupling force on the handle [N], cut, fault,
round trip [ms]). A recording of that runtime reads the ring from its first row
(:class:`DeviceStream`, in the MCAP writer's thread before each flush) and stores the rows of
the steps it has recorded on the topic ``/device``: one message per block, the rows as
float64 little-endian, columns ``step`` (trace rows before it since the recording began) and
the device's. A recording made with no device attached has no ``/device`` topic, so its
file, its hashes and its replay are those of a recording without this module.
:func:`read_device_stream` reads it back.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from hule_viz.device.port import TRACE_COLUMNS

__all__ = [
    "DEVICE_COLUMNS",
    "DEVICE_TOPIC",
    "META_DEVICE",
    "DeviceStream",
    "attach_device_stream",
    "read_device_stream",
]

DEVICE_TOPIC = "/device"
META_DEVICE = "hulerec.device"
DEVICE_COLUMNS: tuple[str, ...] = ("step", *TRACE_COLUMNS)
"""Columns of a stored device row (``step``: the recording's control step it precedes)."""


class DeviceStream:
    """Reads a device ring from absolute trace row ``origin`` on.

    :meth:`take` returns the rows of the steps before ``upto`` (the trace rows written so far)
    with their ``step``; rows the ring overwrote before they were read are counted in
    :attr:`lost`.
    """

    def __init__(self, ring: Any, origin: int) -> None:
        self.ring = ring
        self.origin = int(origin)
        self.read = 0  # next ring row to read (absolute)
        self.lost = 0
        self._held = np.empty((0, ring.buf.shape[1]))  # read, for steps not yet recorded

    def take(self, upto: int) -> np.ndarray:
        """Rows (k, len(:data:`DEVICE_COLUMNS`)) of steps in [0, ``upto``), oldest first."""
        ring = self.ring
        n = int(ring.n)
        lo = max(self.read, n - ring.cap + 1)
        self.lost += lo - self.read
        block = np.array(ring.buf[np.arange(lo, n) % ring.cap]) if n > lo else self._held[:0]
        if int(ring.n) - lo >= ring.cap:  # lapped while copying
            self.lost += 1
        self.read = n
        rows = np.concatenate([self._held, block]) if len(self._held) else block
        width = len(DEVICE_COLUMNS)
        rows = rows[:, :width].copy()
        rows[:, 0] -= self.origin
        rows = rows[rows[:, 0] >= 0]
        keep = rows[:, 0] < upto
        self._held = rows[~keep]
        self._held[:, 0] += self.origin  # held rows keep their absolute row
        return rows[keep]


def attach_device_stream(writer: Any, runtime: Any) -> None:
    """Give ``writer`` (an MCAP writer) the device stream of ``runtime`` (a live runtime with a
    device ring; nothing for a Session or a runtime without one), from the current episode's
    first trace row on: the recording's reset."""
    ring = getattr(runtime, "device_ring", None)
    rows = getattr(runtime, "rows_ring", None)
    if ring is None or rows is None or not hasattr(writer, "device"):
        return
    writer.device = DeviceStream(ring, int(rows.start))


def read_device_stream(path: str | Path) -> tuple[list[str], np.ndarray] | None:
    """(columns, rows (k, len(columns))) of the ``/device`` topic of the MCAP recording
    ``path``; None when it has none (no device was attached)."""
    from mcap.reader import make_reader

    blocks = []
    columns: list[str] = list(DEVICE_COLUMNS)
    with open(path, "rb") as f:
        reader = make_reader(f)
        for _, channel, message in reader.iter_messages(topics=[DEVICE_TOPIC]):
            meta = channel.metadata or {}
            if "columns" in meta:
                columns = list(json.loads(meta["columns"]))
            blocks.append(np.frombuffer(message.data, dtype="<f8").reshape(-1, len(columns)))
    if not blocks:
        return None
    return columns, np.concatenate(blocks)
