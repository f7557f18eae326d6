"""The live page: builds the panels once and keeps them up to date from one viewer thread.

The viewer never touches the session. GUI callbacks send commands to the runtime (validated at
once, in the callback's thread); one viewer thread reads what the runtime publishes and updates
the page: body poses, wall colour and force arrow at ``scene_hz`` inside ``server.atomic()``,
traces at ``trace_hz``, the Subsystems panel at ``subsystems_hz``, the controls and the Z-width
panel at ``sync_hz``, the readout at ``status_hz``. All GUI and scene handles are created once.
The viewer thread keeps the time; each of its updates runs in Viser's event-loop thread
(:meth:`LiveViewer.on_viser_loop`): Viser wakes the senders of its message buffers with
``asyncio.Event.set()``, which is safe only in that thread, and a pose update pushed from the
viewer thread while a page joined or left failed now and then with "deque mutated during
iteration" (docs/page.md).
By default they are the server's (not per client), so every browser sees the same shared
session: a change made in one browser is applied to the session and shows in all. Built with
``client`` (per-client mode, :mod:`hule_viz.server.clients`), they are that browser's alone and
drive its own session.

Panels (one module each): :mod:`.controls` (run, wall, controller), :mod:`.replay_panel`
(the time scale and instant replay), :mod:`.preset_panel`,
:mod:`.plant_panel` (the device), :mod:`.hand` (the person's intent), :mod:`.overlays` (the
3D scene), :mod:`.plots` (traces), :mod:`.subsystems` (VDC's virtual power flows and mass
estimates), :mod:`.lesson_panel` (the lesson course), :mod:`.zwidth_panel` (the Z-width map and
its computation), :mod:`.status` (the readout).
A panel that wants updates implements :class:`Panel` and is added to :attr:`LiveViewer.panels`.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import logging
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol, TypeVar

import viser

from hule_viz.control import available_controllers
from hule_viz.errors import ParamError
from hule_viz.params import TABLE
from hule_viz.recording import DEFAULT_DIR
from hule_viz.server.jobs import JobManager
from hule_viz.server.runtime import LiveRuntime
from hule_viz.server.viewer.actions import Actions
from hule_viz.server.viewer.controls import RunControls, SessionControls
from hule_viz.server.viewer.device_panel import DevicePanel
from hule_viz.server.viewer.hand import HandPanel
from hule_viz.server.viewer.layout import PanelLayout
from hule_viz.server.viewer.lesson_panel import LessonPanel
from hule_viz.server.viewer.overlays import SceneOverlays
from hule_viz.server.viewer.plant_panel import PlantPanel
from hule_viz.server.viewer.plots import TracePlots
from hule_viz.server.viewer.preset_panel import PresetPanel
from hule_viz.server.viewer.presets import load_presets
from hule_viz.server.viewer.recordings_panel import RecordingsPanel
from hule_viz.server.viewer.replay_panel import ReplayPanel
from hule_viz.server.viewer.status import status_html
from hule_viz.server.viewer.subsystems import SubsystemsPanel
from hule_viz.server.viewer.zwidth_panel import ZwidthPanel

__all__ = ["LiveViewer", "Panel"]

log = logging.getLogger(__name__)

R = TypeVar("R")

LOOP_TIMEOUT_S = 5.0
"""Longest wait for an update handed to Viser's event loop [s]."""


class Panel(Protocol):
    """Something on the page updated at ``trace_hz`` from the runtime's published state."""

    def sync(self, st: dict[str, Any]) -> None:
        """Show ``st`` (:meth:`LiveRuntime.state`); called from the viewer thread."""


