"""A real (or simulated) device as the hand of a running Session: what the live runtime owns.

:class:`DeviceLink` is stepped once per control period, before the Session's step, by the one
thread that owns the Session. Two modes (docs/device_port.md):

- **hand**: the device's position, scaled by ``scale`` (sim metres per device metre) along the
  wall normal n, is the target of a virtual coupling, a spring-damper (k_c, b_c) to the handle
  that replaces the person's intent spring. The coupling force F acts on the handle
  (``Plant.set_push``) and its reaction, scaled by ``force_scale`` (device newtons per sim newton),
  is sent to the device through the safety layers (:mod:`hule_viz.device.safety`).
- **local**: the Session's wall (z_e, k_e, b_e, m_d) is mapped into the device's frame, clamped to
  its spec and sent at ``wall_rate_hz``; the firmware renders it at 1 kHz. The coupling still
  moves the simulated hand, the device's own position, force and E_c are reported.

Mapping: sim position along n = n.x_0 + scale (x_dev - x_dev,0); the wall (n.x < z_e) is then
the device's half-space x < x_e with x_e = x_dev,0 + (z_e - n.x_0) / scale, and a sim stiffness
k_e is k_e scale force_scale on the device (the same for b_e and m_d).
"""

from __future__ import annotations

import logging
import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from hule_viz.device import frames as fr
from hule_viz.device.inverse3 import Inverse3Device
from hule_viz.device.remote import FramedDevice
from hule_viz.device.safety import Safety, SafetyConfig
from hule_viz.device.transport import LinkError
from hule_viz.errors import ParamError
from hule_viz.session import Session

__all__ = ["CouplingConfig", "DeviceLink"]

log = logging.getLogger(__name__)

LINK_MODES = ("hand", "local")


