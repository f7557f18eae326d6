"""The device's physics beyond the rigid model: transmission, friction, current loop, cuffs.

Built by :func:`build_device` as ``mujoco.MjSpec`` edits of the robot's own MJCF (no second
hand-kept model file), so everything runs inside MuJoCo's C step
(``mj_step(m, d, nstep=substeps)``). docs/device.md gives each effect's source and range.
The physics model has no geoms and no lights (contacts are off: they only draw, and cost
``mj_step`` their poses); the full model is kept beside it for drawing
(:mod:`hule_viz.sim.physics_model`).

- Torque (current-loop) lag tau_a [s]: each joint actuator gets ``dyntype = filterexact`` with
  time constant tau_a, torque = act, d act/dt = (u - act) / tau_a.
- Transmission compliance k_j [N m/rad], c_j [N m s/rad]: a rotor body per robot joint, a hinge
  (slide) on the same axis as the link joint, child of the link's parent and massless but for
  its armature (the reflected motor inertia, today's joint armature, which the link joint loses).
  A fixed tendon of length q_m - q_link with stiffness k_j and damping c_j ties the two; the
  actuator drives the rotor, and the encoder reads the rotor (motor side), as on cable and
  screw drives. The rigid model is the limit k_j -> inf.
- Friction: the LuGre model on the motor-side dof (rotor, or the joint itself when rigid),
  Coulomb f_c with a Stribeck breakaway f_s, computed inside MuJoCo's step by
  :mod:`hule_viz.sim.friction` (no constraint row; it sticks at zero speed with a presliding
  deflection below z_ba instead of chattering); viscous friction is the MJCF's joint damping,
  moved to the motor side.
- Cuff / soft tissue k_cuff [N/m], c_cuff [N s/m]: each strapped arm segment (upper arm,
  forearm) gets three slide joints along its cuff's axes with joint stiffness and damping,
  the spring reference preloaded so the segment's weight is carried at the start pose.
- Grip K_h [N/m] and hand damping B_h [N s/m] (eq. 22): the "grip" tendon's stiffness and the
  hand joints' damping.

Per-joint quantities are given for a 60 N m joint and scaled by each joint's torque limit
(:class:`~hule_viz.plant_config.PlantConfig`).
"""

from __future__ import annotations

import copy
import functools
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from hule_viz.model import HAND_JOINTS, HUMAN_SEGMENTS, RobotModel
from hule_viz.plant_config import PlantConfig
from hule_viz.sim import friction
from hule_viz.sim.physics_model import split_models

__all__ = ["REFERENCE_TORQUE", "Device", "build_device", "joint_scale"]

REFERENCE_TORQUE = 60.0
"""Torque limit [N m] of the joint for which per-joint device quantities are given."""

SpecEdit = Callable[[mujoco.MjSpec], None]


@dataclass(frozen=True, slots=True)
class Device:
    """A plant model and where its parts live (addresses in that model)."""

    m: mujoco.MjModel
    """The physics model: no geoms and no lights (:mod:`hule_viz.sim.physics_model`)."""
    rebuilt: bool
    """False: the robot's own model (without geoms), the ideal plant; True: built from a spec
    with the device's edits."""
    link_qadr: np.ndarray
    """(n,) qpos addresses of the link joints (robot order)."""
    link_vadr: np.ndarray
    """(n,) dof addresses of the link joints."""
    enc_qadr: np.ndarray
    """(n,) qpos addresses the encoders read (the rotors if compliant, else the links)."""
    motor_vadr: np.ndarray
    """(n,) dof addresses of the motor side (rotor or link): friction acts here."""
    check_vadr: np.ndarray
    """dof addresses bounded by v_max (links, and rotors if any)."""
    act: np.ndarray
    """(n,) actuator ids, robot order."""
    f_coulomb: np.ndarray
    """(n,) Coulomb friction [N m] ([N])."""
    f_stiction: np.ndarray
    """(n,) breakaway friction [N m] ([N]); equal to f_coulomb when there is no stiction."""
    viscous: np.ndarray
    """(n,) motor-side viscous friction [N m s/rad] ([N s/m])."""
    sigma0: np.ndarray
    """(n,) LuGre bristle stiffness [N m/rad] ([N/m]); 0 where there is no friction."""
    sigma1: np.ndarray
    """(n,) LuGre bristle damping at rest [N m s/rad] ([N s/m])."""
    qpos_map: np.ndarray
    """(nq_robot_model,) address in this model of each qpos of the robot's own model."""
    rotor_of: np.ndarray
    """(n,) qpos address of each joint's rotor (-1: rigid)."""
    ee_site: int
    hand_site: int
    grip_tendon: int
    hand_qadr: np.ndarray
    hand_vadr: np.ndarray
    visual: mujoco.MjModel
    """The same model with its geoms and lights, for drawing only (same bodies and ids as
    :attr:`m`; the wall geom's position and colour are written here). Nothing steps it."""


