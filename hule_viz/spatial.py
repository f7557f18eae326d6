"""Spatial algebra in the Virtual Decomposition Control (VDC) convention.

Conventions (paper section III-B, eq. 5-8; W.-H. Zhu, "Virtual Decomposition Control", 2010):

* A 6-vector is **linear part first**: velocity ``V = [v; w]`` (m/s, rad/s), force/moment
  ``F = [f; m]`` (N, N m).
* ``S(a)`` is the 3x3 skew-symmetric matrix with ``S(a) b = a x b``.
* ``^A U_B = [[R_AB, 0], [S(r_AB) R_AB, R_AB]]`` (eq. 5), with ``R_AB`` the orientation of frame
  {B} expressed in {A} (maps B-coordinates to A-coordinates) and ``r_AB`` the origin of {B}
  relative to the origin of {A}, expressed in {A} (m).
* Forces go B -> A: ``^A F = ^A U_B ^B F`` (eq. 8); velocities go A -> B:
  ``^B V = ^A U_B^T ^A V`` (eq. 6-7). The pair conserves power:
  ``(^B V)^T ^B F = (^A V)^T ^A F``.

Quaternions are ``(w, x, y, z)`` (scalar first), Hamilton product, unit norm, and represent the
rotation matrix ``R`` that maps body coordinates to world coordinates.

Every function has a single-frame reference form and, where it runs inside the 1 kHz loop for all
links, a batched form (suffix ``_batch``) operating on stacked arrays of shape ``(n, ...)``
without Python loops.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "U",
    "U_batch",
    "U_inverse",
    "orientation_error",
    "quat_conjugate",
    "quat_error",
    "quat_from_rotmat",
    "quat_multiply",
    "quat_normalize",
    "rotmat_from_quat",
    "rotmat_from_rotvec",
    "skew",
    "skew_batch",
    "slerp",
    "transform_force",
    "transform_force_batch",
    "transform_velocity",
    "transform_velocity_batch",
    "unskew",
]

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.floating[Any]]

# Levi-Civita tensor arranged so that S(a) = a @ _SKEW_BASIS, reshaped to 3x3:
# S(a)_{ik} = sum_j eps_{ijk} a_j.
_EPS = np.zeros((3, 3, 3))
_EPS[0, 1, 2] = _EPS[1, 2, 0] = _EPS[2, 0, 1] = 1.0
_EPS[0, 2, 1] = _EPS[2, 1, 0] = _EPS[1, 0, 2] = -1.0
_SKEW_BASIS: FloatArray = np.ascontiguousarray(_EPS.transpose(1, 0, 2).reshape(3, 9))


# ---------------------------------------------------------------------------------------------
# Skew-symmetric matrices
# ---------------------------------------------------------------------------------------------
def skew(a: ArrayLike) -> FloatArray:
    """Skew-symmetric matrix ``S(a)`` of a 3-vector, ``S(a) b = a x b`` (eq. 5 operator).

    Args:
        a: (3,) vector (any unit; the result carries the same unit).

    Returns:
        (3, 3) skew-symmetric matrix.
    """
    x, y, z = np.asarray(a, dtype=float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def skew_batch(a: ArrayLike) -> FloatArray:
    """Batched :func:`skew`: (n, 3) -> (n, 3, 3), one matrix product, no Python loop."""
    a = np.asarray(a, dtype=float)
    return (a @ _SKEW_BASIS).reshape((*a.shape[:-1], 3, 3))


def unskew(S: ArrayLike) -> FloatArray:
    """Inverse of :func:`skew` for (..., 3, 3) input (uses the skew-symmetric part)."""
    S = np.asarray(S, dtype=float)
    return 0.5 * np.stack(
        [S[..., 2, 1] - S[..., 1, 2], S[..., 0, 2] - S[..., 2, 0], S[..., 1, 0] - S[..., 0, 1]],
        axis=-1,
    )


# ---------------------------------------------------------------------------------------------
# Force / velocity transformation matrix U (eq. 5-8)
# ---------------------------------------------------------------------------------------------
def U(R_AB: ArrayLike, r_AB: ArrayLike) -> FloatArray:
    """Force/velocity transformation ``^A U_B = [[R, 0], [S(r) R, R]]`` (eq. 5).

    Args:
        R_AB: (3, 3) orientation of {B} in {A}.
        r_AB: (3,) origin of {B} relative to {A}, in {A} coordinates (m).

    Returns:
        (6, 6) matrix mapping ``^B F -> ^A F`` (and, transposed, ``^A V -> ^B V``).
    """
    R = np.asarray(R_AB, dtype=float)
    Z = np.zeros((3, 3))
    return np.block([[R, Z], [skew(r_AB) @ R, R]])


def U_batch(R_AB: ArrayLike, r_AB: ArrayLike) -> FloatArray:
    """Batched :func:`U`: R (n, 3, 3), r (n, 3) -> (n, 6, 6) (eq. 5)."""
    R = np.asarray(R_AB, dtype=float)
    out = np.zeros((*R.shape[:-2], 6, 6))
    out[..., :3, :3] = R
    out[..., 3:, 3:] = R
    out[..., 3:, :3] = skew_batch(r_AB) @ R
    return out


def U_inverse(R_AB: ArrayLike, r_AB: ArrayLike) -> FloatArray:
    """Closed-form inverse ``(^A U_B)^-1 = ^B U_A = [[R^T, 0], [-R^T S(r), R^T]]``.

    Equal to ``U(R^T, -R^T r)``. Works for single (3,3)/(3,) and batched input.
    """
    R = np.asarray(R_AB, dtype=float)
    r = np.asarray(r_AB, dtype=float)
    Rt = np.swapaxes(R, -1, -2)
    r_BA = -(Rt @ r[..., None])[..., 0]
    if R.ndim == 2:
        return U(Rt, r_BA)
    return U_batch(Rt, r_BA)


def transform_force(U_AB: ArrayLike, F_B: ArrayLike) -> FloatArray:
    """``^A F = ^A U_B ^B F`` (eq. 8): (6, 6), (6,) -> (6,) [N; N m]."""
    return np.asarray(U_AB, dtype=float) @ np.asarray(F_B, dtype=float)


def transform_velocity(U_AB: ArrayLike, V_A: ArrayLike) -> FloatArray:
    """``^B V = ^A U_B^T ^A V`` (eq. 6): (6, 6), (6,) -> (6,) [m/s; rad/s]."""
    return np.asarray(U_AB, dtype=float).T @ np.asarray(V_A, dtype=float)


def transform_force_batch(U_AB: ArrayLike, F_B: ArrayLike) -> FloatArray:
    """Batched :func:`transform_force`: (n, 6, 6), (n, 6) -> (n, 6)."""
    F = np.asarray(F_B, dtype=float)
    return (np.asarray(U_AB, dtype=float) @ F[..., None])[..., 0]


def transform_velocity_batch(U_AB: ArrayLike, V_A: ArrayLike) -> FloatArray:
    """Batched :func:`transform_velocity`: (n, 6, 6), (n, 6) -> (n, 6)."""
    V = np.asarray(V_A, dtype=float)
    return (V[..., None, :] @ np.asarray(U_AB, dtype=float))[..., 0, :]


# ---------------------------------------------------------------------------------------------
# Quaternions (w, x, y, z), Hamilton convention; all functions broadcast over leading axes
# ---------------------------------------------------------------------------------------------
def quat_normalize(q: ArrayLike) -> FloatArray:
    """Unit quaternion (..., 4), scalar part made non-negative (canonical hemisphere)."""
    qa = np.asarray(q, dtype=float)
    n = np.linalg.norm(qa, axis=-1, keepdims=True)
    if np.any(n <= 0.0):
        raise ValueError("cannot normalize a zero quaternion")
    qn = qa / n
    return np.where(qn[..., :1] < 0.0, -qn, qn)


def quat_conjugate(q: ArrayLike) -> FloatArray:
    """Conjugate (= inverse for unit quaternions) of (..., 4) ``(w, x, y, z)``."""
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_multiply(p: ArrayLike, q: ArrayLike) -> FloatArray:
    """Hamilton product ``p * q`` of (..., 4) quaternions; ``R(p*q) = R(p) R(q)``."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    pw, pv = p[..., :1], p[..., 1:]
    qw, qv = q[..., :1], q[..., 1:]
    w = pw * qw - np.sum(pv * qv, axis=-1, keepdims=True)
    v = pw * qv + qw * pv + np.cross(pv, qv)
    return np.concatenate([w, v], axis=-1)


