"""The sampled-data plant: MuJoCo physics behind a zero-order hold and quantized encoders.

docs/theory.md, "Sampled-data plant": the controller and the virtual wall run at the sample
period T (1 ms); the torques they compute are held constant (ZOH) while MuJoCo integrates
``substeps`` finer physics steps; joint angles are read from quantized encoders, optionally
``delay`` samples late, and joint velocity is a backward difference of those readings
(optionally low-pass filtered). Nothing downstream reads MuJoCo's exact velocities: the exact
state is kept for the energy bookkeeping (what really happened at the environment port) and
for the viewer only.

The human hand (eq. 22) is physics inside the MJCF: a mass on three slide joints with damping to
ground, coupled to the handle by a zero-rest-length tendon spring (the grip). The handle's
force sensor measures that grip force (optionally low-pass filtered, delayed and noisy). The
person's intent is a stiffness on the hand joints toward a target (MuJoCo joint springs),
changed from here.

The device non-idealities (torque lag, transmission compliance with the encoders on the motor
side, friction and its compensation by the drive, soft cuffs) are built into the MuJoCo model by
:mod:`hule_viz.sim.device` (docs/device.md); with every one of them off the plant is the
robot's own model, number for number, but for its geoms and lights: the physics model has
none (they only draw; :mod:`hule_viz.sim.physics_model`), the viewer and the wall's drawing
read :attr:`Plant.visual`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import mujoco
import numpy as np

from hule_viz.model import RobotModel
from hule_viz.plant_config import PlantConfig
from hule_viz.sim import friction
from hule_viz.sim._kernels import (
    drive_torque,
    encoder_sample,
    handle_acceleration,
    hold_torque,
    limit_distance,
    noisy_sensor_chain,
    state_bounds,
)
from hule_viz.sim.device import Device, SpecEdit, build_device

__all__ = ["Divergence", "Plant", "Samples"]

log = logging.getLogger(__name__)

_NOISE_BLOCK = 4096
"""Sensor noise is drawn in blocks of this many samples (one generator call per block)."""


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
    acc: np.ndarray | None = None
    """True handle acceleration (3,) [m/s^2], world frame, mean over the last period (an
    accelerometer before its noise and bias); None unless ``accel_estimator`` is
    "accelerometer"."""


class Plant:
    """One MuJoCo model and data behind ZOH + encoders. Touched by one thread only."""

    def __init__(
        self, robot: RobotModel, cfg: PlantConfig, *, edit: SpecEdit | None = None
    ) -> None:
        """``edit`` (optional): an MjSpec edit applied before the device's (paddle checks)."""
        cfg.validate()
        self.robot = robot
        self.cfg = cfg
        # Own model: the session changes wall position and intent springs in it.
        dev: Device = build_device(robot, cfg, edit)
        self.device = dev
        self.m: mujoco.MjModel = dev.m
        self.m.opt.timestep = cfg.T / cfg.substeps
        self.d = mujoco.MjData(self.m)
        n = robot.n
        self.n = n
        # int64 and contiguous: handed to the kernels as they are
        self._qadr = np.ascontiguousarray(dev.enc_qadr, dtype=np.int64)
        self._link_qadr = np.ascontiguousarray(dev.link_qadr, dtype=np.int64)
        self._vadr = np.ascontiguousarray(dev.check_vadr, dtype=np.int64)
        self._act = np.ascontiguousarray(dev.act, dtype=np.int64)
        hinge = self.m.jnt_type[self.m.dof_jntid[dev.link_vadr]] == mujoco.mjtJoint.mjJNT_HINGE
        if cfg.counts_per_rev > 0:
            self._res = np.where(hinge, 2.0 * np.pi / cfg.counts_per_rev, cfg.linear_resolution)
        else:
            self._res = np.zeros(n)
        self._quantized = bool(self._res.any())
        self._alpha = (
            1.0 - np.exp(-2.0 * np.pi * cfg.vel_filter_hz * cfg.T) if cfg.vel_filter_hz > 0 else 1.0
        )
        self._ee_site = int(dev.ee_site)
        self._has_hand = dev.grip_tendon >= 0
        self._hand_qadr = dev.hand_qadr
        self._hand_jnt = self.m.dof_jntid[dev.hand_vadr] if self._has_hand else None
        self._K_grip = float(self.m.tendon_stiffness[dev.grip_tendon]) if self._has_hand else 0
        self._hand_site = int(dev.hand_site) if self._has_hand else -1
        self._init_device()
        self._bind_views()
        self._tau_max = np.ascontiguousarray(robot.tau_max, dtype=float)
        self._damping0 = self.m.dof_damping.copy()
        self._init_limit_guard()
        self.tau_applied = np.zeros(n)
        self._push = np.zeros(3)
        self.reset()

    def _init_device(self) -> None:
        """Sensor chains, friction and its compensation by the drive of the non-ideal device."""
        cfg, dev = self.cfg, self.device
        self._fs_on = cfg.fs_cutoff_hz > 0.0 or cfg.fs_delay > 0 or cfg.fs_noise > 0.0
        self._fs_beta = (
            1.0 - np.exp(-2.0 * np.pi * cfg.fs_cutoff_hz * cfg.T) if cfg.fs_cutoff_hz > 0 else 1.0
        )
        self._f_c = np.ascontiguousarray(dev.f_coulomb, dtype=float)
        self._fric = np.flatnonzero(dev.f_stiction > 0.0)  # joints with (LuGre) friction
        self._direct = friction.direct(self.m) if self._fric.size else None
        """(mj_step, mj_getState) addresses: the friction's physics steps in compiled code
        (None: through the bindings, or no friction)."""
        self._t_now = np.zeros(1)
        self._comp = cfg.friction_comp > 0.0
        self._comp_c = cfg.friction_comp * self._f_c
        self._comp_b = cfg.friction_comp * np.asarray(dev.viscous, dtype=float)
        step = self._res[self._res > 0]
        # the smooth sign of the compensation spans one encoder count per sample
        self._v_eps = float(step.max() / cfg.T) if step.size else 0.05
        self._accel = cfg.accel_estimator == "accelerometer"
        self._rotors = np.flatnonzero(dev.rotor_of >= 0)

    _VIEWS = ("_qpos", "_qvel", "_ctrl", "_site_xpos", "_site_xmat", "_warnings", "_ud", "_qfrc",
              "_d_addr", "_ee_R")  # fmt: skip

    def _bind_views(self) -> None:
        """Views into the MjData buffers (fixed for the data's lifetime) for the kernels."""
        d = self.d
        self._qpos, self._qvel, self._ctrl = d.qpos, d.qvel, d.ctrl
        self._ud, self._qfrc, self._d_addr = d.userdata, d.qfrc_applied, int(d._address)
        self._ee_R = d.site_xmat[self._ee_site].reshape(3, 3)
        self._ee_R.flags.writeable = False
        self._site_xpos, self._site_xmat = d.site_xpos, d.site_xmat
        self._warnings = d.warning.number

    def __getstate__(self) -> dict[str, object]:
        # a copied view would no longer alias the copied MjData: rebind after copy/unpickle
        return {k: v for k, v in self.__dict__.items() if k not in self._VIEWS}

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self._bind_views()

    # ------------------------------------------------------------------ state
    def reset(self, qpos: np.ndarray | None = None, q_offset: np.ndarray | None = None) -> None:
        """Back to the start keyframe (robot + hand), at rest, clocks and filters cleared.

        ``qpos`` is in the layout of the robot's own model (``robot.qpos_start()``); a rotor
        starts at its link's angle, a cuff at its rest position.
        """
        mujoco.mj_resetData(self.m, self.d)
        self._write_friction()
        self.set_push(self._push)
        q0 = self.robot.qpos_start() if qpos is None else qpos
        dev = self.device
        if dev.rebuilt:
            self.d.qpos[dev.qpos_map] = q0
            self.d.qpos[dev.rotor_of[self._rotors]] = self.d.qpos[self._link_qadr[self._rotors]]
        else:
            self.d.qpos[:] = q0
        if q_offset is not None:
            self.d.qpos[self._link_qadr] += q_offset
            if dev.rebuilt:
                self.d.qpos[dev.rotor_of[self._rotors]] += q_offset[self._rotors]
        self.d.qvel[:] = 0.0
        mujoco.mj_forward(self.m, self.d)
        if self._has_hand:
            if q_offset is not None:
                self._place_hand_on_handle()
            hq = self._hand_qadr
            # slide joints along world axes: hand site = origin + qpos
            self._hand_origin = self.d.site_xpos[self._hand_site] - self.d.qpos[hq]
        q = self._quantize(self.d.qpos[self._qadr])
        self._ring = np.tile(q, (self.cfg.delay, 1))  # the d readings in flight, oldest at head
        self._head = 0
        self._q_prev = q.copy()
        self._q_drive = q.copy()
        self._qd_f = np.zeros(self.n)
        self.tau_applied = np.zeros(self.n)
        self.d.ctrl[:] = 0.0
        self._warn0 = int(self.d.warning.number.sum())
        cfg = self.cfg
        self._fs_state = np.zeros(6)
        self._fs_ring = np.zeros((cfg.fs_delay, 6))
        self._fs_head = 0
        self._fs_rng = np.random.default_rng(cfg.noise_seed)
        self._fs_noise = np.zeros((0, 3))
        self._fs_k = 0
        self._acc = np.zeros(3)
        self._v_end = np.zeros(3)

    def _write_friction(self) -> None:
        """The LuGre parameters into the data, every bristle at rest (after a reset)."""
        if not self._fric.size:
            return
        dev, k = self.device, self._fric
        friction.write(self.d, dev.motor_vadr[k], dev.sigma0[k], dev.sigma1[k],
                       dev.f_coulomb[k], dev.f_stiction[k], self.cfg.v_stribeck)  # fmt: skip

    def _place_hand_on_handle(self) -> None:
        ee = self.d.site_xpos[self._ee_site]
        hq = self._hand_qadr
        self.d.qpos[hq] += ee - self.d.site_xpos[self._hand_site]
        mujoco.mj_forward(self.m, self.d)

    def _init_limit_guard(self) -> None:
        """Joint limits as MuJoCo constraints only where they can act (the same trajectory).

        MuJoCo's limit constraint is active only once a joint reaches its range (margin 0), but
        the constraint pipeline runs at every physics step even with nothing active. At the
        start of each period (:meth:`advance`, so edits of the state from outside count too)
        the limits are switched off if every limited joint is farther than 3 v_max T from its
        range, else on. A joint starts the period at most v_max fast (the speed bound that
        :meth:`advance` enforces at every period's end) and, unless the simulation is
        diverging, its speed changes by less than 2 v_max within one period, so it moves less
        than 3 v_max T: the limits cannot engage while they are off, and the trajectory is the
        same either way (``tests/test_kernels.py`` checks it to the last bit, also while
        driving a joint into its stop).

        Where the limits are the model's only constraints (no friction loss, no equality, no
        tendon constraint, no geom to touch: both profiles, friction being LuGre), the guard
        switches MuJoCo's whole constraint stage instead of the limits alone: with no row either
        way the step is the same to the bit, and the empty stage is skipped.
        """
        m = self.m
        lim = np.flatnonzero(m.jnt_limited.astype(bool) & (m.jnt_margin <= 0.0))
        self._lim_qadr = m.jnt_qposadr[lim].astype(np.int64)
        self._lim_lo = np.ascontiguousarray(m.jnt_range[lim, 0], dtype=float)
        self._lim_hi = np.ascontiguousarray(m.jnt_range[lim, 1], dtype=float)
        dsbl = mujoco.mjtDisableBit
        only_limits = (
            m.neq == 0
            and m.ngeom == 0
            and not bool(np.any(m.dof_frictionloss > 0.0))
            and not bool(np.any(m.tendon_frictionloss > 0.0))
        )
        self._limit_bit = int(dsbl.mjDSBL_CONSTRAINT if only_limits else dsbl.mjDSBL_LIMIT)
        # guard only if limits are on in the model and all of them are plain joint limits
        self._limit_guard = (
            not (m.opt.disableflags & (int(dsbl.mjDSBL_LIMIT) | int(dsbl.mjDSBL_CONSTRAINT)))
            and len(lim) == int(m.jnt_limited.sum())
            and not bool(np.any(m.tendon_limited))
        )
        self.limit_band = 3.0 * self.cfg.v_max * self.cfg.T
        """Distance to a joint's range [rad] ([m]) inside which its limit is simulated."""
        self._limits_on = True

    def _set_limits(self, on: bool) -> None:
        if not self._limit_guard or on == self._limits_on:
            return
        if on:
            self.m.opt.disableflags &= ~self._limit_bit
        else:
            self.m.opt.disableflags |= self._limit_bit
        self._limits_on = on

    def _guard_limits(self) -> None:
        if self._limit_guard:
            dmin = limit_distance(self._qpos, self._lim_qadr, self._lim_lo, self._lim_hi)
            self._set_limits(not dmin > self.limit_band)

    @property
    def limits_simulated(self) -> bool:
        """Whether MuJoCo's joint-limit constraints were on during the last period."""
        return self._limits_on

    def brake(self, on: bool) -> None:
        """Engage (or release) the drives' dynamic brake: viscous damping ``b_brake`` [N m s/rad]
        (scaled by torque limit) on every motor-side dof, what shorted windings give a cut drive
        (:mod:`hule_viz.sim.safety`)."""
        self.m.dof_damping[:] = self._damping0
        if on:
            scale = self._tau_max / 60.0
            self.m.dof_damping[self.motor_vadr] += self.cfg.b_brake * scale

    def set_push(self, force_world: np.ndarray) -> None:
        """A constant external force [N] on the end-effector body (the paddle checks' push)."""
        self._push = np.asarray(force_world, dtype=float).copy()
        body = self.m.site_bodyid[self._ee_site]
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
        self.m.qpos_spring[self._hand_qadr] = np.asarray(target) - self._hand_origin

    # ------------------------------------------------------------------ io
    def _quantize(self, q: np.ndarray) -> np.ndarray:
        if not self._quantized:
            return q.copy()
        return np.round(q / self._res) * self._res

    def sample(self) -> Samples:
        """Read the sensors at the current instant (encoders, differences, handle sensor)."""
        q, qd, f_h, self._head = encoder_sample(
            self._qpos, self._qadr, self._res, self._ring, self._head, self._q_prev,
            self._qd_f, self._alpha, self.cfg.T, self._site_xpos, self._hand_site,
            self._ee_site, self._K_grip,
        )  # fmt: skip
        if self._fs_on:
            f_h = self._force_sensor(f_h)
        return Samples(self.d.time, q, qd, f_h, self._acc.copy() if self._accel else None)

    def _force_sensor(self, f_h: np.ndarray) -> np.ndarray:
        """Low-pass, delay and seeded Gaussian noise of the handle force sensor [N]."""
        sigma = self.cfg.fs_noise
        if sigma > 0.0 and self._fs_k >= len(self._fs_noise):
            self._fs_noise = self._fs_rng.standard_normal((_NOISE_BLOCK, 3))
            self._fs_k = 0
        out, self._fs_head = noisy_sensor_chain(
            f_h, self._fs_state, self._fs_beta, self._fs_ring, self._fs_head,
            self._fs_noise, self._fs_k, sigma,
        )  # fmt: skip
        if sigma > 0.0:
            self._fs_k += 1
        return out

    def advance(self, tau: np.ndarray) -> None:
        """Hold ``tau`` (n,) [N m] (saturated at the actuator limits) for one period T.

        A non-finite torque (NaN or +-inf) is a divergence, not saturated: clipping an infinite
        command would hide a controller that blew up.

        Raises:
            ValueError: ``tau`` is not of shape (n,).
            Divergence: a non-finite torque, a NaN/Inf state, a new MuJoCo warning, or a joint
                speed past v_max.
        """
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (self.n,):
            raise ValueError(f"tau must have shape ({self.n},), got {tau.shape}")
        if self._comp:
            applied, finite = drive_torque(
                tau, self._tau_max, self._ctrl, self._act, self._comp_c, self._comp_b,
                self._v_eps, self._qpos, self._qadr, self._res, self._q_drive, self.cfg.T,
            )  # fmt: skip
        else:
            applied, finite = hold_torque(tau, self._tau_max, self._ctrl, self._act)
        if not finite:
            raise Divergence("controller produced a non-finite torque")
        self.tau_applied = applied
        self._guard_limits()
        if not self._fric.size:
            mujoco.mj_step(self.m, self.d, nstep=self.cfg.substeps)
        elif self._direct is not None:  # the friction between the physics steps, compiled
            fn_step, fn_state = self._direct
            friction.steps(fn_step, fn_state, self.m._address, self._d_addr, self._ud,
                           self._qvel, self._qfrc, self._t_now, self.cfg.substeps)  # fmt: skip
        else:
            friction.step_python(self.m, self.d, self.cfg.substeps)
        if self._accel:  # _acc holds the handle at t - h (see below) until the kernel's update
            self._acc[:] = self._site_xpos[self._ee_site]
        # mj_step leaves positions/sites of the state BEFORE its last integration: refresh them
        # so the energy bookkeeping and the handle sensor see the present, not h ago
        mujoco.mj_kinematics(self.m, self.d)
        if self._accel:
            handle_acceleration(self._site_xpos, self._ee_site, self._acc, self._v_end,
                                self._acc, self.m.opt.timestep, self.cfg.T)  # fmt: skip
        self._check()

    def _check(self) -> None:
        d = self.d
        vmax, w = state_bounds(self._qvel, self._vadr, self._qpos, self._warnings)
        if not vmax <= self.cfg.v_max:
            if vmax == np.inf:
                raise Divergence(f"non-finite state at t = {d.time:.4f} s")
            raise Divergence(
                f"joint speed {vmax:.1f} rad/s exceeds the bound {self.cfg.v_max:g} rad/s"
                f" at t = {d.time:.4f} s"
            )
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
        return self.d.site_xpos[self._ee_site].copy()

    def ee_rotation(self) -> np.ndarray:
        """True end-effector rotation (3, 3) (a copy)."""
        return self.d.site_xmat[self._ee_site].reshape(3, 3).copy()

    def ee_rotation_view(self) -> np.ndarray:
        """True end-effector rotation (3, 3): a read-only view of the data (the present pose
        whenever it is read)."""
        return self._ee_R

    def q_true(self) -> np.ndarray:
        """True link angles (n,) [rad] ([m]) (the encoders read the motors when compliant)."""
        return self.d.qpos[self._link_qadr].copy()

    def accelerometer(self) -> np.ndarray:
        """True handle acceleration (3,) [m/s^2], world frame, mean over the last period.

        Zeros unless ``accel_estimator`` is "accelerometer" (it is only computed then).
        """
        return self._acc.copy()

    @property
    def visual(self) -> mujoco.MjModel:
        """The full model (geoms, lights) for drawing only: same bodies and ids as :attr:`m`,
        poses from :attr:`d` (``xpos`` [m], ``xquat``); nothing steps it (``device.visual``)."""
        return self.device.visual

    @property
    def link_vadr(self) -> np.ndarray:
        """(n,) dof addresses of the link joints in this plant's model."""
        return self.device.link_vadr

    @property
    def motor_vadr(self) -> np.ndarray:
        """(n,) dof addresses of the motor side (rotors if compliant, else the links)."""
        return self.device.motor_vadr

    @property
    def time(self) -> float:
        return float(self.d.time)
