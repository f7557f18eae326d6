"""Compiled inner loops of the VDC controller (numba), same mathematics as the numpy code.

At 1 kHz over 7 links the numpy formulation of :mod:`hule_viz.control.vdc` pays the
interpreter's overhead on every array operation; these kernels do the same arithmetic in one
compiled call. ``tests/test_vdc.py`` checks them against the numpy reference to rounding level.
If numba is not importable, ``AVAILABLE`` is False and the numpy path is used.

The kernels that return arrays have ``*_into`` twins writing into the caller's arrays, whose
work arrays are on the stack (:mod:`hule_viz.control._kernels_linalg`): the same operations
in the same order, without an allocation (the compiled batch period calls these).
"""

from __future__ import annotations

import numpy as np

from hule_viz._jit import AVAILABLE, njit
from hule_viz.control._kernels_chain import chain_kinematics_into
from hule_viz.control._kernels_chain import cross as _cross
from hule_viz.control._kernels_linalg import (
    NMAX,
    local1,
    local2,
    local3,
    log3,
    min_norm_correction,
    min_norm_correction_into,
    nal_taylor_step,
    orientation_error,
    orientation_error_into,
    phi_from_factor,
    sincos_into,
    solve_spd6,
)

__all__ = [
    "AVAILABLE", "KIN_COLS", "K_DJ", "K_F", "K_J", "K_P", "K_QD", "K_QDR", "K_R", "K_TAU",
    "impedance_task",
    "log3", "min_norm_correction", "nal_taylor_step", "orientation_error", "phi_from_factor",
    "solve_spd6", "vdc_forces", "vdc_forces_cut", "vdc_forces_into", "vdc_step", "vdc_step_cut",
    "vdc_step_into", "vdc_task_velocity_into", "vdc_torques",
    "vdc_torques_cut", "vdc_torques_into",
]  # fmt: skip


@njit(cache=True, fastmath=False)
def vdc_forces(  # type: ignore[no-untyped-def]
    Jw, dJw, R, p, qd, qd_r, qdd_r, phi, int_eV, K_D, K_I, f_d, x_ee, g0
):
    """Eq. 6-12 and the force recursion: (kappa^T ^{B_i}F_r (n,), e_V (n, 6), s_B (n, 10)).

    Jw, dJw (6, n): world Jacobian and its time variation (about the origin, linear first);
    R (n, 3, 3) R_WB and p (n, 3) of each joint frame {B_i}; phi (n, 10) estimates; g0 the
    world anti-gravity vector. Same conventions as :mod:`hule_viz.control.regressor`.
    """
    return vdc_forces_cut(
        Jw, dJw, R, p, qd, qd_r, qdd_r, phi, int_eV, K_D, K_I, f_d, x_ee, g0, np.empty((0, 6))
    )


@njit(cache=True, fastmath=False)
def vdc_forces_cut(  # type: ignore[no-untyped-def]
    Jw, dJw, R, p, qd, qd_r, qdd_r, phi, int_eV, K_D, K_I, f_d, x_ee, g0, F_r
):
    """:func:`vdc_forces` that also keeps the required cut wrenches (unless ``F_r`` has no
    rows): F_r (n, 6) is filled with ^{B_i}F_r of eq. 8-10 in world coordinates about the
    origin (linear first), F_r[i] the wrench at the cut driving link i (links i..n and the tip
    wrench f_d), the numbers the virtual power flows of Appendix B are made of
    (:mod:`hule_viz.control._kernels_vpf`).
    """
    n = qd.shape[0]
    e_V = np.zeros((n, 6))
    s_B = np.zeros((n, 10))
    tau = np.zeros(n)
    vdc_forces_into(
        Jw, dJw, R, p, qd, qd_r, qdd_r, phi, int_eV, K_D, K_I, f_d, x_ee, g0, F_r, e_V, s_B, tau
    )
    return tau, e_V, s_B


