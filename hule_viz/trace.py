"""In-memory traces at the control rate: named columns in one growing float64 table.

Scalar channels take one column, vector channels several (``x`` -> ``x0, x1, x2``). The table
grows by doubling, so appending costs a few hundred ns per channel; ``max_rows`` turns it into
a rolling window (the live page keeps the last minutes, headless runs keep everything).

Observers (a recorder) :meth:`Trace.subscribe` to the rows as they are committed and to
:meth:`Trace.clear` (a reset); the returned function unsubscribes them.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from hule_viz._jit import njit
from hule_viz.control._kernels_linalg import orientation_error_into

__all__ = ["RowCallback", "Trace", "row_starts", "session_layout", "write_row"]

RowCallback = Callable[[np.ndarray], None]
"""Called with the committed row (the scratch row itself: copy it to keep it)."""


def session_layout(n: int) -> list[tuple[str, int]]:
    """The channels every session records, in their order, for an ``n``-joint device: time
    [s], phase, the wall's force f_c [N], the energies E_c and E_meas [J] (eq. 27), the
    measured and the true penetration [m], the wall's velocity [m/s] and acceleration [m/s^2]
    estimates, the element's force [N], x and x_d [m], the orientation error e_o [rad], f_h [N],
    tau [N m], q [rad] and the safety layer's ``cut``; a controller's channels follow."""
    return [
        ("t", 1), ("phase", 1), ("f_c", 1), ("E_c", 1), ("E_meas", 1),
        ("delta", 1), ("delta_true", 1), ("v", 1), ("a", 1), ("f_damp", 1),
        ("x", 3), ("x_d", 3), ("e_o", 3), ("f_h", 3), ("tau", n), ("q", n), ("cut", 1),
    ]  # fmt: skip


_VECTORS = ("x", "x_d", "e_o", "f_h", "tau", "q", "cut")
"""The channels after the ten scalars of :func:`session_layout`, in order."""


def row_starts(channels: dict[str, slice]) -> np.ndarray:
    """Where :data:`_VECTORS` start in a session row (int64, for :func:`write_row`)."""
    return np.array([channels[name].start for name in _VECTORS], dtype=np.int64)


@njit(cache=True, fastmath=False)
def write_row(  # type: ignore[no-untyped-def]
    row, t, phase, f_c, E_c, E_meas, delta, delta_true, v, a, f_damp, x, x_d, R_d, R, f_h, tau,
    q, cut, at,
):  # fmt: skip
    """Fill a session row (:func:`session_layout`): the ten scalars, x and x_d (3,) [m], the
    orientation error log(R_d R^T) (3,) [rad], f_h[:3] [N], tau (n,) [N m], q (n,) [rad] and
    cut; ``at``: :func:`row_starts`."""
    row[0], row[1], row[2], row[3], row[4] = t, phase, f_c, E_c, E_meas
    row[5], row[6], row[7], row[8], row[9] = delta, delta_true, v, a, f_damp
    for k in range(3):
        row[at[0] + k] = x[k]
        row[at[1] + k] = x_d[k]
        row[at[3] + k] = f_h[k]
    orientation_error_into(R_d, R, row[at[2] : at[2] + 3])
    for k in range(tau.shape[0]):
        row[at[4] + k] = tau[k]
        row[at[5] + k] = q[k]
    row[at[6]] = cut


class Trace:
    """A table of control-rate samples with named (possibly vector) channels."""

    def __init__(
        self, channels: Sequence[tuple[str, int]], capacity: int = 4096, max_rows: int = 0
    ) -> None:
        self.channels: dict[str, slice] = {}
        self.columns: list[str] = []
        col = 0
        for name, width in channels:
            self.channels[name] = slice(col, col + width)
            self.columns += [name] if width == 1 else [f"{name}{i}" for i in range(width)]
            col += width
        self.width = col
        self.max_rows = max_rows
        self._buf = np.zeros((max(capacity, 16), col))
        self._n = 0
        self._start = 0  # rows dropped from the front (rolling mode)
        self.row = np.zeros(col)
        """Scratch row: fill it, then call :meth:`commit`."""
        self._on_commit: tuple[RowCallback, ...] = ()
        self._on_clear: tuple[Callable[[], None], ...] = ()

    def __len__(self) -> int:
        return self._n - self._start

    def __deepcopy__(self, memo: dict[int, Any]) -> Trace:
        """A deep copy whose buffer holds the rows only (the same capacity): a row is written
        before it is counted, so nothing reads the rest; copying it would write every byte of a
        capacity up to twice the rows (a Z-width trial's branch is such a copy)."""
        new = type(self).__new__(type(self))
        memo[id(self)] = new
        buf = np.empty_like(self._buf)
        buf[self._start : self._n] = self._buf[self._start : self._n]
        memo[id(self._buf)] = buf
        for k, v in self.__dict__.items():
            setattr(new, k, copy.deepcopy(v, memo))
        return new

    def commit(self) -> None:
        """Append the scratch row."""
        if self._n == len(self._buf):
            live = self._n - self._start
            if self.max_rows and live >= self.max_rows:
                keep = self.max_rows // 2
                self._buf[:keep] = self._buf[self._n - keep : self._n]
                self._start, self._n = 0, keep
            else:
                grown = np.zeros((2 * len(self._buf), self.width))
                grown[:live] = self._buf[self._start : self._n]
                self._buf, self._start, self._n = grown, 0, live
        self._buf[self._n] = self.row
        self._n += 1
        for fn in self._on_commit:
            fn(self.row)

    def extend(self, rows: np.ndarray) -> None:
        """Append ``rows`` (k, width) as k :meth:`commit` calls would (subscribers told per
        row, the rolling window kept); the scratch row ends as the last row."""
        k = rows.shape[0]
        if self._on_commit or self.max_rows:
            for r in rows:
                self.row[:] = r
                self.commit()
            return
        live = self._n - self._start
        if self._n + k > len(self._buf):  # grow by doubling, as commit does
            cap = len(self._buf)
            while cap < live + k:
                cap *= 2
            grown = np.zeros((cap, self.width))
            grown[:live] = self._buf[self._start : self._n]
            self._buf, self._start, self._n = grown, 0, live
        self._buf[self._n : self._n + k] = rows
        self._n += k
        if k:
            self.row[:] = rows[-1]

    def subscribe(
        self, on_commit: RowCallback, on_clear: Callable[[], None] | None = None
    ) -> Callable[[], None]:
        """Call ``on_commit(row)`` after each :meth:`commit` and ``on_clear()`` after each
        :meth:`clear`, in the thread that commits; returns the function that unsubscribes both.

        The callbacks run inside the control step: keep them short (a copy, a hash).
        """
        self._on_commit = (*self._on_commit, on_commit)
        if on_clear is not None:
            self._on_clear = (*self._on_clear, on_clear)

        def unsubscribe() -> None:
            self._on_commit = tuple(f for f in self._on_commit if f is not on_commit)
            if on_clear is not None:
                self._on_clear = tuple(f for f in self._on_clear if f is not on_clear)

        return unsubscribe

    @property
    def subscribers(self) -> int:
        """How many row observers are subscribed."""
        return len(self._on_commit)

    def table(self) -> np.ndarray:
        """All rows kept (a view; copy before mutating), shape (rows, width)."""
        return self._buf[self._start : self._n]

    def __getitem__(self, name: str) -> np.ndarray:
        """Column(s) of channel ``name``: (rows,) for scalars, (rows, width) for vectors."""
        sl = self.channels[name]
        block = self._buf[self._start : self._n, sl]
        return block[:, 0] if sl.stop - sl.start == 1 else block

    def tail(self, rows: int) -> np.ndarray:
        """The last ``rows`` rows (copy)."""
        lo = max(self._start, self._n - rows)
        return self._buf[lo : self._n].copy()

    def truncate(self, rows: int) -> None:
        """Keep the first ``rows`` rows kept (no subscriber is told: for a finished run)."""
        self._n = self._start + max(0, min(rows, len(self)))

    def clear(self) -> None:
        """Drop every row (a reset); subscribers' ``on_clear`` are told."""
        self._n = self._start = 0
        for fn in self._on_clear:
            fn()
