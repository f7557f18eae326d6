"""Forward kinematics of a serial chain of revolute joints, compiled (numba): the one
implementation every path calls.

:func:`chain_kinematics_into` gives each joint frame {B_i} (R_WB, origin p), the world Jacobian
about the origin and its time derivative (eq. 6-7: what the VDC recursion of
:mod:`hule_viz.control._kernels` is made of); :func:`frame_kinematics_into` adds the
end-effector frame: its pose and its Jacobian, LOCAL_WORLD_ALIGNED (the measurement of every
controller, :class:`hule_viz.control.kinematics.Kinematics`, and the lockstep batch's). Pinocchio
is the reference: ``tests/test_kinematics.py`` checks these against ``computeJointJacobians`` /
``getFrameJacobian`` at random configurations to rounding level.
"""

from __future__ import annotations

import numpy as np

from hule_viz._jit import njit
from hule_viz.control._kernels_linalg import NMAX, local1, local2, local3, sincos_into

__all__ = [
    "chain_kinematics", "chain_kinematics_into", "cross", "frame_kinematics",
    "frame_kinematics_into",
]  # fmt: skip


@njit(cache=True, fastmath=False)
def cross(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float):  # type: ignore[no-untyped-def]
    """a x b of two 3-vectors given by their components."""
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True, fastmath=False)
def chain_kinematics(q, qd, place_R, place_p, axes):  # type: ignore[no-untyped-def]
    """Serial-chain kinematics of the joint frames (the quantities Pinocchio computes).

    place_R (n, 3, 3), place_p (n, 3): each joint's placement in its parent joint frame;
    axes (n, 3): the revolute axis of each joint in its own frame (kappa_i, eq. 7).
    Returns R (n, 3, 3) R_WB, p (n, 3), the world Jacobian Jw (6, n) about the origin (linear
    first) and its time derivative dJw (6, n) at joint velocities qd.
    """
    n = q.shape[0]
    sn = np.empty(n)
    cn = np.empty(n)
    sincos_into(q, sn, cn)
    R = np.zeros((n, 3, 3))
    p = np.zeros((n, 3))
    Jw = np.zeros((6, n))
    dJw = np.zeros((6, n))
    chain_kinematics_into(sn, cn, qd, place_R, place_p, axes, R, p, Jw, dJw)
    return R, p, Jw, dJw


@njit(cache=True, fastmath=False)
def chain_kinematics_into(sn, cn, qd, place_R, place_p, axes, R, p, Jw, dJw):  # type: ignore[no-untyped-def]
    """:func:`chain_kinematics` from sin q and cos q (n,) into R, p, Jw and dJw (rows or
    columns i < n written)."""
    n = qd.shape[0]
    # 3x3 products written out (numba's @ would call BLAS for each of these small products)
    A = local2(3, 3)
    Rot = local2(3, 3)
    a = local1(3)
    pi = local1(3)
    w0 = w1 = w2 = 0.0  # world angular velocity of the parent link
    v0 = v1 = v2 = 0.0  # world velocity of the parent joint origin
    pp0 = pp1 = pp2 = 0.0
    for i in range(n):
        # R_i = R_{i-1} place_R_i Rot(axis_i, q_i); p_i = p_{i-1} + R_{i-1} place_p_i
        for r in range(3):
            for k in range(3):
                if i == 0:
                    A[r, k] = place_R[i, r, k]
                else:
                    A[r, k] = (
                        R[i - 1, r, 0] * place_R[i, 0, k]
                        + R[i - 1, r, 1] * place_R[i, 1, k]
                        + R[i - 1, r, 2] * place_R[i, 2, k]
                    )
            if i == 0:
                pi[r] = place_p[i, r]
            else:
                pi[r] = p[i - 1, r] + (
                    R[i - 1, r, 0] * place_p[i, 0]
                    + R[i - 1, r, 1] * place_p[i, 1]
                    + R[i - 1, r, 2] * place_p[i, 2]
                )
        ux, uy, uz = axes[i, 0], axes[i, 1], axes[i, 2]
        c, sn_i = cn[i], sn[i]
        C1 = 1.0 - c
        Rot[0, 0] = c + ux * ux * C1
        Rot[0, 1] = ux * uy * C1 - uz * sn_i
        Rot[0, 2] = ux * uz * C1 + uy * sn_i
        Rot[1, 0] = uy * ux * C1 + uz * sn_i
        Rot[1, 1] = c + uy * uy * C1
        Rot[1, 2] = uy * uz * C1 - ux * sn_i
        Rot[2, 0] = uz * ux * C1 - uy * sn_i
        Rot[2, 1] = uz * uy * C1 + ux * sn_i
        Rot[2, 2] = c + uz * uz * C1
        for r in range(3):
            for cc in range(3):
                R[i, r, cc] = A[r, 0] * Rot[0, cc] + A[r, 1] * Rot[1, cc] + A[r, 2] * Rot[2, cc]
            # world joint axis (the rotation about it does not move it)
            a[r] = A[r, 0] * axes[i, 0] + A[r, 1] * axes[i, 1] + A[r, 2] * axes[i, 2]
        # the joint origin moves with the parent link
        c0, c1, c2 = cross(w0, w1, w2, pi[0] - pp0, pi[1] - pp1, pi[2] - pp2)
        vi0, vi1, vi2 = v0 + c0, v1 + c1, v2 + c2
        # column i: angular a, linear about the origin p_i x a
        l0, l1, l2 = cross(pi[0], pi[1], pi[2], a[0], a[1], a[2])
        # da/dt = w_parent x a (the axis is fixed in the parent link)
        da0, da1, da2 = cross(w0, w1, w2, a[0], a[1], a[2])
        # d/dt (p x a) = pdot x a + p x adot
        e0, e1, e2 = cross(vi0, vi1, vi2, a[0], a[1], a[2])
        f0, f1, f2 = cross(pi[0], pi[1], pi[2], da0, da1, da2)
        Jw[0, i], Jw[1, i], Jw[2, i], Jw[3, i], Jw[4, i], Jw[5, i] = l0, l1, l2, a[0], a[1], a[2]
        dJw[0, i], dJw[1, i], dJw[2, i] = e0 + f0, e1 + f1, e2 + f2
        dJw[3, i], dJw[4, i], dJw[5, i] = da0, da1, da2
        p[i, 0], p[i, 1], p[i, 2] = pi[0], pi[1], pi[2]
        w0, w1, w2 = w0 + a[0] * qd[i], w1 + a[1] * qd[i], w2 + a[2] * qd[i]
        v0, v1, v2 = vi0, vi1, vi2
        pp0, pp1, pp2 = pi[0], pi[1], pi[2]


