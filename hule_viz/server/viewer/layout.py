"""Where the page's two panels sit: either side of the scene, or one column on a narrow screen.

The page opens with the controls docked right and the tabbed panel (Traces, Subsystems,
Lessons, Z-width, Recordings) docked left. On a tablet in portrait (820 x 1180 CSS px) those two
columns leave the 3D scene a strip about 120 px wide, so a page built for one browser watches
the shape of its scene (the aspect of the canvas each camera message reports) and stacks both
panels in one right-hand column when the scene gets too thin:

- two columns -> one column when the scene's width / height is below ``NARROW_ASPECT``;
- one column -> two columns when the scene would keep width / height at least ``WIDE_ASPECT``
  with the second column back. What the second column costs is measured, not assumed: it is
  the scene's growth when it left (device pixels), so the two layouts never flip back and
  forth on one window size.

Viser's own phone layout (a bottom sheet, below 576 CSS px) is untouched. A shared page (one
layout for every browser) keeps two columns: only a page built for one client adapts.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from typing import Any

__all__ = ["NARROW_ASPECT", "WIDE_ASPECT", "PanelLayout"]

log = logging.getLogger(__name__)

NARROW_ASPECT = 0.45
"""Scene width / height below which the panels go into one column (820 x 1180 at two
columns: 0.10; 1366 x 768: 0.67)."""
WIDE_ASPECT = 0.6
"""Scene width / height the two-column layout must keep for the page to go back to it."""
MAIN_WIDTH = 400
"""The controls' column in the two-column layout [CSS px]."""
TABS_WIDTH = 440
"""The tabbed panel's column in the two-column layout [CSS px]."""
COLUMN_WIDTH = 360
"""The one column of the narrow layout [CSS px] (820 px wide: the scene keeps 56 %)."""


class PanelLayout:
    """Lays out the main panel and the tabbed panel of one page, and follows its window.

    Args:
        gui: the page's GUI API (``client.gui`` or ``server.gui``).
        panel: the tabbed panel (a Viser ``PanelHandle``).
        camera: the client's camera handle, whose messages carry the canvas size (None: a
            shared page, which keeps two columns).
    """

    def __init__(self, gui: Any, panel: Any, camera: Any = None) -> None:
        self.gui = gui
        self.panel = panel
        self.narrow = False
        """True while both panels share one column."""
        self._cost: float | None = None
        """The scene's width gained when the tabbed panel joined the controls [device px]."""
        self._last_wide: tuple[int, int] | None = None
        self._pending = False
        self._lock = threading.Lock()
        self._two_columns()
        if camera is not None:
            camera.on_update(self._on_camera)

    def _two_columns(self) -> None:
        self._place(lambda: (self.gui.main_panel.dock_right(),
                             self.gui.main_panel.set_width(MAIN_WIDTH),
                             self.panel.dock_left(), self.panel.set_width(TABS_WIDTH)))  # fmt: skip

    def _one_column(self) -> None:
        self._place(lambda: (self.gui.main_panel.dock_right(),
                             self.gui.main_panel.set_width(COLUMN_WIDTH),
                             self.panel.dock_below(self.gui.main_panel)))  # fmt: skip

    @staticmethod
    def _place(send: Callable[[], object], tries: int = 3) -> None:
        """Send placement messages, again if Viser's queue raced: a camera callback runs on a
        worker thread, and Viser's message buffer can then fail to wake its sender
        ("deque mutated during iteration"); the placements are idempotent."""
        for k in range(tries):
            try:
                send()
                return
            except RuntimeError:
                if k == tries - 1:
                    raise
                log.debug("panel placement raced Viser's sender; sending it again")

    def observe(self, width: int, height: int) -> None:
        """One reading of the scene's size [device px]: switch layouts if it calls for it."""
        if width <= 0 or height <= 0:
            return
        with self._lock:
            aspect = width / height
            if not self.narrow:
                self._last_wide = (width, height)
                if aspect < NARROW_ASPECT:
                    self.narrow, self._pending = True, True
                    log.info("scene %dx%d px: panels in one column", width, height)
                    self._one_column()
                return
            if self._pending and self._last_wide is not None:
                gain = width - self._last_wide[0]
                if gain > 0:  # the first reading with the column gone
                    self._cost = float(gain) if self._cost is None else max(self._cost, gain)
                    self._pending = False
                return
            if self._cost is not None and (width - self._cost) / height >= WIDE_ASPECT:
                self.narrow = False
                log.info("scene %dx%d px: panels either side", width, height)
                self._two_columns()

    def _on_camera(self, camera: Any) -> None:
        self.observe(int(camera.image_width), int(camera.image_height))
