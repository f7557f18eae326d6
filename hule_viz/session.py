"""One experiment: plant + controller + virtual environment + trace, stepped at the control rate.

A Session owns its MjData and must be touched by one thread only (the real-time loop, or a
headless caller). Each :meth:`step` is one control period T:

1. the plant samples its sensors (quantized, delayed encoders; handle force sensor);
2. the kinematics maps the sampled angles to the end-effector pose and Jacobian;
3. the virtual wall computes its force from that sampled pose (eq. 28-32);
4. the controller computes torques from the measurement and the reference;
5. the plant holds the torques for T (ZOH) while MuJoCo integrates ``substeps`` steps;
6. the wall's energy E_c (eq. 27) is advanced with the true penetration; the trace records
   it beside E_meas, the same integral on the measured penetration (what the device sees);
7. the device's safety layer (:mod:`hule_viz.sim.safety`) checks the row: past its limits it
   latches a cut (drives off and braked, the wall silent, ``safety_cut`` says when and why) and
   the session runs on; :meth:`reset` re-arms it (a Z-width trial: :attr:`stop_on_cut`).

A numerical failure (a non-finite state, torque or energy) is caught within its step: the
session stops, reports ``diverged`` with the reason, and :meth:`reset` recovers it.
"""

from __future__ import annotations

import copy
import logging
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from hule_viz.commands import (
    Command,
    DeviceCommand,
    Pause,
    Play,
    Reset,
    RunFor,
    SetHandTarget,
    SetOptions,
    SetParams,
    Step,
    parse_command,
)
from hule_viz.config import SessionConfig, apply_params, params_of, set_param
from hule_viz.control import Controller, Kinematics, Measurement, make_controller
from hule_viz.control.telemetry import ChannelWriter, controller_channels
from hule_viz.errors import Unsupported
from hule_viz.jsonable import to_json
from hule_viz.model import RobotModel, load_model
from hule_viz.params import TABLE, ParamError, live_params, validate_param
from hule_viz.sim.environment import VirtualWall
from hule_viz.sim.plant import Divergence, Plant
from hule_viz.sim.safety import SafetyLayer
from hule_viz.sim.trajectory import (
    CartesianPath,
    JointSegment,
    Reference,
    square_path,
    wall_approach_path,
)
from hule_viz.trace import Trace, row_starts, session_layout, write_row
from hule_viz.verdicts import session_status, summarize

__all__ = ["SCENARIO_GEOMETRY", "Session", "Snapshot", "session_status"]

log = logging.getLogger(__name__)

SCENARIO_GEOMETRY: dict[str, dict[str, float]] = {
    # Distances below the start position of the hand [m] (assumptions; the paper gives none).
    # wall: the Z-width trial of Fig. 3, a 5th-order move 8 cm down, through a wall 3 cm below.
    "wall": {"wall_below": 0.03, "depth": 0.08, "settle": 2.0},
    # square: the path of Fig. 5-7, a 10 cm square in the y-z plane whose lower edge runs 4 cm
    # inside a wall 6 cm below the start (a ~4 N press with K_d,z = 100 N/m, cf. Table I F_max).
    "square": {"wall_below": 0.06, "side": 0.10, "settle": 1.0},
    "free": {"wall_below": 0.06, "side": 0.10, "settle": 1.0},
}

@dataclass(slots=True)
class Snapshot:
    """What a viewer needs at one instant (copies; safe to hand to another thread)."""

    t: float
    xpos: np.ndarray
    """Body positions (nbody, 3) [m]."""
    xquat: np.ndarray
    """Body orientations (nbody, 4) (w, x, y, z)."""
    x: np.ndarray
    x_d: np.ndarray
    f_c: float
    E_c: float
    in_contact: bool
    diverged: bool
    reason: str
    z_e: float


