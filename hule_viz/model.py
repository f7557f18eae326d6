"""MJCF -> MuJoCo plant + Pinocchio models; frames, joint axes (eq. 7), start pose.

Two models live in ``models/`` (found through :mod:`hule_viz.resources`, in a checkout or a wheel):

- ``hule7``: the 7-DoF haptic upper-limb exoskeleton. Joints j1..j7 rotate about their local
  z, z, z, z, x, z, y axes (the paper's kappa_i, eq. 7). The operator's upper arm and forearm are
  strapped to links 3 and 4 (no joints), the hand is a 0.45 kg point mass on three world slide
  joints hx, hy, hz tied to the handle by the zero-rest-length tendon "grip" (eq. 22).
- ``paddle``: a 1-DoF slide device (m = 0.2 kg, b = 1 N s/m, no gravity) for closed-form checks.

:class:`RobotModel` holds three views of one file:

- ``mj_model``: the TRUE plant (exo + strapped human segments + hand), simulated by MuJoCo.
- ``pin_model``: Pinocchio, robot joints only (``nq = nv = n``), TRUE inertias including the
  strapped human segments, ``armature`` = reflected motor inertia.
- ``pin_nominal``: Pinocchio, robot joints only, the exo WITHOUT the human segments: what a
  controller knows.

Pinocchio 4.1 notes (checked by tests/test_model.py): ``buildModelFromMJCF`` parses only the FIRST
body under ``<worldbody>`` (the hand and the mocap target are not in it) and throws when a
keyframe's size differs from its ``nq``; the parsers are therefore fed an in-memory copy of the XML
without keyframes and without the other top-level bodies. It does read ``armature`` (into
``model.armature``), ``damping``, ``actuatorfrcrange`` (``effortLimit``) and degree ranges, and
``crba``, ``rnea`` and ``aba`` already INCLUDE ``model.armature`` (do not add it again). It does
not read ``<option gravity>``: the gravity is copied from MuJoCo here. Sites become OP_FRAMEs.

Units: m, kg, kg m^2, s, rad (hinge) or m (slide), N m (hinge) or N (slide).
"""

from __future__ import annotations

import copy
import functools
import hashlib
import logging
import re
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from hule_viz.errors import ParamError
from hule_viz.resources import model_path, models_dir

__all__ = [
    "EE_SITE",
    "HAND_JOINTS",
    "HUMAN_SEGMENTS",
    "MODEL_NAMES",
    "RobotModel",
    "ee_jacobian",
    "ee_placement",
    "load_model",
    "mj_site_jacobian",
    "model_file_hash",
    "models_dir",
]

logger = logging.getLogger(__name__)

MODEL_NAMES: tuple[str, ...] = ("hule7", "paddle")
"""Valid names for :func:`load_model`."""

EE_SITE = "ee"
"""Name of the end-effector site (MuJoCo) and frame (Pinocchio): the handle / force sensor."""

HAND_JOINTS: tuple[str, ...] = ("hx", "hy", "hz")
"""World-aligned slide joints of the operator's hand (hule7 only)."""

HUMAN_SEGMENTS: tuple[str, ...] = ("human_upperarm", "human_forearm")
"""Bodies strapped to the exo: in the true plant, absent from the nominal model."""

_ROBOT_JOINTS: dict[str, tuple[str, ...]] = {
    "hule7": ("j1", "j2", "j3", "j4", "j5", "j6", "j7"),
    "paddle": ("x",),
}
_START_KEY = "start"
_GRIP_TENDON = "grip"
_HAND_SITE = "hand"
_WALL_GEOM = "wall"
_TARGET_BODY = "target"


def _check_name(name: str) -> str:
    if name not in MODEL_NAMES:
        raise ParamError("model", f"unknown model {name!r}; valid names: {', '.join(MODEL_NAMES)}")
    return name


def _xml_path(name: str) -> Path:
    path = model_path(f"{_check_name(name)}.xml")
    if not path.is_file():
        raise FileNotFoundError(f"model file not found: {path}")
    return path


_XML_COMMENT = re.compile(rb"<!--.*?-->", re.DOTALL)


