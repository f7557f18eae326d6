"""The haptic device abstraction: what any device offers the host (CHAI3D's generic device is the
model: open, close, specifications, position and velocity in, force out).

Units: metres, seconds, newtons (SI); a 1-DoF device reports along its own axis.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Protocol, runtime_checkable

__all__ = ["MODES", "DeviceSpec", "DeviceState", "HapticDevice"]

MODES = ("idle", "hand", "local")
"""Device modes, by the firmware's mode code: no force; host force (hand mode); firmware wall."""


@dataclass(frozen=True, slots=True)
class DeviceSpec:
    """What the device can do (reported by its firmware)."""

    dof: int
    max_force: float
    """Largest force the device renders [N]."""
    max_stiffness: float
    """Largest wall stiffness for a 1 kHz loop [N/m]."""
    max_damping: float
    """Largest virtual damping [N s/m]."""
    max_mass: float
    """Largest varying virtual mass [kg]."""
    workspace: tuple[float, float]
    """Reach along the axis [m]."""
    resolution: float
    """Encoder step at the handle [m]."""
    watchdog_s: float
    """Hand mode: the firmware cuts the force this long after the last frame [s]."""
    version: int = 1

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["workspace"] = list(self.workspace)
        return d


@dataclass(frozen=True, slots=True)
class DeviceState:
    """One state report of the device."""

    seq: int
    echo_seq: int
    """The last host frame the device had taken in when it sent this one."""
    t_device: float
    """Device time [s]."""
    position: float
    """[m]"""
    velocity: float
    """Backward difference of the position [m/s]."""
    force: float
    """Force the device held over this period [N]."""
    E_c: float
    """Energy the device's rendered force absorbed at the handle [J] (eq. 27, device signals)."""
    buttons: int
    cut: bool
    """The firmware watchdog holds the force at zero."""
    fault: int
    """Latched fault code (0 none, 1 link lost in contact); cleared by :meth:`HapticDevice.arm`."""
    armed: bool
    contact: bool
    """Local mode: inside the firmware's wall."""
    mode: str
    rx_age_s: float
    """How long before this report the device took in its last host frame [s]."""
    t_host: float
    """Host monotonic time when this report arrived [s]."""

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


@runtime_checkable
class HapticDevice(Protocol):
    """A haptic device as the host sees it."""

    def open(self) -> None:
        """Connect, read the spec and arm the device (raises on failure)."""

    def close(self) -> None:
        """Zero the force and disconnect."""

    def spec(self) -> DeviceSpec:
        """The device's specification (valid after :meth:`open`)."""

    def read(self) -> DeviceState | None:
        """The newest state report (None before the first one); never blocks."""

    def command(self, force: float) -> None:
        """Hand mode: the force [N] to hold from the device's next tick."""

    def arm(self) -> None:
        """Clear a latched fault."""