@njit(cache=True, fastmath=False)
def vdc_forces_into(  # type: ignore[no-untyped-def]
    Jw, dJw, R, p, qd, qd_r, qdd_r, phi, int_eV, K_D, K_I, f_d, x_ee, g0, F_r, e_V, s_B, tau
):
    """:func:`vdc_forces_cut` writing its results into e_V (n, 6), s_B (n, 10) and tau (n,)
    (every element is written)."""
    keep = F_r.shape[0] > 0
    n = qd.shape[0]
    Fw = local2(NMAX, 6) if n <= NMAX else np.empty((n, 6))
    V = local1(6)
    Vr = local1(6)
    dVr = local1(6)
    W = local2(6, 10)
    for k in range(6):
        V[k] = Vr[k] = dVr[k] = 0.0
        for c in range(10):
            W[k, c] = 0.0  # the entries not written below stay zero for every link
    b = local2(3, 6)  # rows: V, V_r, dV_r in body coordinates (all rewritten per link)
    F = local1(6)  # the body wrench of link i (rewritten per link)
    for i in range(n):
        for k in range(6):
            V[k] += Jw[k, i] * qd[i]
            Vr[k] += Jw[k, i] * qd_r[i]
            dVr[k] += Jw[k, i] * qdd_r[i] + dJw[k, i] * qd_r[i]
        # world (about the origin) -> body: v_B = R^T (v + w x p), w_B = R^T w
        px, py, pz = p[i, 0], p[i, 1], p[i, 2]
        for r in range(3):
            src = V if r == 0 else (Vr if r == 1 else dVr)
            c0, c1, c2 = _cross(src[3], src[4], src[5], px, py, pz)
            lv0, lv1, lv2 = src[0] + c0, src[1] + c1, src[2] + c2
            for a in range(3):
                b[r, a] = R[i, 0, a] * lv0 + R[i, 1, a] * lv1 + R[i, 2, a] * lv2
                b[r, 3 + a] = R[i, 0, a] * src[3] + R[i, 1, a] * src[4] + R[i, 2, a] * src[5]
        v0, v1, v2, w0, w1, w2 = b[0, 0], b[0, 1], b[0, 2], b[0, 3], b[0, 4], b[0, 5]
        u0, u1, u2, z0, z1, z2 = b[1, 0], b[1, 1], b[1, 2], b[1, 3], b[1, 4], b[1, 5]
        # d/dt of the body components along the actual motion: dV_r -= V x V_r (motion cross)
        c0, c1, c2 = _cross(w0, w1, w2, u0, u1, u2)
        d0, d1, d2 = _cross(v0, v1, v2, z0, z1, z2)
        e0, e1, e2 = _cross(w0, w1, w2, z0, z1, z2)
        av0, av1, av2 = b[2, 0] - c0 - d0, b[2, 1] - c1 - d1, b[2, 2] - c2 - d2
        aw0, aw1, aw2 = b[2, 3] - e0, b[2, 4] - e1, b[2, 5] - e2
        # gravity in the body frame g = R^T g0
        g_0 = R[i, 0, 0] * g0[0] + R[i, 1, 0] * g0[1] + R[i, 2, 0] * g0[2]
        g_1 = R[i, 0, 1] * g0[0] + R[i, 1, 1] * g0[1] + R[i, 2, 1] * g0[2]
        g_2 = R[i, 0, 2] * g0[0] + R[i, 1, 2] * g0[1] + R[i, 2, 2] * g0[2]
        # regressor (eq. 12): alpha = a_v + w x v_r + g, beta = a_w + w x w_r
        c0, c1, c2 = _cross(w0, w1, w2, u0, u1, u2)
        al0, al1, al2 = av0 + c0 + g_0, av1 + c1 + g_1, av2 + c2 + g_2
        be0, be1, be2 = aw0 + e0, aw1 + e1, aw2 + e2
        W[0, 0], W[1, 0], W[2, 0] = al0, al1, al2
        # force rows, h: S(a_w) + S(w) S(w_r); S(w)S(w_r) = w_r w^T - (w . w_r) E3
        wz = w0 * z0 + w1 * z1 + w2 * z2
        W[0, 1], W[0, 2], W[0, 3] = z0 * w0 - wz, -aw2 + z0 * w1, aw1 + z0 * w2
        W[1, 1], W[1, 2], W[1, 3] = aw2 + z1 * w0, z1 * w1 - wz, -aw0 + z1 * w2
        W[2, 1], W[2, 2], W[2, 3] = -aw1 + z2 * w0, aw0 + z2 * w1, z2 * w2 - wz
        # moment rows, h: -S(alpha)
        W[3, 2], W[3, 3] = al2, -al1
        W[4, 1], W[4, 3] = -al2, al0
        W[5, 1], W[5, 2] = al1, -al0
        # moment rows, I: Y(beta) + S(w) Y(w_r), I x = Y(x) [xx, yy, zz, xy, yz, xz]
        # Y(x) = [[x0, 0, 0, x1, 0, x2], [0, x1, 0, x0, x2, 0], [0, 0, x2, 0, x1, x0]]
        Y0 = (z0, 0.0, 0.0, z1, 0.0, z2)
        Y1 = (0.0, z1, 0.0, z0, z2, 0.0)
        Y2 = (0.0, 0.0, z2, 0.0, z1, z0)
        for c in range(6):
            s0, s1, s2 = _cross(w0, w1, w2, Y0[c], Y1[c], Y2[c])
            W[3, 4 + c] = s0
            W[4, 4 + c] = s1
            W[5, 4 + c] = s2
        W[3, 4] += be0
        W[3, 7] += be1
        W[3, 9] += be2
        W[4, 5] += be1
        W[4, 7] += be0
        W[4, 8] += be2
        W[5, 6] += be2
        W[5, 8] += be1
        W[5, 9] += be0
        ev = (u0 - v0, u1 - v1, u2 - v2, z0 - w0, z1 - w1, z2 - w2)
        for r in range(6):
            acc = 0.0
            for c in range(10):
                acc += W[r, c] * phi[i, c]
            e_V[i, r] = ev[r]
            F[r] = acc + K_D * ev[r] + K_I * int_eV[i, r]
        for c in range(10):
            acc = 0.0
            for r in range(6):
                acc += W[r, c] * ev[r]
            s_B[i, c] = acc
        # body wrench -> world about the origin: f_w = R f, m_w = R m + p x f_w
        for a in range(3):
            Fw[i, a] = R[i, a, 0] * F[0] + R[i, a, 1] * F[1] + R[i, a, 2] * F[2]
            Fw[i, 3 + a] = R[i, a, 0] * F[3] + R[i, a, 1] * F[4] + R[i, a, 2] * F[5]
        c0, c1, c2 = _cross(px, py, pz, Fw[i, 0], Fw[i, 1], Fw[i, 2])
        Fw[i, 3] += c0
        Fw[i, 4] += c1
        Fw[i, 5] += c2
    # tip wrench ^{T7}F_r = f_d at the end effector, then the cut wrenches tip to base
    c0, c1, c2 = _cross(x_ee[0], x_ee[1], x_ee[2], f_d[0], f_d[1], f_d[2])
    cut = local1(6)
    cut[0], cut[1], cut[2] = f_d[0], f_d[1], f_d[2]
    cut[3], cut[4], cut[5] = f_d[3] + c0, f_d[4] + c1, f_d[5] + c2
    for i in range(n - 1, -1, -1):
        acc = 0.0
        for k in range(6):
            cut[k] += Fw[i, k]
            acc += Jw[k, i] * cut[k]
        if keep:
            for k in range(6):
                F_r[i, k] = cut[k]
        tau[i] = acc


