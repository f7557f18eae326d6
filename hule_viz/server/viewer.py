"""The live Viser page: the exoskeleton against the wall, controls, traces and the Z-width map.

The viewer never touches the session. GUI callbacks call :meth:`LiveRuntime.submit` (validated
there, in the callback's thread); one viewer thread reads what the runtime publishes and updates
the page: body poses, wall colour and force arrow at ``scene_hz`` inside ``server.atomic()``,
and traces, readouts and Z-width point at ``trace_hz``. All GUI and scene handles are created
once, on the server (not per client), so every browser sees the same shared session: a change
made in one browser is applied to the session and shows in all.

Slider values come back from the session: when a parameter changes by another route (the HTTP
API, a preset), the viewer sets the slider. Setting a value from Python fires the slider's
callback with ``client_id = None``; those events are ignored, so there is no feedback loop.
"""

from __future__ import annotations

import json
import logging
import math
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import viser
import viser.uplot as uplot

from hule_viz.params import CHOICES, ParamError
from hule_viz.server.runtime import LiveRuntime
from hule_viz.server.scene import MujocoScene, quat_from_z

__all__ = [
    "ZWIDTH_CACHE_DIRS",
    "LiveViewer",
    "load_presets",
    "load_zwidth_curve",
    "status_html",
]

log = logging.getLogger(__name__)

ROOT = Path(__file__).resolve().parents[2]
PRESETS_FILE = ROOT / "assets" / "presets.json"
ZWIDTH_CACHE_DIRS: list[Path] = [
    ROOT / "assets" / "zwidth",
    Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "hule_viz" / "zwidth",
]
"""Where :func:`load_zwidth_curve` looks for ``hule-viz zwidth --json`` results (first wins)."""

SCENARIO_LABELS = {"wall": "wall contact", "square": "square path", "free": "free motion"}
ELEMENT_AXIS = {"damping": ("b_e", "b_e [Ns/m]"), "mass": ("m_d", "m_d [kg]")}

COLOUR_FREE = (90, 160, 230)
COLOUR_CONTACT = (60, 185, 95)
COLOUR_ACTIVE = (230, 60, 45)
FORCE_SCALE = 0.02
"""Length of the contact-force arrow per newton [m/N]."""
FORCE_ARROW_MAX = 0.35
"""Longest contact-force arrow [m]."""
ARROW_OFFSET = np.array([0.0, -0.045, 0.0])
"""Where the force arrow starts relative to the contact point [m] (beside the handle)."""


