"""The sampled-data plant: MuJoCo physics behind a zero-order hold and quantized encoders.

THEORY section 5: the controller and the virtual wall run at the sample period T (1 ms); the
torques they compute are held constant (ZOH) while MuJoCo integrates ``substeps`` finer physics
steps; joint angles are read from quantized encoders, optionally ``delay`` samples late, and
joint velocity is a backward difference of those readings (optionally low-pass filtered).
Nothing downstream reads MuJoCo's exact velocities: the exact state is kept for the energy
bookkeeping (what really happened at the environment port) and for the viewer only.

The human hand (eq. 22) is physics inside the MJCF: a mass on three slide joints with damping to
ground, coupled to the handle by a zero-rest-length tendon spring (the grip). The handle's
force sensor measures that grip force. The person's intent is a stiffness on the hand joints
toward a target (MuJoCo joint springs), changed from here.
"""

from __future__ import annotations

import copy
import logging
from dataclasses import dataclass

import mujoco
import numpy as np

from hule_viz.config import PlantConfig
from hule_viz.model import RobotModel

__all__ = ["Divergence", "Plant", "Samples"]

log = logging.getLogger(__name__)

LINEAR_RESOLUTION = 1e-6
"""Encoder resolution of prismatic joints [m/count] (1 um linear scale; assumption)."""


class Divergence(RuntimeError):
    """The physics blew up: NaN/Inf, a MuJoCo warning, or a joint speed past the bound."""


@dataclass(slots=True)
class Samples:
    """What the device's electronics deliver at one control instant (all sampled)."""

    t: float
    """Sample time [s]."""
    q: np.ndarray
    """Quantized (and delayed) joint positions (n,) [rad] or [m]."""
    qd: np.ndarray
    """Backward-difference joint velocities (n,) [rad/s] (filtered if configured)."""
    f_h: np.ndarray
    """Handle force sensor: wrench the person applies to the handle, world frame (6,) [N, N m]."""


