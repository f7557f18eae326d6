"""The 3D scene: the arm's meshes, the wall, the contact-force arrow, the desired point, the
desired path, the hand's recent path and the draggable hand target.

Nodes are added once (:class:`SceneOverlays` at build time); each update only sets poses,
colours, points and visibility. The wall is coloured by the page's light
(:func:`~hule_viz.server.viewer.status.light_of`): blue free, green in contact, red when the
energy the light judges went below its -eps (the wall generated energy) or the simulation
diverged, orange after a safety cut of a wall that stayed passive.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
import viser

from hule_viz.server.runtime import LiveRuntime
from hule_viz.server.scene import MujocoScene, quat_from_z
from hule_viz.server.viewer.status import judged_passive, light_of
from hule_viz.session import Snapshot

__all__ = [
    "ARROW_OFFSET",
    "CAMERAS",
    "COLOUR_ACTIVE",
    "COLOUR_CONTACT",
    "COLOUR_CUT",
    "COLOUR_FREE",
    "FORCE_ARROW_MAX",
    "FORCE_SCALE",
    "SceneOverlays",
    "wall_colour",
]

COLOUR_FREE = (90, 160, 230)
COLOUR_CONTACT = (60, 185, 95)
COLOUR_ACTIVE = (230, 60, 45)
COLOUR_CUT = (240, 150, 30)
FORCE_SCALE = 0.02
"""Length of the contact-force arrow per newton [m/N]."""
FORCE_ARROW_MAX = 0.35
"""Longest contact-force arrow [m]."""
ARROW_OFFSET = np.array([0.0, -0.045, 0.0])
"""Where the force arrow starts relative to the contact point [m] (beside the handle)."""
CAMERAS: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "hule7": ((0.78, -0.72, 0.02), (0.16, 0.02, -0.27)),
    "paddle": ((0.32, -0.34, 0.16), (0.0, 0.0, -0.02)),
}
"""Camera (position, look-at) [m] per model: from the front right of the person, onto the hand
and the wall (the paddle: onto its rail and the wall under it)."""


def wall_colour(
    status: dict[str, Any], in_contact: bool, wall_enabled: bool
) -> tuple[int, int, int]:
    """The wall's colour for the published ``status``: free, contact, active or diverged
    (red), cut with the judged energy passive (orange)."""
    if not wall_enabled:
        return COLOUR_FREE
    state = light_of(status)["state"]
    if state in ("active", "diverged") or not judged_passive(status):
        return COLOUR_ACTIVE
    if state == "cut":
        return COLOUR_CUT
    return COLOUR_CONTACT if in_contact else COLOUR_FREE


class SceneOverlays:
    """Builds the scene for ``runtime`` on ``server`` and keeps it posed.

    Args:
        runtime: the live runtime (its copy of the plant's visual model gives the static
            geometry; the body poses come from the physics, whose bodies are the same).
        server: the Viser server.
    """

    def __init__(self, runtime: LiveRuntime, server: viser.ViserServer) -> None:
        self.rt = runtime
        sc = server.scene
        m = runtime.model  # the runtime's copy of the visual model: static geometry only
        wall_gid = runtime.wall_geom_id
        target_bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "target")
        sc.add_grid("/floor", width=2.0, height=2.0, position=(0.0, 0.0, -0.8), cell_size=0.1)
        sc.add_light_hemisphere("/hemi", intensity=1.2)
        self.mj = MujocoScene(
            sc,
            m,
            skip_geoms=[wall_gid] if wall_gid >= 0 else [],
            skip_bodies=[target_bid] if target_bid >= 0 else [],
        )
        info = runtime.scene_info()
        hx, hy = (float(v) for v in info["wall_half"])
        v = np.array([[-hx, -hy, 0.0], [hx, -hy, 0.0], [hx, hy, 0.0], [-hx, hy, 0.0]])
        f = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32)
        self.wall = sc.add_mesh_simple(
            "/wall", v, f, color=COLOUR_FREE, opacity=0.45, side="double",
            cast_shadow=False, receive_shadow=False,
        )  # fmt: skip
        self.wall_edge = sc.add_line_segments(
            "/wall/edge",
            np.array([[v[i], v[(i + 1) % 4]] for i in range(4)]),
            (40, 70, 110),
            thickness=0.003,
        )
        self.arrow = sc.add_arrows(
            "/force", np.zeros((1, 2, 3)), COLOUR_ACTIVE, shaft_radius=0.007,
            head_radius=0.018, head_length=0.03, visible=False,
        )  # fmt: skip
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
        """The draggable hand target (its callbacks belong to the hand panel)."""
        sc.add_icosphere("/hand_target/ball", radius=0.015, color=(220, 40, 40))
        self._scene_version = -1
        self._bodies: tuple[str, ...] = ()
        self._layout = int(info.get("layout", 0))
        self._model = str(info.get("model", "hule7"))
        self._server = server
        self.sync_geometry(info)

    def aim_camera(self, camera: Any, model: str | None = None) -> None:
        """Point ``camera`` (a Viser camera handle) at the hand of ``model`` (default: the
        session's) from the front right (:data:`CAMERAS`)."""
        name = self._model if model is None else model
        camera.position, camera.look_at = CAMERAS.get(name, CAMERAS["hule7"])

    def _relayout(self, info: dict[str, Any]) -> None:
        """The session was rebuilt on another model or plant: its meshes, the wall's size and,
        for another model, the cameras."""
        m = self.rt.model
        wall_gid = self.rt.wall_geom_id
        target_bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "target")
        self.mj.rebuild(
            m,
            skip_geoms=[wall_gid] if wall_gid >= 0 else [],
            skip_bodies=[target_bid] if target_bid >= 0 else [],
        )
        self._bodies = ()
        hx, hy = (float(v) for v in info["wall_half"])
        v = np.array([[-hx, -hy, 0.0], [hx, -hy, 0.0], [hx, hy, 0.0], [-hx, hy, 0.0]])
        self.wall.vertices = v.astype(np.float32)
        self.wall_edge.points = np.array([[v[i], v[(i + 1) % 4]] for i in range(4)], np.float32)
        model = str(info.get("model", "hule7"))
        if model != self._model:
            self._model = model
            srv = self._server
            if hasattr(srv, "get_clients"):  # the shared page: every browser, and new ones
                self.aim_camera(srv.initial_camera, model)
                for client in srv.get_clients().values():
                    self.aim_camera(client.camera, model)
            else:  # one browser's page
                self.aim_camera(srv.camera, model)

    def update(self, snap: Snapshot, status: dict[str, Any] | None = None) -> None:
        """Pose the bodies, the desired point, the wall colour and the force arrow (call inside
        ``server.atomic()``); ``status`` the state the wall's colour shows (default: the
        published one; instant replay gives the replayed moment's)."""
        info = self.rt.scene_info()
        if int(info.get("layout", 0)) != self._layout:
            self._layout = int(info.get("layout", 0))
            self._relayout(info)
        if info["bodies"] != self._bodies:  # a rebuilt plant: other bodies (rotors)
            self._bodies = info["bodies"]
            self.mj.set_body_order(self._bodies)
        if len(snap.xpos) == len(self._bodies):  # else a snapshot from before the rebuild
            self.mj.update(snap.xpos, snap.xquat)
        self.x_d_marker.position = np.asarray(snap.x_d, dtype=float)
        shown = self.rt.published if status is None else status
        colour = wall_colour(shown, bool(snap.in_contact), bool(info["wall_enabled"]))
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

    def sync_geometry(self, info: dict[str, Any] | None = None) -> None:
        """Move the wall and the desired path when the runtime republished them."""
        info = self.rt.scene_info() if info is None else info
        if info["version"] == self._scene_version:
            return
        self._scene_version = info["version"]
        self.wall.position = np.asarray(info["wall_centre"], dtype=float)
        self.wall.wxyz = quat_from_z(info["normal"])
        self.wall.visible = bool(info["wall_enabled"])
        path = np.asarray(info["path"], dtype=float)
        if len(path) >= 2:
            self.path_line.points = np.stack([path[:-1], path[1:]], axis=1).astype(np.float32)

    def set_hand_path(self, points: np.ndarray) -> None:
        """The hand's recent path, (k, 3) [m] (k >= 2)."""
        pts = np.asarray(points, dtype=np.float32)
        self.ee_line.points = np.stack([pts[:-1], pts[1:]], axis=1)
