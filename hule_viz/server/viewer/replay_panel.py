"""The "Slow motion and instant replay" folder: the live time scale, and the last seconds of the
session drawn again, the 3D scene and the traces, as slowly as a person needs.

**Time scale** sets the live session's simulated time per wall-clock time
(``set_options time_scale``, :data:`hule_viz.commands.TIME_SCALE_RANGE`): at 0.05 a 90 Hz
contact buzz is a 4.5 Hz wobble; the control steps are the same numbers at any scale.

**Replay the last 2 s at 0.05x** appears once the session had a contact, a safety cut or a
divergence: it plays twenty times slower the 2 s that end :data:`AFTER_EVENT_S` after the
latest of them (or now, when that is sooner), copied from the runtime's rings
(:class:`~hule_viz.server.replay.ReplayWindow`) once that moment has passed, so the copy
outlives a reset (the scenario starting again). **Scrub the last 10 s** copies the last 10 s
and holds the newest moment; the **Replay time** slider moves through them, **Replay** plays
from there at 0.05x, pauses, or goes **Back to live**. While a replay is shown the scene, the
wall's colour, the hand's path and this folder's two plots (contact force; both energies
against -eps) show the replayed moment; the live session runs on, and the rest of the page
follows it. **Export the window (.mcap)** writes the copied window as a recording in the
Recordings folder.
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import viser
import viser.uplot as uplot

from hule_viz.commands import TIME_SCALE_RANGE
from hule_viz.server.replay import ReplayWindow
from hule_viz.server.runtime import LiveRuntime
from hule_viz.server.viewer.actions import Actions
from hule_viz.session import Snapshot

__all__ = [
    "AFTER_EVENT_S",
    "EVENT_SPEED",
    "EVENT_WINDOW_S",
    "LABELS",
    "SCRUB_WINDOW_S",
    "ReplayPanel",
]

log = logging.getLogger(__name__)

EVENT_WINDOW_S = 2.0
"""Simulated time the event button replays [s]."""
EVENT_SPEED = 0.05
"""Its replay speed (simulated time per wall-clock time)."""
AFTER_EVENT_S = 0.5
"""How much of the event's aftermath the event window keeps [s] (the rest leads up to it)."""
SCRUB_WINDOW_S = 10.0
"""Simulated time the scrub button copies [s]."""
PLOT_POINTS = 600
"""Samples per replay plot series."""

LABELS = {
    "time_scale": "Time scale",
    "event": "Replay the last 2 s at 0.05x",
    "scrub": "Scrub the last 10 s",
    "slider": "Replay time [s]",
    "control": "Replay",
    "play": "Play at 0.05x",
    "pause": "Pause",
    "live": "Back to live",
    "export": "Export the window (.mcap)",
}
"""The labels of the folder's controls (what a person, or a browser test, looks for)."""


def _set(handle: Any, prop: str, value: Any) -> None:
    """Set a GUI property only when it changes (each assignment is a message to every
    browser, and re-renders the element: a button under a pointer would never hold still)."""
    if getattr(handle, prop) != value:
        setattr(handle, prop, value)


def _axes(ylabel: str) -> tuple[uplot.Axis, uplot.Axis]:
    return ({"label": "t [s]"}, {"label": ylabel, "size": 56})


