"""The VDC law of one control period in one compiled call: what every compiled path runs.

:func:`vdc_law_into` is the period of :meth:`hule_viz.control.vdc.VdcController.compute` from
the measurement to the torques and the adaptation step: the required velocity (eq. 18, 23-24,
or the joint regulator of Fig. 3b), its filtered derivative, the torques of eq. 14 with the
local laws of eq. 11-16, the integrators, and one step of the natural adaptation law (Lemma 1)
of the links and of the actuators. The serial session (through the controller) and the lockstep
batch (:mod:`hule_viz.batch._period`) call this one function; the numpy path of the controller
(``use_kernels=False``) is its readable reference (``tests/test_vdc.py``,
``tests/test_batch.py``).

What needs Python is reported by the returned status: a singular J J^T (the caller raises the
serial path's LinAlgError), a NAL step outside the Taylor range of the links (:data:`NAL_RB`:
neither estimate stepped) or of the actuators (:data:`NAL_ACT`: the links' stepped); the caller
then finishes the period with :meth:`hule_viz.control.nal.NaturalAdaptation.step`.
"""

from __future__ import annotations

import numpy as np

from hule_viz._jit import njit
from hule_viz.control._kernels import vdc_task_velocity_into, vdc_torques_into
from hule_viz.control._kernels_linalg import (
    NMAX,
    izz_from_factor_into,
    local1,
    nal_taylor_into,
    phi_from_factor_into,
)
from hule_viz.control.nal import TAYLOR_THETA

__all__ = ["NAL_ACT", "NAL_RB", "OK", "SINGULAR", "vdc_law_into"]

OK = 0
"""The period is computed: tau holds the torques, both estimates stepped."""
SINGULAR = 1
"""J J^T is singular (a kinematic singularity): nothing of the period is computed."""
NAL_RB = 2
"""The links' NAL step left the Taylor range: tau, s_B and s_a are computed, no estimate
stepped."""
NAL_ACT = 3
"""The actuators' NAL step left the Taylor range: tau and s_a are computed, the links'
estimate stepped."""

_N10, _N16 = 10 * NMAX, 16 * NMAX


@njit(cache=True, fastmath=False)
def vdc_law_into(  # type: ignore[no-untyped-def]
    joint, sn, cn, q, qd, J, x, R, xd, f_h, f_c,
    r_q, r_qd, r_x, r_R, r_xd, f_d,
    lam, k_null, q_start, K_d, B_d,
    beta, T, K_D, K_I, k_d, k_I, g0, place_R, place_p, axes,
    inv_g_rb, inv_g_act, frozen_rb, frozen_act,
    qd_r_prev, cs, qdd_r, int_eV, int_ea, e_V, e_a, X_r_dot, C_rb, C_act,
    kin, tau, s_B, s_a,
):  # fmt: skip
    """One period of the VDC law (eq. 14-24, Lemma 1); returns :data:`OK` or a status.

    Measurement: sin q, cos q, q, qd (n,) [rad, rad/s], the Jacobian J (6, n), the pose x (3,)
    [m], R (3, 3) and twist xd = J qd (6,), the handle's wrench f_h and the wall's f_c (6,)
    [N, N m]. Reference: ``joint`` (the regulator: r_q, r_qd; else the task: r_x, r_R, r_xd
    and the desired wrench f_d (6,)). Gains: lam [1/s], k_null [1/s] (0: eq. 18 exactly),
    q_start (n,), K_d, B_d (6,), beta (the qdd_r filter's coefficient), T [s], K_D, K_I, k_d,
    k_I, g0 (gravity), the chain (place_R, place_p, axes), the NAL's 1/gamma (n,) and frozen
    flags. State, updated in place: qd_r_prev (n,), cs = (p_T7 [W], qd_r_prev set: 1.0), qdd_r,
    int_eV (n, 6), int_ea, e_V (n, 6), e_a (n,), X_r_dot (6,), the factors C_rb, C_act
    (n, 4, 4). Out: tau (n,) [N m], the adaptation signals s_B, s_a (n, 10), and the step's
    kinematics into ``kin`` unless it has no rows (:data:`hule_viz.control._kernels.KIN_COLS`).
    """
    n = q.shape[0]
    small = n <= NMAX
    qd_r = (local1(NMAX) if small else np.empty(n))[:n]
    fd = local1(6)
    # ---- required velocity (eq. 18, 23-24, or the joint regulator)
    if joint:
        for k in range(n):
            qd_r[k] = r_qd[k] + lam * (r_q[k] - q[k])
        for r in range(6):
            acc = 0.0
            for k in range(n):
                acc += J[r, k] * qd_r[k]
            X_r_dot[r] = acc
            fd[r] = 0.0
    else:
        u = (local1(NMAX) if small else np.empty(n))[:n]
        for k in range(n):
            u[k] = 0.0
        if k_null != 0.0:
            for k in range(n):
                u[k] = k_null * (q_start[k] - q[k])
        for r in range(6):
            fd[r] = f_d[r]
        X = local1(6)
        try:
            p_T7 = vdc_task_velocity_into(
                J, x, R, xd, r_x, r_R, r_xd, f_h, f_c, fd, K_d, B_d, u, qd_r, X
            )
        except Exception:  # solve_spd6: J J^T singular
            return SINGULAR
        for r in range(6):
            X_r_dot[r] = X[r]
        cs[0] = p_T7
    if cs[1] == 0.0:
        qd_r_prev[:] = qd_r
        cs[1] = 1.0
    # ---- torques (eq. 14) and the integrators
    phi = (local1(_N10) if small else np.empty(10 * n))[: 10 * n].reshape((n, 10))
    phi_from_factor_into(C_rb, phi)
    I_m_hat = (local1(NMAX) if small else np.empty(n))[:n]
    izz_from_factor_into(C_act, I_m_hat)
    for k in range(n):
        for r in range(10):
            s_B[k, r] = 0.0
            s_a[k, r] = 0.0
    vdc_torques_into(
        sn, cn, qd, qd_r, qd_r_prev, qdd_r, beta, T, phi, I_m_hat, int_eV, int_ea, K_D, K_I,
        k_d, k_I, fd, x, g0, place_R, place_p, axes, kin, tau, e_V, e_a, s_B, s_a,
    )  # fmt: skip
    qd_r_prev[:] = qd_r
    # ---- adaptation (Lemma 1), NaturalAdaptation.step's kernel branch
    if not frozen_rb and not _nal_step(C_rb, s_B, inv_g_rb, T):
        return NAL_RB
    if not frozen_act and not _nal_step(C_act, s_a, inv_g_act, T):
        return NAL_ACT
    return OK


@njit(cache=True, fastmath=False)
def _nal_step(C, s, inv_g, T):  # type: ignore[no-untyped-def]
    """One step of Lemma 1 on the factors C (n, 4, 4) in place, signal s (n, 10), 1/gamma
    (n,), period T [s]; False (C unchanged) where a step leaves the Taylor range."""
    n = C.shape[0]
    small = n <= NMAX
    C_new = (local1(_N16) if small else np.empty(16 * n))[: 16 * n].reshape((n, 4, 4))
    kg = (local1(NMAX) if small else np.empty(n))[:n]
    for k in range(n):
        kg[k] = (0.5 * T) * inv_g[k]
    if not nal_taylor_into(C, s, kg, TAYLOR_THETA, C_new):
        return False
    C[:] = C_new
    return True

