"""Compiled per-sample bookkeeping of the sampled-data plant (numba), one call per stage.

At 1 kHz the plant's own work (quantize 7 encoders, delay, difference, filter, read the grip
force, saturate and check the torques, bound the speeds) is a dozen small numpy operations,
each with its interpreter overhead. These kernels do the same arithmetic in one call per stage;
``tests/test_kernels.py`` checks them against the plain numpy formulation.
"""

from __future__ import annotations

import numpy as np

from hule_viz._jit import njit

__all__ = [
    "drive_torque",
    "encoder_sample",
    "encoder_sample_into",
    "handle_acceleration",
    "hold_torque",
    "hold_torque_into",
    "limit_distance",
    "noisy_sensor_chain",
    "sensor_chain",
    "sensor_chain_into",
    "state_bounds",
]


@njit(cache=True, fastmath=False)
def encoder_sample(  # type: ignore[no-untyped-def]
    qpos, qadr, res, ring, head, q_prev, qd_f, alpha, T, site_xpos, hand_site, ee_site, K_grip
):
    """One sampling instant of the device's electronics (docs/theory.md, "Sampled-data plant").

    qpos: MuJoCo qpos; qadr (n,) the robot joints' addresses; res (n,) encoder resolution
    [rad/count] ([m/count]), 0 = ideal. ring (d, n) holds the d readings in flight (delay d,
    oldest at ``head``); q_prev (n,) the previous delivered reading and qd_f (n,) the filtered
    velocity are updated in place; alpha the first-order filter gain (1 = none); T [s].
    The grip force on the handle is K_grip (p_hand - p_ee) from site_xpos (hand_site < 0: none).

    Returns (q (n,), qd (n,), f_h (6,), new head): fresh arrays.
    """
    n = qadr.shape[0]
    q = np.empty(n)
    qd = np.empty(n)
    f_h = np.empty(6)
    head = encoder_sample_into(
        np.empty(n), q, qd, f_h, qpos, qadr, res, ring, head, q_prev, qd_f, alpha, T,
        site_xpos, hand_site, ee_site, K_grip,
    )  # fmt: skip
    return q, qd, f_h, head


@njit(cache=True, fastmath=False)
def encoder_sample_into(  # type: ignore[no-untyped-def]
    q_now, q, qd, f_h, qpos, qadr, res, ring, head, q_prev, qd_f, alpha, T, site_xpos,
    hand_site, ee_site, K_grip,
):  # fmt: skip
    """:func:`encoder_sample` into arrays handed in: q (n,), qd (n,), f_h (6,), with q_now (n,)
    a work array (the reading taken now). Returns the new head."""
    n = qadr.shape[0]
    for i in range(n):
        v = qpos[qadr[i]]
        r = res[i]
        q_now[i] = np.rint(v / r) * r if r > 0.0 else v
    d = ring.shape[0]
    if d > 0:
        for i in range(n):
            q[i] = ring[head, i]
            ring[head, i] = q_now[i]
        head = (head + 1) % d
    else:
        for i in range(n):
            q[i] = q_now[i]
    for i in range(n):
        raw = (q[i] - q_prev[i]) / T
        q_prev[i] = q[i]
        if alpha == 1.0:
            qd_f[i] = raw
        else:
            qd_f[i] += alpha * (raw - qd_f[i])
        qd[i] = qd_f[i]
    for k in range(6):
        f_h[k] = 0.0
    if hand_site >= 0:
        for k in range(3):
            f_h[k] = K_grip * (site_xpos[hand_site, k] - site_xpos[ee_site, k])
    return head


@njit(cache=True, fastmath=False)
def hold_torque(tau, tau_max, ctrl, act):  # type: ignore[no-untyped-def]
    """Saturate ``tau`` at +-tau_max and write it to ctrl[act] (the ZOH for the next period).

    Returns the applied torques (a fresh array) and whether all were finite (if not, ctrl is
    left untouched).
    """
    out = np.empty(tau.shape[0])
    return out, hold_torque_into(tau, tau_max, ctrl, act, out)


@njit(cache=True, fastmath=False)
def hold_torque_into(tau, tau_max, ctrl, act, out):  # type: ignore[no-untyped-def]
    """:func:`hold_torque` into ``out`` (n,) handed in; returns whether all were finite."""
    n = tau.shape[0]
    for i in range(n):
        t = tau[i]
        if not np.isfinite(t):
            return False
        m = tau_max[i]
        out[i] = m if t > m else (-m if t < -m else t)
    for i in range(n):
        ctrl[act[i]] = out[i]
    return True


