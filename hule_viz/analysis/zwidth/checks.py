"""Interval checks: is each criterion's ok set in k_e an interval [0, k_max]?

Bisection assumes it. For a few values per element (first, last, evenly between) the sweep
also runs trials at 0.1, 0.3, 0.6, 0.9 and 1.5 x each k_max and reports whether any verdict
contradicts the bracket (ok above it, or not ok below it). Check points within
:data:`SHARE` of one another are one trial, and one within :data:`SHARE` of a trial the search
already ran at that value is that trial (:func:`nearby`): a check needs a verdict well below and
well above each bracket, not at an exact multiple.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np

from .settings import K_CAP, ZwidthSettings
from .trial import TrialResult, run_trial

__all__ = ["SHARE", "check_interval", "interval_ks", "interval_verdict", "nearby", "pick"]

SHARE = 1.1
"""Check points within this factor of each other (or of a search trial) share one trial [-]."""


def check_interval(
    element: str,
    value: float,
    ks: Iterable[float],
    s: ZwidthSettings | None = None,
) -> list[TrialResult]:
    """Trials at each k_e of ``ks`` [N/m] (in this process): to check the interval assumption."""
    st = (s or ZwidthSettings()).resolved().validate()
    return [run_trial(st, element, float(value), float(k)) for k in ks]


def pick(values: list[float], n: int) -> list[float]:
    """``n`` of ``values``: the first, the last and evenly between (all if n >= len)."""
    if n <= 0 or not values:
        return []
    if n >= len(values):
        return list(values)
    idx = sorted({round(i * (len(values) - 1) / max(1, n - 1)) for i in range(n)})
    return [values[i] for i in idx]


def interval_ks(k_max: float | None, k_max_stable: float | None, s: ZwidthSettings) -> list[float]:
    """The k_e [N/m] of the interval check around both results."""
    ks: set[float] = set()
    for k in (k_max, k_max_stable):
        if k is None or k <= s.k_floor or k >= K_CAP:
            continue
        for f in (0.1, 0.3, 0.6, 0.9, 1.5):
            kk = k * f
            if s.k_floor < kk < K_CAP:
                ks.add(float(np.float64(f"{kk:.6g}")))
    out: list[float] = []
    for k in sorted(ks):  # the first of points within SHARE of one another
        if not out or k / out[-1] > SHARE:
            out.append(k)
    return out


def nearby(k: float, ks: Iterable[float]) -> float | None:
    """The k_e of ``ks`` [N/m] nearest to ``k`` within :data:`SHARE` (None: none)."""
    best = None
    for k2 in ks:
        r = max(k / k2, k2 / k)
        if r <= SHARE and (best is None or r < max(k / best, best / k)):
            best = k2
    return best


def interval_verdict(check: dict[str, Any], point: dict[str, Any]) -> dict[str, Any]:
    """Is each criterion's ok set an interval [0, k_max]? (verdicts below and above k_max)."""
    trials: dict[float, TrialResult] = check["trials"]
    out: dict[str, Any] = {"value": check["value"], "k_e": sorted(trials)}
    for c, key in (("passive", "k_max"), ("stable", "k_max_stable")):
        k_ok, k_bad = point[f"{key}_bracket"]
        if k_ok is None:
            continue
        above = math.inf if k_bad is None else k_bad
        bad = [
            k
            for k, r in sorted(trials.items())
            if (k <= k_ok and not getattr(r, c)) or (k >= above and getattr(r, c))
        ]
        out[c] = {
            "verdicts": [bool(getattr(trials[k], c)) for k in sorted(trials)],
            "is_interval": not bad and not point.get(f"{key}_anomalies"),
            "violations": bad + list(point.get(f"{key}_anomalies", [])),
        }
    return out
