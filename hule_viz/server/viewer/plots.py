"""The trace plots: contact force, the wall's energy (eq. 27) where the device measures it and at
the true port, position and orientation error, over a selectable window (:data:`WINDOWS`) of the
runtime's trace ring.

The energy plot draws both energies of the wall: E_meas, eq. 27 on the measured penetration the
wall force is computed from and the force commanded (what the device's own passivity observer
can compute: the paper's Fig. 4 energy), and E_c, the same integral on the true handle motion
(a simulation-only view), with 0 and the tolerance -eps of the energy the light judges
(:func:`~hule_viz.server.viewer.status.light_of`). Its title names that energy. A trace without
an ``E_meas`` column takes its older name ``E_hat``.

The plots are uPlot charts created once; each update replaces their data with a decimated
window (about ``points`` samples per series), and only when the trace has new rows. **Freeze**
keeps the window on screen (the session runs on) until **Resume**; **CSV** and **PNG** send the
visible window to the browser that asked: the CSV every trace column at every control step of
the window (:attr:`LiveRuntime.columns`), the PNG the four plots drawn by matplotlib.
"""

from __future__ import annotations

import io
import logging
from typing import Any

import numpy as np
import viser.uplot as uplot

from hule_viz.server.runtime import LiveRuntime
from hule_viz.server.viewer.status import light_of

__all__ = [
    "ENERGY_LABELS",
    "WINDOWS",
    "TracePlots",
    "energy_title",
    "judged_eps",
    "trace_csv",
    "trace_png",
]

log = logging.getLogger(__name__)

WINDOWS: dict[str, float] = {"2 s": 2.0, "10 s": 10.0, "30 s": 30.0}
"""The windows a person can pick [s]."""


def _axes(ylabel: str) -> tuple[uplot.Axis, uplot.Axis]:
    return ({"label": "t [s]"}, {"label": ylabel, "size": 56})


def _series(*items: tuple[str, str]) -> tuple[uplot.Series, ...]:
    out: list[uplot.Series] = [{"label": "t [s]"}]
    out += [{"label": lb, "stroke": c, "width": 1.5} for lb, c in items]
    return tuple(out)


ENERGY_LABELS = {
    "E_meas": "E_meas [mJ] measured (encoders, commanded force)",
    "E_c": "E_c [mJ] port (true handle motion, simulation only)",
}
"""The energy plot's legend names: where each energy is measured."""


def energy_title(st: dict[str, Any]) -> str:
    """The energy plot's title for status ``st``: eq. 27 and the energy the light judges."""
    judged = "E_meas (measured)" if light_of(st)["energy"] == "measured" else "E_c (port)"
    return f"wall energy, eq. 27 [mJ]: the light judges {judged}, active below -eps"


def judged_eps(st: dict[str, Any]) -> float:
    """The tolerance eps [J] of the energy the light judges in status ``st``."""
    if light_of(st)["energy"] == "measured" and "eps_meas" in st:
        return float(st["eps_meas"])
    return float(st["eps"])


def _measured_column(ix: dict[str, int]) -> int | None:
    """The trace column of the measured energy (``E_meas``, formerly ``E_hat``), or None."""
    for name in ("E_meas", "E_hat"):
        if name in ix:
            return ix[name]
    return None


def _energy_series(has_meas: bool) -> tuple[uplot.Series, ...]:
    """The energy plot's series: E_meas (hidden when the trace has no such column), E_c, 0 and
    the judged energy's -eps."""
    return (
        {"label": "t [s]"},
        {"label": ENERGY_LABELS["E_meas"], "stroke": "#ff7f0e", "width": 1.8, "show": has_meas},
        {"label": ENERGY_LABELS["E_c"], "stroke": "#1f77b4", "width": 1.5},
        {"label": "0", "stroke": "#444", "width": 1, "dash": (4, 4)},
        {"label": "-eps", "stroke": "#e08080", "width": 1, "dash": (2, 3)},
    )


def _derived(cols: list[str], rows: np.ndarray) -> dict[str, np.ndarray]:
    """The plotted series of ``rows``: t [s], f_c [N], E_c and E_meas [mJ] (E_meas all NaN
    without its column), e_x/y/z [mm], |e_o| [deg]."""
    ix = {c: i for i, c in enumerate(cols)}
    x = rows[:, [ix["x0"], ix["x1"], ix["x2"]]]
    err = (rows[:, [ix["x_d0"], ix["x_d1"], ix["x_d2"]]] - x) * 1e3
    e_o = np.degrees(np.linalg.norm(rows[:, [ix["e_o0"], ix["e_o1"], ix["e_o2"]]], axis=1))
    j = _measured_column(ix)
    return {
        "t": rows[:, ix["t"]],
        "f_c": rows[:, ix["f_c"]],
        "E_c": rows[:, ix["E_c"]] * 1e3,
        "E_meas": rows[:, j] * 1e3 if j is not None else np.full(len(rows), np.nan),
        "e": err,
        "e_o": e_o,
        "x": x,
    }


