"""End-effector pose and Jacobian of a serial chain of axis-aligned revolute joints (numba).

The session's kinematics (:class:`hule_viz.control.base.Kinematics`) calls Pinocchio's
``computeJointJacobians``, ``updateFramePlacement`` and ``getFrameJacobian(LOCAL_WORLD_ALIGNED)``
on the nominal model. :func:`frame_kinematics` computes the same quantities with the same
floating-point operations in the same order, so that a batch of trials sees the sampled pose
to the last bit without a Python call per trial:

* joint transform (Pinocchio's ``TransformRevolute::se3Action``): for a joint about axis k of
  its frame, the two columns of the placement rotation orthogonal to k rotate as
  ``c * col_a + s * col_b`` and the third column is the cross product of the other two;
* ``oMi = oMparent * liMi``: rotation and translation products of 3x3 matrices in which the
  first two rows of the result are summed left to right, ``(a0 b0 + a1 b1) + a2 b2``, and the
  third right to left, ``a0 b0 + (a1 b1 + a2 b2)`` (Eigen evaluates rows 0-1 as one SIMD
  packet and row 2 as a scalar reduction; no fused multiply-add in Pinocchio's build);
* Jacobian column i: ``[p_i x w_i; w_i]`` with ``w_i`` the axis column of ``R_i``; the frame
  Jacobian subtracts ``p_f x w_i`` from the linear rows (LOCAL_WORLD_ALIGNED).

``tests/test_batch.py`` checks this against Pinocchio bit for bit at random configurations.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from hule_viz._jit import njit
from hule_viz.control._kernels_linalg import NMAX, local2, local3, sincos_into

__all__ = ["Chain", "chain_of", "frame_kinematics", "frame_kinematics_into"]

_AXIS = {"RX": 0, "RY": 1, "RZ": 2}


class Chain(NamedTuple):
    """The nominal chain as arrays: joint placements, joint axes and the frame placement."""

    place_R: np.ndarray
    """(n, 3, 3) rotation of each joint's placement in its parent joint frame."""
    place_p: np.ndarray
    """(n, 3) translation of each joint's placement [m]."""
    axis: np.ndarray
    """(n,) int64: the joint's axis in its own frame (0 = x, 1 = y, 2 = z)."""
    frame_R: np.ndarray
    """(3, 3) rotation of the end-effector frame in the last joint frame."""
    frame_p: np.ndarray
    """(3,) translation of the end-effector frame in the last joint frame [m]."""


def chain_of(model: Any, frame: str) -> Chain:
    """The :class:`Chain` of a Pinocchio model and frame name.

    Raises:
        ValueError: the model is not a serial chain of RX/RY/RZ joints ending at ``frame``'s
            parent joint.
    """
    n = model.njoints - 1
    names = [model.joints[j].shortname() for j in range(1, n + 1)]
    kinds = [s[-2:] for s in names]
    if not all(
        s.startswith("JointModelR") and k in _AXIS for s, k in zip(names, kinds, strict=True)
    ):
        raise ValueError(f"only axis-aligned revolute joints are supported, got {names}")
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
        np.array([_AXIS[k] for k in kinds], dtype=np.int64),
        np.ascontiguousarray(fr.placement.rotation, dtype=float),
        np.ascontiguousarray(fr.placement.translation, dtype=float),
    )


@njit(cache=True, fastmath=False)
def _sum3(a: float, b: float, c: float, row: int) -> float:
    """One coefficient of a 3x3 product in Eigen's order for result row ``row``."""
    if row < 2:
        return (a + b) + c
    return a + (b + c)


@njit(cache=True, fastmath=False)
def frame_kinematics(q, place_R, place_p, axis, frame_R, frame_p):  # type: ignore[no-untyped-def]
    """(x (3,), R (3, 3), J (6, n)) of the frame at joint angles ``q`` (n,) [rad].

    J is LOCAL_WORLD_ALIGNED, linear rows first: what ``Kinematics.update`` returns.
    """
    n = q.shape[0]
    sn = np.empty(n)
    cn = np.empty(n)
    sincos_into(q, sn, cn)
    x = np.empty(3)
    Rf = np.empty((3, 3))
    J = np.empty((6, n))
    frame_kinematics_into(sn, cn, place_R, place_p, axis, frame_R, frame_p, x, Rf, J)
    return x, Rf, J


