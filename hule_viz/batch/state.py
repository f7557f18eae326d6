"""The state of N sessions as stacked arrays for the period kernel, and back.

:func:`pack` reads every quantity one control period depends on from the sessions' plant, wall
and controller objects into arrays whose first axis is the trial (the layouts of
:mod:`hule_viz.batch._period`); :func:`unpack` writes trial i's arrays back into its objects,
so that after a batched run each session is in the state a serial ``Session.run`` leaves (its
MuJoCo data holds the final state with the positions computed; the other derived MuJoCo fields
are recomputed by the next ``mj_step`` anyway).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from hule_viz.batch import _period as pk
from hule_viz.control.kinematics import Chain, chain_of
from hule_viz.sim.plant import _NOISE_BLOCK as NOISE_BLOCK

__all__ = [
    "Packed", "load_physics", "pack", "reference_key", "set_factor", "steps_to_end",
    "structure_key", "unpack",
]  # fmt: skip

_ESTIMATOR = {"filtered": pk.EST_FILTERED, "accelerometer": pk.EST_ACCELEROMETER}
_ELEMENT = {"none": pk.EL_NONE, "damping": pk.EL_DAMPING, "mass": pk.EL_MASS, "tdpa": pk.EL_TDPA}


@dataclass(slots=True)
class Packed:
    """Stacked per-trial arrays (first axis: trial) and the shared model constants."""

    qadr: np.ndarray
    vadr: np.ndarray
    act: np.ndarray
    lim_qadr: np.ndarray
    ee: int
    hand: int
    chain: Chain
    q_start: np.ndarray
    place_R: np.ndarray
    place_p: np.ndarray
    axes: np.ndarray
    res: np.ndarray
    tau_max: np.ndarray
    lim_lo: np.ndarray
    lim_hi: np.ndarray
    pp: np.ndarray
    ring: np.ndarray
    q_prev: np.ndarray
    qd_f: np.ndarray
    tau_app: np.ndarray
    fs_state: np.ndarray
    fs_ring: np.ndarray
    fs_noise: np.ndarray
    acc: np.ndarray
    v_end: np.ndarray
    x_h: np.ndarray
    acc_noise: np.ndarray
    wp: np.ndarray
    ws: np.ndarray
    cp: np.ndarray
    K_d: np.ndarray
    B_d: np.ndarray
    f_d: np.ndarray
    inv_g_rb: np.ndarray
    inv_g_act: np.ndarray
    int_eV: np.ndarray
    int_ea: np.ndarray
    qdd_r: np.ndarray
    qd_r_prev: np.ndarray
    e_V: np.ndarray
    e_a: np.ndarray
    X_r_dot: np.ndarray
    cs: np.ndarray
    C_rb: np.ndarray
    C_act: np.ndarray
    ist: np.ndarray


def structure_key(session: Any) -> tuple[Any, ...]:
    """Sessions with equal keys share the model constants and can be stepped together."""
    p, r = session.plant, session.robot
    m = p.m
    return (
        id(r), p.cfg.T, p.cfg.substeps, p.cfg.delay, p.cfg.fs_delay, m.nq, m.nv, m.nu, m.nsite,
        m.nuserdata,
        m.opt.timestep, p._qadr.tobytes(), p._vadr.tobytes(), p._act.tobytes(),
        p._lim_qadr.tobytes(), p._ee_site, p._hand_site,
    )  # fmt: skip


def reference_key(session: Any) -> tuple[Any, ...]:
    """Sessions with equal keys have the same reference at every sample of a lockstep run."""
    path, reg = session.path, session.regulator
    return (
        float(session.plant.time), session.cfg.t_reg, session.cfg.scenario, path.t_f,
        path.t_start, path.positions.tobytes(), path.rotations.tobytes(), reg.q0.tobytes(),
        reg.q1.tobytes(), reg.duration, session.x_start.tobytes(), session.R_start.tobytes(),
        session.q_start.tobytes(), session.plant.m.opt.timestep,
    )  # fmt: skip


def steps_to_end(session: Any) -> int:
    """The number of periods ``Session.run()`` takes from now to the scenario's end."""
    t_stop = session.t_end - 1e-9
    return max(0, round((t_stop - session.plant.time) / session.cfg.plant.T + 0.5))


