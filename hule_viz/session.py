"""One experiment: plant + controller + virtual environment + trace, stepped at the control rate.

A Session owns its MjData and must be touched by one thread only (the real-time loop, or a
headless caller). Each :meth:`step` is one control period T:

1. the plant samples its sensors (quantized, delayed encoders; handle force sensor);
2. the kinematics maps the sampled angles to the end-effector pose and Jacobian;
3. the virtual wall computes its force from that sampled pose (eq. 28-32);
4. the controller computes torques from the measurement and the reference;
5. the plant holds the torques for T (ZOH) while MuJoCo integrates ``substeps`` steps;
6. the wall's energy E_c (eq. 27) is advanced with the true penetration; the trace records.

A diverging simulation is caught within the step that diverged: the session stops, reports
``diverged`` with the reason, and :meth:`reset` recovers it.
"""

from __future__ import annotations

import copy
import logging
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from hule_viz.config import SessionConfig
from hule_viz.control import Controller, Kinematics, Measurement, make_controller
from hule_viz.control._kernels import orientation_error
from hule_viz.model import RobotModel, load_model
from hule_viz.params import ParamError, validate_param
from hule_viz.sim.environment import VirtualWall
from hule_viz.sim.plant import Divergence, Plant
from hule_viz.sim.trajectory import (
    CartesianPath,
    JointSegment,
    Reference,
    square_path,
    wall_approach_path,
)
from hule_viz.trace import Trace

__all__ = ["SCENARIO_GEOMETRY", "Session", "Snapshot"]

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

