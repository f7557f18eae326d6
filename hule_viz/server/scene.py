"""MuJoCo geoms as Viser meshes: built once, then only the body poses move.

Every body of the model becomes a Viser frame node (``<root>/<body>``), posed each frame from
the published body positions [m] and quaternions (w, x, y, z) (by body name when the model is
rebuilt with other bodies, :meth:`MujocoScene.set_body_order`); each visible geom becomes a mesh
child of its body's node at the geom's fixed local pose. Primitive geoms (box, sphere,
ellipsoid, capsule, cylinder, plane) are triangulated here; mesh geoms use the model's own
vertices and faces. Nothing is re-added per frame; another model (the live session switched
from the exoskeleton to the paddle) replaces every node once (:meth:`MujocoScene.rebuild`).
:func:`body_poses` gives the poses of a model's bodies from its joint positions (what instant
replay draws from).
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
import viser

__all__ = ["MujocoScene", "body_poses", "geom_mesh", "quat_from_z"]

log = logging.getLogger(__name__)

POSE_TOL = 1e-5
"""A body moved when a position coordinate changed by more than this [m] (10 um) or a
quaternion component by more than this (about 2e-5 rad): below it nothing is sent."""
_SEG = 20  # segments around a circle
_RINGS = 8  # latitude rings per hemisphere


def _revolve(profile: list[tuple[float, float]], seg: int = _SEG) -> tuple[np.ndarray, np.ndarray]:
    """Surface of revolution about z from a meridian ``profile`` of (radius, z) pairs [m].

    The profile runs from top to bottom; a radius of 0 is a pole (one vertex). Two consecutive
    equal points make a crease (separate vertices, no faces between them), so flat caps shade
    flat.
    """
    ang = 2 * np.pi * np.arange(seg) / seg
    cos, sin = np.cos(ang), np.sin(ang)
    verts: list[np.ndarray] = []
    rings: list[list[int]] = []
    for r, z in profile:
        if r <= 0.0:
            rings.append([len(verts)])
            verts.append(np.array([0.0, 0.0, z]))
        else:
            rings.append(list(range(len(verts), len(verts) + seg)))
            verts.extend(np.stack([r * cos, r * sin, np.full(seg, z)], axis=1))
    faces: list[tuple[int, int, int]] = []
    for k in range(len(rings) - 1):
        a, b = rings[k], rings[k + 1]
        if profile[k] == profile[k + 1]:
            continue
        for j in range(seg):
            j1 = (j + 1) % seg
            if len(a) == 1 and len(b) > 1:
                faces.append((a[0], b[j], b[j1]))
            elif len(b) == 1 and len(a) > 1:
                faces.append((a[j], b[0], a[j1]))
            elif len(a) > 1 and len(b) > 1:
                faces += [(a[j], b[j], b[j1]), (a[j], b[j1], a[j1])]
    return np.array(verts), np.array(faces, dtype=np.uint32)


def _sphere_profile(r: float, h: float = 0.0, rings: int = _RINGS) -> list[tuple[float, float]]:
    """Meridian of a sphere of radius r [m] split at the equator by a cylinder of half-length h."""
    top = [(r * np.sin(t), h + r * np.cos(t)) for t in np.linspace(0.0, np.pi / 2, rings + 1)]
    bot = [(r * np.sin(t), -h + r * np.cos(t)) for t in np.linspace(np.pi / 2, np.pi, rings + 1)]
    if h == 0.0:
        bot = bot[1:]
    return [(float(a), float(b)) for a, b in top + bot]


def _uv_sphere() -> tuple[np.ndarray, np.ndarray]:
    """Unit sphere: vertices (V, 3), faces (F, 3)."""
    return _revolve(_sphere_profile(1.0))


def _capsule(r: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Capsule along z: radius r [m], cylinder half-length h [m]."""
    return _revolve(_sphere_profile(r, h))