K_R, K_P, K_J, K_DJ, K_F, K_QD, K_QDR, K_TAU = 0, 9, 12, 18, 24, 30, 31, 32
"""Where each quantity starts in a row i of the per-step buffer ``kin``: R_WB (9, row-major),
p (3), the world Jacobian column J_i (6), its derivative (6), the required cut wrench
^{B_i}F_r (6, world about the origin), qd_i, qd_r,i and tau_i."""
KIN_COLS = K_TAU + 1
"""Columns of ``kin`` (n, KIN_COLS), one row per link."""


@njit(cache=True, fastmath=False)
def _keep(R, p, Jw, dJw, qd, qd_r, kin):  # type: ignore[no-untyped-def]
    n = qd.shape[0]
    for i in range(n):
        for a in range(3):
            for b in range(3):
                kin[i, K_R + 3 * a + b] = R[i, a, b]
            kin[i, K_P + a] = p[i, a]
        for k in range(6):
            kin[i, K_J + k] = Jw[k, i]
            kin[i, K_DJ + k] = dJw[k, i]
        kin[i, K_QD] = qd[i]
        kin[i, K_QDR] = qd_r[i]


@njit(cache=True, fastmath=False)
def vdc_step(  # type: ignore[no-untyped-def]
    q, qd, qd_r, qdd_r, phi, int_eV, K_D, K_I, f_d, x_ee, g0, place_R, place_p, axes
):
    """chain_kinematics + vdc_forces in one compiled call: (tau_a_r, e_V, s_B)."""
    return vdc_step_cut(
        q, qd, qd_r, qdd_r, phi, int_eV, K_D, K_I, f_d, x_ee, g0, place_R, place_p, axes,
        np.empty((0, KIN_COLS)),
    )  # fmt: skip


