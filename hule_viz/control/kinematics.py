"""The serial chain of a robot model and the end-effector kinematics every controller sees.

:func:`chain_of` reads the chain out of the nominal Pinocchio model once: each joint's
placement in its parent joint frame, its revolute axis, and the end-effector frame's placement
in the last joint frame. :class:`Kinematics` evaluates the end-effector pose and Jacobian
(eq. 6-7, 17) with the compiled chain kernel (:mod:`hule_viz.control._kernels_chain`), the same
function the VDC recursion and the lockstep batch call; Pinocchio is the reference it is tested
against (``tests/test_kinematics.py``) and serves the models that are not such a chain.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from hule_viz.control.base import Measurement

if TYPE_CHECKING:
    import pinocchio as pin

__all__ = ["Chain", "Kinematics", "chain_of"]

_AXIS = {"RX": (1.0, 0.0, 0.0), "RY": (0.0, 1.0, 0.0), "RZ": (0.0, 0.0, 1.0)}


class Chain(NamedTuple):
    """A serial chain of revolute joints and its end-effector frame, as arrays."""

    place_R: np.ndarray
    """(n, 3, 3) rotation of each joint's placement in its parent joint frame."""
    place_p: np.ndarray
    """(n, 3) translation of each joint's placement [m]."""
    axes: np.ndarray
    """(n, 3) unit revolute axis of each joint in its own frame (kappa_i, eq. 7)."""
    frame_R: np.ndarray
    """(3, 3) rotation of the end-effector frame in the last joint frame."""
    frame_p: np.ndarray
    """(3,) translation of the end-effector frame in the last joint frame [m]."""


def _axis(joint: Any) -> tuple[float, float, float]:
    kind = joint.shortname()
    if kind.startswith("JointModelR") and kind[-2:] in _AXIS:
        return _AXIS[kind[-2:]]
    if kind == "JointModelRevoluteUnaligned":
        return tuple(float(v) for v in joint.extract().axis)  # type: ignore[return-value]
    raise ValueError(f"only revolute joints are supported, got {kind}")


def chain_of(model: pin.Model, frame: str) -> Chain:
    """The :class:`Chain` of a Pinocchio model ending at the frame named ``frame``.

    Raises:
        ValueError: the frame is missing, or the model is not a serial chain of revolute
            joints (one coordinate each) with ``frame`` on the last one.
    """
    if not model.existFrame(frame):
        raise ValueError(f"frame {frame!r} not in the Pinocchio model")
    n = model.njoints - 1
    axes = [_axis(model.joints[j]) for j in range(1, n + 1)]
    if list(model.parents)[1:] != list(range(n)):
        raise ValueError("only a serial chain (parent of joint i is joint i-1) is supported")
    if model.nq != n or model.nv != n:
        raise ValueError("one configuration variable per joint expected")
    fr = model.frames[model.getFrameId(frame)]
    if int(fr.parentJoint) != n:
        raise ValueError(f"frame {frame!r} must be attached to the last joint")
    return Chain(
        np.ascontiguousarray([model.jointPlacements[j].rotation for j in range(1, n + 1)]),
        np.ascontiguousarray([model.jointPlacements[j].translation for j in range(1, n + 1)]),
        np.ascontiguousarray(axes, dtype=float),
        np.ascontiguousarray(fr.placement.rotation, dtype=float),
        np.ascontiguousarray(fr.placement.translation, dtype=float),
    )


class Kinematics:
    """Forward kinematics and Jacobian of the end-effector frame.

    A serial chain of revolute joints (the exoskeleton) runs the compiled chain kernel; any
    other model (the paddle's prismatic joint) runs Pinocchio's ``computeJointJacobians``.
    ``chain`` is the :class:`Chain`, or None for such a model.
    """

    def __init__(self, model: pin.Model, frame: str) -> None:
        if not model.existFrame(frame):
            raise ValueError(f"frame {frame!r} not in the Pinocchio model")
        self.model = model
        self.chain: Chain | None
        try:
            self.chain = chain_of(model, frame)
        except ValueError:
            self.chain = None
        self._zero = np.zeros(model.nv)
        if self.chain is not None:
            from hule_viz.control._kernels_chain import frame_kinematics

            self._fk = frame_kinematics
        else:
            import pinocchio

            self._pin, self._data = pinocchio, model.createData()
            self._fid = model.getFrameId(frame)

    def update(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x (3,) [m], R (3, 3), J (6, n)) at joint angles q (n,) [rad]; J is
        LOCAL_WORLD_ALIGNED, linear rows first."""
        q = np.asarray(q, dtype=float)
        if self.chain is not None:
            x, R, J = self._fk(q, self._zero, *self.chain)
            return x, R, J
        pin, m, d = self._pin, self.model, self._data
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacement(m, d, self._fid)
        J = pin.getFrameJacobian(m, d, self._fid, pin.LOCAL_WORLD_ALIGNED).reshape(6, -1)
        oMf = d.oMf[self._fid]
        return oMf.translation.copy(), oMf.rotation.copy(), J

    def measure(
        self, t: float, q: np.ndarray, qd: np.ndarray, f_h: np.ndarray, f_c: np.ndarray
    ) -> Measurement:
        """The :class:`Measurement` at time t [s] from the sampled q [rad], qd [rad/s] and the
        wrenches f_h, f_c (6,) [N, N m]."""
        x, R, J = self.update(q)
        return Measurement(t, q, qd, x, R, J, J @ qd, f_h, f_c)
