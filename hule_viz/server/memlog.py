"""Memory diagnostics of a running server (``benchmarks/soak.py --memlog``): what grows as pages
join and leave.

:class:`MemLog` writes one JSON line at every page join and leave and every 30 s: the process's
resident memory by kind (anonymous, file-backed, shared: ``/proc/self/status``), glibc's heap
(in use, free but kept, mmapped: ``mallinfo2``), Viser's buffered shared-page messages and
per-connection states, threads, modules imported since the previous line and Python objects;
with ``trace`` also tracemalloc's largest changes (tracemalloc must have been started before
the server; each snapshot takes tens of seconds while pages are open).
"""

from __future__ import annotations

import contextlib
import json
import sys
import threading
import time
from typing import Any

__all__ = ["MemLog", "mallinfo", "proc_status", "start_tracing"]


def start_tracing() -> None:
    """Start tracemalloc (one frame per allocation) for :class:`MemLog` ``trace``, before the
    server starts; processes forked afterwards (the runtime's loop) do not trace."""
    import os
    import tracemalloc

    tracemalloc.start(1)
    os.register_at_fork(after_in_child=tracemalloc.stop)


def proc_status() -> dict[str, float]:
    """This process's resident memory by kind [MB] (Linux /proc/self/status)."""
    out: dict[str, float] = {}
    with contextlib.suppress(OSError), open("/proc/self/status") as f:
        for line in f:
            key, _, val = line.partition(":")
            if key in ("VmRSS", "RssAnon", "RssFile", "RssShmem"):
                out[key] = int(val.split()[0]) / 1024
    return out


def mallinfo() -> dict[str, float]:
    """glibc's heap [MB]: in use, free but kept by the allocator, and in mmapped chunks."""
    import ctypes

    class _Info(ctypes.Structure):
        _fields_ = [(n, ctypes.c_size_t) for n in (
            "arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks",
            "fordblks", "keepcost")]  # fmt: skip

    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallinfo2.restype = _Info
        mi = libc.mallinfo2()
    except (OSError, AttributeError):
        return {}
    return {"malloc_used": mi.uordblks / 2**20, "malloc_free": mi.fordblks / 2**20,
            "malloc_mmap": mi.hblkhd / 2**20}  # fmt: skip


class MemLog:
    """Diagnostics (``--memlog FILE``): at every page join or leave, and every 30 s, one JSON
    line with this process's memory by kind, glibc's heap, Viser's buffered messages and client
    states, threads, modules and Python objects; with ``--memlog-trace`` also the Python heap
    traced by tracemalloc (started before the server) and its largest changes (slow: each
    snapshot takes tens of seconds while pages are open)."""

    def __init__(
        self, path: str, viser_server: Any, done: threading.Event, *, trace: bool = False
    ) -> None:
        self.path, self.viser, self.done, self.trace = path, viser_server, done, trace
        self.t0 = time.monotonic()
        self.modules = set(sys.modules)
        self.prev: Any = None
        if trace:
            import tracemalloc

            self.snap0 = self.prev = tracemalloc.take_snapshot()

    def _trace(self) -> dict[str, Any]:
        import tracemalloc

        keep = [tracemalloc.Filter(False, tracemalloc.__file__)]
        snap = tracemalloc.take_snapshot().filter_traces(keep)
        diff = snap.compare_to(self.prev, "lineno")[:12]
        total = snap.compare_to(self.snap0, "lineno")[:12]
        self.prev = snap
        return {
            "traced_mb": tracemalloc.get_traced_memory()[0] / 2**20,
            "diff": [f"{d.size_diff / 1024:+.0f} KiB {d.count_diff:+d} {d.traceback}"
                     for d in diff],
            "since_start": [f"{d.size_diff / 1024:+.0f} KiB {d.count_diff:+d} {d.traceback}"
                            for d in total],
        }  # fmt: skip

    def record(self, event: str, ids: set[int]) -> dict[str, Any]:
        import gc

        ws = self.viser._websock_server
        new_modules = sorted(set(sys.modules) - self.modules)
        self.modules |= set(new_modules)
        rec: dict[str, Any] = {
            "t": round(time.monotonic() - self.t0, 1), "event": event, "clients": len(ids),
            **proc_status(), **mallinfo(),
            "broadcast_msgs": len(ws._broadcast_buffer.message_from_id),
            "client_states": len(ws._client_state_from_id),
            "threads": threading.active_count(), "objects": len(gc.get_objects()),
            "new_modules": [len(new_modules), new_modules[:30]],
        }  # fmt: skip
        if self.trace:
            rec.update(self._trace())
        return rec

    def run(self) -> None:
        seen: set[int] = set()
        last = -30.0  # a first line at once: the server at its ready point
        with open(self.path, "w") as f:
            while not self.done.wait(1.0):
                now = time.monotonic() - self.t0
                ids = set(self.viser.get_clients())
                if ids == seen and now - last < 30.0:
                    continue
                event = f"+{sorted(ids - seen)} -{sorted(seen - ids)}" if ids != seen else "tick"
                seen, last = ids, now
                try:
                    rec = self.record(event, ids)
                except Exception as exc:
                    rec = {"t": round(now, 1), "error": repr(exc)}
                f.write(json.dumps(rec) + "\n")
                f.flush()
