"""One control period of N lockstep trials in one compiled call (numba).

For each active trial the kernel first finishes the period the physics has just stepped (what
:meth:`hule_viz.session.Session.step` does after ``mj_step``: the speed, state and warning
checks of ``Plant._check``, eq. 27's energy with the TRUE penetration, the trace row), then runs
the next period up to the physics (encoder sampling, kinematics, the wall of eq. 28-32, the VDC
law of eq. 14-24 with the NAL of Lemma 1, the ZOH and the joint-limit guard). The VDC law is
the controller's own compiled period (:func:`hule_viz.control._kernels_law.vdc_law_into`, which
the serial controller calls too); the sensors and the kinematics are the plant's and the
session's kernels (:mod:`hule_viz.sim._kernels`, :mod:`hule_viz.control._kernels_chain`; their
``*_into`` twins, with the work arrays on the stack, sin q and cos q computed once for both
kinematics); what the serial path does in Python around them (the wall and its energy, the
trace row) is written here operation for operation, so the results are the same to the bit
(``tests/test_batch.py``).

What needs Python (a NAL step past the Taylor range, a divergence message) is reported by a
status code per trial; :mod:`hule_viz.batch.engine` finishes it.
"""

from __future__ import annotations

import numpy as np

from hule_viz._jit import njit

try:
    from numba import prange
except ImportError:  # pragma: no cover - numba is a declared dependency
    prange = range  # type: ignore[misc,assignment]
from hule_viz.control._kernels import KIN_COLS
from hule_viz.control._kernels_chain import frame_kinematics_into
from hule_viz.control._kernels_law import NAL_ACT as LAW_NAL_ACT
from hule_viz.control._kernels_law import NAL_RB as LAW_NAL_RB
from hule_viz.control._kernels_law import SINGULAR as LAW_SINGULAR
from hule_viz.control._kernels_law import vdc_law_into
from hule_viz.control._kernels_linalg import (
    NMAX,
    local1,
    local2,
    orientation_error_into,
    sincos_into,
)
from hule_viz.sim._kernels import (
    encoder_sample_into,
    hold_torque_into,
    limit_distance,
    sensor_chain_into,
    state_bounds,
)
from hule_viz.trace import Trace, session_layout

__all__ = ["BATCH_DOF", "ROW", "TRACE_COLUMNS", "period", "period_parallel"]

# status codes (one per trial and call)
READY = 0
"""The period is computed up to the physics: step it."""
DONE = 1
"""The trial has run its periods."""
SPEED = 2
NONFINITE = 3
WARNING = 4
ENERGY = 5
SINGULAR = 6
TORQUE = 7
NAL_RB = 8
"""The links' NAL step left the Taylor range: finish the period in Python."""
NAL_ACT = 9
"""The actuators' NAL step left the Taylor range: finish the period in Python."""
NOISE = 10
"""The force sensor's noise block is used up: draw the next (Python), then call again."""
ACC_NOISE = 11
"""The accelerometer's noise block is used up: draw the next (Python), then call again."""

# plant parameters pp[i, :]
P_ALPHA, P_T, P_KGRIP, P_VMAX, P_BAND, P_GUARD, P_FSBETA, P_FSON, P_FSNOISE, P_ACCEL, P_H = range(
    11
)
NPP = 11
# wall parameters wp[i, :]
(W_ZE, W_N0, W_N1, W_N2, W_ON, W_KE, W_BE, W_MD, W_EL, W_BETA, W_AMAX, W_VMIN, W_EST, W_ANOISE,
 W_ABIAS) = range(15)  # fmt: skip
NWP = 15
# wall state ws[i, :]
(S_DPREV, S_VPREV, S_AF, S_FHELD, S_DTRUE, S_EC, S_EHAT, S_EMIN, S_ESPR, S_DMAX, S_FMAX, S_PO,
 S_ALPHA, S_LASTF, S_INC) = range(15)  # fmt: skip
