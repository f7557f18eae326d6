"""The compiler decorator for the hot loops: numba's ``njit``, or a no-op without numba.

numba is a declared dependency; the fallback keeps every kernel importable (and correct, only
slow) where it cannot be installed.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ["AVAILABLE", "njit"]

try:
    from numba import njit

    AVAILABLE = True
except ImportError:  # pragma: no cover - numba is a declared dependency
    AVAILABLE = False

    def njit(*args: Any, **kwargs: Any) -> Callable[[Any], Any]:  # type: ignore[no-redef]
        def wrap(f: Any) -> Any:
            return f

        return wrap