def model_file_hash(name: str) -> str:
    """SHA-256 (hex) of the model's XML file without its comments, to tie recordings and results
    to a model version (an edit of a comment changes no number of the model, so not its hash)."""
    return hashlib.sha256(_XML_COMMENT.sub(b"", _xml_path(name).read_bytes())).hexdigest()


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class RobotModel:
    """One robot model file seen by MuJoCo (true plant) and Pinocchio (true and nominal).

    The instance returned by :func:`load_model` is cached and shared: do not mutate
    ``mj_model`` in place (wall position, hand stiffness, ...) from a session; take
    :meth:`new_mj_model` instead. All arrays are read-only.
    """

    name: str
    """"hule7" or "paddle"."""
    xml_path: Path
    mj_model: mujoco.MjModel
    """TRUE plant: exo + strapped human segments + hand."""
    pin_model: pin.Model
    """Robot joints only (nq = nv = n), TRUE inertias incl. human segments, armature set."""
    pin_nominal: pin.Model
    """Robot joints only, exo WITHOUT the human segments (what controllers know)."""
    ee_frame: str
    """Pinocchio frame name of the "ee" site (same in both Pinocchio models)."""
    ee_site_id: int
    """MuJoCo site id of "ee"."""
    n: int
    """Number of robot joints (7 or 1)."""
    qpos_adr: np.ndarray
    """(n,) int, MuJoCo qpos addresses of the robot joints, in Pinocchio's order."""
    dof_adr: np.ndarray
    """(n,) int, MuJoCo dof addresses of the robot joints."""
    actuator_ids: np.ndarray
    """(n,) int, MuJoCo actuator driving robot joint i (gear 1)."""
    joint_axes: np.ndarray
    """(n, 3) unit rotation (or slide) axis of each joint in its body frame: kappa_i of eq. 7."""
    q_start: np.ndarray
    """(n,) start pose [rad] ([m] for the paddle)."""
    armature: np.ndarray
    """(n,) reflected motor inertia I_m [kg m^2] ([kg] for the paddle)."""
    damping: np.ndarray
    """(n,) viscous joint friction [N m s/rad] ([N s/m] for the paddle)."""
    tau_max: np.ndarray
    """(n,) actuator torque limits [N m] ([N] for the paddle); |tau_i| <= tau_max_i."""
    q_min: np.ndarray
    """(n,) lower joint limits [rad] ([m]); -inf if unlimited."""
    q_max: np.ndarray
    """(n,) upper joint limits [rad] ([m]); +inf if unlimited."""
    hand_qpos_adr: np.ndarray
    """(3,) qpos addresses of hx, hy, hz (hule7); empty for the paddle."""
    hand_dof_adr: np.ndarray
    """(3,) dof addresses of hx, hy, hz (hule7); empty for the paddle."""
    grip_tendon_id: int
    """MuJoCo tendon id of "grip" (hand-handle spring K_h); -1 for the paddle."""
    hand_site_id: int
    """MuJoCo site id of "hand"; -1 for the paddle."""
    wall_geom_id: int
    """MuJoCo geom id of the visual wall plane ("wall"); geom_pos is a point on the surface."""
    target_mocap_id: int
    """Mocap index of the "target" body (desired position marker); -1 if none."""
    _qpos_start: np.ndarray = field(repr=False)

    def qpos_start(self) -> np.ndarray:
        """Full MuJoCo qpos (robot + hand) of the "start" keyframe, a fresh (nq,) array."""
        return np.array(self._qpos_start, copy=True)

    def new_mj_model(self) -> mujoco.MjModel:
        """A private deep copy of the true plant, safe to modify (wall, hand stiffness)."""
        return copy.deepcopy(self.mj_model)


def _pin_from_tree(mjcf: ET.Element, drop_bodies: tuple[str, ...]) -> pin.Model:
    """Build a Pinocchio model from an in-memory copy of an MJCF tree.

    Removes the keyframes and every top-level body but the first (what Pinocchio 4.1 parses)
    and the bodies named in ``drop_bodies`` (anywhere in the tree).
    """
    root = copy.deepcopy(mjcf)
    for key in root.findall("keyframe"):
        root.remove(key)
    worldbody = root.find("worldbody")
    if worldbody is None:
        raise ValueError("MJCF has no <worldbody>")
    for body in worldbody.findall("body")[1:]:
        worldbody.remove(body)
    dropped: set[str] = set()
    for parent in list(root.iter()):
        for child in list(parent):
            if child.tag == "body" and child.get("name") in drop_bodies:
                parent.remove(child)
                dropped.add(str(child.get("name")))
    missing = set(drop_bodies) - dropped
    if missing:
        raise ValueError(f"bodies to drop not found in the robot tree: {sorted(missing)}")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "model.xml"
        ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)
        return pin.buildModelFromMJCF(str(path))