NWS = 15
# controller parameters cp[i, :]
C_KD, C_KI, C_kd, C_kI, C_BETA, C_LAMBDA, C_KNULL, C_FROZEN_RB, C_FROZEN_ACT = range(9)
NCP = 9
# controller scalar state cs[i, :]
CS_PT7, CS_PREV = range(2)  # the layout of vdc_law_into's cs
NCS = 2
# integer state ist[i, :]
I_HEAD, I_WARN0, I_STEPS, I_NROWS, I_FSHEAD, I_WANTLIM, I_FSK, I_FSLEN, I_AK, I_ALEN = range(10)
NIS = 10
# elements, acceleration estimators
EL_NONE, EL_DAMPING, EL_MASS, EL_TDPA = range(4)
EST_FILTERED, EST_ACCELEROMETER = range(2)

_N6, _N10, _N16 = 6 * NMAX, 10 * NMAX, 16 * NMAX  # stack work arrays of (6 | 10 | 16, n)

BATCH_DOF = 7
"""The joints of the device the compiled batch is built for (the trace row's width is a
constant of its machine code); :func:`hule_viz.batch.support.unsupported_reason` refuses
others."""

_ROW_TRACE = Trace(session_layout(BATCH_DOF), capacity=1)
TRACE_COLUMNS: tuple[str, ...] = tuple(_ROW_TRACE.columns)
"""The session trace's own columns, the ones a batched trial's rows hold."""
ROW = _ROW_TRACE.width
"""Trace row width of a :data:`BATCH_DOF` session (:func:`hule_viz.trace.session_layout`);
pend[:, ROW] is in_contact. The kernel never writes ``cut`` (0): a batched trial's safety cut
is found on its rows afterwards (:func:`hule_viz.batch.engine.run_sessions`), and the trial
ends there."""
_AT = {name: sl.start for name, sl in _ROW_TRACE.channels.items()}
C_T, C_PHASE, C_FC, C_EC, C_EMEAS = _AT["t"], _AT["phase"], _AT["f_c"], _AT["E_c"], _AT["E_meas"]
C_DELTA, C_DTRUE, C_V, C_A, C_FDAMP = (
    _AT["delta"], _AT["delta_true"], _AT["v"], _AT["a"], _AT["f_damp"]
)  # fmt: skip
C_X, C_XD, C_EO, C_FH, C_TAU, C_Q = (
    _AT["x"], _AT["x_d"], _AT["e_o"], _AT["f_h"], _AT["tau"], _AT["q"]
)  # fmt: skip
"""Where each channel starts in a trace row (its name in :func:`~hule_viz.trace.session_layout`)."""


@njit(cache=True, fastmath=False)
def _penetration(w, x):  # type: ignore[no-untyped-def]
    """z_e - n.x [m] (the normal is axis-aligned, so every product and sum is exact)."""
    return w[W_ZE] - ((w[W_N0] * x[0] + w[W_N1] * x[1]) + w[W_N2] * x[2])


@njit(cache=True, fastmath=False)
def _wall_update(w, s, x, T, a_acc):  # type: ignore[no-untyped-def]
    """VirtualWall.update: (f_c, delta, v, a, f_damp, inside). The acceleration is the filtered
    double difference, or ``a_acc`` (the accelerometer's reading) for that estimator."""
    delta = _penetration(w, x)
    v = (delta - s[S_DPREV]) / T
    if w[W_EST] == EST_FILTERED:
        a_raw = (v - s[S_VPREV]) / T
        s[S_AF] += w[W_BETA] * (a_raw - s[S_AF])
        a = s[S_AF]
    else:
        a = a_acc
    s[S_DPREV] = delta
    s[S_VPREV] = v
    inside = w[W_ON] != 0.0 and delta > 0.0
    el = int(w[W_EL])
    f_s = 0.0
    f_damp = 0.0
    if inside:
        f_s = w[W_KE] * delta
        if el == EL_DAMPING:
            f_damp = w[W_BE] * v
        elif el == EL_MASS:
            f_damp = w[W_MD] * a if a * v >= 0.0 else 0.0
        elif el == EL_TDPA:
            s[S_PO] += s[S_FHELD] * v * T
            E = s[S_PO] + T * f_s * v
            alpha = 0.0
            if E < 0.0 and abs(v) > w[W_VMIN]:
                alpha = -E / (T * v * v)
                if w[W_AMAX] < alpha:  # Python's min(alpha, alpha_max)
                    alpha = w[W_AMAX]
            s[S_ALPHA] = alpha
            f_damp = alpha * v
    elif el == EL_TDPA:
        if s[S_PO] > 0.0:  # Python's min(po, 0.0)
            s[S_PO] = 0.0
        s[S_ALPHA] = 0.0
    f_c = 0.0
    if inside:
        f = f_s + f_damp
        f_c = f if f > 0.0 else 0.0  # Python's max(0.0, f)
    s[S_EHAT] += s[S_FHELD] * v * T
    s[S_FHELD] = f_c
    if f_c > s[S_FMAX]:  # Python's max(f_max, f_c)
        s[S_FMAX] = f_c
    if delta > s[S_DMAX]:
        s[S_DMAX] = delta
    return f_c, delta, v, a, f_damp, inside