LIVE_PARAMS = ("k_e", "b_e", "m_d", "element", "z_e", "f_d", "K_d", "B_d", "gamma", "t_f")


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
    ) -> None:
        self.cfg = (cfg or SessionConfig()).validate()
        self.robot = robot or load_model(self.cfg.model)
        self.live = live
        T = self.cfg.plant.T
        self.plant = Plant(self.robot, copy.deepcopy(self.cfg.plant))
        self.kin = Kinematics(self.robot.pin_nominal, self.robot.ee_frame)
        self.wall = VirtualWall(self.cfg.env, 0.0, T)
        self.controller: Controller = self._make_controller(self.cfg.controller)
        n = self._n = self.robot.n
        self._zero_q = np.zeros(n)
        self._zero_q.flags.writeable = False  # shared by every task-mode reference
        self.trace = Trace(
            [
                ("t", 1), ("phase", 1), ("f_c", 1), ("E_c", 1), ("E_hat", 1),
                ("delta", 1), ("delta_true", 1), ("v", 1), ("a", 1), ("f_damp", 1),
                ("x", 3), ("x_d", 3), ("e_o", 3), ("f_h", 3), ("tau", n), ("q", n),
            ],
            capacity=16384,
            max_rows=240_000 if live else 0,
        )  # fmt: skip
        self.wall_time = 0.0
        self.reset()

    # ------------------------------------------------------------------ setup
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
        """Move the drawn wall (a visual plane whose position is a point of its surface)."""
        gid = self.robot.wall_geom_id
        if gid < 0:
            return
        m = self.plant.m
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
        """Advance one control period. Returns False (and does nothing) once diverged."""
        if self.diverged:
            return False
        plant, wall = self.plant, self.wall
        s = plant.sample()
        x, R, J = self.kin.update(s.q)
        env = wall.update(x)
        f_c = wall.wrench(env.f_c)
        meas = Measurement(s.t, s.q, s.qd, x, R, J, J @ s.qd, s.f_h, f_c)
        ref = self.reference(s.t)
        try:
            tau = self.controller.compute(meas, ref)
            plant.advance(tau)
        except (Divergence, np.linalg.LinAlgError, FloatingPointError) as exc:
            self._diverge(str(exc))
            return False
        x_true = plant.ee_position()
        E_c = wall.integrate_energy(x_true)
        if not math.isfinite(E_c):
            self._diverge(f"non-finite wall energy at t = {s.t:.4f} s")
            return False
        self._last_f_c = env.f_c
        self._in_contact = env.in_contact
        self._x_d = ref.x
        tr = self.trace
        row = tr.row
        row[:10] = (
            s.t, 0.0 if ref.mode == "joint" else 1.0, env.f_c, E_c, wall.E_hat,
            env.delta, wall.delta_true, env.v, env.a, env.f_damp,
        )  # fmt: skip
        row[10:13] = x_true
        row[13:16] = ref.x
        row[16:19] = orientation_error(ref.R, plant.ee_rotation_view())
        row[19:22] = s.f_h[:3]
        n = self._n
        row[22 : 22 + n] = plant.tau_applied
        row[22 + n : 22 + 2 * n] = s.q
        tr.commit()
        return True

    def _diverge(self, reason: str) -> None:
        self.diverged = True
        self.reason = reason
        log.warning("session diverged: %s", reason)

    def run(self, duration: float | None = None) -> dict[str, Any]:
        """Step headless as fast as possible for ``duration`` [s] (default: to the scenario's end).

        Returns :meth:`summary`.
        """
        if duration is not None and not (math.isfinite(duration) and 0.0 <= duration <= 3600.0):
            raise ParamError("duration", f"{duration!r} s out of range [0, 3600]")
        t_stop = (self.t_end if duration is None else self.plant.time + duration) - 1e-9
        T = self.cfg.plant.T
        steps = max(0, round((t_stop - self.plant.time) / T + 0.5))
        t0 = time.perf_counter()
        step = self.step
        for _ in range(steps):
            if not step():
                break
        self.wall_time += time.perf_counter() - t0
        return self.summary()

    # ------------------------------------------------------------------ params
    def set_params(self, **params: Any) -> dict[str, Any]:
        """Change live parameters (validated; a bad one raises ParamError, nothing applied).

        k_e [N/m], b_e [Ns/m], m_d [kg], element, z_e [m], f_d [N], K_d and B_d (6 diagonals),
        gamma, t_f [s] (takes effect at the next reset), controller (switches live), scenario
        (resets). Returns the applied values.
        """
        clean: dict[str, Any] = {}
        names = (*LIVE_PARAMS, "controller", "scenario")
        for key, value in params.items():
            if key not in names:
                raise ParamError(key, f"not a live parameter; valid: {', '.join(names)}")
            clean[key] = validate_param(key, value)
        env, imp = self.cfg.env, self.cfg.impedance
        for key, value in clean.items():
            if key in ("k_e", "b_e", "m_d", "element"):
                setattr(env, key, value)
            elif key == "z_e":
                env.z_e = value
                self.wall.z_e = value
                self._sync_wall_geom()
            elif key == "f_d":
                imp.f_d = value
                self._f_d[:3] = -value * self.wall.n
            elif key in ("K_d", "B_d"):
                setattr(imp, key, value)
                self.controller.set_params(**{key: value})
            elif key == "gamma":
                self.cfg.vdc.gamma = value
                self.controller.set_params(gamma=value)
            elif key == "t_f":
                self.cfg.t_f = value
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
        """
        if target is not None:
            t = np.asarray(target, dtype=float)
            if t.shape != (3,) or not np.all(np.isfinite(t)) or np.any(np.abs(t) > 2.0):
                raise ParamError("hand_target", "must be 3 finite coordinates within 2 m [m]")
            if not (math.isfinite(stiffness) and 0.0 <= stiffness <= 5000.0):
                raise ParamError("stiffness", f"{stiffness!r} out of range [0, 5000] N/m")
            self.cfg.human.intent_target = (float(t[0]), float(t[1]), float(t[2]))
        else:
            self.cfg.human.intent_target = None
        self.cfg.human.intent_stiffness = float(stiffness) if target is not None else 0.0
        self.plant.set_intent(
            None if target is None else np.asarray(target, dtype=float), float(stiffness)
        )

    def params(self) -> dict[str, Any]:
        """Current live parameters (JSON-ready)."""
        env, imp = self.cfg.env, self.cfg.impedance
        return {
            "k_e": env.k_e, "b_e": env.b_e, "m_d": env.m_d, "element": env.element,
            "z_e": self.wall.z_e, "f_d": imp.f_d, "K_d": list(map(float, imp.K_d)),
            "B_d": list(map(float, imp.B_d)), "gamma": self.cfg.vdc.gamma, "t_f": self.cfg.t_f,
            "controller": self.cfg.controller, "scenario": self.cfg.scenario,
        }  # fmt: skip

    # ------------------------------------------------------------------ outputs
    def snapshot(self) -> Snapshot:
        d = self.plant.d
        return Snapshot(
            float(d.time), d.xpos.copy(), d.xquat.copy(), self.plant.ee_position(),
            np.asarray(self._x_d, dtype=float).copy(), self._last_f_c, self.wall.E_c,
            self._in_contact, self.diverged, self.reason, self.wall.z_e,
        )  # fmt: skip

    def summary(self) -> dict[str, Any]:
        """The ``run --json`` keys of DESIGN.md (plus verdict details)."""
        from hule_viz.analysis.metrics import summarize

        return summarize(self)