@dataclass(frozen=True, slots=True)
class CouplingConfig:
    """The virtual coupling and the device <-> sim scales."""

    k_c: float = 300.0
    """Coupling stiffness [N/m] (the intent spring's default)."""
    b_c: float = 10.0
    """Coupling damping [N s/m]."""
    scale: float = 5.0
    """Sim metres per device metre (a Hapkit's +-4 cm is +-20 cm of the hand)."""
    sim_force: float = 20.0
    """Sim force [N] that maps to the device's max force (sets ``force_scale``)."""
    wall_rate_hz: float = 100.0
    """Local mode: how often the wall's parameters are sent [Hz]."""

    def validate(self) -> None:
        for name in ("k_c", "scale", "sim_force", "wall_rate_hz"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ParamError(name, f"{v}: must be a finite number > 0")
        if not (math.isfinite(self.b_c) and self.b_c >= 0.0):
            raise ParamError("b_c", f"{self.b_c}: must be >= 0")


class DeviceLink:
    """One device driving one Session's hand (:meth:`attach`, :meth:`step`, :meth:`state`)."""

    def __init__(
        self,
        device: FramedDevice | Inverse3Device,
        *,
        mode: str = "hand",
        safety: SafetyConfig | None = None,
        coupling: CouplingConfig | None = None,
    ) -> None:
        self.device = device
        self.coupling = coupling or CouplingConfig()
        self.coupling.validate()
        self.set_mode(mode)
        self.safety = Safety(device.spec(), safety)
        self.force_scale = device.spec().max_force / self.coupling.sim_force
        """Device newtons per sim newton."""
        self._n = np.array([0.0, 0.0, 1.0])
        self._x0 = np.zeros(3)
        self._s0 = 0.0
        self._x_dev0: float | None = None
        self._x_dev_prev: float | None = None
        self._s_prev: float | None = None
        self._t_last_state: float | None = None
        self._ticks = 0
        self._wall_every = 10
        self.F_coupling = 0.0
        """Coupling force on the handle along n at the last step [N]."""
        self.f_sent = 0.0
        """Force sent to the device at the last step [N] (hand mode)."""
        self.wall_clamped: list[str] = []
        self.attached = False
        self._arm_seq: int | None = None  # the re-arm's frame, until a report echoes it

    def set_mode(self, mode: str) -> None:
        """``hand`` or ``local`` (raises :class:`ParamError` otherwise)."""
        if mode not in LINK_MODES:
            raise ParamError("mode", f"{mode!r}: one of {', '.join(LINK_MODES)}")
        if mode == "local" and not getattr(self.device, "local_mode", True):
            raise ParamError("mode", f"{self.device.url} has hand mode only (no local wall)")
        self.mode = mode

    # ------------------------------------------------------------------ lifecycle
    def attach(self, session: Session, T: float = 1e-3) -> None:
        """Take over the hand of ``session`` (its intent spring is released)."""
        self._n = np.asarray(session.wall.n, dtype=float)
        self._x0 = np.asarray(session.plant.ee_position(), dtype=float).copy()
        self._s0 = float(self._n @ self._x0)
        self._x_dev0 = None
        self._s_prev = None
        self._wall_every = max(1, round(1.0 / (self.coupling.wall_rate_hz * T)))
        session.set_hand_target(None)
        self.attached = True

    def detach(self, session: Session | None = None) -> None:
        """Zero the force, release the handle, close the device."""
        if session is not None:
            session.plant.set_push(np.zeros(3))
        self.attached = False
        try:
            self.device.close()
        except LinkError as exc:
            log.warning("device close: %s", exc)

    def rearm(self) -> None:
        """The page's re-arm: clear the host's and the device's latched faults."""
        self.safety.rearm()
        self.device.arm()
        seq = getattr(self.device, "seq", None)
        self._arm_seq = int(seq) if seq is not None else None

    def _device_fault(self, st: Any) -> int:
        """The fault a report carries, 0 for one sent before the device took in the re-arm
        (its echo precedes the ARM frame's seq, 16-bit wrap-around): those still say
        "fault" and must not latch the host again."""
        if st is None:
            return 0
        if self._arm_seq is not None:
            if (int(st.echo_seq) - self._arm_seq) & 0xFFFF >= 0x8000:
                return 0
            self._arm_seq = None
        return int(st.fault)

    # ------------------------------------------------------------------ the period
    @property
    def x_dev0(self) -> float | None:
        """Device position at attach [m] (the first report after it)."""
        return self._x_dev0

    def device_to_sim(self, x_dev: float) -> float:
        """Device position [m] -> sim position along n [m]."""
        x0 = self._x_dev0 if self._x_dev0 is not None else x_dev
        return self._s0 + self.coupling.scale * (x_dev - x0)

    def step(self, session: Session, t: float | None = None, T: float = 1e-3) -> None:
        """One control period: read the device, couple, send. ``t`` [s] is the host time on
        the device's clock (default: read it now); the link checks and the late-tick layer
        compare it with the reports' arrival times and the previous period's ``t``."""
        if t is None:
            t = self.device.clock()
        self._ticks += 1
        st = None
        try:
            states = self.device.poll()
        except LinkError as exc:
            states = []
            log.warning("device link: %s", exc)
        if states:
            st = states[-1]
            self._t_last_state = st.t_host
            if self._x_dev0 is None:
                self._x_dev0 = st.position
        last = self.device.latest
        self.safety.check_link(t, self._t_last_state, self._device_fault(last))
        if last is None:
            return
        c = self.coupling
        target = self.device_to_sim(last.position)
        v_target = c.scale * last.velocity
        s = float(self._n @ session.plant.ee_position())
        v = 0.0 if self._s_prev is None else (s - self._s_prev) / T
        self._s_prev = s
        F = c.k_c * (target - s) + c.b_c * (v_target - v)
        if self.safety.fault is not None:
            F = 0.0
        self.F_coupling = F
        session.plant.set_push(F * self._n)
        dx = 0.0 if self._x_dev_prev is None else last.position - self._x_dev_prev
        self._x_dev_prev = last.position
        try:
            if self.mode == "hand":
                self.f_sent = self.safety.force(-self.force_scale * F, t=t, v=last.velocity, dx=dx)
                self.device.command(self.f_sent)
            elif self._ticks % self._wall_every == 0:
                self.f_sent = 0.0
                self.device.set_wall(self._wall_payload(session))
        except LinkError as exc:
            log.warning("device link: %s", exc)

    def _wall_payload(self, session: Session) -> fr.WallPayload:
        c, w = self.coupling, session.wall
        gain = c.scale * self.force_scale
        cfg = session.cfg.env
        m_d = float(cfg.m_d) if cfg.element == "mass" else 0.0
        b_e = float(cfg.b_e) if cfg.element == "damping" else 0.0
        vals, self.wall_clamped = self.safety.clamp_wall(
            float(cfg.k_e) * gain, b_e * gain, m_d * gain, self.safety.f_limit
        )
        if self.safety.fault is not None or not w.enabled:
            vals["k_e"] = vals["b_e"] = vals["m_d"] = 0.0
        x0 = self._x_dev0 if self._x_dev0 is not None else 0.0
        x_e = x0 + (float(w.z_e) - self._s0) / c.scale
        div = max(1, self._wall_every)
        return fr.WallPayload(x_e, vals["k_e"], vals["b_e"], vals["m_d"], vals["f_max"], -1, div)

    # ------------------------------------------------------------------ what the API shows
    def state(self) -> dict[str, Any]:
        """The API state's ``device`` block (JSON-ready)."""
        st = self.device.latest
        stats = self.device.stats()
        out: dict[str, Any] = {
            "url": self.device.url, "mode": self.mode, "attached": self.attached,
            "spec": self.device.spec().to_json(), "rtt_ms_p50": stats.rtt_ms_p50,
            "rtt_ms_p99": stats.rtt_ms_p99, "received": stats.received, "lost": stats.lost,
            "bad": stats.bad, "fault": self.safety.fault, "phase": self.safety.phase,
            "cuts": self.safety.cuts, "late_ticks": self.safety.late_ticks,
            "E_sent": self.safety.E_sent, "E_withheld": self.safety.E_withheld,
            "F_coupling": self.F_coupling, "f_sent": self.f_sent,
            "force_scale": self.force_scale, "wall_clamped": list(self.wall_clamped),
            "coupling": asdict(self.coupling), "device": None, "marker": None,
        }  # fmt: skip
        if st is not None:
            out["device"] = {
                "t": st.t_device, "position": st.position, "velocity": st.velocity,
                "force": _finite(st.force), "E_c": _finite(st.E_c), "cut": st.cut,
                "fault": st.fault, "armed": st.armed, "contact": st.contact, "mode": st.mode,
            }  # fmt: skip
            m = self._x0 + self._n * (self.device_to_sim(st.position) - self._s0)
            out["marker"] = [float(v) for v in m]  # the coupling's target in the world [m]
        return out


def _finite(v: float) -> float | None:
    """``v``, or None for a value the device does not report (JSON has no NaN)."""
    return float(v) if math.isfinite(v) else None