@njit(cache=True, fastmath=False)
def vdc_step_cut(  # type: ignore[no-untyped-def]
    q, qd, qd_r, qdd_r, phi, int_eV, K_D, K_I, f_d, x_ee, g0, place_R, place_p, axes, kin
):
    """:func:`vdc_step` that also fills ``kin`` (:data:`KIN_COLS`; all but tau) unless it has
    no rows."""
    n = q.shape[0]
    sn = local1(NMAX) if n <= NMAX else np.empty(n)
    cn = local1(NMAX) if n <= NMAX else np.empty(n)
    sincos_into(q, sn, cn)
    tau_a_r = np.zeros(n)
    e_V = np.zeros((n, 6))
    s_B = np.zeros((n, 10))
    vdc_step_into(
        sn, cn, qd, qd_r, qdd_r, phi, int_eV, K_D, K_I, f_d, x_ee, g0, place_R, place_p, axes,
        kin, tau_a_r, e_V, s_B,
    )  # fmt: skip
    return tau_a_r, e_V, s_B


@njit(cache=True, fastmath=False)
def vdc_step_into(  # type: ignore[no-untyped-def]
    sn, cn, qd, qd_r, qdd_r, phi, int_eV, K_D, K_I, f_d, x_ee, g0, place_R, place_p, axes, kin,
    tau_a_r, e_V, s_B,
):  # fmt: skip
    """:func:`vdc_step_cut` from sin q and cos q (n,), into tau_a_r (n,), e_V (n, 6) and s_B
    (n, 10), the chain's kinematics on the stack."""
    n = qd.shape[0]
    small = n <= NMAX
    R = local3(NMAX, 3, 3) if small else np.empty((n, 3, 3))
    p = local2(NMAX, 3) if small else np.empty((n, 3))
    Jw = local2(6, NMAX) if small else np.empty((6, n))
    dJw = local2(6, NMAX) if small else np.empty((6, n))
    chain_kinematics_into(sn, cn, qd, place_R, place_p, axes, R, p, Jw, dJw)
    if kin.shape[0] > 0:
        _keep(R, p, Jw, dJw, qd, qd_r, kin)
    vdc_forces_into(
        Jw, dJw, R, p, qd, qd_r, qdd_r, phi, int_eV, K_D, K_I, f_d, x_ee, g0, kin[:, K_F : K_F + 6],
        e_V, s_B, tau_a_r,
    )  # fmt: skip