# ---------------------------------------------------------------------- data hooks
def load_presets(path: Path | None = None) -> list[dict[str, Any]]:
    """The classroom presets (``assets/presets.json``); [] when the file is missing or bad."""
    p = path or PRESETS_FILE
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
        presets = list(data["presets"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        log.warning("no presets loaded from %s: %s", p, exc)
        return []
    return [pr for pr in presets if isinstance(pr, dict) and "name" in pr and "params" in pr]


def _curve_from_result(data: Any, element: str, model: str) -> list[tuple[float, float]] | None:
    if not isinstance(data, dict) or data.get("element") != element:
        return None
    if data.get("model", model) != model:
        return None
    pts = []
    for p in data.get("points", []):
        try:
            value, k_max = float(p["value"]), float(p["k_max"])
        except (KeyError, TypeError, ValueError):
            continue
        if math.isfinite(value) and math.isfinite(k_max):
            pts.append((value, k_max))
    return sorted(pts) or None


def load_zwidth_curve(element: str, model: str = "hule7") -> list[tuple[float, float]] | None:
    """The Z-width curve of ``element``: [(element value, k_max [N/m])] sorted, or None.

    The value is b_e [Ns/m] for "damping" and m_d [kg] for "mass". First asks the Z-width
    module (``hule_viz.analysis.zwidth.load_zwidth_curve(element)``, imported lazily: it may
    not be built); then reads ``hule-viz zwidth --json`` results (``*.json`` with ``element``,
    ``model`` and ``points: [{value, k_max}]``) in :data:`ZWIDTH_CACHE_DIRS`.
    """
    hook: Any = None
    try:
        from hule_viz.analysis import zwidth as zw  # optional module

        hook = getattr(zw, "load_zwidth_curve", None)
    except Exception:  # missing or broken: fall back to the cache files
        hook = None
    if callable(hook):
        try:
            res = hook(element)
            if res:
                return sorted((float(v), float(k)) for v, k in res)
        except Exception:
            log.exception("hule_viz.analysis.zwidth.load_zwidth_curve failed")
    for folder in ZWIDTH_CACHE_DIRS:
        if not folder.is_dir():
            continue
        for f in sorted(folder.glob("*.json"), key=lambda p: p.stat().st_mtime, reverse=True):
            try:
                curve = _curve_from_result(
                    json.loads(f.read_text(encoding="utf-8")), element, model
                )
            except (OSError, ValueError):
                continue
            if curve:
                return curve
    return None


# ---------------------------------------------------------------------- the viewer
class LiveViewer:
    """Builds the page on ``server`` for ``runtime`` and keeps it up to date.

    Args:
        runtime: the live runtime (started or not).
        server: the Viser server.
        scene_hz: pose update rate [Hz] (30-60).
        trace_hz: trace and Z-width update rate [Hz].
        status_hz: readout (sim time, real-time factor, lateness, light) update rate [Hz].
        window_s: trace window [s].
        trace_points: samples per trace series sent to the page.
    """

    def __init__(
        self,
        runtime: LiveRuntime,
        server: viser.ViserServer,
        *,
        scene_hz: float = 45.0,
        trace_hz: float = 12.0,
        status_hz: float = 4.0,
        window_s: float = 10.0,
        trace_points: int = 500,
        presets: list[dict[str, Any]] | None = None,
    ) -> None:
        if not (5.0 <= scene_hz <= 120.0):
            raise ParamError("scene_hz", f"{scene_hz:g} Hz out of range [5, 120]")
        if not (1.0 <= trace_hz <= scene_hz):
            raise ParamError("trace_hz", f"{trace_hz:g} Hz out of range [1, scene_hz]")
        self.rt = runtime
        self.server = server
        self.scene_hz = scene_hz
        self.trace_hz = trace_hz
        self.status_hz = status_hz
        self.window_s = window_s
        self._decimate = max(1, round(window_s / runtime.T / trace_points))
        self.presets = load_presets() if presets is None else presets
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._counts = {"scene": 0, "trace": 0}
        self._count_t0 = time.perf_counter()
        self._seen_params: dict[str, Any] = {}
        self._scene_version = -1
        self._zw_key: tuple[Any, ...] | None = None
        self._zw_curves: dict[str, list[tuple[float, float]] | None] = {}
        self._zw_job: threading.Thread | None = None
        self._zw_loading: set[str] = set()
        self._status_html = ""
        self._trace_key: tuple[int, float] = (0, -1.0)
        self._touched: dict[str, float] = {}  # slider -> last change from a page [perf s]
        self._zw_element = ""
        self._hand_enabled = False
        self._build()

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        """Start the update thread (idempotent)."""
        if self._thread is not None and self._thread.is_alive():
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="hule-viewer", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the update thread (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None

    def rates(self) -> dict[str, float]:
        """Scene and trace update rates since the last call [Hz] (as sent by the server)."""
        now = time.perf_counter()
        dt = max(now - self._count_t0, 1e-9)
        out = {"scene_hz": self._counts["scene"] / dt, "trace_hz": self._counts["trace"] / dt}
        self._counts = {"scene": 0, "trace": 0}
        self._count_t0 = now
        return out

    # ------------------------------------------------------------------ building
    def _build(self) -> None:
        srv, gui = self.server, self.server.gui
        st = self.rt.state()
        params = st["params"]
        gui.configure_theme(
            control_width="large",
            show_share_button=False,
            brand_color=(40, 95, 170),
            titlebar_content=None,
        )
        srv.scene.set_up_direction("+z")
        # a view from the front right of the person, onto the hand and the wall
        srv.initial_camera.position = (0.78, -0.72, 0.02)
        srv.initial_camera.look_at = (0.16, 0.02, -0.27)
        self._build_scene()
        gui.main_panel.dock_right()
        gui.main_panel.set_width(400)

        # -- header and status
        gui.add_markdown(
            "### HULE: adaptive impedance control against a virtual wall\n"
            "A 7-DoF upper-limb exoskeleton, the paper's VDC controller, and a virtual wall "
            "rendered at 1 kHz. Pick a preset, watch the wall colour and the light, and read "
            "what to try."
        )
        self.status = gui.add_html(status_html(st))
        with gui.add_folder("Run", expand_by_default=True):
            b_play = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY, color="green")
            b_pause = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE)
            b_reset = gui.add_button("Reset", icon=viser.Icon.REFRESH, color="orange")
            b_step = gui.add_button("Single step (1 ms)", icon=viser.Icon.PLAYER_TRACK_NEXT)
            self.cb_loop = gui.add_checkbox(
                "Repeat scenario", st["loop_scenario"], hint="restart at the end of the scenario"
            )
        b_play.on_click(lambda e: self._submit(e, "play"))
        b_pause.on_click(lambda e: self._submit(e, "pause"))
        b_reset.on_click(lambda e: self._submit(e, "reset"))
        b_step.on_click(self._single_step)
        self.cb_loop.on_update(
            lambda e: (
                self._submit(e, "set_options", loop_scenario=bool(self.cb_loop.value))
                if e.client_id is not None
                else None
            )
        )

        # -- presets
        with gui.add_folder("Classroom presets", expand_by_default=True):
            names = [p["name"] for p in self.presets] or ["(no presets)"]
            self.dd_preset = gui.add_dropdown("Preset", names, initial_value=names[0])
            b_apply = gui.add_button("Apply preset", icon=viser.Icon.SCHOOL, color="blue")
            self.md_preset = gui.add_markdown(self._preset_text(names[0]))
        self.dd_preset.on_update(lambda e: self._show_preset())
        b_apply.on_click(self._apply_preset)

        # -- wall
        self.sliders: dict[str, viser.GuiSliderHandle] = {}
        with gui.add_folder("Virtual wall", expand_by_default=True):
            self.dd_scenario = gui.add_dropdown(
                "scenario",
                [SCENARIO_LABELS[s] for s in CHOICES["scenario"]],
                initial_value=SCENARIO_LABELS[params["scenario"]],
            )
            self.dd_element = gui.add_dropdown(
                "damping element", list(CHOICES["element"]), initial_value=params["element"]
            )
            self.sliders["k_e"] = gui.add_slider(
                "k_e [N/m]",
                0.0,
                10000.0,
                50.0,
                float(params["k_e"]),
                hint="wall stiffness (eq. 28)",
            )
            self.sliders["b_e"] = gui.add_slider(
                "b_e [Ns/m]",
                0.0,
                100.0,
                0.5,
                float(params["b_e"]),
                hint="virtual damping, used when the element is 'damping' (eq. 31)",
            )
            self.sliders["m_d"] = gui.add_slider(
                "m_d [kg]",
                0.0,
                3.0,
                0.01,
                float(params["m_d"]),
                hint="varying virtual mass, used when the element is 'mass' (eq. 29)",
            )
        # -- controller and impedance
        from hule_viz.control import available_controllers

        ctrls = [c for c in CHOICES["controller"] if c in available_controllers()]
        if params["controller"] not in ctrls:
            ctrls.append(params["controller"])
        with gui.add_folder("Controller and impedance", expand_by_default=True):
            self.dd_controller = gui.add_dropdown(
                "controller", ctrls, initial_value=params["controller"]
            )
            K, B = params["K_d"], params["B_d"]
            self.sliders["K_t"] = gui.add_slider(
                "K_d trans. z [N/m] (x, y: 2x)",
                0.0,
                1000.0,
                5.0,
                float(K[2]),
                hint="desired stiffness along z; x and y get twice this, as in the paper",
            )
            self.sliders["K_r"] = gui.add_slider(
                "K_d rot. [Nm/rad]",
                0.0,
                500.0,
                5.0,
                float(K[3]),
                hint="desired rotational stiffness",
            )
            self.sliders["B_t"] = gui.add_slider(
                "B_d trans. [Ns/m]", 1.0, 200.0, 1.0, float(B[2]), hint="desired damping (x, y, z)"
            )
            self.sliders["B_r"] = gui.add_slider(
                "B_d rot. [Nms/rad]",
                1.0,
                200.0,
                1.0,
                float(B[3]),
                hint="desired rotational damping",
            )
            self.sliders["t_f"] = gui.add_slider(
                "t_f [s] (on reset)",
                0.5,
                120.0,
                0.5,
                float(params["t_f"]),
                hint="duration of one 5th-order path segment; applies at the next reset",
            )
        # -- the person
        with gui.add_folder("Person's hand", expand_by_default=False):
            gui.add_markdown(
                "Turn on the pull, then drag the red sphere's arrows: a spring pulls the hand "
                "toward it. Drag it into the wall to push the arm against it."
            )
            self.cb_hand = gui.add_checkbox("Hand pulls toward the red target", False)
            self.sl_hand = gui.add_slider("intent stiffness [N/m]", 0.0, 2000.0, 10.0, 300.0)
            b_here = gui.add_button("Target to the hand", icon=viser.Icon.HAND_FINGER)
            b_push = gui.add_button("Target 5 cm into the wall", icon=viser.Icon.ARROW_DOWN)
        self.cb_hand.on_update(self._on_hand_toggle)
        self.sl_hand.on_update(lambda e: self._send_hand(e) if e.client_id is not None else None)
        b_here.on_click(self._target_to_hand)
        b_push.on_click(self._target_into_wall)

        for key, sl in self.sliders.items():
            sl.on_update(self._slider_cb(key))
        for dd, name in (
            (self.dd_element, "element"),
            (self.dd_controller, "controller"),
            (self.dd_scenario, "scenario"),
        ):
            dd.on_update(self._dropdown_cb(dd, name))

        # -- the traces and Z-width panel
        self.panel = gui.add_panel()
        with self.panel.add_tab("Traces", viser.Icon.CHART_LINE):
            self._build_plots()
        with self.panel.add_tab("Z-width", viser.Icon.CHART_AREA):
            self._build_zwidth()
        self.panel.dock_left()
        self.panel.set_width(440)
        self._seen_params = params

    def _build_scene(self) -> None:
        sc = self.server.scene
        m = self.rt.model  # the runtime's copy: static geometry only
        wall_gid = self.rt.wall_geom_id

        target_bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "target")
        self._target_bid = int(target_bid)
        sc.add_grid("/floor", width=2.0, height=2.0, position=(0.0, 0.0, -0.8), cell_size=0.1)
        sc.add_light_hemisphere("/hemi", intensity=1.2)
        self.mj = MujocoScene(
            sc,
            m,
            skip_geoms=[wall_gid] if wall_gid >= 0 else [],
            skip_bodies=[target_bid] if target_bid >= 0 else [],
        )
        info = self.rt.scene_info()
        hx, hy = (float(v) for v in info["wall_half"])
        v = np.array([[-hx, -hy, 0.0], [hx, -hy, 0.0], [hx, hy, 0.0], [-hx, hy, 0.0]])
        f = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32)
        self.wall = sc.add_mesh_simple(
            "/wall",
            v,
            f,
            color=COLOUR_FREE,
            opacity=0.45,
            side="double",
            cast_shadow=False,
            receive_shadow=False,
        )
        self.wall_edge = sc.add_line_segments(
            "/wall/edge",
            np.array([[v[i], v[(i + 1) % 4]] for i in range(4)]),
            (40, 70, 110),
            thickness=0.003,
        )
        self.arrow = sc.add_arrows(
            "/force",
            np.zeros((1, 2, 3)),
            COLOUR_ACTIVE,
            shaft_radius=0.007,
            head_radius=0.018,
            head_length=0.03,
            visible=False,
        )
        self.x_d_marker = sc.add_icosphere(
            "/x_d", radius=0.012, color=(40, 200, 80), opacity=0.7, position=tuple(info["x_start"])
        )
        self.path_line = sc.add_line_segments(
            "/path", np.zeros((1, 2, 3)), (40, 200, 80), thickness=0.003
        )
        self.ee_line = sc.add_line_segments(
            "/ee_trace", np.zeros((1, 2, 3)), (255, 140, 0), thickness=0.004
        )
        start = np.asarray(info["x_start"], dtype=float)
        self.hand_ctl = sc.add_transform_controls(
            "/hand_target",
            scale=0.12,
            disable_rotations=True,
            position=start + np.array([0.06, 0.0, 0.0]),
            visible=False,  # shown while the hand pulls toward it
        )
        sc.add_icosphere("/hand_target/ball", radius=0.015, color=(220, 40, 40))
        self.hand_ctl.on_update(lambda e: self._send_hand(e) if self._hand_enabled else None)
        self._pose_wall(info)

    def _build_plots(self) -> None:
        gui = self.server.gui
        z = np.zeros(2)
        t = np.array([0.0, 1e-3])
        xs: dict[str, uplot.Scale] = {"x": {"time": False}}

        def axes(ylabel: str) -> tuple[uplot.Axis, uplot.Axis]:
            return ({"label": "t [s]"}, {"label": ylabel, "size": 56})

        def series(*items: tuple[str, str]) -> tuple[uplot.Series, ...]:
            out: list[uplot.Series] = [{"label": "t [s]"}]
            out += [{"label": lb, "stroke": c, "width": 1.5} for lb, c in items]
            return tuple(out)

        self.plot_f = gui.add_uplot(
            (t, z),
            series(("f_c [N]", "#d62728")),
            title="contact force f_c [N]",
            scales=xs,
            axes=axes("N"),
            aspect=2.2,
        )
        self.plot_E = gui.add_uplot(
            (t, z, z, z),
            (
                {"label": "t [s]"},
                {"label": "E_c [mJ]", "stroke": "#1f77b4", "width": 1.5},
                {"label": "0", "stroke": "#444", "width": 1, "dash": (4, 4)},
                {"label": "-eps", "stroke": "#e08080", "width": 1, "dash": (2, 3)},
            ),
            title="wall energy E_c [mJ] (passive: stays above 0)",
            scales=xs,
            axes=axes("mJ"),
            aspect=2.2,
        )
        self.plot_p = gui.add_uplot(
            (t, z, z, z),
            series(("e_x [mm]", "#d62728"), ("e_y [mm]", "#2ca02c"), ("e_z [mm]", "#1f77b4")),
            title="position error x_d - x [mm]",
            scales=xs,
            axes=axes("mm"),
            aspect=2.2,
        )
        self.plot_o = gui.add_uplot(
            (t, z),
            series(("|e_o| [deg]", "#9467bd")),
            title="orientation error [deg]",
            scales=xs,
            axes=axes("deg"),
            aspect=2.2,
        )

    def _build_zwidth(self) -> None:
        gui = self.server.gui
        gui.add_markdown(
            "**Z-width** is the range of impedances a haptic device can render while staying "
            "*passive* (never giving back more energy than it received). A sampled virtual wall "
            "(k_e computed every 1 ms, held in between) returns a little extra energy on every "
            "bounce; damping absorbs it. Each curve is the **largest passive k_e** for each "
            "amount of damping element: below the curve the wall is safe, above it E_c goes "
            "negative. The red stem is your current setting (element value, k_e).\n\n"
            "The map is for the standard trial (the wall approach with t_f = 5 s and the "
            "paper's K_d, B_d); a faster approach or a softer impedance lowers the curve."
        )
        self.md_zw = gui.add_markdown("no Z-width map yet")
        z = np.zeros(2)
        self.plot_zw = gui.add_uplot(
            (np.array([0.0, 1.0]), z, z),
            (
                {"label": "value"},
                {
                    "label": "k_max [N/m]",
                    "stroke": "#1f77b4",
                    "width": 2,
                    "fill": "rgba(31,119,180,0.12)",
                },
                {
                    "label": "your (value, k_e)",
                    "stroke": "#d62728",
                    "width": 3,
                    "points": {"show": False},
                },
            ),
            title="Z-width: largest passive k_e [N/m]",
            scales={"x": {"time": False}},
            axes=({"label": "element value"}, {"label": "k_e [N/m]", "size": 60}),
            aspect=1.4,
        )
        self.b_zw = gui.add_button("Compute this Z-width map", icon=viser.Icon.CALCULATOR)
        self.pb_zw = gui.add_progress_bar(0.0, visible=False, animated=True)
        self.b_zw.on_click(self._compute_zwidth)

    # ------------------------------------------------------------------ callbacks
    def _submit(self, event: Any, kind: str, **payload: Any) -> None:
        try:
            fut = self.rt.submit(kind, **payload)
        except ParamError as exc:
            self._notify(event, "Not applied", str(exc))
            return
        fut.add_done_callback(
            lambda f: self._notify(event, "Failed", str(f.exception())) if f.exception() else None
        )

    def _single_step(self, event: Any) -> None:
        self._submit(event, "pause")
        self._submit(event, "step", n=1)

    def _notify(self, event: Any, title: str, body: str) -> None:
        client = getattr(event, "client", None)
        if client is None:
            log.warning("%s: %s", title, body)
            return
        try:
            client.add_notification(title, body, color="red", auto_close_seconds=6.0)
        except Exception:
            log.warning("%s: %s", title, body)

    def _slider_cb(self, key: str) -> Callable[[Any], None]:
        def cb(event: Any) -> None:
            if event.client_id is None:  # set from Python: no feedback loop
                return
            self._touched[key] = time.perf_counter()
            value = float(self.sliders[key].value)
            if key in ("k_e", "b_e", "m_d", "t_f"):
                self._submit(event, "set_params", **{key: value})
                return
            s = self.sliders
            if key in ("K_t", "K_r"):
                kt, kr = float(s["K_t"].value), float(s["K_r"].value)
                self._submit(event, "set_params", K_d=[2 * kt, 2 * kt, kt, kr, kr, kr])
            else:
                bt, br = float(s["B_t"].value), float(s["B_r"].value)
                self._submit(event, "set_params", B_d=[bt, bt, bt, br, br, br])

        return cb

    def _dropdown_cb(self, dd: viser.GuiDropdownHandle[str], name: str) -> Callable[[Any], None]:
        def cb(event: Any) -> None:
            if event.client_id is None:
                return
            value = str(dd.value)
            if name == "scenario":
                value = {v: k for k, v in SCENARIO_LABELS.items()}.get(value, value)
            self._submit(event, "set_params", **{name: value})

        return cb

    def _preset(self) -> dict[str, Any] | None:
        for p in self.presets:
            if p["name"] == self.dd_preset.value:
                return p
        return None

    def _preset_text(self, name: str) -> str:
        for p in self.presets:
            if p["name"] == name:
                return str(p.get("explain", ""))
        return "No presets found."

    def _show_preset(self) -> None:
        self.md_preset.content = self._preset_text(str(self.dd_preset.value))

    def _apply_preset(self, event: Any) -> None:
        p = self._preset()
        if p is None:
            return
        params = dict(p["params"])
        self._submit(event, "set_params", **params)
        hand = p.get("hand")
        if hand:
            start = np.asarray(self.rt.scene_info()["x_start"], dtype=float)
            target = start + np.asarray(hand.get("offset", (0.0, 0.0, 0.0)), dtype=float)
            self.sl_hand.value = float(hand.get("stiffness", self.sl_hand.value))  # type: ignore[misc]
            self.hand_ctl.position = np.asarray(target, dtype=float)
            self._set_hand_enabled(True)
            self.cb_hand.value = True  # type: ignore[misc]
            self._send_hand(event)
        elif self._hand_enabled:
            self._set_hand_enabled(False)
            self.cb_hand.value = False  # type: ignore[misc]
            self._submit(event, "set_hand_target", target=None, stiffness=0.0)
        self._submit(event, "reset")
        self._submit(event, "play")

    def _on_hand_toggle(self, event: Any) -> None:
        self._set_hand_enabled(bool(self.cb_hand.value))
        if event.client_id is None:
            return
        if self._hand_enabled:
            self._send_hand(event)
        else:
            self._submit(event, "set_hand_target", target=None, stiffness=0.0)

    def _set_hand_enabled(self, on: bool) -> None:
        self._hand_enabled = on
        self.hand_ctl.visible = on

    def _send_hand(self, event: Any) -> None:
        if not self._hand_enabled:
            return
        pos = tuple(float(v) for v in self.hand_ctl.position)
        self._submit(event, "set_hand_target", target=pos, stiffness=float(self.sl_hand.value))

    def _target_to_hand(self, event: Any) -> None:
        self.hand_ctl.position = np.asarray(self.rt.snapshot.x, dtype=float)
        self._send_hand(event)

    def _target_into_wall(self, event: Any) -> None:
        info = self.rt.scene_info()
        n = np.asarray(info["normal"])
        x = np.asarray(self.rt.snapshot.x, dtype=float)
        target = x - (float(n @ x) - info["z_e"] + 0.05) * n
        self.hand_ctl.position = np.asarray(target, dtype=float)
        if not self._hand_enabled:
            self._set_hand_enabled(True)
            self.cb_hand.value = True  # type: ignore[misc]
        self._send_hand(event)

    # ------------------------------------------------------------------ Z-width
    def _compute_zwidth(self, event: Any) -> None:
        element = str(self.dd_element.value)
        if element not in ELEMENT_AXIS:
            self._notify(event, "Z-width", "choose the 'damping' or 'mass' element first")
            return
        if self._zw_job is not None and self._zw_job.is_alive():
            self._notify(event, "Z-width", "a computation is already running")
            return
        self._zw_job = threading.Thread(
            target=self._zwidth_job, args=(element, event), name="hule-zwidth", daemon=True
        )
        self._zw_job.start()

    def _zwidth_job(self, element: str, event: Any) -> None:
        """Run ``hule-viz zwidth`` in a low-priority child process (keeps the loop on time)."""
        out_dir = ZWIDTH_CACHE_DIRS[-1]
        out_dir.mkdir(parents=True, exist_ok=True)
        self.pb_zw.visible = True
        self.pb_zw.value = 2.0  # type: ignore[misc]
        self.b_zw.disabled = True
        self.md_zw.content = f"computing the Z-width map for '{element}' ..."
        cmd = [
            sys.executable,
            "-m",
            "hule_viz.cli",
            "zwidth",
            "--element",
            element,
            "--json",
            "--out",
            str(out_dir / f"sweep_{element}"),
        ]
        t0 = time.perf_counter()
        try:
            proc = subprocess.Popen(
                cmd,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                preexec_fn=(lambda: os.nice(10)) if hasattr(os, "nice") else None,
            )
            while proc.poll() is None and not self._stop.is_set():
                # no progress report from the sweep: an asymptotic estimate over ~5 min
                el = time.perf_counter() - t0
                self.pb_zw.value = float(100.0 * (1.0 - math.exp(-el / 120.0)))  # type: ignore[misc]
                self.md_zw.content = f"computing the Z-width map for '{element}' ... {el:.0f} s"
                time.sleep(0.5)
            if proc.poll() is None:
                proc.kill()
            stdout, stderr = proc.communicate(timeout=10)
            if proc.returncode != 0:
                raise RuntimeError(stderr.strip().splitlines()[-1] if stderr.strip() else "failed")
            result = json.loads(stdout.strip().splitlines()[-1])
            (out_dir / f"zwidth_{element}.json").write_text(json.dumps(result), encoding="utf-8")
            self._zw_curves.pop(element, None)
            self._zw_key = None
        except Exception as exc:
            log.warning("Z-width computation failed: %s", exc)
            self.md_zw.content = f"Z-width computation failed: {exc}"
            self._notify(event, "Z-width", str(exc))
        finally:
            self.pb_zw.visible = False
            self.b_zw.disabled = False

    def _load_curve(self, element: str) -> None:
        try:
            self._zw_curves[element] = load_zwidth_curve(element)
        finally:
            self._zw_loading.discard(element)

    def _update_zwidth(self, params: dict[str, Any]) -> None:
        element = params["element"]
        key = (element, params["k_e"], params["b_e"], params["m_d"])
        if key == self._zw_key:
            return
        self._zw_key = key
        if element not in ELEMENT_AXIS:
            self.md_zw.content = (
                f"element '{element}': no damping element to sweep. Choose 'damping' or "
                "'mass' to see its Z-width curve."
            )
            return
        if element not in self._zw_curves:
            # reading the cache can take a second (it checks the code version): not here
            if element not in self._zw_loading:
                self._zw_loading.add(element)
                threading.Thread(
                    target=self._load_curve, args=(element,), name="hule-zwidth-load", daemon=True
                ).start()
            self.md_zw.content = f"loading the Z-width map for '{element}' ..."
            self._zw_key = None  # look again at the next update
            return
        curve = self._zw_curves[element]
        name, label = ELEMENT_AXIS[element]
        value, k_e = float(params[name]), float(params["k_e"])
        # uPlot cannot take gaps (NaN) in this data: the current setting is drawn as a red stem
        # from 0 up to k_e at the element's value (three samples at the same x)
        if not curve:
            self.md_zw.content = f"no Z-width map yet for '{element}' (press Compute)"
            hi = max(2.0 * value, 1.0)
            xs = np.array([0.0, value, value, value, hi])
            self.plot_zw.data = (xs, np.zeros(5), np.array([0.0, 0.0, k_e, 0.0, 0.0]))
        else:
            cx = np.array([c[0] for c in curve])
            cy = np.array([c[1] for c in curve])
            k_at = float(np.interp(value, cx, cy))
            verdict = "inside (passive)" if k_e <= k_at else "outside (expect E_c < 0)"
            beyond = "" if cx[0] <= value <= cx[-1] else " (beyond the computed range)"
            self.md_zw.content = (
                f"'{element}': at {label.split(' ')[0]} = {value:g}{beyond}, k_max is about "
                f"{k_at:.0f} N/m; your k_e = {k_e:.0f} N/m is **{verdict}**."
            )
            i = int(np.searchsorted(cx, value))
            xs = np.concatenate([cx[:i], [value] * 3, cx[i:]])
            ys = np.interp(xs, cx, cy)
            stem = np.zeros(len(xs))
            stem[i + 1] = k_e
            self.plot_zw.data = (xs, ys, stem)
        if element != self._zw_element:
            self._zw_element = element
            self.plot_zw.axes = ({"label": label}, {"label": "k_e [N/m]", "size": 60})

    # ------------------------------------------------------------------ updating
    def _run(self) -> None:
        period = 1.0 / self.scene_hz
        trace_dt, status_dt = 1.0 / self.trace_hz, 1.0 / self.status_hz
        nxt = next_trace = next_status = time.perf_counter()
        last_t = None
        while not self._stop.is_set():
            try:
                snap = self.rt.snapshot
                now = time.perf_counter()
                slow = now >= next_trace
                if snap.t != last_t or slow:
                    with self.server.atomic():
                        self._update_scene(snap)
                    self._counts["scene"] += 1
                    last_t = snap.t
                if slow:
                    status = now >= next_status
                    self._update_slow(status=status)
                    self._counts["trace"] += 1
                    next_trace = max(next_trace + trace_dt, now - trace_dt)
                    if status:
                        next_status = max(next_status + status_dt, now)
            except Exception:
                log.exception("viewer update failed")
            nxt += period
            delay = nxt - time.perf_counter()
            if delay > 0:
                self._stop.wait(delay)
            else:
                nxt = time.perf_counter()

    def _update_scene(self, snap: Any) -> None:
        self.mj.update(snap.xpos, snap.xquat)
        self.x_d_marker.position = np.asarray(snap.x_d, dtype=float)
        st = self.rt.status  # published dict; reading a reference is atomic
        info = self.rt.scene_info()
        if not info["wall_enabled"]:
            colour = COLOUR_FREE
        elif not st["passive"] or st["E_c"] < -st["eps"]:
            colour = COLOUR_ACTIVE
        elif snap.in_contact:
            colour = COLOUR_CONTACT
        else:
            colour = COLOUR_FREE
        if tuple(self.wall.color) != colour:
            self.wall.color = colour
        f = float(snap.f_c)
        if f > 0.05 and info["wall_enabled"]:
            n = np.asarray(info["normal"], dtype=float)
            length = min(FORCE_ARROW_MAX, FORCE_SCALE * f)
            # from the wall surface under the hand, beside the (vertical) handle so it shows
            x = np.asarray(snap.x, dtype=float)
            p0 = x - (float(n @ x) - float(info["z_e"])) * n + ARROW_OFFSET
            self.arrow.points = np.array([[p0, p0 + length * n]], dtype=np.float32)
            self.arrow.visible = True
        else:
            self.arrow.visible = False

    def _update_slow(self, status: bool = True) -> None:
        st = self.rt.state()
        if status:
            html = status_html(st)
            if html != self._status_html:
                self.status.content = html
                self._status_html = html
        info = self.rt.scene_info()
        if info["version"] != self._scene_version:
            self._scene_version = info["version"]
            self._pose_wall(info)
        self._sync_controls(st)
        self._update_traces()
        self._update_zwidth(st["params"])

    def _pose_wall(self, info: dict[str, Any]) -> None:
        self.wall.position = np.asarray(info["wall_centre"], dtype=float)
        self.wall.wxyz = quat_from_z(info["normal"])
        self.wall.visible = bool(info["wall_enabled"])
        path = np.asarray(info["path"], dtype=float)
        if len(path) >= 2:
            self.path_line.points = np.stack([path[:-1], path[1:]], axis=1).astype(np.float32)

    def _sync_controls(self, st: dict[str, Any]) -> None:
        """Show parameter changes made elsewhere (API, presets, other pages) in the controls.

        A slider a page moved in the last half second is left alone (its newer values are
        still on their way to the session), and synced afterwards.
        """
        p = st["params"]
        seen = dict(self._seen_params)
        now = time.perf_counter()

        def busy(*keys: str) -> bool:
            return any(now - self._touched.get(k, -1e9) < 0.5 for k in keys)

        for key in ("k_e", "b_e", "m_d", "t_f"):
            if p[key] != seen.get(key) and not busy(key):
                self._set_quiet(self.sliders[key], float(p[key]))
                seen[key] = p[key]
        if p["K_d"] != seen.get("K_d") and not busy("K_t", "K_r"):
            self._set_quiet(self.sliders["K_t"], float(p["K_d"][2]))
            self._set_quiet(self.sliders["K_r"], float(p["K_d"][3]))
            seen["K_d"] = p["K_d"]
        if p["B_d"] != seen.get("B_d") and not busy("B_t", "B_r"):
            self._set_quiet(self.sliders["B_t"], float(p["B_d"][2]))
            self._set_quiet(self.sliders["B_r"], float(p["B_d"][3]))
            seen["B_d"] = p["B_d"]
        if p["element"] != seen.get("element"):
            self._set_quiet(self.dd_element, p["element"])
        if p["controller"] in self.dd_controller.options:
            self._set_quiet(self.dd_controller, p["controller"])
        if p["scenario"] != seen.get("scenario"):
            self._set_quiet(self.dd_scenario, SCENARIO_LABELS[p["scenario"]])
        if st["loop_scenario"] != self.cb_loop.value:
            self._set_quiet(self.cb_loop, st["loop_scenario"])
        for key in ("element", "controller", "scenario"):
            seen[key] = p[key]
        self._seen_params = seen

    @staticmethod
    def _set_quiet(handle: Any, value: Any) -> None:
        if isinstance(handle, viser.GuiSliderHandle):
            value = min(max(value, handle.min), handle.max)
        if handle.value != value:
            handle.value = value  # fires on_update with client_id None: ignored there

    def _update_traces(self) -> None:
        cols, rows = self.rt.trace_window(self.window_s, decimate=self._decimate)
        ix = {c: i for i, c in enumerate(cols)}
        key = (len(rows), float(rows[-1, ix["t"]]) if len(rows) else -1.0)
        if len(rows) < 2 or key == self._trace_key:
            return  # paused or just reset: nothing new to draw
        self._trace_key = key
        t = rows[:, ix["t"]]
        E = rows[:, ix["E_c"]] * 1e3  # [mJ]
        eps = float(self.rt.status["eps"]) * 1e3
        err = (
            rows[:, [ix["x_d0"], ix["x_d1"], ix["x_d2"]]] - rows[:, [ix["x0"], ix["x1"], ix["x2"]]]
        )
        err *= 1e3
        e_o = np.degrees(np.linalg.norm(rows[:, [ix["e_o0"], ix["e_o1"], ix["e_o2"]]], axis=1))
        zero = np.zeros_like(t)
        self.plot_f.data = (t, rows[:, ix["f_c"]])
        self.plot_E.data = (t, E, zero, zero - eps)
        self.plot_p.data = (t, err[:, 0], err[:, 1], err[:, 2])
        self.plot_o.data = (t, e_o)
        pts = rows[:, [ix["x0"], ix["x1"], ix["x2"]]].astype(np.float32)
        self.ee_line.points = np.stack([pts[:-1], pts[1:]], axis=1)


