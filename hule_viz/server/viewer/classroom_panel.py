"""The projector's page: a read-only view of the session the teacher put on the projector.

:class:`ProjectorView` builds, on one browser (a Viser client), the 3D scene
(:class:`~hule_viz.server.viewer.overlays.SceneOverlays`, without the draggable hand target),
the readout with the light (:func:`~hule_viz.server.viewer.status.status_html`) and the traces
(:class:`~hule_viz.server.viewer.plots.TracePlots`, without its window and export buttons):
no input of any kind. It follows the session ``pick()`` names, and rebuilds when the teacher
chooses another one. Its updates run in Viser's event-loop thread, as the live page's do.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import logging
import threading
from collections.abc import Callable
from typing import Any

from hule_viz.server.viewer.overlays import SceneOverlays
from hule_viz.server.viewer.plots import TracePlots
from hule_viz.server.viewer.status import status_html

__all__ = ["ProjectorView"]

log = logging.getLogger(__name__)


class ProjectorView:
    """The read-only view on ``client`` of the session ``pick()`` returns.

    Args:
        server: the Viser server.
        client: the projector's browser.
        pick: ``() -> (sid, runtime, title)`` of the session on the projector (sid None:
            none chosen).
        hz: scene update rate [Hz] (traces at half of it, the readout at 4 Hz).
    """

    def __init__(
        self,
        server: Any,
        client: Any,
        pick: Callable[[], tuple[str | None, Any, str]],
        hz: float = 30.0,
    ) -> None:
        self.server = server
        self.client = client
        self.pick = pick
        self.hz = float(hz)
        self.sid: str | None = "?"
        self.rt: Any = None
        self.overlays: SceneOverlays | None = None
        self.plots: TracePlots | None = None
        self.status: Any = None
        self.title: Any = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="hule-projector", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop following (idempotent)."""
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=5.0)

    # ------------------------------------------------------------------ building
    def _build(self, sid: str | None, rt: Any, title: str) -> None:
        c = self.client
        c.gui.reset()
        c.scene.reset()
        self.overlays = self.plots = None
        c.gui.configure_theme(control_width="large", show_share_button=False,
                              brand_color=(40, 95, 170), titlebar_content=None)  # fmt: skip
        self.sid, self.rt = sid, rt
        if sid is None or rt is None:
            self.title = c.gui.add_markdown(
                "### Projector\nNo session on the projector yet: the teacher picks one on the "
                "dashboard."
            )
            return
        self.title = c.gui.add_markdown(f"### Projector: {title}\nRead-only view of `{sid}`.")
        self.status = c.gui.add_html(status_html(rt.state()))
        c.scene.set_up_direction("+z")
        c.camera.position = (0.78, -0.72, 0.02)
        c.camera.look_at = (0.16, 0.02, -0.27)
        self.overlays = SceneOverlays(rt, c)
        self.overlays.hand_ctl.remove()  # the draggable target is an input: not here
        self.plots = TracePlots(rt, c, window_s=10.0, points=300)
        for handle in (self.plots.dd_window, self.plots.bg):
            handle.remove()  # the window and export buttons are inputs too

    # ------------------------------------------------------------------ updating
    def _on_loop(self, fn: Callable[..., Any], *args: Any) -> Any:
        loop = self.server.get_event_loop()
        fut: concurrent.futures.Future[Any] = concurrent.futures.Future()

        def run() -> None:
            try:
                fut.set_result(fn(*args))
            except BaseException as exc:
                fut.set_exception(exc)

        loop.call_soon_threadsafe(run)
        return fut.result(5.0)

    def _tick(self, n: int) -> None:
        sid, rt, title = self.pick()
        if sid != self.sid or rt is not self.rt:
            self._build(sid, rt, title)
            return
        if self.overlays is None or rt is None:
            return
        with self.client.atomic():
            self.overlays.update(rt.snapshot)
        if n % 2 == 0 and self.plots is not None:
            path = self.plots.update()
            if path is not None:
                self.overlays.set_hand_path(path)
        if n % max(1, round(self.hz / 4.0)) == 0 and self.status is not None:
            self.status.content = status_html(rt.state())
            self.overlays.sync_geometry()

    def _run(self) -> None:
        n = 0
        while not self._stop.wait(1.0 / self.hz):
            try:
                self._on_loop(self._tick, n)
            except Exception:
                if self._stop.is_set():
                    break
                log.exception("projector update failed")
                with contextlib.suppress(Exception):
                    self._stop.wait(1.0)
            n += 1