@njit(cache=True, fastmath=False)
def vdc_task_velocity_into(J, x, R, xd, x_d, R_d, xd_d, f_h, f_c, f_d, K_d, B_d, u, qd_r, X):  # type: ignore[no-untyped-def]
    """Eq. 23-24 and eq. 18 into qd_r (n,) and X = X_r' (6,); returns p_T7 [W].

    e = [x_d - x; log(R_d R^T)], f = -(f_h + f_c) (the force the HULE exerts, eq. 21),
    X_r' = xd_d + B_d^-1 (K_d e + f_d - f), qd_r = u + J^T (J J^T)^-1 (X_r' - J u) (u = 0:
    eq. 18 exactly), p_T7 = (X_r' - xd) . (f_d - f) (eq. B.8).
    """
    lw = local1(3)
    orientation_error_into(R_d, R, lw)
    p_T7 = 0.0
    for k in range(6):
        e = x_d[k] - x[k] if k < 3 else lw[k - 3]
        df = f_d[k] + (f_h[k] + f_c[k])  # f_d - f
        X[k] = xd_d[k] + (K_d[k] * e + df) / B_d[k]
        p_T7 += (X[k] - xd[k]) * df
    min_norm_correction_into(J, X, u, qd_r)
    return p_T7


@njit(cache=True, fastmath=False)
def vdc_torques(  # type: ignore[no-untyped-def]
    q, qd, qd_r, qd_r_prev, qdd_r, beta, T, phi, I_m_hat, int_eV, int_ea,
    K_D, K_I, k_d, k_I, f_d, x_ee, g0, place_R, place_p, axes,
):  # fmt: skip
    """One VDC period after qd_r: the filtered qdd_r, eq. 14 and the adaptation signals.

    Updates in place: qdd_r += beta ((qd_r - qd_r_prev) / T - qdd_r) (the filtered
    derivative), then, after the torques, the integrators int_eV += e_V T, int_ea += e_a T.
    Actuators (eq. 15-16): tau* = I_m_hat qdd_r + k_d e_a + k_I int e_a with e_a = qd_r - qd,
    s_a = W_a e_a with W_a picking I_zz. Returns (tau (n,), e_V (n, 6), e_a (n,), s_B (n, 10),
    s_a (n, 10)).
    """
    return vdc_torques_cut(
        q, qd, qd_r, qd_r_prev, qdd_r, beta, T, phi, I_m_hat, int_eV, int_ea,
        K_D, K_I, k_d, k_I, f_d, x_ee, g0, place_R, place_p, axes, np.empty((0, KIN_COLS)),
    )  # fmt: skip


@njit(cache=True, fastmath=False)
def vdc_torques_cut(  # type: ignore[no-untyped-def]
    q, qd, qd_r, qd_r_prev, qdd_r, beta, T, phi, I_m_hat, int_eV, int_ea,
    K_D, K_I, k_d, k_I, f_d, x_ee, g0, place_R, place_p, axes, kin,
):  # fmt: skip
    """:func:`vdc_torques` that also fills the step's buffer ``kin`` (:data:`KIN_COLS`) unless
    it has no rows: the chain kinematics and the required cut wrenches the torques were
    computed from (the virtual power flows of Appendix B are made of these numbers)."""
    n = q.shape[0]
    sn = local1(NMAX) if n <= NMAX else np.empty(n)
    cn = local1(NMAX) if n <= NMAX else np.empty(n)
    sincos_into(q, sn, cn)
    tau = np.empty(n)
    e_V = np.zeros((n, 6))
    e_a = np.empty(n)
    s_B = np.zeros((n, 10))
    s_a = np.zeros((n, 10))
    vdc_torques_into(
        sn, cn, qd, qd_r, qd_r_prev, qdd_r, beta, T, phi, I_m_hat, int_eV, int_ea,
        K_D, K_I, k_d, k_I, f_d, x_ee, g0, place_R, place_p, axes, kin, tau, e_V, e_a, s_B, s_a,
    )  # fmt: skip
    return tau, e_V, e_a, s_B, s_a


