"""Compiled kernels of the VDC controller's telemetry: the virtual power flows of Appendix B.

Two parts, both used by :class:`hule_viz.control.vdc.VdcController`:

1. ``vdc_torques_cut`` / ``vdc_step_cut`` (defined in :mod:`hule_viz.control._kernels`, the
   one implementation behind ``vdc_torques`` and ``vdc_step``), that also hand back
   the chain kinematics and the REQUIRED cut wrenches ^{B_i}F_r (eq. 8-10) the torques were
   computed from, in preallocated arrays. The flows are then made of the controller's own
   numbers, not of a second computation.
2. ``vdc_channels``: the ACTUAL side and the flows. The true chain (links with the person's
   arm, rotor inertias; ``robot.pin_model``) is driven by the controller's torque at the
   sampled state, with the measured tip wrench f = -(f_h + f_c) (docs/theory.md#impedance-law):
   M(q) q'' + h(q, q', f) = tau gives q'', hence the actual net wrench of every link and the
   actual cut wrenches ^{B_i}F. The virtual power flow at the cut driving link i (VDC,
   Definition 1; Appendix B) is then

       p_{B_i} = (^{B_i}V_r - ^{B_i}V)^T (^{B_i}F_r - ^{B_i}F)     [W]

   evaluated in world coordinates about the origin (a twist-wrench pairing does not depend on
   the frame it is written in), and the tip flow p_{T_7} = (X_r' - X')^T (f_d - f) (B.8).
   This is a simulation-only view, as the accompanying function nu is: the controller itself
   never knows the internal forces of the real chain.

World-frame rigid-body dynamics about the fixed origin (Featherstone's form): link j with
spatial inertia I_j (6x6, linear first), twist V_j = sum_{k<=j} J_k qd_k and acceleration
A_j = sum_{k<=j} (J_k qdd_k + Jdot_k qd_k) has the net wrench F*_j = I_j (A_j + G) + V_j x* I_j V_j
with G = [g0; 0] the anti-gravity acceleration; the cut wrench is F_i = sum_{j>=i} F*_j + f_tip
and the actuator i obeys I_m,i qdd_i = tau_i - J_i^T F_i (eq. 13-14).
"""

from __future__ import annotations

import math

import numpy as np

from hule_viz._jit import njit
from hule_viz.control._kernels import (
    K_DJ,
    K_F,
    K_J,
    K_P,
    K_QD,
    K_QDR,
    K_R,
    K_TAU,
    KIN_COLS,
    vdc_forces_cut,
    vdc_step_cut,
    vdc_torques_cut,
)
from hule_viz.control._kernels_chain import cross as _cross
from hule_viz.control._kernels_linalg import cholesky_solve_into

__all__ = [
    "BODY_COLS",
    "KIN_COLS",
    "vdc_channels",
    "vdc_forces_cut",
    "vdc_step_cut",
    "vdc_torques_cut",
    "workspace_size",
    "workspace_views",
]

_G0 = (0.0, 0.0, 9.81)  # the anti-gravity vector [m/s^2] (regressor.G0)


BODY_COLS = 14
"""Columns of ``body`` (n, 14), the true links: rotor inertia I_m [kg m^2], mass [kg], centre
of mass (3) [m] and rotational inertia about it (9, row-major) [kg m^2], in the body frame."""


@njit(cache=True, fastmath=False)
def _spatial_inertia(m, c, Ic, out):  # type: ignore[no-untyped-def]
    """Spatial inertia (6x6, linear first) about the world origin of a body of mass m [kg],
    centre of mass c (3,) [m] and rotational inertia Ic (3, 3) about it [kg m^2] (world axes):
    [[m E, -m S(c)], [m S(c), Ic + m (|c|^2 E - c c^T)]]."""
    cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2]
    for a in range(6):
        for b in range(6):
            out[a, b] = 0.0
    for a in range(3):
        out[a, a] = m
        for b in range(3):
            out[3 + a, 3 + b] = Ic[a, b] - m * c[a] * c[b] + (m * cc if a == b else 0.0)
    # S(c) = [[0, -c2, c1], [c2, 0, -c0], [-c1, c0, 0]]
    out[3, 1], out[3, 2] = -m * c[2], m * c[1]
    out[4, 0], out[4, 2] = m * c[2], -m * c[0]
    out[5, 0], out[5, 1] = -m * c[1], m * c[0]
    for a in range(3):
        for b in range(3):
            out[a, 3 + b] = -out[3 + a, b]


