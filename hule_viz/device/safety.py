"""The host's safety layers between the simulation and a real device (docs/device_port.md).

In the order a force passes them, each with its own test:

1. optional TDPA on the device link (Hannaford & Ryu, IEEE T-RA 2002; docs/theory.md): a
   passivity observer of the energy the hand put into the link, and a variable damper that
   removes any energy the link would have created;
2. a soft start: no force until the requested force is small, then a linear ramp;
3. a clamp to min(the device's max force, the user's cap);
4. a slew limit on the force [N/s];
5. a late tick: if the host's tick comes later than ``late_tick_s`` after the previous one, the
   force sent is zero, and the energy it would have exchanged is booked (``E_withheld``);
6. a latched fault: a link lost while the force is above ``contact_force``, or a device fault,
   holds the force at zero until :meth:`Safety.rearm` (the page's re-arm button).

Wall parameters for local mode are clamped by :meth:`Safety.clamp_wall` to the device's spec.
Sign convention: ``f`` is the force on the handle [N], ``x`` its position [m]; the energy the
environment absorbed is -sum f dx [J] (eq. 27 at the device's port).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hule_viz.device.protocol import DeviceSpec
from hule_viz.errors import ParamError

__all__ = ["Safety", "SafetyConfig", "Tdpa"]


@dataclass(frozen=True, slots=True)
class SafetyConfig:
    """Limits of the host's safety layers (SI units)."""

    force_cap: float = 2.0
    """User cap on the force [N] (the device's own max force also applies)."""
    slew_rate: float = 400.0
    """Largest change of the force per second [N/s]."""
    soft_start_force: float = 0.2
    """The requested force must be below this [N] before any force is sent."""
    ramp_s: float = 0.5
    """Soft start: the force's gain rises linearly from 0 to 1 over this time [s]."""
    late_tick_s: float = 2e-3
    """A host tick more than this after the previous one sends zero force [s]."""
    link_timeout_s: float = 0.05
    """No state report for this long is a lost link [s] (the firmware has cut the force long
    before: this latches the host's fault)."""
    contact_force: float = 0.1
    """A lost link with the force above this [N] latches a fault."""
    tdpa: bool = False
    """Passivity observer and controller on the link (layer 1)."""

    def validate(self) -> None:
        for name in ("force_cap", "slew_rate", "soft_start_force", "late_tick_s",
                     "link_timeout_s", "contact_force"):  # fmt: skip
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ParamError(name, f"{v}: must be a finite number > 0")
        if not (math.isfinite(self.ramp_s) and self.ramp_s >= 0.0):
            raise ParamError("ramp_s", f"{self.ramp_s}: must be >= 0")


class Tdpa:
    """TDPA at the device port: observer E(n) = sum (f_env v T) + sum (alpha v^2 T), controller
    alpha = -E / (T v^2) when E < 0 (Hannaford & Ryu 2002), saturated at ``alpha_max`` [N s/m].
    ``f_env`` = -f is the force of the hand on the environment."""

    def __init__(self, alpha_max: float, v_min: float = 1e-4) -> None:
        self.alpha_max = alpha_max
        self.v_min = v_min
        self.E = 0.0
        self.alpha = 0.0

    def __call__(self, f: float, v: float, T: float) -> float:
        self.E += -f * v * T
        self.alpha = 0.0
        if self.E < 0.0 and abs(v) > self.v_min:
            self.alpha = min(-self.E / (T * v * v), self.alpha_max)
            self.E += self.alpha * v * v * T
        return f - self.alpha * v