class Plant:
    """One MuJoCo model and data behind ZOH + encoders. Touched by one thread only."""

    def __init__(self, robot: RobotModel, cfg: PlantConfig) -> None:
        cfg.validate()
        self.robot = robot
        self.cfg = cfg
        # Own copy: the session changes wall position and intent springs in the model.
        self.m: mujoco.MjModel = copy.deepcopy(robot.mj_model)
        self.m.opt.timestep = cfg.T / cfg.substeps
        self.d = mujoco.MjData(self.m)
        n = robot.n
        self.n = n
        self._qadr = robot.qpos_adr
        self._vadr = robot.dof_adr
        self._act = robot.actuator_ids
        hinge = self.m.jnt_type[self.m.dof_jntid[robot.dof_adr]] == mujoco.mjtJoint.mjJNT_HINGE
        if cfg.counts_per_rev > 0:
            self._res = np.where(hinge, 2.0 * np.pi / cfg.counts_per_rev, LINEAR_RESOLUTION)
        else:
            self._res = np.zeros(n)
        self._quantized = bool(self._res.any())
        self._alpha = (
            1.0 - np.exp(-2.0 * np.pi * cfg.vel_filter_hz * cfg.T) if cfg.vel_filter_hz > 0 else 1.0
        )
        self._has_hand = robot.grip_tendon_id >= 0
        self._hand_jnt = self.m.dof_jntid[robot.hand_dof_adr] if self._has_hand else None
        self._K_grip = float(self.m.tendon_stiffness[robot.grip_tendon_id]) if self._has_hand else 0
        self.tau_applied = np.zeros(n)
        self._push = np.zeros(3)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, qpos: np.ndarray | None = None, q_offset: np.ndarray | None = None) -> None:
        """Back to the start keyframe (robot + hand), at rest, clocks and filters cleared."""
        mujoco.mj_resetData(self.m, self.d)
        self.set_push(self._push)
        self.d.qpos[:] = self.robot.qpos_start() if qpos is None else qpos
        if q_offset is not None:
            self.d.qpos[self._qadr] += q_offset
        self.d.qvel[:] = 0.0
        mujoco.mj_forward(self.m, self.d)
        if self._has_hand:
            if q_offset is not None:
                self._place_hand_on_handle()
            hq = self.robot.hand_qpos_adr
            # slide joints along world axes: hand site = origin + qpos
            self._hand_origin = self.d.site_xpos[self.robot.hand_site_id] - self.d.qpos[hq]
        q = self._quantize(self.d.qpos[self._qadr])
        self._hist = [q.copy() for _ in range(self.cfg.delay)]  # d samples in flight
        self._q_prev = q.copy()
        self._qd_f = np.zeros(self.n)
        self.tau_applied = np.zeros(self.n)
        self.d.ctrl[:] = 0.0
        self._warn0 = int(self.d.warning.number.sum())

    def _place_hand_on_handle(self) -> None:
        ee = self.d.site_xpos[self.robot.ee_site_id]
        hq = self.robot.hand_qpos_adr
        self.d.qpos[hq] += ee - self.d.site_xpos[self.robot.hand_site_id]
        mujoco.mj_forward(self.m, self.d)

    def set_push(self, force_world: np.ndarray) -> None:
        """A constant external force [N] on the end-effector body (the paddle checks' push)."""
        self._push = np.asarray(force_world, dtype=float).copy()
        body = self.m.site_bodyid[self.robot.ee_site_id]
        self.d.xfrc_applied[body, :3] = self._push

    def set_intent(self, target: np.ndarray | None, stiffness: float) -> None:
        """The person's intent: hand pulled toward ``target`` [m] with ``stiffness`` [N/m]."""
        if not self._has_hand:
            return
        jid = self._hand_jnt
        if target is None or stiffness <= 0.0:
            self.m.jnt_stiffness[jid] = 0.0
            return
        self.m.jnt_stiffness[jid] = stiffness
        # slide joints along world x, y, z: springref = target minus the joint's zero position
        self.m.qpos_spring[self.robot.hand_qpos_adr] = np.asarray(target) - self._hand_origin

    # ------------------------------------------------------------------ io
    def _quantize(self, q: np.ndarray) -> np.ndarray:
        if not self._quantized:
            return q.copy()
        return np.round(q / self._res) * self._res

    def sample(self) -> Samples:
        """Read the sensors at the current instant (encoders, differences, handle sensor)."""
        T = self.cfg.T
        q_now = self._quantize(self.d.qpos[self._qadr])
        if self._hist:
            self._hist.append(q_now)
            q = self._hist.pop(0)
        else:
            q = q_now
        qd_raw = (q - self._q_prev) / T
        self._q_prev = q
        if self._alpha == 1.0:
            self._qd_f = qd_raw
        else:
            self._qd_f += self._alpha * (qd_raw - self._qd_f)
        f_h = np.zeros(6)
        if self._has_hand:
            # zero-rest-length tendon spring: force on the handle = K_h (p_hand - p_ee)
            f_h[:3] = self._K_grip * (
                self.d.site_xpos[self.robot.hand_site_id] - self.d.site_xpos[self.robot.ee_site_id]
            )
        return Samples(self.d.time, q, self._qd_f.copy(), f_h)

    def advance(self, tau: np.ndarray) -> None:
        """Hold ``tau`` [N m] (saturated at the actuator limits) for one period T.

        Raises:
            Divergence: NaN/Inf state, a new MuJoCo warning, or a joint speed past v_max.
        """
        tau = np.clip(tau, -self.robot.tau_max, self.robot.tau_max)
        if not np.all(np.isfinite(tau)):
            raise Divergence("controller produced a non-finite torque")
        self.tau_applied = tau
        self.d.ctrl[self._act] = tau
        mujoco.mj_step(self.m, self.d, nstep=self.cfg.substeps)
        # mj_step leaves positions/sites of the state BEFORE its last integration: refresh them
        # so the energy bookkeeping and the handle sensor see the present, not h ago
        mujoco.mj_kinematics(self.m, self.d)
        self._check()

    def _check(self) -> None:
        d = self.d
        # one reduction: NaN/Inf anywhere in qvel propagates into the max (and fails the test)
        vmax = float(np.max(np.abs(d.qvel[self._vadr])))
        if not vmax <= self.cfg.v_max:
            if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
                raise Divergence(f"non-finite state at t = {d.time:.4f} s")
            raise Divergence(
                f"joint speed {vmax:.1f} rad/s exceeds the bound {self.cfg.v_max:g} rad/s"
                f" at t = {d.time:.4f} s"
            )
        w = int(d.warning.number.sum())
        if w > self._warn0:
            names = [
                mujoco.mjtWarning(i).name
                for i in range(len(d.warning.number))
                if d.warning.number[i] > 0
            ]
            self._warn0 = w
            raise Divergence(f"MuJoCo warning {', '.join(names)} at t = {d.time:.4f} s")

    # ------------------------------------------------------------------ truth
    def ee_position(self) -> np.ndarray:
        """True end-effector position (3,) [m] (for energy bookkeeping and the viewer)."""
        return self.d.site_xpos[self.robot.ee_site_id].copy()

    def ee_rotation(self) -> np.ndarray:
        return self.d.site_xmat[self.robot.ee_site_id].reshape(3, 3).copy()

    def q_true(self) -> np.ndarray:
        return self.d.qpos[self._qadr].copy()

    @property
    def time(self) -> float:
        return float(self.d.time)