class Session:
    """Plant + controller + environment + trace. See the module docstring."""

    def __init__(
        self,
        cfg: SessionConfig | None = None,
        *,
        robot: RobotModel | None = None,
        live: bool = False,
        channels: bool = True,
    ) -> None:
        self.live = live
        self.record_channels = channels
        """Record the controller's trace channels (VDC's virtual power flows and estimates:
        :mod:`hule_viz.control.telemetry`); off for sweeps, which judge E_c only."""
        self.stop_on_cut = False
        """End the run at a safety cut, as at a divergence (a Z-width trial: the rows after
        the cut judge nothing); otherwise the session keeps running with the drives off."""
        self._build((cfg or SessionConfig()).validate(), robot)

    # ------------------------------------------------------------------ setup
    def _build(self, cfg: SessionConfig, robot: RobotModel | None) -> None:
        """Make the plant, controller, wall and trace of ``cfg`` and reset (also a rebuild)."""
        self.cfg = cfg
        self.robot = robot or load_model(self.cfg.model)
        live = self.live
        T = self.cfg.plant.T
        self.plant = Plant(self.robot, copy.deepcopy(self.cfg.plant))
        self.kin = Kinematics(self.robot.pin_nominal, self.robot.ee_frame)
        # the plant's configuration selects the wall's acceleration estimator (eq. 29)
        self.wall = VirtualWall(self.cfg.env, 0.0, T, plant=self.cfg.plant)
        self.controller: Controller = self._make_controller(self.cfg.controller)
        self._channels = ChannelWriter(
            controller_channels(self.controller) if self.record_channels else (), self.controller
        )
        n = self._n = self.robot.n
        self._zero_q = np.zeros(n)
        self._zero_q.flags.writeable = False  # shared by every task-mode reference
        self.trace = Trace(
            [*session_layout(n), *((name, 1) for name in self._channels.columns)],
            capacity=16384,
            max_rows=240_000 if live else 0,
        )
        ch = self._at = self.trace.channels
        """The row's slice of each channel by name (the scalars first, in this order)."""
        self._cols = (ch["f_c"].start, ch["tau"].start, ch["q"].start)
        """Trace columns the safety layer reads: commanded force, applied torques, encoders."""
        self._row_at = row_starts(ch)
        """Where each channel of the row starts (:func:`hule_viz.trace.write_row`)."""
        pc = self.cfg.plant
        self.safety = SafetyLayer(pc.f_cut, pc.qd_cut, pc.t_sat_cut, T, self.robot.tau_max)
        self._zero_tau = np.zeros(n)
        self.wall_time = 0.0
        self.reset()

    def _make_controller(self, name: str) -> Controller:
        if self.cfg.model == "paddle":
            name = "render" if name in ("vdc", "render") else name
        return make_controller(name, self.robot, self.cfg)

    def reset(self) -> None:
        """Start the scenario again from the start pose (adaptation restarts too)."""
        cfg = self.cfg
        rng = np.random.default_rng(cfg.seed)
        n = self.robot.n
        q_off = cfg.q_offset * rng.uniform(-1.0, 1.0, n) if cfg.q_offset else None
        self.plant.reset(q_offset=q_off)
        self.plant.set_intent(
            None if cfg.human.intent_target is None else np.asarray(cfg.human.intent_target),
            cfg.human.intent_stiffness,
        )
        self.q_start = self.robot.q_start.copy()
        # the start pose of the hand, from the nominal kinematics at the start angles
        x_s, R_s, _ = self.kin.update(self.q_start)
        self.x_start, self.R_start = x_s, R_s
        geo = SCENARIO_GEOMETRY[cfg.scenario]
        self.wall.enabled = cfg.scenario != "free"
        self.wall.z_e = (
            cfg.env.z_e if cfg.env.z_e is not None else float(self.wall.n @ x_s) - geo["wall_below"]
        )
        t0 = cfg.t_reg
        self.regulator = JointSegment(self.plant.q_true(), self.q_start, max(t0 * 0.8, 1e-9))
        self.path: CartesianPath
        if cfg.scenario == "wall":
            self.path = wall_approach_path(x_s, R_s, geo["depth"], cfg.t_f, t0)
        else:
            self.path = square_path(x_s, R_s, geo["side"], cfg.t_f, t0)
        self.t_end = t0 + self.path.duration + geo["settle"]
        self.diverged = False
        self.reason = ""
        self.safety_cut: dict[str, Any] | None = None
        """None, or ``{"t": s, "reason": str}``: when and why the safety layer cut the drives."""
        self.cut_row = 0
        """Trace rows up to and including the one that tripped the cut (0: no cut)."""
        self.safety.reset()
        self.plant.brake(False)
        self.E_meas_min = 0.0
        """Lowest measured energy so far [J]."""
        self.delta_meas_peak = 0.0
        """Deepest measured penetration in contact so far [m] (sets ``eps_meas``)."""
        self.trace.clear()
        self.wall_time = 0.0
        self._last_f_c = 0.0
        self._in_contact = False
        self._x_d = x_s.copy()
        s = self.plant.sample()
        x, R, J = self.kin.update(s.q)
        self.wall.reset(self.plant.ee_position(), x)
        self._f_d = np.zeros(6)
        self._f_d[:3] = -cfg.impedance.f_d * self.wall.n
        self._sync_wall_geom()
        self.controller.reset(Measurement(s.t, s.q, s.qd, x, R, J, J @ s.qd, s.f_h, np.zeros(6)))

    def _sync_wall_geom(self) -> None:
        """Move the drawn wall: a plane geom of the plant's visual model (the physics has none)."""
        gid = self.robot.wall_geom_id
        if gid < 0:
            return
        m = self.plant.visual
        n = self.wall.n
        m.geom_pos[gid] = self.x_start - (float(n @ self.x_start) - self.wall.z_e) * n
        m.geom_rgba[gid][3] = 0.35 if self.wall.enabled else 0.0

    # ------------------------------------------------------------------ reference
    def reference(self, t: float) -> Reference:
        """The reference at time t [s]: joint regulation first, then the Cartesian path."""
        if t < self.cfg.t_reg:
            q, qd, qdd = self.regulator(t)
            return Reference(t, "joint", q, qd, qdd, x=self.x_start, R=self.R_start)
        x, R, xd, xdd = self.path(t)
        z = self._zero_q
        return Reference(t, "task", self.q_start, z, z, x=x, R=R, xd=xd, xdd=xdd, f_d=self._f_d)

    # ------------------------------------------------------------------ stepping
    def step(self) -> bool:
        """Advance one control period. Returns False (and does nothing) once diverged (or cut,
        with :attr:`stop_on_cut`)."""
        if self.diverged or (self.stop_on_cut and self.safety_cut is not None):
            return False
        plant, wall = self.plant, self.wall
        cut = self.safety_cut is not None
        s = plant.sample()
        x, R, J = self.kin.update(s.q)
        env = wall.update(x, s.acc)  # the handle accelerometer's reading, if the plant has one
        ref = self.reference(s.t)
        try:
            if cut:  # the drives are off: no torque, whatever the controller would say
                plant.advance(self._zero_tau)
            else:
                f_c = wall.wrench(env.f_c)
                meas = Measurement(s.t, s.q, s.qd, x, R, J, J @ s.qd, s.f_h, f_c)
                plant.advance(self.controller.compute(meas, ref))
        except (Divergence, np.linalg.LinAlgError, FloatingPointError) as exc:
            self.diverge(str(exc))
            return False
        x_true = plant.ee_position()
        E_c = wall.integrate_energy(x_true)
        if not math.isfinite(E_c):
            self.diverge(f"non-finite wall energy at t = {s.t:.4f} s")
            return False
        self._last_f_c = env.f_c
        self._in_contact = env.in_contact
        self._x_d = ref.x
        tr = self.trace
        row = tr.row
        write_row(
            row, s.t, 0.0 if ref.mode == "joint" else 1.0, env.f_c, E_c, wall.E_meas,
            env.delta, wall.delta_true, env.v, env.a, env.f_damp, x_true, ref.x, ref.R,
            plant.ee_rotation_view(), s.f_h, plant.tau_applied, s.q, 1.0 if cut else 0.0,
            self._row_at,
        )  # fmt: skip
        if self._channels.columns:
            if self._channels.controller is not self.controller:  # switched live
                self._channels = ChannelWriter(self._channels.columns, self.controller)
            self._channels.write(row[self._at["cut"].stop :])
        tr.commit()
        E_meas = wall.E_meas
        if E_meas < self.E_meas_min:
            self.E_meas_min = E_meas
        if env.in_contact and env.delta > self.delta_meas_peak:
            self.delta_meas_peak = env.delta
        if not cut:
            hit = self.safety.check(row[None, :], *self._cols)
            if hit is not None:
                self.cut(s.t, hit[1])
        return True

    def cut(self, t: float, reason: str) -> None:
        """Latch the safety cut at time ``t`` [s]: drives off and braked, the wall silent
        (:mod:`hule_viz.sim.safety`); :meth:`reset` re-arms."""
        if self.safety_cut is not None:
            return
        self.safety_cut = {"t": float(t), "reason": reason}
        self.cut_row = len(self.trace)
        self.plant.brake(True)
        self.wall.mute()
        log.info("safety cut at t = %.3f s: %s", t, reason)

    def diverge(self, reason: str) -> None:
        """Stop the session as diverged with ``reason`` (:meth:`reset` recovers it)."""
        self.diverged, self.reason = True, reason
        log.warning("session diverged: %s", reason)

    def run(self, duration: float | None = None) -> dict[str, Any]:
        """Step headless as fast as possible for ``duration`` [s] (default: to the scenario's end).

        Returns :meth:`summary`.
        """
        if duration is not None:
            validate_param("duration", duration)
        t_stop = (self.t_end if duration is None else self.plant.time + duration) - 1e-9
        T = self.cfg.plant.T
        self.advance(max(0, round((t_stop - self.plant.time) / T + 0.5)))
        return self.summary()

    def advance(self, steps: int) -> int:
        """Step ``steps`` control periods as fast as possible (stops early once diverged);
        the time taken is added to :attr:`wall_time` [s]. Returns the steps taken."""
        t0 = time.perf_counter()
        step = self.step
        done = 0
        for _ in range(steps):
            if not step():
                break
            done += 1
        self.wall_time += time.perf_counter() - t0
        return done

    # ------------------------------------------------------------------ params
    def default_z_e(self) -> float:
        """The scenario's wall position along the normal [m] (a fixed distance below the start)."""
        geo = SCENARIO_GEOMETRY[self.cfg.scenario]
        return float(self.wall.n @ self.x_start) - geo["wall_below"]

    def set_params(self, **params: Any) -> dict[str, Any]:
        """Change live parameters (:func:`hule_viz.params.live_params`), validated by the
        parameter table; a bad one raises ParamError and nothing is applied.

        Each value is stored at its place in the configuration (:func:`hule_viz.config.set_param`);
        ``z_e`` [m] also moves the wall (None: the scenario's), ``f_d`` [N] the desired wrench,
        the controller's parameters (``K_d``, ``B_d``, ``gamma``) reach the controller;
        ``t_f`` [s] takes effect at the next reset, ``controller`` switches live, ``scenario``
        resets. Returns the applied values.
        """
        cmd = parse_command("set_params", params)
        assert isinstance(cmd, SetParams)
        return self._set_params(dict(cmd.values))

    def _set_params(self, clean: dict[str, Any]) -> dict[str, Any]:
        clean = {k: validate_param(k, v) for k, v in clean.items()}  # vectors back to arrays
        for key, value in clean.items():
            if key in ("controller", "scenario"):
                continue
            set_param(self.cfg, key, value)
            if key == "z_e":
                self.wall.z_e = self.default_z_e() if value is None else value
                self._sync_wall_geom()
            elif key == "f_d":
                self._f_d[:3] = -value * self.wall.n
            if TABLE[key].controller:
                self.controller.set_params(**{key: value})
        if "controller" in clean and clean["controller"] != self.cfg.controller:
            self.controller = self._make_controller(clean["controller"])
            self.cfg.controller = clean["controller"]
            s = self.plant.sample()
            x, R, J = self.kin.update(s.q)
            meas = Measurement(s.t, s.q, s.qd, x, R, J, J @ s.qd, s.f_h, np.zeros(6))
            self.controller.reset(meas)
        if "scenario" in clean and clean["scenario"] != self.cfg.scenario:
            self.cfg.scenario = clean["scenario"]
            self.reset()
        return clean

    def set_hand_target(self, target: Any | None, stiffness: float = 300.0) -> None:
        """The person's intent: pull the hand toward ``target`` (3,) [m] with ``stiffness`` [N/m].

        ``None`` relaxes the arm (the hand then only loads the handle with its mass and damping).
        The ranges are the parameter table's ``hand_target`` and ``stiffness``.
        """
        if target is not None:
            t = validate_param("hand_target", target)
            stiffness = validate_param("stiffness", stiffness)
            self.cfg.human.intent_target = (float(t[0]), float(t[1]), float(t[2]))
        else:
            self.cfg.human.intent_target = None
        self.cfg.human.intent_stiffness = float(stiffness) if target is not None else 0.0
        self.plant.set_intent(
            None if target is None else np.asarray(target, dtype=float), float(stiffness)
        )

    def params(self) -> dict[str, Any]:
        """Current live parameters by name (:func:`hule_viz.params.live_params`; JSON-ready
        but for gamma = inf); ``z_e`` is the wall's actual position [m]."""
        every = params_of(self.cfg)
        out = {name: every[name] for name in live_params()}
        out["z_e"] = float(self.wall.z_e)
        return out

    # ------------------------------------------------------------------ commands
    def apply(self, cmd: Command) -> dict[str, Any]:
        """Apply any command (:mod:`hule_viz.commands`) and return its result, JSON-ready.

        ``SetParams``: the applied values. ``Reset``: ``{"t"}``. ``SetHandTarget``: the target
        and stiffness (None stiffness keeps the current one). ``Step``, ``RunFor``: ``{"t",
        "diverged"}``. ``Play``/``Pause``: a headless session has no clock and steps only when
        asked, so they change nothing and return ``{"paused", "headless": True}``.
        ``SetOptions``: ``scenario``/``controller`` as in ``SetParams``; ``model``, ``plant``,
        ``plant_set`` rebuild the session (new plant, controller and trace) and return the
        new ``params_of`` configuration; ``loop_scenario`` and ``time_scale`` are refused (live
        runtime only).

        Raises:
            ParamError: an invalid command (nothing applied). Unsupported: a command of the
                live runtime only (nothing applied).
        """
        if isinstance(cmd, SetParams):
            return to_json(self._set_params(dict(cmd.values)))  # type: ignore[no-any-return]
        if isinstance(cmd, Reset):
            self.reset()
            return {"t": float(self.plant.time)}
        if isinstance(cmd, SetHandTarget):
            k = self.cfg.human.intent_stiffness if cmd.stiffness is None else cmd.stiffness
            self.set_hand_target(cmd.target, k)
            tgt = None if cmd.target is None else [float(v) for v in cmd.target]
            return {"target": tgt, "stiffness": float(k)}
        if isinstance(cmd, (Step, RunFor)):
            # as the live loop counts a run_for: round(duration / T) periods
            self.advance(cmd.n if isinstance(cmd, Step) else round(cmd.duration / self.cfg.plant.T))
            return {"t": float(self.plant.time), "diverged": bool(self.diverged)}
        if isinstance(cmd, (Play, Pause)):
            return {"paused": isinstance(cmd, Pause), "headless": True}
        if isinstance(cmd, SetOptions):
            return self._set_options(cmd)
        if isinstance(cmd, DeviceCommand):  # the device port: hule-viz serve --device URL
            raise Unsupported("device", "live runtime only (hule-viz serve --device URL)")
        raise ParamError("kind", f"not a command: {cmd!r}")

    def _set_options(self, cmd: SetOptions) -> dict[str, Any]:
        if cmd.time_scale is not None:
            raise Unsupported("time_scale", "only the live runtime has a wall clock to scale")
        if cmd.loop_scenario is not None:
            raise Unsupported("loop_scenario", "only the live runtime loops a scenario; a "
                              "headless one stops at its end (send reset)")  # fmt: skip
        if cmd.rebuilds():
            values: dict[str, Any] = {
                k: getattr(cmd, k)
                for k in ("scenario", "controller", "model", "plant", "plant_set")
                if getattr(cmd, k) is not None
            }
            cfg = apply_params(self.cfg, values)
            robot = self.robot if cfg.model == self.cfg.model else None
            self._build(cfg, robot)
            return to_json(params_of(self.cfg))  # type: ignore[no-any-return]
        values = {k: getattr(cmd, k) for k in ("scenario", "controller")}
        return to_json(self._set_params({k: v for k, v in values.items() if v is not None}))  # type: ignore[no-any-return]

    def status(self) -> dict[str, Any]:
        """:func:`session_status` of this session."""
        return session_status(self)

    # ------------------------------------------------------------------ public state
    @property
    def in_contact(self) -> bool:
        """The sampled pose was inside the wall at the last step (what the wall computed)."""
        return self._in_contact

    @property
    def f_c(self) -> float:
        """Contact force along the normal at the last step [N] (eq. 28-32)."""
        return self._last_f_c

    @property
    def x_d(self) -> np.ndarray:
        """Desired end-effector position at the last step (3,) [m]."""
        return self._x_d

    @property
    def desired_wrench(self) -> np.ndarray:
        """Desired contact wrench (6,) [N, N m]: -f_d along the wall normal (eq. 20)."""
        return self._f_d

    # ------------------------------------------------------------------ outputs
    def snapshot(self) -> Snapshot:
        d = self.plant.d
        return Snapshot(
            float(d.time), d.xpos.copy(), d.xquat.copy(), self.plant.ee_position(),
            np.asarray(self._x_d, dtype=float).copy(), self._last_f_c, self.wall.E_c,
            self._in_contact, self.diverged, self.reason, self.wall.z_e,
        )  # fmt: skip

    def summary(self) -> dict[str, Any]:
        """The ``hule-viz run --json`` object (:func:`hule_viz.verdicts.summarize`)."""
        return summarize(self)