def joint_scale(robot: RobotModel) -> np.ndarray:
    """(n,) factor of each joint's k_j, c_j [-]: tau_max,i / 60 N m for a hinge, 1 for a slide.

    (The paddle's slide joint takes k_j, c_j as they are, in N/m and N s/m.)
    """
    m = robot.mj_model
    hinge = m.jnt_type[m.dof_jntid[np.asarray(robot.dof_adr)]] == mujoco.mjtJoint.mjJNT_HINGE
    return np.where(hinge, np.asarray(robot.tau_max, dtype=float) / REFERENCE_TORQUE, 1.0)


def _needs_spec(cfg: PlantConfig) -> bool:
    return (
        cfg.k_j > 0.0 or cfg.tau_a > 0.0 or cfg.f_coulomb > 0.0 or cfg.f_stiction > 0.0
        or cfg.k_cuff > 0.0
    )  # fmt: skip


def build_device(robot: RobotModel, cfg: PlantConfig, edit: SpecEdit | None = None) -> Device:
    """The plant model for ``cfg``: the robot's own model when ideal, else MjSpec edits of it.

    Either way the physics model ``m`` is compiled without geoms and lights and the full model
    kept as ``visual`` (:func:`~hule_viz.sim.physics_model.split_models`: same numbers, same
    trajectory to the last bit). ``edit`` (optional) changes the spec first (the two-mass
    paddle of the paddle checks) and forces a rebuild.
    """
    src = robot.mj_model
    n = robot.n
    names = _robot_joint_names(robot)
    scale = joint_scale(robot)
    fc = cfg.f_coulomb * np.asarray(robot.tau_max, dtype=float)
    fs = np.maximum(fc, cfg.f_stiction * np.asarray(robot.tau_max, dtype=float))
    if not _needs_spec(cfg) and edit is None:
        m, visual = (copy.deepcopy(x) for x in _plain_models(str(robot.xml_path)))
        for model in (m, visual):
            _set_hand(model, robot, cfg)
        qadr = np.asarray(robot.qpos_adr, dtype=np.int64)
        vadr = np.asarray(robot.dof_adr, dtype=np.int64)
        return Device(
            m, False, qadr, vadr, qadr, vadr, vadr, np.asarray(robot.actuator_ids, np.int64),
            fc, fs, np.asarray(m.dof_damping[vadr], dtype=float), np.zeros(n), np.zeros(n),
            np.arange(src.nq, dtype=np.int64), np.full(n, -1, np.int64),
            robot.ee_site_id, robot.hand_site_id, robot.grip_tendon_id,
            np.asarray(robot.hand_qpos_adr, np.int64), np.asarray(robot.hand_dof_adr, np.int64),
            visual,
        )  # fmt: skip
    spec = mujoco.MjSpec.from_file(str(robot.xml_path))
    if edit is not None:
        edit(spec)
    compliant = cfg.k_j > 0.0
    act_names = [mujoco.mj_id2name(src, mujoco.mjtObj.mjOBJ_ACTUATOR, int(a)) for a in
                 robot.actuator_ids]  # fmt: skip
    for i, jname in enumerate(names):
        joint = spec.joint(jname)
        motor_joint = jname
        if compliant and i < cfg.compliant_joints:
            motor_joint = _add_rotor(spec, src, jname, joint)
            tendon = spec.add_tendon()
            tendon.name = f"transmission_{jname}"
            tendon.stiffness = _poly(tendon.stiffness, cfg.k_j * scale[i])
            tendon.damping = _poly(tendon.damping, cfg.c_j * scale[i])
            tendon.springlength = [0.0, 0.0]
            tendon.wrap_joint(motor_joint, 1.0)
            tendon.wrap_joint(jname, -1.0)
        a = spec.actuator(act_names[i])
        a.target = motor_joint
        if cfg.tau_a > 0.0:
            a.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT
            prm = np.zeros(len(a.dynprm))
            prm[0] = cfg.tau_a
            a.dynprm = prm
    if cfg.k_cuff > 0.0:
        _soften_cuffs(spec, src, cfg)
    for key in list(spec.keys):  # keyframes no longer match nq; the plant maps qpos itself
        spec.delete(key)
    spec.nuserdata = friction.size(int(np.count_nonzero(fs > 0.0)))
    m, visual = split_models(spec)
    for model in (m, visual):
        _set_hand(model, robot, cfg, rebuilt=True)
    jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in names]
    link_q = m.jnt_qposadr[jid].astype(np.int64)
    link_v = m.jnt_dofadr[jid].astype(np.int64)
    enc_q, motor_v, rotor_of = link_q.copy(), link_v.copy(), np.full(n, -1, np.int64)
    for i, jname in enumerate(names):
        r = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"rotor_{jname}")
        if r >= 0:
            enc_q[i] = rotor_of[i] = m.jnt_qposadr[r]
            motor_v[i] = m.jnt_dofadr[r]
    check = np.unique(np.concatenate([link_v, motor_v]))
    qmap = np.empty(src.nq, dtype=np.int64)
    for j in range(src.njnt):
        jname = mujoco.mj_id2name(src, mujoco.mjtObj.mjOBJ_JOINT, j)
        k = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, jname)
        width = {0: 7, 1: 4}.get(int(src.jnt_type[j]), 1)
        a0, b0 = int(src.jnt_qposadr[j]), int(m.jnt_qposadr[k])
        qmap[a0 : a0 + width] = np.arange(b0, b0 + width)
    act = np.array(
        [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in act_names], np.int64
    )
    hand = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, h) for h in HAND_JOINTS]
    has_hand = robot.grip_tendon_id >= 0
    sigma0, sigma1 = _bristles(m, motor_v, fs, cfg)
    return Device(
        m, True, link_q, link_v, enc_q, motor_v, check, act, fc, fs,
        np.asarray(m.dof_damping[motor_v], dtype=float), sigma0, sigma1, qmap, rotor_of,
        mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "ee"),
        mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "hand") if has_hand else -1,
        mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, "grip") if has_hand else -1,
        m.jnt_qposadr[hand].astype(np.int64) if has_hand else np.zeros(0, np.int64),
        m.jnt_dofadr[hand].astype(np.int64) if has_hand else np.zeros(0, np.int64),
        visual,
    )  # fmt: skip


