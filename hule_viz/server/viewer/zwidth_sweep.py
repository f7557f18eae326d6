"""One computation of the Z-width tab: its job, the points found so far and each value's newest
bracket, as the sweep's threads report them (:mod:`.zwidth_panel` draws them).

The sweep runs coarse to fine (:data:`.zwidth_maps.PAGE_COARSE`): every value's bracket first
reaches 10 %, then each is refined to the search's 2 %. :meth:`MapSweep.view` is the map as far
as it is known once every value has a bracket, flagged ``coarse`` until all are refined; the
job's partial result carries the points and the brackets (``GET /api/jobs/{id}``).
"""

from __future__ import annotations

import math
import threading
from typing import Any

from hule_viz.server.jobs import Job, JobProgress
from hule_viz.server.viewer.zwidth_maps import MapTarget, MapView, bracket_of

__all__ = ["MapSweep"]


class MapSweep:
    """One computation: its job, the points found so far and each value's newest bracket."""

    def __init__(
        self, target: MapTarget, values: list[float], rel_tol: float, coarse: float = 0.0
    ) -> None:
        self.target = target
        self.element = target.element
        self.values = values
        self.model = target.model
        self.rel_tol = rel_tol
        self.coarse = 100.0 * coarse if coarse > rel_tol else 0.0
        """The coarse pass's resolution [%] (0: none)."""
        self.points: list[tuple[float, float]] = []  # (value, k_max) as each search ends
        self.bands: dict[float, tuple[float, float, float]] = {}  # value: (lo, hi, resolution)
        self.version = 0
        """Counts the points and brackets received (the tab redraws when it changes)."""
        self.job: Job | None = None
        self._progress: JobProgress | None = None
        self._lock = threading.Lock()

    def on_point(self, value: float, k_max: float | None, _k_stable: float | None) -> None:
        """A value's search ended: keep its point and show it as the job's partial result."""
        if k_max is not None and math.isfinite(k_max):
            with self._lock:
                self.points.append((float(value), float(k_max)))
                self.version += 1
        self._publish()

    def on_band(self, point: dict[str, Any]) -> None:
        """A value's bracket reached a pass's resolution (coarse, then final): keep it."""
        bracket = bracket_of(point)
        if bracket is not None:
            value, lo, hi = bracket
            with self._lock:
                self.bands[value] = (lo, hi, float(point.get("resolution") or self.rel_tol))
                self.version += 1
        self._publish()

    def _publish(self) -> None:
        if self._progress is None:
            return
        with self._lock:
            pts = [{"value": v, "k_max": k} for v, k in sorted(self.points)]
            bands = [{"value": v, "lo": lo, "hi": hi, "resolution": r}
                     for v, (lo, hi, r) in sorted(self.bands.items())]  # fmt: skip
        self._progress.publish(
            {"element": self.element, "model": self.model, "points": pts, "bands": bands}
        )

    def _brackets(self) -> list[tuple[float, tuple[float, float, float]]]:
        with self._lock:
            return sorted(self.bands.items())

    def known(self) -> list[tuple[float, float, float]]:
        """[(value, lo, hi) [N/m]]: the newest bracket of every value that has one, sorted."""
        return [(v, lo, hi) for v, (lo, hi, _r) in self._brackets()]

    def view(self, source: str) -> MapView | None:
        """The map as far as it is known: every value's newest bracket (None before every
        value has one); ``coarse`` set while any value is still at a coarser resolution."""
        items = self._brackets()
        if len(items) < len(self.values):
            return None
        band = [(v, lo, hi) for v, (lo, hi, _r) in items]
        coarse = max(r for _v, (_lo, _hi, r) in items)
        curve = [(v, lo) for v, lo, _hi in band]
        return MapView(curve, source, band, coarse if coarse > self.rel_tol else None)