@njit(cache=True, fastmath=False)
def state_bounds(qvel, vadr, qpos, warnings):  # type: ignore[no-untyped-def]
    """After a period: (max |qd| of the robot joints [rad/s] (inf if any velocity or position
    is not finite), total MuJoCo warning count)."""
    for i in range(qvel.shape[0]):
        if not np.isfinite(qvel[i]):
            return np.inf, 0
    for i in range(qpos.shape[0]):
        if not np.isfinite(qpos[i]):
            return np.inf, 0
    vmax = 0.0
    for i in range(vadr.shape[0]):
        a = abs(qvel[vadr[i]])
        if a > vmax:
            vmax = a
    w = 0
    for i in range(warnings.shape[0]):
        w += warnings[i]
    return vmax, w


@njit(cache=True, fastmath=False)
def limit_distance(qpos, lim_qadr, lim_lo, lim_hi):  # type: ignore[no-untyped-def]
    """Smallest distance of a limited joint to its range [rad] ([m]); inf if none."""
    dmin = np.inf
    for j in range(lim_qadr.shape[0]):
        q = qpos[lim_qadr[j]]
        dist = min(q - lim_lo[j], lim_hi[j] - q)
        if dist < dmin:
            dmin = dist
    return dmin


@njit(cache=True, fastmath=False)
def sensor_chain(x, y_f, beta, ring, head):  # type: ignore[no-untyped-def]
    """A sensor's electronics: first-order low-pass (gain ``beta``; 1 = none) of ``x`` into the
    state ``y_f`` (in place), then a delay line of ``ring.shape[0]`` samples (oldest at
    ``head``). Returns (the delivered reading, a fresh array; new head)."""
    out = np.empty(x.shape[0])
    return out, sensor_chain_into(x, y_f, beta, ring, head, out)


@njit(cache=True, fastmath=False)
def sensor_chain_into(x, y_f, beta, ring, head, out):  # type: ignore[no-untyped-def]
    """:func:`sensor_chain` into ``out`` handed in (it may be ``x`` itself: ``x`` is read
    first); returns the new head."""
    n = x.shape[0]
    for i in range(n):
        if beta == 1.0:
            y_f[i] = x[i]
        else:
            y_f[i] += beta * (x[i] - y_f[i])
    d = ring.shape[0]
    if d > 0:
        for i in range(n):
            out[i] = ring[head, i]
            ring[head, i] = y_f[i]
        head = (head + 1) % d
    else:
        for i in range(n):
            out[i] = y_f[i]
    return head


@njit(cache=True, fastmath=False)
def noisy_sensor_chain(x, y_f, beta, ring, head, noise, k, sigma):  # type: ignore[no-untyped-def]
    """:func:`sensor_chain`, then ``sigma`` times row ``k`` of the pre-drawn standard normal
    block ``noise`` (m, 3) added to the delivered force (the first three components) [N]."""
    out, head = sensor_chain(x, y_f, beta, ring, head)
    if sigma > 0.0:
        for i in range(3):
            out[i] += sigma * noise[k, i]
    return out, head


@njit(cache=True, fastmath=False)
def handle_acceleration(site_xpos, site, x_h, v_end, acc, h, T):  # type: ignore[no-untyped-def]
    """The handle accelerometer's true reading (docs/device.md), in place: the handle's speed
    over the last physics step v = (x(t) - x(t - h)) / h [m/s] from the site position now and
    ``x_h`` (at t - h), and the mean acceleration over the period (v - v_end) / T [m/s^2] into
    ``acc`` (which may be ``x_h`` itself); ``v_end`` becomes v."""
    for i in range(3):
        v = (site_xpos[site, i] - x_h[i]) / h
        acc[i] = (v - v_end[i]) / T
        v_end[i] = v


@njit(cache=True, fastmath=False)
def drive_torque(  # type: ignore[no-untyped-def]
    tau, tau_max, ctrl, act, comp_c, comp_b, v_eps, qpos, qadr, res, q_prev, T
):
    """Drive firmware: ``tau`` plus the nominal friction compensation
    comp_c tanh(v / v_eps) + comp_b v from the drive's own (undelayed) encoder velocity v
    (backward difference of the quantized reading, q_prev updated in place), then saturated at
    +-tau_max and written to ctrl[act]. Returns (applied torques, all finite)."""
    n = tau.shape[0]
    out = np.empty(n)
    for i in range(n):
        if not np.isfinite(tau[i]):
            return out, False
    for i in range(n):
        v = qpos[qadr[i]]
        r = res[i]
        q = np.rint(v / r) * r if r > 0.0 else v
        qd = (q - q_prev[i]) / T
        q_prev[i] = q
        t = tau[i] + comp_c[i] * np.tanh(qd / v_eps) + comp_b[i] * qd
        m = tau_max[i]
        out[i] = m if t > m else (-m if t < -m else t)
    for i in range(n):
        ctrl[act[i]] = out[i]
    return out, True