@njit(cache=True, fastmath=False)
def frame_kinematics(q, qd, place_R, place_p, axes, frame_R, frame_p):  # type: ignore[no-untyped-def]
    """(x (3,) [m], R (3, 3), J (6, n)) of the end-effector frame at joint angles ``q`` (n,)
    [rad]: the frame is placed at (frame_R, frame_p) in the last joint frame; J is
    LOCAL_WORLD_ALIGNED (the frame origin's velocity, then the angular velocity, in world
    axes). ``qd`` [rad/s] is the speed the chain's Jacobian derivative is taken at."""
    n = q.shape[0]
    sn = np.empty(n)
    cn = np.empty(n)
    sincos_into(q, sn, cn)
    x = np.empty(3)
    Rf = np.empty((3, 3))
    J = np.empty((6, n))
    frame_kinematics_into(sn, cn, qd, place_R, place_p, axes, frame_R, frame_p, x, Rf, J)
    return x, Rf, J


@njit(cache=True, fastmath=False)
def frame_kinematics_into(sn, cn, qd, place_R, place_p, axes, frame_R, frame_p, x, Rf, J):  # type: ignore[no-untyped-def]
    """:func:`frame_kinematics` from sin q and cos q (n,) into x (3,), Rf (3, 3), J (6, n).

    x = p_n + R_n frame_p, R = R_n frame_R, and column i of J is the world Jacobian's column
    [p_i x a_i; a_i] with the linear part moved to the frame origin: - x x a_i.
    """
    n = qd.shape[0]
    small = n <= NMAX
    R = local3(NMAX, 3, 3) if small else np.empty((n, 3, 3))
    p = local2(NMAX, 3) if small else np.empty((n, 3))
    Jw = local2(6, NMAX) if small else np.empty((6, n))
    dJw = local2(6, NMAX) if small else np.empty((6, n))
    chain_kinematics_into(sn, cn, qd, place_R, place_p, axes, R, p, Jw, dJw)
    last = n - 1
    for r in range(3):
        x[r] = p[last, r] + (
            R[last, r, 0] * frame_p[0] + R[last, r, 1] * frame_p[1] + R[last, r, 2] * frame_p[2]
        )
        for k in range(3):
            Rf[r, k] = (
                R[last, r, 0] * frame_R[0, k]
                + R[last, r, 1] * frame_R[1, k]
                + R[last, r, 2] * frame_R[2, k]
            )
    for i in range(n):
        c0, c1, c2 = cross(x[0], x[1], x[2], Jw[3, i], Jw[4, i], Jw[5, i])
        J[0, i], J[1, i], J[2, i] = Jw[0, i] - c0, Jw[1, i] - c1, Jw[2, i] - c2
        J[3, i], J[4, i], J[5, i] = Jw[3, i], Jw[4, i], Jw[5, i]