@njit(cache=True, fastmath=False)
def vdc_torques_into(  # type: ignore[no-untyped-def]
    sn, cn, qd, qd_r, qd_r_prev, qdd_r, beta, T, phi, I_m_hat, int_eV, int_ea,
    K_D, K_I, k_d, k_I, f_d, x_ee, g0, place_R, place_p, axes, kin, tau, e_V, e_a, s_B, s_a,
):  # fmt: skip
    """:func:`vdc_torques_cut` from sin q and cos q (n,), into tau (n,), e_V (n, 6), e_a (n,),
    s_B (n, 10) and s_a (n, 10) (column 6 of s_a written, the others left as they are)."""
    n = qd.shape[0]
    keep = kin.shape[0] > 0
    for i in range(n):
        qdd_r[i] += beta * ((qd_r[i] - qd_r_prev[i]) / T - qdd_r[i])
    tau_a_r = local1(NMAX) if n <= NMAX else np.empty(n)
    vdc_step_into(
        sn, cn, qd, qd_r, qdd_r, phi, int_eV, K_D, K_I, f_d, x_ee, g0, place_R, place_p, axes,
        kin, tau_a_r, e_V, s_B,
    )  # fmt: skip
    for i in range(n):
        e = qd_r[i] - qd[i]
        e_a[i] = e
        tau[i] = (I_m_hat[i] * qdd_r[i] + k_d * e + k_I * int_ea[i]) + tau_a_r[i]
        if keep:
            kin[i, K_TAU] = tau[i]
        s_a[i, 6] = qdd_r[i] * e
        int_ea[i] += e * T
        for k in range(6):
            int_eV[i, k] += e_V[i, k] * T


@njit(cache=True, fastmath=False)
def impedance_task(  # type: ignore[no-untyped-def]
    J, x, R, xd, x_d, R_d, xd_d, xdd_d, f_h, f_c, K_d, B_d, M_d, a0, q, qd, q_post, k_np, k_nd
):
    """The task-space law of :mod:`hule_viz.control.impedance` up to the joint accelerations.

    e = [x_d - x; log(R_d R^T)], e_dot = xd_d - xd,
    a_x = xdd_d + M_d^-1 (K_d e + B_d e_dot + f_h + f_c),
    u = k_np (q_post - q) - k_nd qd,
    qdd = J^T (J J^T)^-1 (a_x - a0 - J u) + u   (a0 = Jdot qd, the frame's classical acc.)
    Returns (qdd (n,), J^T f_h (n,), a_x (6,)).
    """
    n = q.shape[0]
    lw = orientation_error(R_d, R)
    a_x = np.empty(6)
    for k in range(6):
        e = x_d[k] - x[k] if k < 3 else lw[k - 3]
        a_x[k] = xdd_d[k] + (K_d[k] * e + B_d[k] * (xd_d[k] - xd[k]) + f_h[k] + f_c[k]) / M_d[k]
    u = np.empty(n)
    for i in range(n):
        u[i] = k_np * (q_post[i] - q[i]) - k_nd * qd[i]
    b = np.empty(6)
    for r in range(6):
        b[r] = a_x[r] - a0[r]
    qdd = min_norm_correction(J, b, u)
    JTf_h = np.zeros(n)
    for i in range(n):
        for r in range(6):
            JTf_h[i] += J[r, i] * f_h[r]
    return qdd, JTf_h, a_x