class Safety:
    """Layers 1-6 for one device link; one :meth:`force` call per host tick."""

    def __init__(self, spec: DeviceSpec, cfg: SafetyConfig | None = None) -> None:
        self.spec = spec
        self.cfg = cfg or SafetyConfig()
        self.cfg.validate()
        self.f_limit = min(spec.max_force, self.cfg.force_cap)
        self.tdpa = Tdpa(alpha_max=spec.max_damping) if self.cfg.tdpa else None
        self.fault: str | None = None
        self.phase = "wait"
        """Soft start: ``wait`` (no force yet), ``ramp``, ``on``."""
        self._ramp_t0 = 0.0
        self._t_prev: float | None = None
        self.f_prev = 0.0
        self._f_withheld = 0.0
        self.E_sent = 0.0
        """Energy the sent force absorbed at the handle, -sum f_sent dx [J]."""
        self.E_withheld = 0.0
        """Energy the zeroed late ticks did not exchange: -sum f dx over the periods that followed
        them, f the force the layers would have sent [J]."""
        self.late_ticks = 0
        self.clamped = 0
        self.slewed = 0
        self.cuts = 0
        """Faults latched."""

    # ------------------------------------------------------------------ wall (local mode)
    def clamp_wall(
        self, k_e: float, b_e: float, m_d: float, f_max: float
    ) -> tuple[dict[str, float], list[str]]:
        """Local mode's wall limited to the device: k_e <= max_stiffness, b_e <= max_damping,
        m_d <= max_mass, f_max <= min(max_force, cap). Returns the values and the names clamped."""
        s = self.spec
        want = {"k_e": k_e, "b_e": b_e, "m_d": m_d, "f_max": f_max}
        top = {"k_e": s.max_stiffness, "b_e": s.max_damping, "m_d": s.max_mass,
               "f_max": self.f_limit}  # fmt: skip
        out, clamped = {}, []
        for k, v in want.items():
            if not math.isfinite(v):
                raise ParamError(k, f"{v}: must be finite")
            c = min(max(v, 0.0), top[k])
            if c != v:
                clamped.append(k)
            out[k] = c
        return out, clamped

    # ------------------------------------------------------------------ force (hand mode)
    def force(self, f_wanted: float, *, t: float, v: float = 0.0, dx: float = 0.0) -> float:
        """The force to send this tick [N] for the requested ``f_wanted`` [N] at host time ``t``
        [s]; ``v`` [m/s] the device's velocity, ``dx`` [m] its displacement since the last tick
        (for the energy books)."""
        dt = 1e-3 if self._t_prev is None else t - self._t_prev
        late = self._t_prev is not None and dt > self.cfg.late_tick_s
        self._t_prev = t
        self.E_sent -= self.f_prev * dx
        self.E_withheld -= self._f_withheld * dx
        self._f_withheld = 0.0
        f = f_wanted
        if self.tdpa is not None:
            f = self.tdpa(f, v, max(min(dt, self.cfg.late_tick_s), 1e-4))
        if self.phase == "wait":
            if abs(f) < self.cfg.soft_start_force and self.fault is None:
                self.phase, self._ramp_t0 = "ramp", t
            f = 0.0
        if self.phase == "ramp":
            g = 1.0 if self.cfg.ramp_s == 0 else min(1.0, (t - self._ramp_t0) / self.cfg.ramp_s)
            f *= g
            if g >= 1.0:
                self.phase = "on"
        if abs(f) > self.f_limit:
            f = math.copysign(self.f_limit, f)
            self.clamped += 1
        step = self.cfg.slew_rate * max(min(dt, self.cfg.late_tick_s), 1e-4)
        if abs(f - self.f_prev) > step:
            f = self.f_prev + math.copysign(step, f - self.f_prev)
            self.slewed += 1
        if late:
            self.late_ticks += 1
            self._f_withheld = f
            f = 0.0
        if self.fault is not None:
            f = 0.0
        self.f_prev = f
        return f

    # ------------------------------------------------------------------ link and faults
    def check_link(self, t: float, t_last_state: float | None, device_fault: int = 0) -> None:
        """Latch a fault when the device reports one, or when no report came for
        ``link_timeout_s`` while the force was above ``contact_force``; a quiet link with no
        force restarts the soft start."""
        if self.fault is not None:
            return
        if device_fault:
            self._latch(f"device fault {device_fault} (its watchdog cut the force in contact)")
            return
        if t_last_state is None or t - t_last_state <= self.cfg.link_timeout_s:
            return
        if abs(self.f_prev) > self.cfg.contact_force:
            self._latch(f"link lost for {1e3 * (t - t_last_state):.1f} ms in contact")
        else:
            self.phase = "wait"

    def _latch(self, reason: str) -> None:
        self.fault = reason
        self.cuts += 1
        self.phase = "wait"
        self.f_prev = 0.0

    def rearm(self) -> None:
        """Clear the latched fault; the force comes back through the soft start."""
        self.fault = None
        self.phase = "wait"
        self.f_prev = 0.0
        if self.tdpa is not None:
            self.tdpa.E = 0.0