def pack(sessions: list[Any]) -> Packed:
    """Stack the sessions' state (all of one :func:`structure_key`)."""
    s0 = sessions[0]
    p0, c0 = s0.plant, s0.controller
    N, n = len(sessions), s0.robot.n
    nlim = p0._lim_qadr.shape[0]
    block = NOISE_BLOCK if any(s.plant.cfg.fs_noise > 0.0 for s in sessions) else 0
    a_block = NOISE_BLOCK if any(s.wall.estimator == "accelerometer" for s in sessions) else 0

    def z(*shape: int) -> np.ndarray:
        return np.zeros((N, *shape))

    out = Packed(
        qadr=p0._qadr, vadr=p0._vadr, act=p0._act, lim_qadr=p0._lim_qadr, ee=int(p0._ee_site),
        hand=int(p0._hand_site), chain=chain_of(s0.kin.model, s0.robot.ee_frame),
        q_start=np.ascontiguousarray(s0.robot.q_start, dtype=float), place_R=c0._place_R,
        place_p=c0._place_p, axes=c0._axes, res=z(n), tau_max=z(n), lim_lo=z(nlim),
        lim_hi=z(nlim), pp=z(pk.NPP), ring=z(p0.cfg.delay, n), q_prev=z(n), qd_f=z(n),
        tau_app=z(n), fs_state=z(6), fs_ring=z(p0.cfg.fs_delay, 6), fs_noise=z(block, 3),
        acc=z(3), v_end=z(3), x_h=z(3), acc_noise=z(a_block), wp=z(pk.NWP), ws=z(pk.NWS),
        cp=z(pk.NCP), K_d=z(6), B_d=z(6), f_d=z(6), inv_g_rb=z(n), inv_g_act=z(n),
        int_eV=z(n, 6), int_ea=z(n), qdd_r=z(n), qd_r_prev=z(n), e_V=z(n, 6), e_a=z(n),
        X_r_dot=z(6), cs=z(pk.NCS), C_rb=z(n, 4, 4), C_act=z(n, 4, 4),
        ist=np.zeros((N, pk.NIS), dtype=np.int64),
    )  # fmt: skip
    for i, s in enumerate(sessions):
        _pack_one(out, i, s)
    return out


def _pack_one(o: Packed, i: int, s: Any) -> None:
    p, w, c = s.plant, s.wall, s.controller
    cfg = p.cfg
    o.res[i], o.tau_max[i] = p._res, p._tau_max
    o.lim_lo[i], o.lim_hi[i] = p._lim_lo, p._lim_hi
    o.pp[i, pk.P_ALPHA], o.pp[i, pk.P_T], o.pp[i, pk.P_KGRIP] = p._alpha, cfg.T, p._K_grip
    o.pp[i, pk.P_VMAX], o.pp[i, pk.P_BAND] = cfg.v_max, p.limit_band
    o.pp[i, pk.P_GUARD], o.pp[i, pk.P_FSBETA], o.pp[i, pk.P_FSON] = (
        p._limit_guard,
        p._fs_beta,
        p._fs_on,
    )
    o.pp[i, pk.P_FSNOISE] = cfg.fs_noise
    o.pp[i, pk.P_ACCEL], o.pp[i, pk.P_H] = float(p._accel), p.m.opt.timestep
    o.acc[i], o.v_end[i] = p._acc, p._v_end
    k_block = len(p._fs_noise) if o.fs_noise.shape[1] else 0
    if k_block:
        o.fs_noise[i] = p._fs_noise
    o.ring[i], o.q_prev[i], o.qd_f[i], o.tau_app[i] = p._ring, p._q_prev, p._qd_f, p.tau_applied
    o.fs_state[i], o.fs_ring[i] = p._fs_state, p._fs_ring
    ec = w.cfg
    o.wp[i] = (
        w.z_e, w.n[0], w.n[1], w.n[2], float(w.enabled), ec.k_e, ec.b_e, ec.m_d,
        _ELEMENT[ec.element], w._beta, ec.tdpa_alpha_max, w.tdpa_v_min,
        _ESTIMATOR[w.estimator], w.plant.accel_noise, w.plant.accel_bias,
    )  # fmt: skip
    o.ws[i] = (
        w._delta_prev, w._v_prev, w._a_f, w._f_held, w._delta_true, w.E_c, w.E_meas, w.E_min,
        w.E_spring_peak, w.delta_max, w.f_max, w._po, w._alpha, s._last_f_c,
        float(s._in_contact),
    )  # fmt: skip
    o.cp[i] = (
        c.K_D, c.K_I, c.k_d, c.k_I, c._beta, c.lambda_joint, c.k_null,
        float(c.rb._frozen), float(c.act._frozen),
    )  # fmt: skip
    o.K_d[i], o.B_d[i], o.f_d[i] = c.K_d, c.B_d, s._f_d
    o.inv_g_rb[i], o.inv_g_act[i] = c.rb._inv_gamma, c.act._inv_gamma
    o.int_eV[i], o.int_ea[i], o.qdd_r[i] = c.int_eV, c.int_ea, c.qdd_r
    if c.qd_r_prev is not None:
        o.qd_r_prev[i] = c.qd_r_prev
    o.e_V[i], o.e_a[i], o.X_r_dot[i] = c.e_V, c.e_a, c.X_r_dot
    o.cs[i] = (c.p_T7, float(c.qd_r_prev is not None))
    o.C_rb[i], o.C_act[i] = c.rb.factor, c.act.factor
    o.ist[i] = (
        p._head, p._warn0, steps_to_end(s), 0, p._fs_head, int(p._limits_on), p._fs_k, k_block,
        0, 0,
    )  # fmt: skip