@njit(cache=True, fastmath=False)
def _finish(i, qvel, qpos, site_xpos, site_xmat, warn, vadr, ee, pp, wp, ws, ist, val,
            pend, pend_R, rows, acc, v_end, x_h):  # type: ignore[no-untyped-def]  # fmt: skip
    """After the physics: the accelerometer's mean acceleration over the period (from the
    positions h before its end, ``x_h``), Plant._check, VirtualWall.integrate_energy, the row."""
    if pp[i, P_ACCEL] != 0.0:
        for k in range(3):
            ve = (site_xpos[i, ee, k] - x_h[i, k]) / pp[i, P_H]
            acc[i, k] = (ve - v_end[i, k]) / pp[i, P_T]
            v_end[i, k] = ve
    vmax, nwarn = state_bounds(qvel[i], vadr, qpos[i], warn[i])
    if not vmax <= pp[i, P_VMAX]:
        val[i] = vmax
        return NONFINITE if vmax == np.inf else SPEED
    if nwarn > ist[i, I_WARN0]:
        ist[i, I_WARN0] = nwarn
        return WARNING
    w = wp[i]
    s = ws[i]
    xt = site_xpos[i, ee]
    d_next = _penetration(w, xt)
    s[S_EC] += s[S_FHELD] * (d_next - s[S_DTRUE])
    s[S_DTRUE] = d_next
    E_c = s[S_EC]
    if E_c < s[S_EMIN]:
        s[S_EMIN] = E_c
    if d_next > 0.0 and w[W_ON] != 0.0:
        e_spring = 0.5 * w[W_KE] * d_next * d_next
        if e_spring > s[S_ESPR]:
            s[S_ESPR] = e_spring
    if not np.isfinite(E_c):
        return ENERGY
    row = pend[i]
    s[S_LASTF] = row[C_FC]
    s[S_INC] = row[ROW]
    row[C_EC] = E_c
    row[C_DTRUE] = d_next
    for k in range(3):
        row[C_X + k] = xt[k]
    e_o = local1(3)
    orientation_error_into(pend_R[i], site_xmat[i, ee].reshape((3, 3)), e_o)
    for k in range(3):
        row[C_EO + k] = e_o[k]
    r = ist[i, I_NROWS]
    for k in range(ROW):
        rows[i, r, k] = row[k]
    ist[i, I_NROWS] = r + 1
    return READY