def trace_csv(cols: list[str], rows: np.ndarray) -> bytes:
    """``rows`` (k, len(cols)) as CSV with a header of the column names."""
    buf = io.StringIO()
    np.savetxt(buf, rows, delimiter=",", header=",".join(cols), comments="", fmt="%.9g")
    return buf.getvalue().encode()


def trace_png(
    cols: list[str], rows: np.ndarray, eps_mj: float, title: str = "wall energy, eq. 27 [mJ]"
) -> bytes:
    """The four plots of ``rows`` as a PNG (matplotlib, no display); ``eps_mj`` the judged
    energy's tolerance [mJ], ``title`` the energy plot's."""
    from matplotlib.figure import Figure

    d = _derived(cols, rows)
    fig = Figure(figsize=(7.0, 8.0), dpi=110, layout="constrained")
    ax = fig.subplots(4, 1, sharex=True)
    ax[0].plot(d["t"], d["f_c"], color="#d62728")
    ax[0].set_ylabel("f_c [N]")
    if np.isfinite(d["E_meas"]).any():
        ax[1].plot(d["t"], d["E_meas"], color="#ff7f0e", label=ENERGY_LABELS["E_meas"])
    ax[1].plot(d["t"], d["E_c"], color="#1f77b4", label=ENERGY_LABELS["E_c"])
    ax[1].axhline(0.0, color="#444", ls="--", lw=1)
    ax[1].axhline(-eps_mj, color="#e08080", ls=":", lw=1, label="-eps")
    ax[1].set_ylabel("energy [mJ]")
    ax[1].set_title(title, fontsize=9)
    ax[1].legend(loc="best", fontsize=7)
    for j, (lb, c) in enumerate((("e_x", "#d62728"), ("e_y", "#2ca02c"), ("e_z", "#1f77b4"))):
        ax[2].plot(d["t"], d["e"][:, j], color=c, label=lb)
    ax[2].set_ylabel("x_d - x [mm]")
    ax[2].legend(loc="best", fontsize=8)
    ax[3].plot(d["t"], d["e_o"], color="#9467bd")
    ax[3].set_ylabel("|e_o| [deg]")
    ax[3].set_xlabel("t [s]")
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