def _bristles(
    m: mujoco.MjModel, motor_v: np.ndarray, fs: np.ndarray, cfg: PlantConfig
) -> tuple[np.ndarray, np.ndarray]:
    """LuGre gains (sigma0, sigma1) of each joint's motor-side dof (0 without friction) on the
    dof's inertia: MuJoCo's ``dof_M0``, the mass matrix's diagonal at the reference pose (a
    rotor's is its armature)."""
    return friction.bristle_gains(fs, m.dof_M0[motor_v], cfg.z_presliding, cfg.T / cfg.substeps)


@functools.lru_cache(maxsize=8)
def _plain_models(xml_path: str) -> tuple[mujoco.MjModel, mujoco.MjModel]:
    """(physics, visual) of the robot's own MJCF, compiled once per file (callers copy them)."""
    return split_models(mujoco.MjSpec.from_file(xml_path))


def _robot_joint_names(robot: RobotModel) -> list[str]:
    m = robot.mj_model
    jnt = m.dof_jntid[np.asarray(robot.dof_adr)]
    return [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, int(j)) for j in jnt]


def _add_rotor(spec: mujoco.MjSpec, src: mujoco.MjModel, jname: str, joint: mujoco.MjsJoint) -> str:
    """A rotor body beside the link (same frame, same axis), carrying the joint's armature."""
    jid = mujoco.mj_name2id(src, mujoco.mjtObj.mjOBJ_JOINT, jname)
    bid = int(src.jnt_bodyid[jid])
    parent = int(src.body_parentid[bid])
    pname = mujoco.mj_id2name(src, mujoco.mjtObj.mjOBJ_BODY, parent)
    pbody = spec.worldbody if parent == 0 else spec.body(pname)
    rotor = pbody.add_body()
    rotor.name = f"rotor_{jname}"
    rotor.pos = np.array(src.body_pos[bid], dtype=float)
    rotor.quat = np.array(src.body_quat[bid], dtype=float)
    # massless but for the armature (a tiny inertia keeps the compiler's checks satisfied)
    rotor.explicitinertial = True
    rotor.mass = 1e-6
    rotor.inertia = np.array([1e-9, 1e-9, 1e-9])
    rj = rotor.add_joint()
    rj.name = f"rotor_{jname}"
    rj.type = joint.type
    rj.axis = np.array(joint.axis, dtype=float)
    rj.pos = np.array(joint.pos, dtype=float)
    rj.armature = joint.armature
    rj.damping = np.array(joint.damping, dtype=float)
    joint.armature = 0.0
    joint.damping = np.zeros(len(joint.damping))
    return rj.name


