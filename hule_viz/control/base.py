"""The controller protocol and the measurement every controller receives.

Controllers see only sampled signals (quantized joint angles, backward-difference velocities,
the handle force sensor) and the virtual wall's force computed from them. The kinematics
(:mod:`hule_viz.control.kinematics`) is the controller's nominal model's: the exoskeleton's
geometry is known exactly, its inertia without the person's arm.

Sign conventions (the paper's eq. 21 read physically): ``f_h`` is the wrench the person applies
to the handle and ``f_c`` the wrench the virtual wall applies to it, both in the world frame,
linear part first. The paper's f, "the force applied to the HULE from outside" that enters the
impedance law (eq. 20, 23), is used as the force the HULE exerts on its surroundings,
f = -(f_h + f_c), so that the robot yields along what pushes it (Appendix A then holds as
written).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from hule_viz.sim.trajectory import Reference

__all__ = ["Controller", "Measurement"]


@dataclass(slots=True)
class Measurement:
    """Everything a controller may use at one control instant (world frame, linear first)."""

    t: float
    """Sample time [s]."""
    q: np.ndarray
    """Quantized joint positions (n,) [rad]."""
    qd: np.ndarray
    """Backward-difference joint velocities (n,) [rad/s]."""
    x: np.ndarray
    """End-effector position from q (3,) [m]."""
    R: np.ndarray
    """End-effector rotation from q (3, 3)."""
    J: np.ndarray
    """End-effector Jacobian (6, n), LOCAL_WORLD_ALIGNED, linear rows first."""
    xd: np.ndarray
    """End-effector twist J qd (6,) [m/s, rad/s]."""
    f_h: np.ndarray
    """Handle force sensor: wrench of the person on the handle (6,) [N, N m]."""
    f_c: np.ndarray
    """Virtual wall wrench on the handle (6,) [N, N m], held for this period."""


@runtime_checkable
class Controller(Protocol):
    """A torque controller running at the control rate.

    A class that subclasses this protocol inherits working defaults for everything but
    :meth:`compute`: no state to reset, no live parameters, no telemetry, no trace channels.
    Register it with :func:`hule_viz.register_controller` or the entry-point group
    ``hule_viz.controllers`` (docs/controllers.md).
    """

    name: str
    """The registered name (``--controller NAME``)."""

    def reset(self, meas: Measurement) -> None:
        """Initialise internal states (integrators, estimates) at the first sample."""
        return None

    def compute(self, meas: Measurement, ref: Reference) -> np.ndarray:
        """Joint torques (n,) [N m] to hold for the next period."""
        ...

    def set_params(self, **params: Any) -> None:
        """Change live parameters (K_d, B_d, gamma, ...) without resetting internal state."""
        return None

    def telemetry(self) -> dict[str, Any]:
        """Quantities worth logging or showing (names to floats or arrays)."""
        return {}

    def channels(self) -> tuple[str, ...]:
        """Trace channels this controller records per step, fixed after construction
        (:mod:`hule_viz.control.telemetry`; may be empty)."""
        return ()

    def channel_doc(self) -> dict[str, str]:
        """``{channel: "[unit] meaning"}`` for :meth:`channels`."""
        return {}

    def write_channels(self, out: np.ndarray) -> None:
        """Fill ``out[:len(channels())]`` with this step's values (after :meth:`compute`)."""
        return None