def status_html(st: dict[str, Any]) -> str:
    """The readouts of :meth:`LiveRuntime.state` as HTML: light, times, lateness, force, energy."""
    if st["diverged"]:
        light = ("#d62728", "DIVERGED")
    elif st["passive"]:
        light = ("#2ca02c", "passive")
    else:
        light = ("#d62728", "ACTIVE: the wall generated energy")
    contact = "in contact" if st["in_contact"] else "free"
    state = "paused" if st["paused"] else "running"
    rows = [
        f"<span style='display:inline-block;width:14px;height:14px;border-radius:7px;"
        f"background:{light[0]};vertical-align:middle;margin-right:6px'></span>"
        f"<b style='color:{light[0]}'>{light[1]}</b> &nbsp; {contact}, {state}",
        f"sim time <b>{st['t']:7.3f} s</b> of {st['t_end']:.1f} s &nbsp; "
        f"real-time factor <b>{st['realtime_factor']:.2f}</b>",
        f"tick lateness median <b>{st['lateness_median_ms']:.2f} ms</b>, "
        f"p99 <b>{st['lateness_p99_ms']:.2f} ms</b> &nbsp; step {st['step_ms']:.2f} ms",
        f"f_c <b>{st['f_c']:6.2f} N</b> &nbsp; E_c <b>{st['E_c'] * 1e3:8.3f} mJ</b> "
        f"(min {st['E_min'] * 1e3:.3f} mJ, eps {st['eps'] * 1e3:.3f} mJ)",
    ]
    body = "<br>".join(rows)
    if st["diverged"]:
        body += (
            "<div style='margin-top:6px;padding:6px;border-radius:4px;background:#fdecea;"
            f"color:#b71c1c'><b>Simulation diverged:</b> {_escape(st['reason'])}<br>"
            "Press <b>Reset</b> to recover.</div>"
        )
    return f"<div id='hule-status' style='font-size:13px;line-height:1.55'>{body}</div>"


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