class TracePlots:
    """The window, freeze and export controls and the four trace plots, built in the current
    GUI container.

    Args:
        runtime: the live runtime whose trace ring is drawn.
        server: the Viser server (or a client handle: its ``gui``).
        window_s: initial window [s] (one of :data:`WINDOWS`, else the nearest).
        points: samples per series sent to the page.
    """

    def __init__(self, runtime: LiveRuntime, server: Any, *, window_s: float, points: int) -> None:
        self.rt = runtime
        self.points = points
        label = min(WINDOWS, key=lambda k: abs(WINDOWS[k] - window_s))
        self.window_s = WINDOWS[label]
        self.frozen = False
        self._frozen_full: tuple[list[str], np.ndarray] | None = None
        self._key: tuple[int, float, float] = (0, -1.0, 0.0)
        gui = server.gui
        self.dd_window = gui.add_dropdown("Window", tuple(WINDOWS), initial_value=label)
        self.bg = gui.add_button_group("Traces", ("Freeze", "CSV", "PNG"))
        self.md_state = gui.add_markdown("Live: the plots follow the session.")
        self.dd_window.on_update(lambda _e: self.set_window(WINDOWS[str(self.dd_window.value)]))
        self.bg.on_click(self._on_click)
        z = np.zeros(2)
        t = np.array([0.0, 1e-3])
        xs: dict[str, uplot.Scale] = {"x": {"time": False}}
        self.plot_f = gui.add_uplot(
            (t, z), _series(("f_c [N]", "#d62728")), title="contact force f_c [N]",
            scales=xs, axes=_axes("N"), aspect=2.2,
        )  # fmt: skip
        self._title = energy_title(runtime.published)
        self._has_meas = _measured_column({c: i for i, c in enumerate(runtime.columns)}) is not None
        self.plot_E = gui.add_uplot(
            (t, z, z, z, z),
            _energy_series(self._has_meas),
            title=self._title,
            scales=xs,
            axes=_axes("mJ"),
            aspect=2.0,
        )
        self.plot_p = gui.add_uplot(
            (t, z, z, z),
            _series(("e_x [mm]", "#d62728"), ("e_y [mm]", "#2ca02c"), ("e_z [mm]", "#1f77b4")),
            title="position error x_d - x [mm]",
            scales=xs,
            axes=_axes("mm"),
            aspect=2.2,
        )
        self.plot_o = gui.add_uplot(
            (t, z), _series(("|e_o| [deg]", "#9467bd")), title="orientation error [deg]",
            scales=xs, axes=_axes("deg"), aspect=2.2,
        )  # fmt: skip

    @property
    def decimate(self) -> int:
        """Rows per plotted sample."""
        return max(1, round(self.window_s / self.rt.T / self.points))

    def set_window(self, seconds: float) -> None:
        """Show the last ``seconds`` [s] (redrawn at the next update, frozen or not)."""
        self.window_s = float(seconds)
        self._key = (0, -1.0, 0.0)
        if self.frozen and self._frozen_full is not None:
            self._draw(*self._visible(self._frozen_full))

    def freeze(self, on: bool) -> None:
        """Keep the visible window on screen (True) or follow the session again (False)."""
        self.frozen = bool(on)
        if on:
            self._frozen_full = self.rt.trace_window(max(WINDOWS.values()))
            rows = self._frozen_full[1]
            t = f"{rows[-1, 0]:.3f} s" if len(rows) else "the start"
            self.md_state.content = f"Frozen at t = {t} (the session runs on): press Resume."
        else:
            self._frozen_full = None
            self._key = (0, -1.0, 0.0)
            self.md_state.content = "Live: the plots follow the session."
        self.bg.options = ("Resume" if on else "Freeze", "CSV", "PNG")

    def _visible(self, full: tuple[list[str], np.ndarray]) -> tuple[list[str], np.ndarray]:
        """The part of ``full`` (every row) inside the window, at every control step."""
        cols, rows = full
        k = max(1, round(self.window_s / self.rt.T))
        return cols, rows[-k:]

    def visible_window(self) -> tuple[list[str], np.ndarray]:
        """The window on screen at every control step: (columns, rows (k, width))."""
        if self.frozen and self._frozen_full is not None:
            return self._visible(self._frozen_full)
        return self.rt.trace_window(self.window_s)

    def _on_click(self, event: Any) -> None:
        value = str(self.bg.value)
        if value in ("Freeze", "Resume"):
            self.freeze(value == "Freeze")
            return
        cols, rows = self.visible_window()
        client = getattr(event, "client", None)
        if client is None or len(rows) == 0:
            return
        t0 = rows[0, cols.index("t")]
        name = f"hule_trace_t{t0:.3f}-{rows[-1, cols.index('t')]:.3f}s"
        try:
            if value == "CSV":
                client.send_file_download(
                    f"{name}.csv", trace_csv(cols, rows), save_immediately=True
                )
            elif value == "PNG":
                st = self.rt.published
                png = trace_png(cols, rows, judged_eps(st) * 1e3, energy_title(st))
                client.send_file_download(f"{name}.png", png, save_immediately=True)
        except Exception:
            log.exception("trace export failed")

    def update(self) -> np.ndarray | None:
        """Redraw from the newest window; returns the hand positions (k, 3) [m] drawn, or None
        when nothing new arrived (paused, just reset, or frozen)."""
        if self.frozen:
            return None
        cols, rows = self.rt.trace_window(self.window_s, decimate=self.decimate)
        key = (len(rows), float(rows[-1, 0]) if len(rows) else -1.0, self.window_s)
        if len(rows) < 2 or key == self._key:
            return None
        self._key = key
        return self._draw(cols, rows)

    def _draw(self, cols: list[str], rows: np.ndarray) -> np.ndarray | None:
        if len(rows) < 2:
            return None
        if len(rows) > 2 * self.points:
            rows = rows[:: max(1, len(rows) // self.points)]
        d = _derived(cols, rows)
        t = d["t"]
        st = self.rt.published
        eps = judged_eps(st) * 1e3
        zero = np.zeros_like(t)
        title = energy_title(st)
        if title != self._title:
            self._title = title
            self.plot_E.title = title
        has_meas = bool(np.isfinite(d["E_meas"]).any())
        if has_meas != self._has_meas:  # a trace without the measured energy hides its line
            self._has_meas = has_meas
            self.plot_E.series = _energy_series(has_meas)
        e_meas = np.nan_to_num(d["E_meas"], nan=0.0)  # uPlot takes no gaps (NaN)
        self.plot_f.data = (t, d["f_c"])
        self.plot_E.data = (t, e_meas, d["E_c"], zero, zero - eps)
        self.plot_p.data = (t, d["e"][:, 0], d["e"][:, 1], d["e"][:, 2])
        self.plot_o.data = (t, d["e_o"])
        x: np.ndarray = d["x"]
        return x