@njit(cache=True, fastmath=False)
def _trial(  # type: ignore[no-untyped-def]
    i, stepped, qpos, qvel, ctrl, site_xpos, site_xmat, warn, time,
    qadr, vadr, act, lim_qadr, ee, hand, res, tau_max, lim_lo, lim_hi, pp,
    ring, q_prev, qd_f, tau_app, fs_state, fs_ring, fs_noise,
    acc, v_end, x_h, acc_noise, chain_R, chain_p, chain_ax,
    frame_R, frame_p,
    wp, ws, cp, K_d, B_d, f_d, inv_g_rb, inv_g_act, q_start, g0, place_R, place_p, axes,
    int_eV, int_ea, qdd_r, qd_r_prev, e_V, e_a, X_r_dot, cs, C_rb, C_act,
    gidx, g_mode, g_x, g_R, g_xd, g_q, g_qd, ist, val, s_B_out, s_a_out, tau_out,
    pend, pend_R, rows,
):  # fmt: skip
    """One trial's share of :func:`period`; returns its status code."""
    n = qadr.shape[0]
    if stepped:
        c = _finish(i, qvel, qpos, site_xpos, site_xmat, warn, vadr, ee, pp, wp, ws, ist,
                    val, pend, pend_R, rows, acc, v_end, x_h)  # fmt: skip
        if c != READY:
            return c
    if ist[i, I_STEPS] <= 0:
        return DONE
    if pp[i, P_FSNOISE] > 0.0 and ist[i, I_FSK] >= ist[i, I_FSLEN]:
        return NOISE
    w = wp[i]
    if w[W_EST] != EST_FILTERED and w[W_ANOISE] > 0.0 and ist[i, I_AK] >= ist[i, I_ALEN]:
        return ACC_NOISE
    ist[i, I_STEPS] -= 1
    T = pp[i, P_T]
    # ---- sample (Plant.sample)
    small = n <= NMAX
    q = (local1(NMAX) if small else np.empty(n))[:n]
    qd = (local1(NMAX) if small else np.empty(n))[:n]
    f_h = local1(6)
    ist[i, I_HEAD] = encoder_sample_into(
        (local1(NMAX) if small else np.empty(n))[:n], q, qd, f_h, qpos[i], qadr, res[i],
        ring[i], ist[i, I_HEAD], q_prev[i], qd_f[i], pp[i, P_ALPHA], T, site_xpos[i], hand,
        ee, pp[i, P_KGRIP],
    )  # fmt: skip
    if pp[i, P_FSON] != 0.0:
        ist[i, I_FSHEAD] = sensor_chain_into(
            f_h, fs_state[i], pp[i, P_FSBETA], fs_ring[i], ist[i, I_FSHEAD], f_h
        )
        if pp[i, P_FSNOISE] > 0.0:  # Plant._force_sensor: out[:3] += fs_noise * block[k]
            k = ist[i, I_FSK]
            for r in range(3):
                f_h[r] += pp[i, P_FSNOISE] * fs_noise[i, k, r]
            ist[i, I_FSK] = k + 1
    # ---- kinematics, wall (the work arrays on the stack: see _kernels_linalg.local1)
    sn = (local1(NMAX) if small else np.empty(n))[:n]
    cn = (local1(NMAX) if small else np.empty(n))[:n]
    sincos_into(q, sn, cn)  # shared by both kinematics
    x = local1(3)
    R = local2(3, 3)
    J = (local1(_N6) if small else np.empty(6 * n))[: 6 * n].reshape((6, n))
    frame_kinematics_into(sn, cn, qd, chain_R, chain_p, chain_ax, frame_R, frame_p, x, R, J)
    a_acc = 0.0
    if w[W_EST] != EST_FILTERED:  # VirtualWall._accelerometer: -n.a + noise + bias
        a_acc = -((w[W_N0] * acc[i, 0] + w[W_N1] * acc[i, 1]) + w[W_N2] * acc[i, 2])
        if w[W_ANOISE] > 0.0:
            k = ist[i, I_AK]
            a_acc += w[W_ANOISE] * acc_noise[i, k]
            ist[i, I_AK] = k + 1
        a_acc = a_acc + w[W_ABIAS]
    f_c, delta, v, a, f_damp, inside = _wall_update(w, ws[i], x, T, a_acc)
    fc6 = local1(6)
    fc6[0], fc6[1], fc6[2] = w[W_N0] * f_c, w[W_N1] * f_c, w[W_N2] * f_c
    fc6[3], fc6[4], fc6[5] = 0.0 * f_c, 0.0 * f_c, 0.0 * f_c
    xd = local1(6)
    for r in range(6):
        xd[r] = 0.0
        for k in range(n):
            xd[r] += J[r, k] * qd[k]
    # ---- the pending trace row (completed after the physics)
    g = gidx[i]
    row = pend[i]
    row[C_T], row[C_PHASE], row[C_FC] = time[i], 0.0 if g_mode[g] == 0 else 1.0, f_c
    row[C_EMEAS], row[C_DELTA], row[C_V], row[C_A], row[C_FDAMP] = (
        ws[i, S_EHAT], delta, v, a, f_damp
    )  # fmt: skip
    for k in range(3):
        row[C_XD + k] = g_x[g, k]
        row[C_FH + k] = f_h[k]
    for k in range(n):
        row[C_Q + k] = q[k]
    row[ROW] = 1.0 if inside else 0.0
    pend_R[i] = g_R[g]
    # ---- the VDC law (eq. 14-24) and the adaptation (Lemma 1): the controller's own kernel
    c = cp[i]
    tau = (local1(NMAX) if small else np.empty(n))[:n]
    s_B = (local1(_N10) if small else np.empty(10 * n))[: 10 * n].reshape((n, 10))
    s_a = (local1(_N10) if small else np.empty(10 * n))[: 10 * n].reshape((n, 10))
    law = vdc_law_into(
        g_mode[g] == 0, sn, cn, q, qd, J, x, R, xd, f_h, fc6,
        g_q[g], g_qd[g], g_x[g], g_R[g], g_xd[g], f_d[i],
        c[C_LAMBDA], c[C_KNULL], q_start, K_d[i], B_d[i],
        c[C_BETA], T, c[C_KD], c[C_KI], c[C_kd], c[C_kI], g0, place_R, place_p, axes,
        inv_g_rb[i], inv_g_act[i], c[C_FROZEN_RB] != 0.0, c[C_FROZEN_ACT] != 0.0,
        qd_r_prev[i], cs[i], qdd_r[i], int_eV[i], int_ea[i], e_V[i], e_a[i], X_r_dot[i],
        C_rb[i], C_act[i], local2(0, KIN_COLS), tau, s_B, s_a,
    )  # fmt: skip
    if law == LAW_SINGULAR:
        return SINGULAR
    if law == LAW_NAL_RB:
        s_B_out[i] = s_B
        s_a_out[i] = s_a
        tau_out[i] = tau
        return NAL_RB
    if law == LAW_NAL_ACT:
        s_a_out[i] = s_a
        tau_out[i] = tau
        return NAL_ACT
    # ---- ZOH (Plant.advance) and the joint-limit guard
    return hold(i, tau, qpos, ctrl, act, tau_max, tau_app, lim_qadr, lim_lo, lim_hi,
                   pp, ist, pend)  # fmt: skip


