"""Load limits of the servers: the request-body cap and per-token rate limits."""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict

__all__ = ["BODY_LIMIT", "RateLimiter"]

BODY_LIMIT = 64 * 1024
"""Largest request body the API reads [bytes]; longer ones are answered 413."""


class RateLimiter:
    """A token bucket per key (a token's hash, or an address without a token).

    Args:
        rate: sustained requests per second per key (> 0).
        burst: requests a key may send at once (>= 1).
        max_keys: keys remembered (the least recently seen forgotten beyond it).
    """

    def __init__(self, rate: float, burst: int, *, max_keys: int = 4096) -> None:
        if not (rate > 0 and math.isfinite(rate)):
            raise ValueError(f"rate: {rate!r} must be a finite number > 0 [1/s]")
        if burst < 1:
            raise ValueError(f"burst: {burst!r} must be >= 1")
        self.rate = float(rate)
        self.burst = float(burst)
        self.max_keys = int(max_keys)
        self._buckets: OrderedDict[str, tuple[float, float]] = OrderedDict()
        self._lock = threading.Lock()

    def hit(self, key: str, now: float | None = None) -> float:
        """Count one request of ``key``: 0.0 if allowed, else the seconds until one is [s]."""
        now = time.monotonic() if now is None else now
        with self._lock:
            level, t = self._buckets.pop(key, (self.burst, now))
            level = min(self.burst, level + (now - t) * self.rate)
            if level >= 1.0:
                self._buckets[key] = (level - 1.0, now)
                wait = 0.0
            else:
                self._buckets[key] = (level, now)
                wait = (1.0 - level) / self.rate
            while len(self._buckets) > self.max_keys:
                self._buckets.popitem(last=False)
            return wait