def rotmat_from_quat(q: ArrayLike) -> FloatArray:
    """Rotation matrix (..., 3, 3) of a quaternion (..., 4) ``(w, x, y, z)`` (normalized here)."""
    qa = np.asarray(q, dtype=float)
    qn = qa / np.linalg.norm(qa, axis=-1, keepdims=True)
    w, x, y, z = qn[..., 0], qn[..., 1], qn[..., 2], qn[..., 3]
    R = np.empty((*qn.shape[:-1], 3, 3))
    R[..., 0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[..., 0, 1] = 2.0 * (x * y - w * z)
    R[..., 0, 2] = 2.0 * (x * z + w * y)
    R[..., 1, 0] = 2.0 * (x * y + w * z)
    R[..., 1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[..., 1, 2] = 2.0 * (y * z - w * x)
    R[..., 2, 0] = 2.0 * (x * z - w * y)
    R[..., 2, 1] = 2.0 * (y * z + w * x)
    R[..., 2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return R


def quat_from_rotmat(R: ArrayLike) -> FloatArray:
    """Unit quaternion ``(w, x, y, z)`` with ``w >= 0`` of a rotation matrix (..., 3, 3).

    Shepperd's method: the largest of ``(w, x, y, z)`` in magnitude is computed from the
    diagonal first, the others from off-diagonal sums, so the result is accurate everywhere
    (including 180 deg rotations).
    """
    R = np.asarray(R, dtype=float)
    shape = R.shape[:-2]
    Rf = R.reshape((-1, 3, 3))
    m00, m11, m22 = Rf[:, 0, 0], Rf[:, 1, 1], Rf[:, 2, 2]
    tr = m00 + m11 + m22
    # 4 q_k^2 - 1 candidates for (w, x, y, z)
    cand = np.stack([tr, 2 * m00 - tr, 2 * m11 - tr, 2 * m22 - tr], axis=-1)
    k = np.argmax(cand, axis=-1)
    q = np.empty((Rf.shape[0], 4))
    d21 = Rf[:, 2, 1] - Rf[:, 1, 2]
    d02 = Rf[:, 0, 2] - Rf[:, 2, 0]
    d10 = Rf[:, 1, 0] - Rf[:, 0, 1]
    s01 = Rf[:, 0, 1] + Rf[:, 1, 0]
    s02 = Rf[:, 0, 2] + Rf[:, 2, 0]
    s12 = Rf[:, 1, 2] + Rf[:, 2, 1]
    big = 0.5 * np.sqrt(np.maximum(1.0 + cand[np.arange(k.size), k], 0.0))
    f = 0.25 / big
    rows = [
        np.stack([big, d21 * f, d02 * f, d10 * f], axis=-1),
        np.stack([d21 * f, big, s01 * f, s02 * f], axis=-1),
        np.stack([d02 * f, s01 * f, big, s12 * f], axis=-1),
        np.stack([d10 * f, s02 * f, s12 * f, big], axis=-1),
    ]
    for j in range(4):
        sel = k == j
        q[sel] = rows[j][sel]
    return quat_normalize(q).reshape((*shape, 4))


def rotmat_from_rotvec(theta_u: ArrayLike) -> FloatArray:
    """Rodrigues' formula: rotation matrix of the rotation vector ``theta u`` (rad), (3,)."""
    rv = np.asarray(theta_u, dtype=float)
    th = float(np.linalg.norm(rv))
    K = skew(rv)
    if th < 1e-8:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + np.sin(th) / th * K + (1.0 - np.cos(th)) / th**2 * K @ K


def quat_error(q_d: ArrayLike, q: ArrayLike) -> FloatArray:
    """Error quaternion ``q_e = q_d * q^-1`` with ``w_e >= 0`` (shortest rotation).

    ``q_e`` is the rotation that carries the actual orientation onto the desired one, expressed
    in the world (base) frame: ``R(q_e) = R_d R^T``. Flipping the sign so that ``w_e >= 0``
    selects the rotation angle in ``[0, pi]`` (``q`` and ``-q`` are the same attitude).
    """
    qe = quat_multiply(q_d, quat_conjugate(q))
    return np.where(qe[..., :1] < 0.0, -qe, qe)


def orientation_error(q_d: ArrayLike, q: ArrayLike, exact: bool = False) -> FloatArray:
    """End-effector orientation error ``e_o`` (rad) used in ``e = X_d - X = [e_p, e_o]`` (eq. 20).

    Convention: ``q_e = q_d * q^-1`` with ``w_e >= 0`` (see :func:`quat_error`), expressed in
    the world (base) frame, and

    * ``exact=False`` (default): ``e_o = 2 v_e = 2 sin(theta/2) u``, twice the vector part of
      the error quaternion (the quaternion-error form the paper refers to); it equals the
      rotation vector ``theta u`` to first order and is smooth everywhere.
    * ``exact=True``: the rotation vector ``theta u`` (log map), ``theta in [0, pi]``.

    For small errors ``R_d ~ (E3 + S(e_o)) R`` and ``d e_o/dt ~ w_d - w`` (world frame), so
    ``e_o`` plays the role of ``X_d - X`` for the angular rows of eq. 20 and 23.

    Args:
        q_d: desired orientation quaternion (..., 4), ``(w, x, y, z)``.
        q: actual orientation quaternion (..., 4).
        exact: return the exact rotation vector instead of ``2 v_e``.

    Returns:
        (..., 3) orientation error (rad).
    """
    qe = quat_error(q_d, q)
    v = qe[..., 1:]
    if not exact:
        return 2.0 * v
    sin_half = np.linalg.norm(v, axis=-1, keepdims=True)
    half = np.arctan2(sin_half, qe[..., :1])
    # theta / sin(theta/2) -> 2 as theta -> 0
    scale = np.where(sin_half > 1e-12, 2.0 * half / np.maximum(sin_half, 1e-300), 2.0)
    return scale * v


def slerp(q0: ArrayLike, q1: ArrayLike, t: ArrayLike) -> FloatArray:
    """Spherical linear interpolation between unit quaternions along the shortest arc.

    Args:
        q0: start quaternion (..., 4).
        q1: end quaternion (..., 4).
        t: interpolation parameter in ``[0, 1]`` (scalar or broadcastable to (...,)).

    Returns:
        (..., 4) unit quaternion, ``w`` sign as produced by the arc (not canonicalized).
    """
    p0 = np.asarray(q0, dtype=float)
    p1 = np.asarray(q1, dtype=float)
    tt = np.asarray(t, dtype=float)[..., None]
    u0 = p0 / np.linalg.norm(p0, axis=-1, keepdims=True)
    u1 = p1 / np.linalg.norm(p1, axis=-1, keepdims=True)
    dot = np.sum(u0 * u1, axis=-1, keepdims=True)
    u1 = np.where(dot < 0.0, -u1, u1)  # shortest arc
    d = np.abs(dot)
    theta = np.arccos(np.clip(d, -1.0, 1.0))
    sin_t = np.sin(theta)
    near = sin_t < 1e-8
    safe = np.where(near, 1.0, sin_t)
    w0 = np.where(near, 1.0 - tt, np.sin((1.0 - tt) * theta) / safe)
    w1 = np.where(near, tt, np.sin(tt * theta) / safe)
    out = w0 * u0 + w1 * u1
    return out / np.linalg.norm(out, axis=-1, keepdims=True)
