"""The Z-width tab's chart: k_max per element value, the band its search has narrowed it to,
and the current setting as a red stem.

A map's value is a bracket [lo, hi] of k_e [N/m]: lo verified passive, hi verified not (the
search of :mod:`hule_viz.analysis.zwidth.search`). The curve is lo (what the sentence quotes
as k_max); the shaded band between lo and hi is how far the boundary is known: within 10 %
while a computation's coarse pass is in, within 2 % once refined, and as wide as the trials
left it when a value's search hit the k_e cap.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["Band", "Curve", "MapPlot"]

Curve = list[tuple[float, float]]
"""[(element value, k [N/m])], sorted by value."""

Band = list[tuple[float, float, float]]
"""[(element value, lo, hi [N/m])], sorted by value: each value's bracket."""

ELEMENT_AXIS = {"damping": ("b_e", "b_e [Ns/m]"), "mass": ("m_d", "m_d [kg]")}
"""Elements the map is drawn for: the live parameter on its x axis and the axis label."""


class MapPlot:
    """The chart, built in the current GUI container of ``gui`` (a Viser GUI API)."""

    def __init__(self, gui: Any) -> None:
        z = np.zeros(2)
        self.plot = gui.add_uplot(
            (np.array([0.0, 1.0]), z, z, z),
            (
                {"label": "value"},
                {"label": "k_max [N/m]", "stroke": "#1f77b4", "width": 2,
                 "fill": "rgba(31,119,180,0.12)"},
                {"label": "your (value, k_e)", "stroke": "#d62728", "width": 3,
                 "points": {"show": False}},
                {"label": "not passive from [N/m]", "stroke": "rgba(31,119,180,0.5)",
                 "width": 1, "dash": [4, 4], "points": {"show": False}},
            ),
            title="Z-width: largest passive k_e [N/m]",
            bands=({"series": (3, 1), "fill": "rgba(31,119,180,0.30)"},),
            scales={"x": {"time": False}},
            axes=({"label": "element value"}, {"label": "k_e [N/m]", "size": 60}),
            aspect=1.4,
        )  # fmt: skip
        self._element = ""

    @property
    def data(self) -> tuple[np.ndarray, ...]:
        """(x, k_max, stem, band top) as drawn."""
        return tuple(self.plot.data)

    def draw(
        self, element: str, band: Band | None, params: dict[str, Any]
    ) -> tuple[float, float, bool] | None:
        """Draw ``band`` and the red stem of the current setting; returns (lo, hi) [N/m] at the
        setting's element value and whether that value is inside the map's range (None
        without a map)."""
        name, label = ELEMENT_AXIS[element]
        value, k_e = float(params[name]), float(params["k_e"])
        out: tuple[float, float, bool] | None = None
        # uPlot cannot take gaps (NaN) in this data: the current setting is drawn as a red stem
        # from 0 up to k_e at the element's value (three samples at the same x)
        if not band:
            hi = max(2.0 * value, 1.0)
            xs = np.array([0.0, value, value, value, hi])
            zero = np.zeros(5)
            self.plot.data = (xs, zero, np.array([0.0, 0.0, k_e, 0.0, 0.0]), zero)
        else:
            cx = np.array([b[0] for b in band])
            lo = np.array([b[1] for b in band])
            top = np.array([b[2] for b in band])
            out = (
                float(np.interp(value, cx, lo)),
                float(np.interp(value, cx, top)),
                bool(cx[0] <= value <= cx[-1]),
            )
            i = int(np.searchsorted(cx, value))
            xs = np.concatenate([cx[:i], [value] * 3, cx[i:]])
            stem = np.zeros(len(xs))
            stem[i + 1] = k_e
            self.plot.data = (xs, np.interp(xs, cx, lo), stem, np.interp(xs, cx, top))
        if element != self._element:
            self._element = element
            self.plot.axes = ({"label": label}, {"label": "k_e [N/m]", "size": 60})
        return out