@njit(cache=True, fastmath=False)
def frame_kinematics_into(sn, cn, place_R, place_p, axis, frame_R, frame_p, x, Rf, J):  # type: ignore[no-untyped-def]
    """:func:`frame_kinematics` from sin q and cos q (n,) into x (3,), Rf (3, 3), J (6, n)."""
    n = sn.shape[0]
    R = local3(NMAX, 3, 3) if n <= NMAX else np.empty((n, 3, 3))
    p = local2(NMAX, 3) if n <= NMAX else np.empty((n, 3))
    L = local2(3, 3)
    for i in range(n):
        s = sn[i]
        c = cn[i]
        ax = axis[i]
        P = place_R[i]
        if ax == 0:
            for r in range(3):
                L[r, 0] = P[r, 0]
                L[r, 1] = c * P[r, 1] + s * P[r, 2]
            a0, a1, a2 = L[0, 0], L[1, 0], L[2, 0]
            b0, b1, b2 = L[0, 1], L[1, 1], L[2, 1]
            L[0, 2], L[1, 2], L[2, 2] = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
        elif ax == 1:
            for r in range(3):
                L[r, 2] = c * P[r, 2] + s * P[r, 0]
                L[r, 1] = P[r, 1]
            a0, a1, a2 = L[0, 1], L[1, 1], L[2, 1]
            b0, b1, b2 = L[0, 2], L[1, 2], L[2, 2]
            L[0, 0], L[1, 0], L[2, 0] = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
        else:
            for r in range(3):
                L[r, 0] = c * P[r, 0] + s * P[r, 1]
                L[r, 2] = P[r, 2]
            a0, a1, a2 = L[0, 2], L[1, 2], L[2, 2]
            b0, b1, b2 = L[0, 0], L[1, 0], L[2, 0]
            L[0, 1], L[1, 1], L[2, 1] = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
        if i == 0:
            for r in range(3):
                p[0, r] = place_p[0, r]
                for k in range(3):
                    R[0, r, k] = L[r, k]
        else:
            for r in range(3):
                p[i, r] = p[i - 1, r] + _sum3(
                    R[i - 1, r, 0] * place_p[i, 0],
                    R[i - 1, r, 1] * place_p[i, 1],
                    R[i - 1, r, 2] * place_p[i, 2],
                    r,
                )
                for k in range(3):
                    R[i, r, k] = _sum3(
                        R[i - 1, r, 0] * L[0, k],
                        R[i - 1, r, 1] * L[1, k],
                        R[i - 1, r, 2] * L[2, k],
                        r,
                    )
        w0, w1, w2 = R[i, 0, ax], R[i, 1, ax], R[i, 2, ax]
        p0, p1, p2 = p[i, 0], p[i, 1], p[i, 2]
        J[0, i], J[1, i], J[2, i] = p1 * w2 - p2 * w1, p2 * w0 - p0 * w2, p0 * w1 - p1 * w0
        J[3, i], J[4, i], J[5, i] = w0, w1, w2
    last = n - 1
    for r in range(3):
        x[r] = p[last, r] + _sum3(
            R[last, r, 0] * frame_p[0], R[last, r, 1] * frame_p[1], R[last, r, 2] * frame_p[2], r
        )
        for k in range(3):
            Rf[r, k] = _sum3(
                R[last, r, 0] * frame_R[0, k],
                R[last, r, 1] * frame_R[1, k],
                R[last, r, 2] * frame_R[2, k],
                r,
            )
    for i in range(n):
        w0, w1, w2 = J[3, i], J[4, i], J[5, i]
        J[0, i] -= x[1] * w2 - x[2] * w1
        J[1, i] -= x[2] * w0 - x[0] * w2
        J[2, i] -= x[0] * w1 - x[1] * w0