class ReplayPanel:
    """The folder, built in the current GUI container; a page panel (:meth:`sync`).

    Args:
        runtime: the live runtime.
        server: the Viser server (or a client handle: its ``gui``).
        actions: command submission.
        recordings_dir: where **Export** writes (the Recordings folder).
    """

    def __init__(
        self, runtime: LiveRuntime, server: Any, actions: Actions, recordings_dir: str | Path
    ) -> None:
        self.rt = runtime
        self.act = actions
        self.recordings_dir = Path(recordings_dir)
        self.window: ReplayWindow | None = None
        self.cursor = 0.0  # simulated time shown [s]
        self.speed = EVENT_SPEED
        self.playing = False
        self._play_from = (0.0, 0.0)  # (wall clock [perf s], simulated time [s]) at Play
        self._lock = threading.Lock()
        self.event: tuple[str, float] | None = None
        """The latest contact, safety cut or divergence: (what, simulated time [s])."""
        self.held: tuple[tuple[str, float], ReplayWindow] | None = None
        """The latest event's 2 s, copied once they passed: (event, window)."""
        self._plotted = -1
        self.exported: Path | None = None
        st = runtime.state()
        gui = server.gui
        lo, hi = TIME_SCALE_RANGE
        with gui.add_folder("Slow motion and instant replay"):
            gui.add_markdown(
                "**Slow motion.** The time scale is simulated time per wall-clock time: at "
                "0.05 a 90 Hz buzz is a 4.5 Hz wobble. The 1 kHz steps are the same at any "
                "scale. **Replay** draws the last seconds again, scene and traces, while the "
                "session runs on."
            )
            self.sl_scale = gui.add_slider(
                LABELS["time_scale"], lo, hi, 0.01, float(st.get("time_scale", 1.0))
            )
            self.md_event = gui.add_markdown(" ")
            self.b_event = gui.add_button(
                LABELS["event"], icon=viser.Icon.PLAYER_TRACK_PREV, color="red", visible=False
            )
            self.b_scrub = gui.add_button(LABELS["scrub"], icon=viser.Icon.HISTORY)
            self.sl_t = gui.add_slider(LABELS["slider"], 0.0, 1.0, 0.001, 0.0, visible=False)
            self.bg = gui.add_button_group(
                LABELS["control"], (LABELS["play"], LABELS["pause"], LABELS["live"]),
                visible=False,
            )  # fmt: skip
            self.b_export = gui.add_button(
                LABELS["export"], icon=viser.Icon.DEVICE_FLOPPY, visible=False
            )
            self.md_state = gui.add_markdown(" ")
            z, t = np.zeros(2), np.array([0.0, 1e-3])
            xs: dict[str, uplot.Scale] = {"x": {"time": False}}
            self.plot_f = gui.add_uplot(
                (t, z),
                ({"label": "t [s]"}, {"label": "f_c [N]", "stroke": "#d62728", "width": 1.5}),
                title="replay: contact force f_c [N]", scales=xs, axes=_axes("N"), aspect=2.4,
                visible=False,
            )  # fmt: skip
            self.plot_E = gui.add_uplot(
                (t, z, z, z),
                (
                    {"label": "t [s]"},
                    {"label": "E_meas [mJ] (measured)", "stroke": "#1f77b4", "width": 1.5},
                    {"label": "E_c [mJ] (port)", "stroke": "#ff7f0e", "width": 1.2},
                    {"label": "-eps", "stroke": "#e08080", "width": 1, "dash": (2, 3)},
                ),
                title="replay: wall energy [mJ] (passive: stays above -eps)", scales=xs,
                axes=_axes("mJ"), aspect=2.4, visible=False,
            )  # fmt: skip
        self.sl_scale.on_update(self._on_scale)
        self.b_event.on_click(lambda e: self.replay_event(e))
        self.b_scrub.on_click(lambda e: self.scrub(e))
        self.sl_t.on_update(self._on_slider)
        self.bg.on_click(self._on_control)
        self.b_export.on_click(lambda e: self.export(e))

    # ------------------------------------------------------------------ state
    @property
    def active(self) -> bool:
        """True while a replay is shown instead of the live session."""
        return self.window is not None

    def current(self) -> tuple[Snapshot, dict[str, Any]] | None:
        """What the scene shows now: (snapshot, state at that moment) of the replay, advanced
        by the wall clock while it plays; None when the page shows the live session."""
        with self._lock:
            w = self.window
            if w is None:
                return None
            if w.layout is not self.rt.layout:  # the session was rebuilt: other bodies
                self.window, self.playing = None, False
                return None
            if self.playing:
                wall0, sim0 = self._play_from
                self.cursor = sim0 + self.speed * (time.perf_counter() - wall0)
                if self.cursor >= w.t_end:
                    self.cursor, self.playing = w.t_end, False
            t = self.cursor
        return w.snapshot(t), w.status(t)

    # ------------------------------------------------------------------ commands
    def _on_scale(self, event: Any) -> None:
        if event.client_id is None:  # set from Python (sync): no feedback loop
            return
        self.act.touch("time_scale")
        self.act.submit(event, "set_options", controls=("time_scale",),
                        time_scale=float(self.sl_scale.value))  # fmt: skip

    def _start(self, window: ReplayWindow, *, at: float, play: bool, speed: float) -> None:
        with self._lock:
            self.window = window
            self.speed = speed
            self.cursor = at
            self.playing = play
            self._play_from = (time.perf_counter(), at)
        self._plotted = -1
        s = self.sl_t
        s.max = max(float(s.max), window.t_end)
        s.min = window.t_start
        s.max = window.t_end
        s.value = min(max(at, window.t_start), window.t_end)
        for h in (self.sl_t, self.bg, self.b_export, self.plot_f, self.plot_E):
            _set(h, "visible", True)
        scales: dict[str, uplot.Scale] = {"x": {"time": False, "range": (window.t_start,
                                                                       window.t_end)}}  # fmt: skip
        self.plot_f.scales = scales
        self.plot_E.scales = scales
        self.exported = None

    def replay_event(self, event: Any = None) -> bool:
        """Replay the 2 s around the latest event at 0.05x; False when there is none."""
        ev, held = self.event, self.held
        if held is not None and (ev is None or held[0] == ev):
            w: ReplayWindow | None = held[1]
        elif ev is not None:
            w = self._capture_event(ev)
        else:
            self.act.notify(event, "No replay", "no contact, safety cut or divergence yet")
            return False
        if w is None:
            self.act.notify(event, "No replay", "the session has no rows of that moment now")
            return False
        self._start(w, at=w.t_start, play=True, speed=EVENT_SPEED)
        return True

    def _capture_event(self, ev: tuple[str, float]) -> ReplayWindow | None:
        what, t_ev = ev
        end = min(t_ev + AFTER_EVENT_S, float(self.rt.snapshot.t))
        return ReplayWindow.capture(self.rt, EVENT_WINDOW_S, end=end,
                                    reason=f"{what} at t = {t_ev:.3f} s")  # fmt: skip

    def scrub(self, event: Any = None) -> bool:
        """Copy the last 10 s and hold the newest moment; False when there are no rows."""
        w = ReplayWindow.capture(self.rt, SCRUB_WINDOW_S, reason="scrub the last 10 s")
        if w is None:
            self.act.notify(event, "No replay", "no steps since the last reset")
            return False
        self._start(w, at=w.t_end, play=False, speed=EVENT_SPEED)
        return True

    def _on_slider(self, event: Any) -> None:
        if event.client_id is None:
            return
        self.seek(float(self.sl_t.value))

    def seek(self, t: float) -> None:
        """Show simulated time ``t`` [s] of the replay (paused there)."""
        with self._lock:
            if self.window is None:
                return
            self.cursor = min(max(t, self.window.t_start), self.window.t_end)
            self.playing = False

    def play(self) -> None:
        """Play the replay from the moment shown (from its start when at its end) at 0.05x."""
        with self._lock:
            w = self.window
            if w is None:
                return
            if self.cursor >= w.t_end:
                self.cursor = w.t_start
            self.speed = EVENT_SPEED
            self._play_from = (time.perf_counter(), self.cursor)
            self.playing = True

    def back_to_live(self) -> None:
        """Stop replaying: the page shows the live session again."""
        with self._lock:
            self.window = None
            self.playing = False
        for h in (self.sl_t, self.bg, self.b_export, self.plot_f, self.plot_E):
            _set(h, "visible", False)
        _set(self.md_state, "content", " ")

    def _on_control(self, event: Any) -> None:
        value = str(self.bg.value)
        if value == LABELS["play"]:
            self.play()
        elif value == LABELS["pause"]:
            with self._lock:
                self.playing = False
        elif value == LABELS["live"]:
            self.back_to_live()

    def export(self, event: Any = None) -> threading.Thread | None:
        """Write the replayed window as a ``.mcap`` recording (a background thread)."""
        w = self.window
        if w is None:
            return None

        def run() -> None:
            try:
                self.exported = w.export(self.recordings_dir)
            except Exception as exc:
                log.exception("replay export failed")
                self.act.notify(event, "Export failed", str(exc))
                return
            self.act.notify(event, "Exported", f"the window is {self.exported}", error=False)

        th = threading.Thread(target=run, name="hule-replay-export", daemon=True)
        th.start()
        return th

    # ------------------------------------------------------------------ updates
    def sync(self, st: dict[str, Any]) -> None:
        """Follow the session (viewer thread, at the page's sync rate): the time scale, and the
        latest contact, safety cut or divergence that the event button replays."""
        if self.window is None and self.sl_t.visible:  # a replay ended by a rebuild
            self.back_to_live()
        if self.held is not None and self.held[1].layout is not self.rt.layout:
            self.held = None  # drawn with other bodies than the scene has now
        refused = self.act.take_refused("time_scale")
        scale = float(st.get("time_scale", 1.0))
        if refused or (scale != self.sl_scale.value and not self.act.busy("time_scale")):
            self.sl_scale.value = scale
        self._find_event(st)

    def _find_event(self, st: dict[str, Any]) -> None:
        now = float(st["t"])
        if self.event is not None and (self.event[1] > now or now - self.event[1] > SCRUB_WINDOW_S):
            self.event = None  # a reset since, or out of the rings' reach
        cut = st.get("safety_cut")
        if st.get("diverged"):
            self.event = ("divergence", now)
        elif isinstance(cut, dict):
            self.event = ("safety cut", float(cut["t"]))
        else:
            cols, rows = self.rt.trace_window(0.3)
            name = "delta" if "delta" in cols else "f_c"
            if len(rows) > 1 and name in cols:
                inside = rows[:, cols.index(name)] > 0.0
                onsets = np.flatnonzero(inside[1:] & ~inside[:-1]) + 1
                if len(onsets):
                    self.event = ("contact", float(rows[onsets[-1], 0]))
        ev = self.event
        # copy the event's 2 s once they passed (or the session stopped): it outlives a reset
        stopped = bool(st.get("paused")) or bool(st.get("diverged"))
        new = ev is not None and (self.held is None or self.held[0] != ev)
        if ev is not None and new and (now >= ev[1] + AFTER_EVENT_S or stopped):
            w = self._capture_event(ev)
            if w is not None:
                self.held = (ev, w)
        held = self.held
        _set(self.b_event, "visible", ev is not None or held is not None)
        if ev is not None:
            text = f"Latest: {ev[0]} at t = {ev[1]:.3f} s."
        elif held is not None:
            text = f"Held: {held[0][0]} at t = {held[0][1]:.3f} s, before the last reset."
        else:
            text = " "
        _set(self.md_event, "content", text)

    def update(self) -> np.ndarray | None:
        """Redraw the slider, the readout and the plots (viewer thread, at the trace rate);
        returns the hand's path up to the moment shown (k, 3) [m], or None when live."""
        w = self.window
        if w is None:
            return None
        with self._lock:
            t, playing, speed = self.cursor, self.playing, self.speed
        i = w.index(t)
        if float(self.sl_t.value) != round(w.t[i], 3):
            self.sl_t.value = round(float(w.t[i]), 3)
        st = w.status(t)
        mode = f"playing at {speed:g}x" if playing else "paused"
        cut = st["safety_cut"]
        text = (
            f"**Replay** ({mode}) of {w.reason}: t = {w.t[i]:.3f} s of "
            f"[{w.t_start:.3f}, {w.t_end:.3f}] s; f_c = {w.column('f_c')[i]:.1f} N, "
            f"E_meas = {st['E_meas'] * 1e3:.3f} mJ, E_c = {st['E_c'] * 1e3:.3f} mJ"
            + (f"; safety cut at t = {cut['t']:.3f} s: {cut['reason']}" if cut else "")
            + ". The session runs on live."
            + (f" Exported to `{self.exported}`." if self.exported else "")
        )
        _set(self.md_state, "content", text)
        if i != self._plotted:
            self._plot(w, i)
        x = np.stack([w.column(f"x{k}")[: i + 1] for k in range(3)], axis=1)
        step = max(1, len(x) // 400)
        path = x[::-1][::step][::-1]
        return path if len(path) >= 2 else None

    def _plot(self, w: ReplayWindow, i: int) -> None:
        self._plotted = i
        step = max(1, len(w.rows) // PLOT_POINTS)
        sel = np.arange(0, i + 1, step)
        if len(sel) < 2:
            sel = np.array([0, min(1, len(w.rows) - 1)])
        t = w.t[sel]
        eps = -1e3 * w.eps_meas[sel]
        e_c = 1e3 * w.column("E_c")[sel]
        e_meas = 1e3 * w.column("E_meas")[sel] if "E_meas" in w.columns else e_c
        self.plot_f.data = (t, w.column("f_c")[sel])
        self.plot_E.data = (t, e_meas, e_c, eps)
