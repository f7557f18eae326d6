"""Desired trajectories: 5th-order point-to-point segments, the paper's square path, regulation.

The paper (Sec. VI-A, ref. [27]) moves the end effector along 5th-order ("smooth-acceleration")
Cartesian segments of duration t_f, with zero velocity and acceleration at both ends, after a
VDC joint regulator has brought the arm to its start pose (Fig. 3). Orientation follows the
same time scaling along the geodesic R(s) = R0 exp(s log(R0^T R1)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from hule_viz._jit import njit

__all__ = [
    "CartesianPath",
    "JointSegment",
    "Reference",
    "quintic",
    "square_path",
    "wall_approach_path",
]


def quintic(tau: float) -> tuple[float, float, float]:
    """Time scaling s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 and its derivatives in tau.

    Returns (s, ds/dtau, d2s/dtau2); tau is clipped to [0, 1].
    """
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    t2 = tau * tau
    t3 = t2 * tau
    return (
        t3 * (10.0 - 15.0 * tau + 6.0 * t2),
        30.0 * t2 * (1.0 - 2.0 * tau + t2),
        60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2),
    )


@dataclass(slots=True)
class Reference:
    """What the controllers are asked to do at one control instant.

    mode "joint": track q, qd, qdd (regulation to the start pose).
    mode "task": track the end-effector pose x [m], R (3x3), twist xd = [v; w] [m/s, rad/s] and
    its derivative xdd (world frame, linear first), with desired force f_d [N, N m].
    """

    t: float
    mode: Literal["joint", "task"]
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    x: np.ndarray = field(default_factory=lambda: np.zeros(3))
    R: np.ndarray = field(default_factory=lambda: np.eye(3))
    xd: np.ndarray = field(default_factory=lambda: np.zeros(6))
    xdd: np.ndarray = field(default_factory=lambda: np.zeros(6))
    f_d: np.ndarray = field(default_factory=lambda: np.zeros(6))


@dataclass(frozen=True)
class JointSegment:
    """5th-order joint-space move q0 -> q1 over duration T_s [s] (the regulator's reference)."""

    q0: np.ndarray
    q1: np.ndarray
    duration: float

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self.duration <= 0.0:
            z = np.zeros_like(self.q1)
            return self.q1.copy(), z, z.copy()
        s, ds, dds = quintic(t / self.duration)
        dq = self.q1 - self.q0
        return (
            self.q0 + s * dq,
            dq * (ds / self.duration),
            dq * (dds / self.duration**2),
        )


def _log_so3(R: np.ndarray) -> np.ndarray:
    """Rotation vector of R [rad] (axis * angle)."""
    c = np.clip((np.trace(R) - 1.0) * 0.5, -1.0, 1.0)
    angle = float(np.arccos(c))
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if angle < 1e-9:
        return 0.5 * w
    if np.pi - angle < 1e-6:
        # near pi: axis from the diagonal
        axis = np.sqrt(np.maximum((np.diag(R) + 1.0) * 0.5, 0.0))
        k = int(np.argmax(axis))
        axis[np.arange(3) != k] *= np.sign(R[k, np.arange(3) != k] + R[np.arange(3) != k, k])
        return angle * axis / np.linalg.norm(axis)
    return angle * w / (2.0 * np.sin(angle))


def _exp_so3(w: np.ndarray) -> np.ndarray:
    angle = float(np.linalg.norm(w))
    if angle < 1e-12:
        return np.eye(3)
    k = w / angle
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


@njit(cache=True, fastmath=False)
def _segment(p0, dp, twist, s, ds, dds_t):  # type: ignore[no-untyped-def]
    """(p0 + s dp (3,) [m], twist ds (6,), twist dds_t (6,)) of one segment at scaling s."""
    x, xd, xdd = np.empty(3), np.empty(6), np.empty(6)
    for k in range(3):
        x[k] = p0[k] + s * dp[k]
    for k in range(6):
        xd[k] = twist[k] * ds
        xdd[k] = twist[k] * dds_t
    return x, xd, xdd


@dataclass
class CartesianPath:
    """A chain of 5th-order Cartesian segments through waypoints, each of duration t_f [s].

    Poses: positions (k, 3) [m] and rotations (k, 3, 3); segment i goes from waypoint i to
    i + 1 and starts at t_start + i t_f. After the last segment the last pose is held.
    """

    positions: np.ndarray
    rotations: np.ndarray
    t_f: float
    t_start: float = 0.0
    _rotvec: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.positions = np.asarray(self.positions, dtype=float)
        self.rotations = np.asarray(self.rotations, dtype=float)
        if len(self.positions) < 1 or len(self.positions) != len(self.rotations):
            raise ValueError("positions and rotations need the same number (>= 1) of waypoints")
        if self.t_f <= 0.0:
            raise ValueError("t_f must be > 0 s")
        rv = [
            self.rotations[i] @ _log_so3(self.rotations[i].T @ self.rotations[i + 1])
            for i in range(len(self.rotations) - 1)
        ]
        self._rotvec = np.array(rv).reshape(-1, 3)  # world-frame rotation vector per segment
        dp = np.diff(self.positions, axis=0).reshape(-1, 3)
        self._dp = dp
        self._twist = np.concatenate([dp, self._rotvec], axis=1) / self.t_f  # per unit ds
        self._rotates = [bool(r.any()) for r in self._rotvec]

    @property
    def duration(self) -> float:
        """Time of the last waypoint after t_start [s]."""
        return (len(self.positions) - 1) * self.t_f

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Pose and derivatives at time t [s]: (x (3,), R (3, 3), xd (6,), xdd (6,))."""
        nseg = len(self.positions) - 1
        tau_all = (t - self.t_start) / self.t_f
        if nseg == 0 or tau_all >= nseg:
            return self.positions[-1].copy(), self.rotations[-1].copy(), np.zeros(6), np.zeros(6)
        i = min(max(math.floor(tau_all), 0), nseg - 1)
        s, ds, dds = quintic(tau_all - i)
        R0 = self.rotations[i]
        # world-frame rotation vector rv = R0 log(R0^T R1): R(s) = exp(s [rv]) R0
        R = _exp_so3(s * self._rotvec[i]) @ R0 if self._rotates[i] else R0.copy()
        x, xd, xdd = _segment(self.positions[i], self._dp[i], self._twist[i], s, ds,
                              dds / self.t_f)  # fmt: skip
        return x, R, xd, xdd


def square_path(
    p0: np.ndarray, R0: np.ndarray, side: float, t_f: float, t_start: float
) -> CartesianPath:
    """The paper's square path in the y-z plane (Sec. VI-B, Fig. 5-7), constant orientation.

    From p0 (top-left corner): down by ``side`` in z (into the wall placed below p0), along +y,
    up, and back along -y to p0; each edge is one 5th-order segment of duration t_f [s].
    """
    dz = np.array([0.0, 0.0, -side])
    dy = np.array([0.0, side, 0.0])
    pts = np.array([p0, p0 + dz, p0 + dz + dy, p0 + dy, p0])
    return CartesianPath(pts, np.repeat(R0[None], len(pts), axis=0), t_f, t_start)


def wall_approach_path(
    p0: np.ndarray, R0: np.ndarray, depth: float, t_f: float, t_start: float
) -> CartesianPath:
    """The Z-width trial of Fig. 3: one 5th-order move straight down by ``depth`` [m] over t_f."""
    pts = np.array([p0, p0 + np.array([0.0, 0.0, -depth])])
    return CartesianPath(pts, np.repeat(R0[None], 2, axis=0), t_f, t_start)