class LiveViewer:
    """Builds the page on ``server`` for ``runtime`` and keeps it up to date.

    Args:
        runtime: the live runtime (started or not).
        server: the Viser server.
        client: build the page for this browser alone (per-client mode; None: the server's
            shared page).
        session_label: what the page says it drives (default: the shared session "live").
        scene_hz: pose update rate [Hz] (5-120).
        trace_hz: trace update rate [Hz] (1 to scene_hz).
        subsystems_hz: Subsystems panel update rate [Hz] (1 to scene_hz).
        sync_hz: rate at which the controls, the geometry and the Z-width panel follow the
            session [Hz] (1 to scene_hz).
        status_hz: readout (sim time, real-time factor, lateness, light) update rate [Hz].
        window_s: initial trace window [s] (2, 10 or 30).
        trace_points: samples per trace series sent to the page.
        presets: the classroom presets (default: :func:`load_presets`).
        jobs: the server's job manager for Z-width computations (None: the page's own).
        zwidth_model: the model the page's Z-width button sweeps ("hule7" or "paddle").
        zwidth_values: element values it sweeps, per element (default: the paper's grids).
        zwidth_workers: worker processes of a sweep.
        recordings_dir: the folder the Recordings tab lists (the API's recordings folder).
        allowance: a student's page: their share of the class
            (:class:`~hule_viz.server.classroom.quotas.Allowance`): the Recordings tab lists
            their recordings only, and their Z-width jobs count against their quota.
    """

    def __init__(
        self,
        runtime: LiveRuntime,
        server: viser.ViserServer,
        *,
        client: viser.ClientHandle | None = None,
        session_label: str | None = None,
        scene_hz: float = 45.0,
        trace_hz: float = 40.0,
        subsystems_hz: float = 15.0,
        sync_hz: float = 12.0,
        status_hz: float = 4.0,
        window_s: float = 10.0,
        trace_points: int = 500,
        presets: list[dict[str, Any]] | None = None,
        jobs: JobManager | None = None,
        zwidth_model: str = "hule7",
        zwidth_values: dict[str, list[float]] | None = None,
        zwidth_workers: int = 2,
        recordings_dir: str | Path = DEFAULT_DIR,
        allowance: Any = None,
    ) -> None:
        if not (5.0 <= scene_hz <= 120.0):
            raise ParamError("scene_hz", f"{scene_hz:g} Hz out of range [5, 120]")
        if not (1.0 <= trace_hz <= scene_hz):
            raise ParamError("trace_hz", f"{trace_hz:g} Hz out of range [1, scene_hz]")
        if not (1.0 <= subsystems_hz <= scene_hz):
            raise ParamError("subsystems_hz", f"{subsystems_hz:g} Hz out of range [1, scene_hz]")
        if not (1.0 <= sync_hz <= scene_hz):
            raise ParamError("sync_hz", f"{sync_hz:g} Hz out of range [1, scene_hz]")
        if not (0.1 <= status_hz <= scene_hz):
            raise ParamError("status_hz", f"{status_hz:g} Hz out of range [0.1, scene_hz]")
        if zwidth_model not in TABLE["model"].choices:
            models = ", ".join(TABLE["model"].choices)
            raise ParamError("zwidth_model", f"must be one of {models}")
        self.rt = runtime
        self.server = server
        self.client = client
        self.target: Any = server if client is None else client
        """Where the page is built: the server (shared) or one client (per-client mode)."""
        self.session_label = session_label
        self.scene_hz = scene_hz
        self.trace_hz = trace_hz
        self.subsystems_hz = subsystems_hz
        self.sync_hz = sync_hz
        self.status_hz = status_hz
        self.window_s = window_s
        self.presets = load_presets() if presets is None else presets
        self.actions = Actions(runtime)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._counts = {"scene": 0, "trace": 0, "subsystems": 0}
        self._count_t0 = time.perf_counter()
        self._status_html = ""
        self.recordings_dir = Path(recordings_dir)
        self.allowance = allowance
        self._build(trace_points, jobs, zwidth_model, zwidth_values, zwidth_workers)

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        """Start the update thread (idempotent)."""
        if self._thread is not None and self._thread.is_alive():
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="hule-viewer", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the update thread and a running Z-width computation (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        self.zwidth.close()

    def rates(self) -> dict[str, float]:
        """Scene and trace update rates since the last call [Hz] (as sent by the server)."""
        now = time.perf_counter()
        dt = max(now - self._count_t0, 1e-9)
        out = {f"{k}_hz": v / dt for k, v in self._counts.items()}
        self._counts = dict.fromkeys(self._counts, 0)
        self._count_t0 = now
        return out

    # ------------------------------------------------------------------ building
    def _build(
        self,
        trace_points: int,
        jobs: JobManager | None,
        zwidth_model: str,
        zwidth_values: dict[str, list[float]] | None,
        zwidth_workers: int,
    ) -> None:
        srv, gui, act = self.target, self.target.gui, self.actions
        st = self.rt.state()
        gui.configure_theme(
            control_width="large",
            show_share_button=False,
            brand_color=(40, 95, 170),
            titlebar_content=None,
        )
        srv.scene.set_up_direction("+z")
        # a view from the front right of the person, onto the hand and the wall
        self.overlays = SceneOverlays(self.rt, srv)
        # a view from the front right of the person, onto the hand and the wall
        self.overlays.aim_camera(srv.initial_camera if self.client is None else self.client.camera)
        gui.add_markdown(
            "### HULE: adaptive impedance control against a virtual wall\n"
            "A 7-DoF upper-limb exoskeleton, the paper's VDC controller, and a virtual wall "
            "rendered at 1 kHz. Pick a preset, watch the wall colour and the light, and read "
            "what to try."
        )
        label = self.session_label or (
            "You drive the **shared session** `live`: every browser on this page drives it."
        )
        self.md_session = gui.add_markdown(label)
        self.status = gui.add_html(status_html(st))
        self.run_controls = RunControls(srv, act, st)
        self.replay = ReplayPanel(self.rt, srv, act, self.recordings_dir)
        self.preset_panel = PresetPanel(self.rt, srv, act, self.presets)
        ctrls = list(available_controllers())
        if st["params"]["controller"] not in ctrls:
            ctrls.append(st["params"]["controller"])
        self.controls = SessionControls(srv, act, st, ctrls)
        self.plant = PlantPanel(srv, act, st)
        self.hand = HandPanel(self.rt, srv, act, self.overlays.hand_ctl)
        self.preset_panel.hand = self.hand
        self.device = DevicePanel(srv, act, st)
        self.panel = gui.add_panel()
        """The left panel; a new panel adds its own tab with ``panel.add_tab``."""
        with self.panel.add_tab("Traces", viser.Icon.CHART_LINE):
            self.plots = TracePlots(self.rt, srv, window_s=self.window_s, points=trace_points)
        with self.panel.add_tab("Subsystems", viser.Icon.BINARY_TREE):
            self.subsystems = SubsystemsPanel(self.rt, srv, self.overlays.mj)
        with self.panel.add_tab("Lessons", viser.Icon.SCHOOL):
            self.lessons = LessonPanel(self.rt, srv, act, self.hand)
        with self.panel.add_tab("Z-width", viser.Icon.CHART_AREA):
            self.zwidth = ZwidthPanel(
                self.rt, srv, act, jobs=jobs, model=zwidth_model, values=zwidth_values,
                workers=zwidth_workers,
            )  # fmt: skip
            self.zwidth.allowance = self.allowance
        with self.panel.add_tab("Recordings", viser.Icon.DEVICE_FLOPPY):
            only = self.allowance.recordings if self.allowance is not None else None
            self.recordings = RecordingsPanel(srv, self.recordings_dir, only=only)
        self.layout = PanelLayout(
            gui, self.panel, None if self.client is None else self.client.camera
        )
        """Both panels either side of the scene, or one column on a narrow screen."""
        self.panels: list[Panel] = [
            self.run_controls, self.replay, self.controls, self.plant, self.device,
        ]  # fmt: skip
        """Panels synced from the state at ``trace_hz`` (the Z-width panel and the traces are
        updated beside them)."""

    # ------------------------------------------------------------------ updating
    def on_viser_loop(self, fn: Callable[..., R], *args: Any) -> R:
        """``fn(*args)`` run in Viser's event-loop thread; returns its result (or raises its
        exception) once it ran. Called from that thread, or without a running loop, it runs
        here."""
        loop = self.server.get_event_loop()
        try:
            here = asyncio.get_running_loop() is loop
        except RuntimeError:  # no loop runs in this thread
            here = False
        if here or not loop.is_running():
            return fn(*args)
        fut: concurrent.futures.Future[R] = concurrent.futures.Future()

        def run() -> None:
            if not fut.set_running_or_notify_cancel():
                return
            try:
                fut.set_result(fn(*args))
            except BaseException as exc:
                fut.set_exception(exc)

        loop.call_soon_threadsafe(run)
        try:
            return fut.result(LOOP_TIMEOUT_S)
        except concurrent.futures.TimeoutError:
            fut.cancel()
            raise

    def _tick(self, ready: set[str], last_t: float | None) -> float | None:
        """One update (in Viser's event loop): the poses when the session (or the replay shown
        instead of it) moved or anything is due, then the due slower updates. Returns the
        simulated time shown."""
        shown = self.replay.current()
        snap, moment = (self.rt.snapshot, None) if shown is None else shown
        if snap.t != last_t or ready:
            with self.target.atomic():
                self.overlays.update(snap, moment)
            self._counts["scene"] += 1
            last_t = snap.t
        if ready:
            self._update(ready)
        return last_t

    def _run(self) -> None:
        period = 1.0 / self.scene_hz
        dts = {"trace": 1.0 / self.trace_hz, "subsystems": 1.0 / self.subsystems_hz,
               "sync": 1.0 / self.sync_hz, "status": 1.0 / self.status_hz}  # fmt: skip
        nxt = time.perf_counter()
        due = dict.fromkeys(dts, nxt)
        last_t = None
        while not self._stop.is_set():
            try:
                now = time.perf_counter()
                ready = {k for k, t in due.items() if now >= t}
                if ready or self.replay.active or self.rt.snapshot.t != last_t:
                    last_t = self.on_viser_loop(self._tick, ready, last_t)
                for k in ready:
                    due[k] = max(due[k] + dts[k], now - dts[k])
            except Exception:
                if self._stop.is_set():
                    break  # the server stopping under the last update
                log.exception("viewer update failed")
            nxt += period
            delay = nxt - time.perf_counter()
            if delay > 0:
                self._stop.wait(delay)
            else:
                nxt = time.perf_counter()

    def _update(self, ready: set[str]) -> None:
        """The slower updates that are due: ``trace`` (plots, hand path), ``subsystems``,
        ``sync`` (controls,
        geometry, Z-width panel), ``status`` (the readout)."""
        if "trace" in ready:
            path = self.plots.update()
            replayed = self.replay.update()  # the replay's path while one is shown
            if replayed is not None:
                self.overlays.set_hand_path(replayed)
            elif path is not None and not self.replay.active:
                self.overlays.set_hand_path(path)
            self._counts["trace"] += 1
        if "subsystems" in ready:
            self.subsystems.update()
            self._counts["subsystems"] += 1
        if not ready & {"sync", "status"}:
            return
        st = self.rt.state()
        if "status" in ready:
            html = status_html(st)
            if html != self._status_html:
                self.status.content = html
                self._status_html = html
        if "sync" in ready:
            self.overlays.sync_geometry()
            for panel in self.panels:
                panel.sync(st)
            self.zwidth.update(st["params"])