@njit(cache=True, fastmath=False)
def _crossf(V, F, out):  # type: ignore[no-untyped-def]
    """out = V x* F, force cross product, linear first: [w x f; w x m + v x f]."""
    a0, a1, a2 = _cross(V[3], V[4], V[5], F[0], F[1], F[2])
    b0, b1, b2 = _cross(V[3], V[4], V[5], F[3], F[4], F[5])
    c0, c1, c2 = _cross(V[0], V[1], V[2], F[0], F[1], F[2])
    out[0], out[1], out[2] = a0, a1, a2
    out[3], out[4], out[5] = b0 + c0, b1 + c1, b2 + c2


@njit(cache=True, fastmath=False)
def _tip_wrench(f, x_ee, out):  # type: ignore[no-untyped-def]
    """A wrench f (6,) applied at x_ee (world axes) written about the world origin."""
    c0, c1, c2 = _cross(x_ee[0], x_ee[1], x_ee[2], f[0], f[1], f[2])
    out[0], out[1], out[2] = f[0], f[1], f[2]
    out[3], out[4], out[5] = f[3] + c0, f[4] + c1, f[5] + c2


@njit(cache=True, fastmath=False)
def vdc_channels(  # type: ignore[no-untyped-def]
    kin, body, f_h, f_c, f_d, x_ee, phi_hat, B_d, X_r_dot, xd, task, out, ws
):
    """The VDC telemetry row: out[0:n] p_{B_i} [W], out[n] p_{T_7} [W], out[n+1:2n+1] the
    estimated link masses [kg], out[2n+1] the eq. 20 residual |B_d (X_r' - X')|, force part [N]
    (0 outside the task phase).

    kin (n, :data:`KIN_COLS`): the controller's step (kinematics, required cut wrenches, qd,
    qd_r, tau); body (n, :data:`BODY_COLS`): the true links; f_h, f_c (6,) the measured wrenches
    on the handle, f_d (6,) the required tip wrench, x_ee (3,) the handle [m]; phi_hat (n, 10)
    the estimates; B_d (6,), X_r_dot, xd (6,) the impedance law's damping, required and actual
    task velocities; task: the task phase.
    ws: a workspace of :func:`workspace_size` floats; afterwards ``workspace_views(ws, n)``
    holds the true chain's accelerations qdd (n,) and actual cut wrenches F (n, 6).
    """
    n = kin.shape[0]
    F_r = kin[:, K_F : K_F + 6]
    qd = kin[:, K_QD]
    qd_r = kin[:, K_QDR]
    tau = kin[:, K_TAU]
    I_m = body[:, 0]
    mass = body[:, 1]
    com = body[:, 2:5]
    g0 = _G0
    # every temporary is a view of the caller's workspace (no allocation per call)
    o = 0
    Iw = ws[o : o + 36 * n].reshape((n, 6, 6))
    o += 36 * n
    b = ws[o : o + 6 * n].reshape((n, 6))
    o += 6 * n
    Bcut = ws[o : o + 6 * n].reshape((n, 6))
    o += 6 * n
    Ia = ws[o : o + 6 * n].reshape((n, 6))
    o += 6 * n
    F = ws[o : o + 6 * n].reshape((n, 6))
    o += 6 * n
    M = ws[o : o + n * n].reshape((n, n))
    o += n * n
    Lc = ws[o : o + n * n].reshape((n, n))
    o += n * n
    rhs = ws[o : o + n]
    y = ws[o + n : o + 2 * n]
    qdd = ws[o + 2 * n : o + 3 * n]
    o += 3 * n
    Ic = ws[o : o + 36].reshape((6, 6))
    Icw = ws[o + 36 : o + 45].reshape((3, 3))
    o += 45
    cw = ws[o : o + 3]
    V, A0, IV, xf = ws[o + 3 : o + 9], ws[o + 9 : o + 15], ws[o + 15 : o + 21], ws[o + 21 : o + 27]
    f, tip, IcJ, acc_w = (
        ws[o + 27 : o + 33],
        ws[o + 33 : o + 39],
        ws[o + 39 : o + 45],
        ws[o + 45 : o + 51],
    )
    run, ew, tip_r, bc = (
        ws[o + 51 : o + 57],
        ws[o + 57 : o + 63],
        ws[o + 63 : o + 69],
        ws[o + 69 : o + 75],
    )
    for k in range(6):
        V[k] = A0[k] = acc_w[k] = run[k] = ew[k] = 0.0
        for c in range(6):
            Ic[k, c] = 0.0
    for i in range(n):
        for k in range(n):
            M[i, k] = Lc[i, k] = 0.0
    for j in range(n):
        # the true link in world axes: centre of mass and its rotational inertia
        for a in range(3):
            cw[a] = (
                kin[j, K_P + a]
                + kin[j, K_R + 3 * a + 0] * com[j, 0]
                + kin[j, K_R + 3 * a + 1] * com[j, 1]
                + kin[j, K_R + 3 * a + 2] * com[j, 2]
            )
        for a in range(3):
            for c in range(3):
                acc = 0.0
                for k in range(3):
                    acc += kin[j, K_R + 3 * a + k] * (
                        body[j, 5 + 3 * k] * kin[j, K_R + 3 * c]
                        + body[j, 6 + 3 * k] * kin[j, K_R + 3 * c + 1]
                        + body[j, 7 + 3 * k] * kin[j, K_R + 3 * c + 2]
                    )
                Icw[a, c] = acc
        _spatial_inertia(mass[j], cw, Icw, Iw[j])
        for k in range(6):
            V[k] += kin[j, K_J + k] * qd[j]
            A0[k] += kin[j, K_DJ + k] * qd[j]
        # bias wrench at qdd = 0: I (A0 + G) + V x* I V
        for a in range(6):
            acc = 0.0
            acc2 = 0.0
            for k in range(6):
                g = A0[k] + (g0[k] if k < 3 else 0.0)
                acc += Iw[j, a, k] * g
                acc2 += Iw[j, a, k] * V[k]
            b[j, a] = acc
            IV[a] = acc2
        _crossf(V, IV, xf)
        for a in range(6):
            b[j, a] += xf[a]
    # f = -(f_h + f_c): the wrench the HULE exerts at the tip (eq. 21)
    for k in range(6):
        f[k] = -(f_h[k] + f_c[k])
    _tip_wrench(f, x_ee, tip)
    # composite inertias and bias cut wrenches, tip to base; M q'' = tau - J^T Bcut
    for k in range(6):
        bc[k] = tip[k]
    for i in range(n - 1, -1, -1):
        for a in range(6):
            bc[a] += b[i, a]
            Bcut[i, a] = bc[a]
            for c in range(6):
                Ic[a, c] += Iw[i, a, c]
        # M[j, i] = J_j^T Ic_i J_i for j <= i (Ic_i: links i..n, max(i, j) = i)
        for a in range(6):
            acc = 0.0
            for c in range(6):
                acc += Ic[a, c] * kin[i, K_J + c]
            IcJ[a] = acc
        for k in range(i + 1):
            acc = 0.0
            for a in range(6):
                acc += kin[k, K_J + a] * IcJ[a]
            M[i, k] = acc
            M[k, i] = acc
        M[i, i] += I_m[i]
        acc = 0.0
        for a in range(6):
            acc += kin[i, K_J + a] * Bcut[i, a]
        rhs[i] = tau[i] - acc
    if not cholesky_solve_into(M, rhs, qdd, Lc, y):  # M is positive definite: never
        for i in range(n):
            qdd[i] = np.nan
    # actual cut wrenches F_i = Bcut_i + sum_{j>=i} I_j a_j, a_j = sum_{k<=j} J_k qdd_k
    for j in range(n):
        for k in range(6):
            acc_w[k] += kin[j, K_J + k] * qdd[j]
        for a in range(6):
            acc = 0.0
            for k in range(6):
                acc += Iw[j, a, k] * acc_w[k]
            Ia[j, a] = acc
    for i in range(n - 1, -1, -1):
        for a in range(6):
            run[a] += Ia[i, a]
            F[i, a] = Bcut[i, a] + run[a]
    # the flows: e_V of link i about the origin is sum_{k<=i} J_k (qd_r - qd)_k
    for i in range(n):
        for k in range(6):
            ew[k] += kin[i, K_J + k] * (qd_r[i] - qd[i])
        acc = 0.0
        for k in range(6):
            acc += ew[k] * (F_r[i, k] - F[i, k])
        out[i] = acc
    _tip_wrench(f_d, x_ee, tip_r)
    acc = 0.0
    for k in range(6):
        acc += ew[k] * (tip_r[k] - tip[k])
    out[n] = acc
    for i in range(n):
        out[n + 1 + i] = phi_hat[i, 0]
    res = 0.0
    if task:
        for k in range(3):
            r = B_d[k] * (X_r_dot[k] - xd[k])
            res += r * r
    out[2 * n + 1] = math.sqrt(res)


def workspace_size(n: int) -> int:
    """Floats of the workspace :func:`vdc_channels` needs for an n-link chain."""
    return 36 * n + 24 * n + 2 * n * n + 3 * n + 45 + 75


def workspace_views(ws: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(qdd (n,), F (n, 6)) of the last :func:`vdc_channels` call, views of ``ws``."""
    o = 36 * n + 18 * n
    F = ws[o : o + 6 * n].reshape(n, 6)
    o += 6 * n + 2 * n * n
    return ws[o + 2 * n : o + 3 * n], F