def _cylinder(r: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Closed cylinder along z: radius r [m], half-length h [m]."""
    return _revolve([(0.0, h), (r, h), (r, h), (r, -h), (r, -h), (0.0, -h)])


def _box(sx: float, sy: float, sz: float) -> tuple[np.ndarray, np.ndarray]:
    """Box with half-extents (sx, sy, sz) [m]; 24 vertices so each face is flat."""
    verts: list[np.ndarray] = []
    faces: list[tuple[int, ...]] = []
    for axis in range(3):
        for sign in (1.0, -1.0):
            u, w = [a for a in range(3) if a != axis]
            base = len(verts)
            for du, dw in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = np.zeros(3)
                p[axis] = sign
                p[u], p[w] = du, dw
                verts.append(p)
            # outward winding: (u x w) has the sign of the axis permutation
            outward = np.cross(np.eye(3)[u], np.eye(3)[w])[axis] * sign > 0
            quad = [(0, 1, 2), (0, 2, 3)] if outward else [(0, 2, 1), (0, 3, 2)]
            faces += [tuple(base + i for i in tri) for tri in quad]
    return np.array(verts) * np.array([sx, sy, sz]), np.array(faces, dtype=np.uint32)


def _plane(sx: float, sy: float) -> tuple[np.ndarray, np.ndarray]:
    """Rectangle in the local x-y plane with half-sizes (sx, sy) [m], normal +z."""
    v = np.array([[-sx, -sy, 0.0], [sx, -sy, 0.0], [sx, sy, 0.0], [-sx, sy, 0.0]])
    return v, np.array([(0, 1, 2), (0, 2, 3)], dtype=np.uint32)


def geom_mesh(m: mujoco.MjModel, gid: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Vertices (V, 3) [m] and faces (F, 3) of geom ``gid`` in its own frame (None: no shape)."""
    t = int(m.geom_type[gid])
    size = np.asarray(m.geom_size[gid], dtype=float)
    G = mujoco.mjtGeom
    if t == G.mjGEOM_BOX:
        return _box(*size)
    if t == G.mjGEOM_SPHERE:
        v, f = _uv_sphere()
        return v * size[0], f
    if t == G.mjGEOM_ELLIPSOID:
        v, f = _uv_sphere()
        return v * size, f
    if t == G.mjGEOM_CAPSULE:
        return _capsule(size[0], size[1])
    if t == G.mjGEOM_CYLINDER:
        return _cylinder(size[0], size[1])
    if t == G.mjGEOM_PLANE:
        sx = size[0] if size[0] > 0 else 1.0
        sy = size[1] if size[1] > 0 else 1.0
        return _plane(sx, sy)
    if t == G.mjGEOM_MESH:
        mid = int(m.geom_dataid[gid])
        va, vn = int(m.mesh_vertadr[mid]), int(m.mesh_vertnum[mid])
        fa, fn = int(m.mesh_faceadr[mid]), int(m.mesh_facenum[mid])
        return np.array(m.mesh_vert[va : va + vn]), np.array(m.mesh_face[fa : fa + fn], np.uint32)
    return None


def geom_rgba(m: mujoco.MjModel, gid: int) -> np.ndarray:
    """Colour of geom ``gid`` (r, g, b, a) in [0, 1] (its material's if it has one)."""
    mat = int(m.geom_matid[gid])
    if mat >= 0 and np.allclose(m.geom_rgba[gid], (0.5, 0.5, 0.5, 1.0)):
        return np.array(m.mat_rgba[mat], dtype=float)
    return np.array(m.geom_rgba[gid], dtype=float)


def quat_from_z(n: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) rotating +z onto the direction ``n``."""
    n = np.asarray(n, dtype=float)
    n = n / np.linalg.norm(n)
    z = np.array([0.0, 0.0, 1.0])
    c = float(z @ n)
    if c < -1.0 + 1e-9:
        return np.array([0.0, 1.0, 0.0, 0.0])
    axis = np.cross(z, n)
    q = np.array([1.0 + c, *axis])
    return q / np.linalg.norm(q)


def body_poses(
    m: mujoco.MjModel, qpos: np.ndarray, data: mujoco.MjData | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Body positions (nbody, 3) [m] and quaternions (nbody, 4) (w, x, y, z) of model ``m`` at
    joint positions ``qpos`` (nq,) (forward kinematics only; ``data`` a scratch MjData of
    ``m`` to reuse). Mocap bodies stay at the model's reference pose."""
    d = mujoco.MjData(m) if data is None else data
    d.qpos[:] = qpos
    mujoco.mj_kinematics(m, d)
    return d.xpos.copy(), d.xquat.copy()


@dataclass(slots=True)
class _BodyNode:
    bid: int
    name: str
    handle: viser.FrameHandle


class MujocoScene:
    """The model's geoms as Viser meshes under ``root``; :meth:`update` poses the bodies.

    Args:
        scene: the Viser scene API (``server.scene``).
        m: the MuJoCo model with the geoms (a plant's visual model, :attr:`Plant.visual`;
            read once here); :meth:`update` takes body poses of a model with the same bodies.
        root: scene-tree prefix.
        skip_geoms: geom ids not to draw (for example the wall, drawn separately).
        skip_bodies: body ids whose geoms are not drawn and whose pose is not updated.
        groups: geom groups to draw.
    """

    def __init__(
        self,
        scene: viser.SceneApi,
        m: mujoco.MjModel,
        *,
        root: str = "/hule",
        skip_geoms: Iterable[int] = (),
        skip_bodies: Iterable[int] = (),
        groups: Iterable[int] = (0, 1, 2),
    ) -> None:
        self.root = root
        self._scene = scene
        self._groups = tuple(groups)
        self._frames: list[viser.FrameHandle] = []
        self._build(m, skip_geoms, skip_bodies)

    def rebuild(
        self, m: mujoco.MjModel, *, skip_geoms: Iterable[int] = (), skip_bodies: Iterable[int] = ()
    ) -> None:
        """Replace every node with those of model ``m`` (another model: other bodies and
        geoms); the root, the groups drawn and this object stay."""
        for mesh in self.mesh_handles.values():
            mesh.remove()
        for frame in self._frames:
            frame.remove()
        self._frames = []
        self._build(m, skip_geoms, skip_bodies)

    def _build(
        self, m: mujoco.MjModel, skip_geoms: Iterable[int], skip_bodies: Iterable[int]
    ) -> None:
        scene, root = self._scene, self.root
        skip_g, skip_b, grp = set(skip_geoms), set(skip_bodies), set(self._groups)
        self._nodes: list[_BodyNode] = []
        self.mesh_handles: dict[int, viser.MeshHandle] = {}
        self._base_colour: dict[int, tuple[int, int, int]] = {}
        self._body_geoms: dict[str, list[int]] = {}
        by_body: dict[int, list[int]] = {}
        for gid in range(m.ngeom):
            bid = int(m.geom_bodyid[gid])
            if gid in skip_g or bid in skip_b or int(m.geom_group[gid]) not in grp:
                continue
            if geom_rgba(m, gid)[3] <= 0.0:
                continue
            by_body.setdefault(bid, []).append(gid)
        for bid, gids in by_body.items():
            bname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, bid) or f"body{bid}"
            path = f"{root}/{bname}"
            # poses come from the simulation; start at the model's reference pose
            frame = scene.add_frame(path, show_axes=False)
            self._frames.append(frame)
            if bid != 0:
                self._nodes.append(_BodyNode(bid, bname, frame))
            for gid in gids:
                mesh = geom_mesh(m, gid)
                if mesh is None:
                    continue
                v, f = mesh
                rgba = geom_rgba(m, gid)
                colour = tuple(int(c) for c in np.round(255 * rgba[:3]))
                self._base_colour[gid] = (colour[0], colour[1], colour[2])
                self._body_geoms.setdefault(bname, []).append(gid)
                gname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, gid) or f"geom{gid}"
                self.mesh_handles[gid] = scene.add_mesh_simple(
                    f"{path}/{gname}",
                    v,
                    f,
                    color=self._base_colour[gid],
                    opacity=float(rgba[3]) if rgba[3] < 1.0 else None,
                    flat_shading=int(m.geom_type[gid]) == mujoco.mjtGeom.mjGEOM_BOX,
                    side="double"
                    if int(m.geom_type[gid]) == mujoco.mjtGeom.mjGEOM_PLANE
                    else "front",
                    cast_shadow=rgba[3] >= 1.0,
                    receive_shadow=rgba[3] >= 1.0,
                    position=np.array(m.geom_pos[gid], dtype=float),
                    wxyz=np.array(m.geom_quat[gid], dtype=float),
                )
        self.body_names = [n.name for n in self._nodes]
        """Names of the posed bodies; their model indices are :attr:`body_ids`."""
        self.body_ids = np.array([n.bid for n in self._nodes], dtype=int)
        self._sent: tuple[np.ndarray, np.ndarray] | None = None
        """The poses last sent per drawn body (positions, quaternions)."""
        log.debug("scene: %d bodies, %d meshes", len(self._nodes), len(self.mesh_handles))

    def set_body_order(self, names: Sequence[str]) -> None:
        """Follow a model whose bodies are ``names`` (by index), for example a plant rebuilt
        with rotor bodies inserted: each drawn body is posed from its name's index; a body the
        model no longer has is hidden."""
        index = {n: i for i, n in enumerate(names)}
        for node in self._nodes:
            bid = index.get(node.name, -1)
            node.handle.visible = bid >= 0
            node.bid = bid
        self.body_ids = np.array([n.bid for n in self._nodes], dtype=int)
        self._sent = None  # pose every body again

    def tint_body(self, name: str, colour: tuple[int, int, int] | None) -> None:
        """Colour every mesh of body ``name`` with ``colour`` (RGB 0-255), or give them back
        their model colours (None). Only changed colours are sent."""
        for gid in self._body_geoms.get(name, ()):
            want = self._base_colour[gid] if colour is None else colour
            handle = self.mesh_handles[gid]
            if tuple(int(c) for c in handle.color) != want:
                handle.color = want

    def update(self, xpos: np.ndarray, xquat: np.ndarray) -> None:
        """Pose every drawn body from positions (nbody, 3) [m] and quaternions (nbody, 4).

        Only the bodies that moved by more than :data:`POSE_TOL` since they were last sent
        are sent (one vectorised comparison; a still body costs nothing on the wire or in
        Viser's setters)."""
        ids = self.body_ids
        if ids.size == 0:
            return
        live = ids >= 0
        pos = np.asarray(xpos, dtype=float)[np.where(live, ids, 0)]
        quat = np.asarray(xquat, dtype=float)[np.where(live, ids, 0)]
        sent = self._sent
        if sent is None or sent[0].shape != pos.shape:
            moved = live
            sent = self._sent = (pos.copy(), quat.copy())
        else:
            moved = live & (
                (np.abs(pos - sent[0]).max(axis=1) > POSE_TOL)
                | (np.abs(quat - sent[1]).max(axis=1) > POSE_TOL)
            )
        for i in np.flatnonzero(moved):
            handle = self._nodes[i].handle
            handle.position = pos[i]
            handle.wxyz = quat[i]
        sent[0][moved] = pos[moved]
        sent[1][moved] = quat[moved]