@njit(cache=True, fastmath=False)
def period(  # type: ignore[no-untyped-def]
    ids, stepped, qpos, qvel, ctrl, site_xpos, site_xmat, warn, time,
    qadr, vadr, act, lim_qadr, ee, hand, res, tau_max, lim_lo, lim_hi, pp,
    ring, q_prev, qd_f, tau_app, fs_state, fs_ring, fs_noise,
    acc, v_end, x_h, acc_noise, chain_R, chain_p, chain_ax,
    frame_R, frame_p,
    wp, ws, cp, K_d, B_d, f_d, inv_g_rb, inv_g_act, q_start, g0, place_R, place_p, axes,
    int_eV, int_ea, qdd_r, qd_r_prev, e_V, e_a, X_r_dot, cs, C_rb, C_act,
    gidx, g_mode, g_x, g_R, g_xd, g_q, g_qd, ist, code, val, s_B_out, s_a_out, tau_out,
    pend, pend_R, rows,
):  # fmt: skip
    """Finish the stepped period (if ``stepped``) and compute the next one for trials ``ids``.

    Every array's first axis is the trial (batch rows for the MuJoCo fields); ``g_*`` hold the
    reference of each trial group (index ``gidx``) at this sample. Sets ``code[i]`` for each
    trial (see the module's constants) and returns nothing.
    """
    for j in range(ids.shape[0]):
        i = ids[j]
        code[i] = _trial(
            i, stepped, qpos, qvel, ctrl, site_xpos, site_xmat, warn, time,
            qadr, vadr, act, lim_qadr, ee, hand, res, tau_max, lim_lo, lim_hi, pp,
            ring, q_prev, qd_f, tau_app, fs_state, fs_ring, fs_noise,
            acc, v_end, x_h, acc_noise, chain_R, chain_p, chain_ax,
            frame_R, frame_p,
            wp, ws, cp, K_d, B_d, f_d, inv_g_rb, inv_g_act, q_start, g0, place_R, place_p, axes,
            int_eV, int_ea, qdd_r, qd_r_prev, e_V, e_a, X_r_dot, cs, C_rb, C_act,
            gidx, g_mode, g_x, g_R, g_xd, g_q, g_qd, ist, val, s_B_out, s_a_out, tau_out,
            pend, pend_R, rows,
        )  # fmt: skip


