"""A fixed-capacity ring of float64 rows in shared memory: one writer, lock-free readers.

The live loop writes one trace row (and one lateness sample) per control tick; the page, the API
and the recorder read windows of them. The ring lives in anonymous shared memory, so a loop
forked into a child process writes the pages the parent reads, without a copy through a pipe.

Its memory is committed when it is made, not as the loop first fills it: every page is written
once at construction, and a process forked afterwards maps them all with :meth:`Ring.prefault`
(a fork does not copy the page tables of a shared mapping). Otherwise the loop takes a page
fault every ten rows or so of a trace ring (a 4 KiB page holds ten 52-column rows) during its
first lap (about 65 s at 1 kHz, docs/page.md), and the memory of the server grows by the size
of its rings during its first minute: 27 MiB for the live trace ring, once in each process
that maps it.
"""

from __future__ import annotations

import mmap

import numpy as np

__all__ = ["Ring"]

_HEAD = 24
"""Bytes before the rows: the counters ``n``, ``start`` and ``tag`` (int64 each)."""


class Ring:
    """Fixed-capacity ring of float64 rows, one writer, lock-free readers.

    The writer fills row ``n % cap`` and then increments ``n`` (a single 8-byte store). A
    reader copies a range and then checks that the writer has not lapped it; with a capacity
    well above the longest window read, it never retries. A row may be narrower than the ring
    (a model whose trace has fewer columns): it fills the first columns. Each episode carries
    a ``tag`` (an int the writer sets with :meth:`mark_start`, for example which columns its
    rows have), which readers check with :meth:`last_tagged`.

    Args:
        capacity: rows kept.
        width: floats per row.
    """

    def __init__(self, capacity: int, width: int) -> None:
        self.cap = capacity
        # anonymous shared memory: a forked child writes, the parent reads the same pages
        self._mem = mmap.mmap(-1, _HEAD + 8 * capacity * width)
        self._ctr = np.ndarray((3,), np.int64, self._mem, 0)  # n, start, tag
        self.buf = np.ndarray((capacity, width), np.float64, self._mem, _HEAD)
        """The rows, (cap, width); row ``i`` of the stream is ``buf[i % cap]``."""
        self._page_bytes()[:] = 0  # commit every page now (they are zero already)

    @property
    def nbytes(self) -> int:
        """Size of the shared memory [bytes]."""
        return len(self._mem)

    def prefault(self) -> int:
        """Map every page of the ring into this process (a process forked after the ring was
        made: the pages exist, only this process's page table lacks them) and return the pages
        touched. Reads only: safe while another process writes."""
        touched = self._page_bytes()
        int(touched.sum())  # one read per page maps it
        return int(touched.size)

    def _page_bytes(self) -> np.ndarray:
        """The first byte of every page of the shared memory (a strided view)."""
        return np.ndarray((len(self._mem),), np.uint8, self._mem)[:: mmap.PAGESIZE]

    @property
    def n(self) -> int:
        """Rows written so far."""
        return int(self._ctr[0])

    @property
    def start(self) -> int:
        """Index of the first row of the current episode (after the last reset)."""
        return int(self._ctr[1])

    @property
    def tag(self) -> int:
        """The tag of the current episode (:meth:`mark_start`)."""
        return int(self._ctr[2])

    def push(self, row: np.ndarray) -> None:
        """Append one row of at most ``width`` values (writer only)."""
        n = int(self._ctr[0])
        self.buf[n % self.cap, : row.shape[0]] = row
        self._ctr[0] = n + 1

    def push2(self, a: float, b: float) -> None:
        """Append a row of two floats (writer only; the lateness ring)."""
        n = int(self._ctr[0])
        row = self.buf[n % self.cap]
        row[0] = a
        row[1] = b
        self._ctr[0] = n + 1

    def mark_start(self, tag: int | None = None) -> None:
        """Start a new episode at the next row, tagged ``tag`` (None: the same tag; writer
        only). The tag is stored before the start, so a reader that sees the new start sees
        the new tag."""
        if tag is not None:
            self._ctr[2] = tag
        self._ctr[1] = self._ctr[0]

    @property
    def readable(self) -> int:
        """Most rows :meth:`last` returns: the capacity less a margin the writer may fill
        while a reader copies (``cap // 64`` rows: about 1 s at 1 kHz for the live rings)."""
        return self.cap - max(1, self.cap // 64)

    def last(self, rows: int, stride: int = 1, cols: np.ndarray | None = None) -> np.ndarray:
        """A copy of the last ``rows`` rows of the episode (at most :attr:`readable`), every
        ``stride``-th, newest kept; only the columns ``cols`` (indices) when given."""
        width = self.buf.shape[1] if cols is None else len(cols)
        for attempt in range(4):
            n, start = self.n, self.start
            lo = max(start, n - rows, n - self.readable)
            # align to the newest row so decimated windows end at the latest sample
            lo += (n - 1 - lo) % stride if n > lo else 0
            rows_at = np.arange(lo, n, stride)
            at = rows_at % self.cap
            out = self.buf[at] if cols is None else self.buf[np.ix_(at, cols)]
            n2 = self.n  # the writer is at row n2 now: rows up to n2 - cap may be overwritten
            if n2 - lo < self.cap:
                return out
            if attempt == 3:  # a writer that laps the margin every time: the rows still intact
                return out[rows_at > n2 - self.cap]
        return np.zeros((0, width))

    def last_tagged(
        self, rows: int, stride: int = 1, cols: np.ndarray | None = None
    ) -> tuple[int, np.ndarray]:
        """``(tag, rows)``: :meth:`last` with the tag of the episode those rows belong to."""
        while True:
            tag = self.tag
            out = self.last(rows, stride, cols)
            if self.tag == tag:  # no new episode began while copying
                return tag, out
