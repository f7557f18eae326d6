"""The Z-width tab's worker pool: made by the first computation, kept between computations, and
stopped after ``idle_s`` without one (or when the page closes), or at once after a failure."""

from __future__ import annotations

import logging
import threading

from hule_viz.analysis import zwidth

__all__ = ["SweepPool"]

log = logging.getLogger(__name__)


class SweepPool:
    """The worker processes of the tab's computations.

    Args:
        workers: worker processes.
        idle_s: seconds without a computation after which the workers stop [s].
    """

    def __init__(self, workers: int, idle_s: float) -> None:
        self.workers = workers
        self.idle_s = idle_s
        self.executor: zwidth.LocalExecutor | None = None
        """The running workers (None: stopped)."""
        self._lock = threading.Lock()
        self._users = 0
        self._idle_timer: threading.Timer | None = None

    def take(self) -> zwidth.LocalExecutor:
        """The worker pool for a computation (made on first use, in the calling thread: its
        workers inherit that thread's priority)."""
        with self._lock:
            self._cancel_idle_stop()
            if self.executor is None:
                self.executor = zwidth.LocalExecutor(self.workers, batch=True)
            self._users += 1
            return self.executor

    def give_back(self, failed: bool) -> None:
        """A computation is done with the pool: a failed pool is stopped (the next
        computation makes a new one), else it is stopped after :attr:`idle_s` unused."""
        with self._lock:
            self._users -= 1
            if failed:
                self._drop()
            if self._users == 0 and self.executor is not None:
                timer = threading.Timer(self.idle_s, self._stop_idle)
                timer.daemon = True
                timer.start()
                self._idle_timer = timer

    def close(self) -> None:
        """Stop the workers now (a pending idle stop is dropped)."""
        with self._lock:
            self._cancel_idle_stop()
            self._drop()

    def _stop_idle(self) -> None:
        with self._lock:
            if self._users == 0:
                self._drop()
                self._idle_timer = None

    def _cancel_idle_stop(self) -> None:
        """Cancel a pending idle stop (lock held)."""
        if self._idle_timer is not None:
            self._idle_timer.cancel()
            self._idle_timer = None

    def _drop(self) -> None:
        """Stop the workers (lock held)."""
        if self.executor is not None:
            self.executor.close()
            self.executor = None
            log.info("Z-width workers stopped")