def load_physics(batch: Any, i: int, session: Any) -> None:
    """Trial i's MuJoCo state (and warning counters) into row i of a ``mujoco.batch.Batch``."""
    p = session.plant
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    mujoco.mj_getState(p.m, p.d, batch.state[i], spec)
    batch.warning[i, :, 0] = p.d.warning.lastinfo
    batch.warning[i, :, 1] = p.d.warning.number


def unpack(o: Packed, i: int, session: Any, batch: Any) -> None:
    """Write trial i's arrays (and its batch row) back into ``session``'s objects (batch None:
    the fused mode, which stepped the session's own mjData)."""
    p, w, c = session.plant, session.wall, session.controller
    if batch is not None:
        mujoco.mj_setState(p.m, p.d, batch.state[i], mujoco.mjtState.mjSTATE_INTEGRATION)
        p.d.warning.lastinfo[:] = batch.warning[i, :, 0]
        p.d.warning.number[:] = batch.warning[i, :, 1]
        mujoco.mj_kinematics(p.m, p.d)
    p._ring[:] = o.ring[i]
    p._q_prev[:] = o.q_prev[i]
    p._qd_f[:] = o.qd_f[i]
    p.tau_applied = o.tau_app[i].copy()
    p._fs_state[:] = o.fs_state[i]
    p._fs_ring[:] = o.fs_ring[i]
    p._head, p._warn0 = int(o.ist[i, pk.I_HEAD]), int(o.ist[i, pk.I_WARN0])
    p._fs_head = int(o.ist[i, pk.I_FSHEAD])
    if o.ist[i, pk.I_FSLEN]:
        p._fs_noise = o.fs_noise[i].copy()
    p._fs_k = int(o.ist[i, pk.I_FSK])
    p._acc, p._v_end = o.acc[i].copy(), o.v_end[i].copy()
    ws = [float(v) for v in o.ws[i]]
    (w._delta_prev, w._v_prev, w._a_f, w._f_held, w._delta_true, w.E_c, w.E_meas, w.E_min,
     w.E_spring_peak, w.delta_max, w.f_max, w._po, w._alpha) = ws[: pk.S_LASTF]  # fmt: skip
    session._last_f_c = ws[pk.S_LASTF]
    session._in_contact = bool(ws[pk.S_INC])
    c.int_eV, c.int_ea, c.qdd_r = o.int_eV[i].copy(), o.int_ea[i].copy(), o.qdd_r[i].copy()
    c.qd_r_prev = o.qd_r_prev[i].copy() if o.cs[i, pk.CS_PREV] else None
    c.e_V, c.e_a, c.X_r_dot = o.e_V[i].copy(), o.e_a[i].copy(), o.X_r_dot[i].copy()
    c.p_T7 = float(o.cs[i, pk.CS_PT7])
    set_factor(c.rb, o.C_rb[i])
    set_factor(c.act, o.C_act[i])


def set_factor(nal: Any, C: np.ndarray) -> None:
    """Give a NaturalAdaptation the factor C (n, 4, 4) (its caches invalidated)."""
    nal.set_factor(C)