@njit(cache=True, fastmath=False, parallel=True)
def period_parallel(  # type: ignore[no-untyped-def]
    ids, stepped, qpos, qvel, ctrl, site_xpos, site_xmat, warn, time,
    qadr, vadr, act, lim_qadr, ee, hand, res, tau_max, lim_lo, lim_hi, pp,
    ring, q_prev, qd_f, tau_app, fs_state, fs_ring, fs_noise,
    acc, v_end, x_h, acc_noise, chain_R, chain_p, chain_ax,
    frame_R, frame_p,
    wp, ws, cp, K_d, B_d, f_d, inv_g_rb, inv_g_act, q_start, g0, place_R, place_p, axes,
    int_eV, int_ea, qdd_r, qd_r_prev, e_V, e_a, X_r_dot, cs, C_rb, C_act,
    gidx, g_mode, g_x, g_R, g_xd, g_q, g_qd, ist, code, val, s_B_out, s_a_out, tau_out,
    pend, pend_R, rows,
):  # fmt: skip
    """:func:`period` with the trials on numba's threads (``numba.set_num_threads``): they
    are independent, each writing its own rows only."""
    for j in prange(ids.shape[0]):
        i = ids[j]
        code[i] = _trial(
            i, stepped, qpos, qvel, ctrl, site_xpos, site_xmat, warn, time,
            qadr, vadr, act, lim_qadr, ee, hand, res, tau_max, lim_lo, lim_hi, pp,
            ring, q_prev, qd_f, tau_app, fs_state, fs_ring, fs_noise,
            acc, v_end, x_h, acc_noise, chain_R, chain_p, chain_ax,
            frame_R, frame_p,
            wp, ws, cp, K_d, B_d, f_d, inv_g_rb, inv_g_act, q_start, g0, place_R, place_p, axes,
            int_eV, int_ea, qdd_r, qd_r_prev, e_V, e_a, X_r_dot, cs, C_rb, C_act,
            gidx, g_mode, g_x, g_R, g_xd, g_q, g_qd, ist, val, s_B_out, s_a_out, tau_out,
            pend, pend_R, rows,
        )  # fmt: skip


@njit(cache=True, fastmath=False)
def hold(i, tau, qpos, ctrl, act, tau_max, tau_app, lim_qadr, lim_lo, lim_hi, pp, ist,
         pend):  # type: ignore[no-untyped-def]  # fmt: skip
    """Plant.advance up to the physics for trial i: ZOH (saturated), the limit decision."""
    n = tau.shape[0]
    applied = (local1(NMAX) if n <= NMAX else np.empty(n))[:n]
    if not hold_torque_into(tau, tau_max[i], ctrl[i], act, applied):
        return TORQUE
    for k in range(n):
        tau_app[i, k] = applied[k]
        pend[i, C_TAU + k] = applied[k]
    if pp[i, P_GUARD] != 0.0:
        dmin = limit_distance(qpos[i], lim_qadr, lim_lo[i], lim_hi[i])
        ist[i, I_WANTLIM] = 0 if dmin > pp[i, P_BAND] else 1
    return READY