def _check_pin(pm: pin.Model, joints: tuple[str, ...], label: str) -> None:
    names = tuple(pm.names[i] for i in range(1, pm.njoints))
    if names != joints:
        raise ValueError(f"{label}: Pinocchio joints {names} differ from the robot joints {joints}")
    if pm.nq != len(joints) or pm.nv != len(joints):
        raise ValueError(f"{label}: expected nq = nv = {len(joints)}, got {pm.nq}, {pm.nv}")
    if not pm.existFrame(EE_SITE):
        raise ValueError(f"{label}: no frame {EE_SITE!r}")


def _id(m: mujoco.MjModel, obj: mujoco.mjtObj, name: str) -> int:
    return int(mujoco.mj_name2id(m, obj, name))


@functools.lru_cache(maxsize=len(MODEL_NAMES))
def _load_cached(name: str) -> RobotModel:
    xml_path = _xml_path(name)
    m = mujoco.MjModel.from_xml_path(str(xml_path))
    joints = _ROBOT_JOINTS[name]
    n = len(joints)

    jnt_ids = np.array([_id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in joints], dtype=int)
    if (jnt_ids < 0).any():
        missing = [j for j, i in zip(joints, jnt_ids, strict=True) if i < 0]
        raise ValueError(f"{name}: missing robot joints {missing}")
    allowed = {int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)}
    if any(int(m.jnt_type[i]) not in allowed for i in jnt_ids):
        raise ValueError(f"{name}: robot joints must be hinge or slide joints")
    qpos_adr = m.jnt_qposadr[jnt_ids].astype(int)
    dof_adr = m.jnt_dofadr[jnt_ids].astype(int)

    # one gear-1 joint actuator per robot joint
    act_ids = np.full(n, -1, dtype=int)
    for a in range(m.nu):
        if int(m.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT):
            hits = np.flatnonzero(jnt_ids == m.actuator_trnid[a, 0])
            if hits.size:
                act_ids[hits[0]] = a
    if (act_ids < 0).any():
        raise ValueError(f"{name}: every robot joint needs a joint actuator")
    if not np.allclose(m.actuator_gear[act_ids, 0], 1.0):
        raise ValueError(f"{name}: actuator gears must be 1")
    tau_max = np.full(n, np.inf)
    for i, a in enumerate(act_ids):
        if m.actuator_forcelimited[a]:
            tau_max[i] = min(tau_max[i], np.abs(m.actuator_forcerange[a]).min())
        if m.actuator_ctrllimited[a]:
            tau_max[i] = min(tau_max[i], np.abs(m.actuator_ctrlrange[a]).min())

    limited = m.jnt_limited[jnt_ids].astype(bool)
    q_min = np.where(limited, m.jnt_range[jnt_ids, 0], -np.inf)
    q_max = np.where(limited, m.jnt_range[jnt_ids, 1], np.inf)

    key = _id(m, mujoco.mjtObj.mjOBJ_KEY, _START_KEY)
    qpos_start = np.array(m.key_qpos[key] if key >= 0 else m.qpos0, dtype=float)
    q_start = qpos_start[qpos_adr]

    hand_ids = [_id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in HAND_JOINTS]
    if all(i >= 0 for i in hand_ids):
        hand_qpos_adr = m.jnt_qposadr[hand_ids].astype(int)
        hand_dof_adr = m.jnt_dofadr[hand_ids].astype(int)
    elif any(i >= 0 for i in hand_ids):
        raise ValueError(f"{name}: the hand needs all of the joints {HAND_JOINTS}")
    else:
        hand_qpos_adr = np.zeros(0, dtype=int)
        hand_dof_adr = np.zeros(0, dtype=int)

    target_body = _id(m, mujoco.mjtObj.mjOBJ_BODY, _TARGET_BODY)
    target_mocap = int(m.body_mocapid[target_body]) if target_body >= 0 else -1
    ee_site = _id(m, mujoco.mjtObj.mjOBJ_SITE, EE_SITE)
    wall = _id(m, mujoco.mjtObj.mjOBJ_GEOM, _WALL_GEOM)
    if ee_site < 0 or wall < 0:
        raise ValueError(f"{name}: the model needs a site {EE_SITE!r} and a geom {_WALL_GEOM!r}")

    mjcf = ET.parse(xml_path).getroot()
    present = tuple(b for b in HUMAN_SEGMENTS if _id(m, mujoco.mjtObj.mjOBJ_BODY, b) >= 0)
    pin_true = _pin_from_tree(mjcf, ())
    pin_nominal = _pin_from_tree(mjcf, present)
    for label, pm in (("pin_model", pin_true), ("pin_nominal", pin_nominal)):
        _check_pin(pm, joints, f"{name} {label}")
        pm.gravity = pin.Motion(np.concatenate([m.opt.gravity, np.zeros(3)]))
        pm.referenceConfigurations[_START_KEY] = q_start.copy()

    model = RobotModel(
        name=name,
        xml_path=xml_path,
        mj_model=m,
        pin_model=pin_true,
        pin_nominal=pin_nominal,
        ee_frame=EE_SITE,
        ee_site_id=ee_site,
        n=n,
        qpos_adr=_readonly(qpos_adr),
        dof_adr=_readonly(dof_adr),
        actuator_ids=_readonly(act_ids),
        joint_axes=_readonly(m.jnt_axis[jnt_ids]),
        q_start=_readonly(q_start),
        armature=_readonly(m.dof_armature[dof_adr]),
        damping=_readonly(m.dof_damping[dof_adr]),
        tau_max=_readonly(tau_max),
        q_min=_readonly(q_min),
        q_max=_readonly(q_max),
        hand_qpos_adr=_readonly(hand_qpos_adr),
        hand_dof_adr=_readonly(hand_dof_adr),
        grip_tendon_id=_id(m, mujoco.mjtObj.mjOBJ_TENDON, _GRIP_TENDON),
        hand_site_id=_id(m, mujoco.mjtObj.mjOBJ_SITE, _HAND_SITE),
        wall_geom_id=wall,
        target_mocap_id=target_mocap,
        _qpos_start=_readonly(qpos_start),
    )
    logger.info(
        "loaded %s: n=%d, robot mass true %.3f kg, nominal %.3f kg",
        name,
        n,
        pin.computeTotalMass(pin_true),
        pin.computeTotalMass(pin_nominal),
    )
    return model


