"""What the rows of the live rings are: their layout (model, trace columns, visual model).

The loop tags each episode of its rings with a layout number
(:class:`~hule_viz.server.runtime.loop.RuntimeLoop`), which changes when the session is
rebuilt on another model or plant. The runtime keeps the layouts it was told about
(:class:`Layouts`, from the published scene dicts) and reads windows that carry the columns of
the rows they hold (:func:`tagged_window`), and the poses beside them for instant replay
(:func:`replay_window`).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import numpy as np

from hule_viz.server.runtime.ring import Ring

__all__ = [
    "LAYOUTS_KEPT",
    "POSE_ROWS",
    "POSE_WIDTH",
    "ROW_WIDTH",
    "Layout",
    "Layouts",
    "episode_columns",
    "replay_window",
    "tagged_window",
]

ROW_WIDTH = 64
"""Columns of the trace ring: room for the widest trace of any model (the hule7's 52 or so;
the paddle's are fewer), so the live session can switch model."""

POSE_ROWS = 1 << 14
"""Rows kept in the pose ring (about 16 s at 1 kHz: the page replays the last 10 s)."""

POSE_WIDTH = 48
"""Floats per pose row: the time and up to 47 joint positions (the able hule7 has 20)."""

LAYOUTS_KEPT = 4
"""Layouts (model, columns, visual model) kept for readers of older rows."""


@dataclass(frozen=True)
class Layout:
    """What the rows of one layout are: ``model`` name, trace ``columns`` and ``channels``
    ((name, width) pairs), ``nq`` joint positions per pose row, the plant's ``visual`` MjModel
    (a copy: static geometry) and its ``wall_geom_id`` (-1: none)."""

    model: str
    columns: tuple[str, ...]
    channels: tuple[tuple[str, int], ...]
    nq: int
    visual: Any
    wall_geom_id: int


class Layouts:
    """The layouts a runtime knows, by number, and the current one (the last published)."""

    def __init__(self) -> None:
        self._by_tag: dict[int, Layout] = {}
        self._current = -1

    def take(self, scene: dict[str, Any]) -> None:
        """Learn the layout of a published scene dict (its ``visual`` model copied, once)."""
        tag = int(scene["layout"])
        if tag not in self._by_tag and scene.get("visual") is not None:
            self._by_tag[tag] = Layout(
                str(scene["model"]), tuple(scene["columns"]),
                tuple((str(n), int(w)) for n, w in scene["channels"]), int(scene["nq"]),
                copy.deepcopy(scene["visual"]), int(scene["wall_geom_id"]),
            )  # fmt: skip
            for old in sorted(self._by_tag)[:-LAYOUTS_KEPT]:
                del self._by_tag[old]
        if tag in self._by_tag:
            self._current = tag

    def get(self, tag: int) -> Layout | None:
        """Layout ``tag``, None if not known (yet, or any more)."""
        return self._by_tag.get(tag)

    @property
    def current(self) -> Layout:
        """The layout of the last published scene."""
        return self._by_tag[self._current]

    @property
    def current_tag(self) -> int:
        """The number of :attr:`current`."""
        return self._current


def tagged_window(
    ring: Ring, layouts: Layouts, rows: int, stride: int = 1
) -> tuple[list[str], np.ndarray]:
    """The last ``rows`` trace rows of ``ring``'s episode, every ``stride``-th: (columns,
    rows (k, len(columns))) with the columns of that episode's layout (empty while the layout
    is not known yet)."""
    tag, block = ring.last_tagged(rows, stride)
    lay = layouts.get(tag)
    if lay is None:
        cols = list(layouts.current.columns)
        return cols, np.zeros((0, len(cols)))
    return list(lay.columns), block[:, : len(lay.columns)]


def episode_columns(
    ring: Ring, layouts: Layouts, names: list[str]
) -> tuple[Layout, np.ndarray] | None:
    """Columns ``names`` of every row of ``ring``'s episode (at most :attr:`Ring.readable`):
    (layout, values (k, len(names))); None while the layout is not known or lacks a name."""
    for _ in range(4):
        lay = layouts.get(ring.tag)
        if lay is None or any(n not in lay.columns for n in names):
            return None
        idx = np.array([lay.columns.index(n) for n in names])
        tag, block = ring.last_tagged(ring.cap, 1, idx)
        if layouts.get(tag) is lay:
            return lay, block
    return None


def replay_window(
    rows_ring: Ring, poses_ring: Ring, layouts: Layouts, seconds: float, period: float
) -> tuple[Layout, np.ndarray, np.ndarray] | None:
    """The last ``seconds`` [s] of the episode at every control step (``period`` [s]) with
    their poses: (layout, trace rows (k, columns), joint positions (k, nq)), the rows that
    have a pose; None when there is none (no rows, or a layout not known yet)."""
    n_rows = max(0, int(np.ceil(seconds / period)))
    tol = 0.25 * period
    for _ in range(4):
        tag, poses = poses_ring.last_tagged(n_rows)
        cols, rows = tagged_window(rows_ring, layouts, n_rows)
        lay = layouts.get(tag)
        if lay is None or len(poses) == 0 or len(rows) == 0:
            return None
        if list(lay.columns) != cols:
            continue  # a rebuild between the two reads
        # align on the time column: both rings get one row per control step
        lo = int(np.searchsorted(rows[:, 0], poses[0, 0] - tol))
        rows = rows[lo:]
        k = min(len(rows), len(poses))
        rows, poses = rows[:k], poses[:k]
        if k and np.allclose(rows[:, 0], poses[:, 0], rtol=0.0, atol=tol):
            return lay, rows, poses[:, 1 : 1 + lay.nq].copy()
    return None