def _poly(current: object, linear: float) -> object:
    """A stiffness/damping spec value: MuJoCo 4 keeps (linear, polynomial terms) arrays."""
    if np.ndim(current) == 0:  # type: ignore[arg-type]
        return float(linear)
    out = np.zeros(len(current))  # type: ignore[arg-type]
    out[0] = linear
    return out


def _soften_cuffs(spec: mujoco.MjSpec, src: mujoco.MjModel, cfg: PlantConfig) -> None:
    """Three slide joints (cuff axes) with stiffness k_cuff, damping c_cuff per arm segment."""
    d = mujoco.MjData(src)
    mujoco.mj_forward(src, d)
    g = np.asarray(src.opt.gravity, dtype=float)
    for seg in HUMAN_SEGMENTS:
        bid = mujoco.mj_name2id(src, mujoco.mjtObj.mjOBJ_BODY, seg)
        if bid < 0:
            continue
        body = spec.body(seg)
        R = d.xmat[bid].reshape(3, 3)
        mass = float(src.body_mass[bid])
        for k, axis in enumerate(np.eye(3)):
            j = body.add_joint()
            j.name = f"cuff_{seg}_{'xyz'[k]}"
            j.type = mujoco.mjtJoint.mjJNT_SLIDE
            j.axis = axis
            j.stiffness = _poly(j.stiffness, cfg.k_cuff)
            j.damping = _poly(j.damping, cfg.c_cuff)
            # the spring carries the segment's weight at the start pose: k (ref - 0) = -m g.a
            j.springref = -mass * float(g @ (R @ axis)) / cfg.k_cuff


def _set_hand(
    m: mujoco.MjModel, robot: RobotModel, cfg: PlantConfig, rebuilt: bool = False
) -> None:
    """Grip stiffness K_h [N/m] and hand damping B_h [N s/m] (eq. 22) into the model."""
    if robot.grip_tendon_id < 0:
        return
    tid = (
        mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, "grip") if rebuilt
        else robot.grip_tendon_id
    )  # fmt: skip
    if m.tendon_stiffness[tid] != cfg.k_grip:
        m.tendon_stiffness[tid] = cfg.k_grip
    for h in HAND_JOINTS:
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, h)
        v = int(m.jnt_dofadr[j])
        if m.dof_damping[v] != cfg.b_hand:
            m.dof_damping[v] = cfg.b_hand