def load_model(name: str = "hule7") -> RobotModel:
    """Load (once per name, then cached) the model ``name``, one of :data:`MODEL_NAMES`.

    Raises:
        ParamError: unknown name (``model``; the message lists the valid names).
        ValueError: a malformed model file.
    """
    return _load_cached(_check_name(name))


def ee_placement(
    pin_model: pin.Model, data: pin.Data, q: np.ndarray, frame: str = EE_SITE
) -> tuple[np.ndarray, np.ndarray]:
    """End-effector position p (3,) [m] and rotation R (3, 3) (frame -> world) at q [rad].

    Runs the forward kinematics (updates ``data.oMf``).
    """
    fid = pin_model.getFrameId(frame)
    pin.framesForwardKinematics(pin_model, data, np.asarray(q, dtype=float))
    oMf = data.oMf[fid]
    return np.array(oMf.translation), np.array(oMf.rotation)


def ee_jacobian(
    pin_model: pin.Model, data: pin.Data, q: np.ndarray, frame: str = EE_SITE
) -> np.ndarray:
    """End-effector Jacobian (6, n) at q [rad], LOCAL_WORLD_ALIGNED, rows [v (m/s); w (rad/s)].

    The velocity is that of the frame origin, expressed in world axes. Runs the kinematics.
    """
    fid = pin_model.getFrameId(frame)
    J = pin.computeFrameJacobian(
        pin_model, data, np.asarray(q, dtype=float), fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    )
    # a 6x1 Eigen matrix comes back as a (6,) array: restore the column
    return np.array(J).reshape(6, pin_model.nv)


def mj_site_jacobian(
    mj_model: mujoco.MjModel, mj_data: mujoco.MjData, site_id: int, dof_adr: np.ndarray
) -> np.ndarray:
    """MuJoCo site Jacobian (6, len(dof_adr)), rows [v (m/s); w (rad/s)] in world axes.

    Same convention as :func:`ee_jacobian`. Needs the kinematics of ``mj_data`` computed
    (``mj_kinematics`` + ``mj_comPos``, or ``mj_forward``).
    """
    jacp = np.zeros((3, mj_model.nv))
    jacr = np.zeros((3, mj_model.nv))
    mujoco.mj_jacSite(mj_model, mj_data, jacp, jacr, site_id)
    return np.vstack([jacp, jacr])[:, np.asarray(dof_adr, dtype=int)]
