"""JSON-ready data: the one conversion used by the CLI, the API, recordings and the caches.

JSON has no NaN or infinity, and numpy scalars and arrays are not JSON types. ``to_json`` maps
arrays to lists, numpy scalars to Python ones and non-finite floats to the strings
"inf", "-inf" and "nan" (``gamma = inf`` means "adaptation frozen" and must survive the trip).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["to_json"]


def to_json(x: Any) -> Any:
    """``x`` as JSON-ready data: arrays to lists, non-finite floats to "inf"/"-inf"/"nan"."""
    if isinstance(x, dict):
        return {str(k): to_json(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_json(v) for v in x]
    if isinstance(x, np.ndarray):
        return to_json(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        v = float(x)
        if math.isfinite(v):
            return v
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return x
