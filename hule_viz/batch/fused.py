"""Many control periods in one compiled call: the period kernel and MuJoCo's C API together.

The thread-pool engine (``mujoco.batch.Batch``) pays a Python round trip per control period
(the reference, the kernel's dispatch, the batch call and the bookkeeping around them) whatever
the batch size. Here the loop over periods runs inside numba. Per period it calls
:func:`.._period.period` (each trial's kernel, the same numbers), then ``mj_step``
``substeps`` times and ``mj_kinematics`` on the session's own ``mjModel`` / ``mjData``
through their C addresses: exactly the calls of ``Plant.advance``
(``mujoco.mj_step(m, d, nstep=substeps)``, ``mujoco.mj_kinematics``) in the same order, so a
fused trial equals a serial one to the bit (``tests/test_batch.py``). The loop returns to
Python for everything rare (an event code of the kernel, a joint-limit switch, a reference it
has no row for, a full row buffer), which :mod:`.engine` handles.

MuJoCo's C functions are called as :mod:`hule_viz.sim.mjc` calls them, on models it admits
(:func:`model_ok`: no error path in ``mj_step``); other models use the thread pool. A trial with
friction is stepped as its plant steps it (:func:`hule_viz.sim.friction.steps`: the LuGre
torques before each physics step).

The reference (joint regulator or Cartesian path, :meth:`hule_viz.session.Session.reference`)
is tabulated at the sample times the trials will reach (``time += timestep`` per substep, as
MuJoCo advances it); the loop checks each period's time against the table and returns when it
differs, so the table is an optimisation, never an approximation.

Reference counts: every array view and every array passed to a kernel costs numba an atomic
increment and decrement of its owner's count (a few hundred per trial and period, about a
quarter of the kernel pass's time). :func:`periods` therefore works on its arguments without
their owners (``_borrow``: the same data, shape and strides, a NULL meminfo, which numba's
reference counting skips); the caller holds them for the whole call. The arithmetic is
untouched, so the numbers are the same to the bit.
"""

from __future__ import annotations

import logging
from collections import OrderedDict
from typing import Any, ClassVar

import numpy as np

from hule_viz._cptr import AVAILABLE as _NUMBA
from hule_viz._cptr import as_intrinsic as _intrinsic
from hule_viz.batch import _period as pk
from hule_viz.batch._period import READY, period
from hule_viz.sim import friction
from hule_viz.sim.mjc import c_functions, model_ok

log = logging.getLogger(__name__)

__all__ = ["EVENT", "LIMIT", "NOREF", "RefTable", "c_functions", "model_ok", "periods"]

EVENT = 1
"""periods() stopped after the kernel pass: a trial's status is not READY (no physics yet)."""
LIMIT = 2
"""periods() stopped after the kernel pass: a trial's joint-limit guard switches (no physics)."""
NOREF = 3
"""periods() stopped before the kernel pass: no reference row for this period's time."""
BUDGET = 0
"""periods() ran the periods it was allowed (each with its physics)."""
PENDING = 4
"""periods() flag: first run :func:`physics` for ``ids`` (the physics of the kernel pass the
last call stopped after, once Python has handled that period)."""

if _NUMBA:  # pragma: no branch - numba is a declared dependency
    from llvmlite import ir
    from numba import carray, njit, types


if _NUMBA:
    from hule_viz._cptr import as_f64 as _f64
    from hule_viz._cptr import as_i32 as _i32
    from hule_viz.sim.mjc import STATE_TIME, call_md, call_state

    @_intrinsic
    def _borrow(typingctx, a):  # type: ignore[no-untyped-def]
        """The array ``a`` without its owner (a NULL meminfo): same data, shape and strides,
        so taking views of it and passing it on costs no atomic reference counting. Only for
        arrays the caller keeps alive for the whole call (every argument of :func:`periods`).
        Never return, box or store a borrowed array or a view of it: nothing would keep its
        data alive (:func:`periods` returns an int).
        """
        if not isinstance(a, types.Array):
            return None
        sig = a(a)

        def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
            ary = context.make_array(a)(context, builder, value=args[0])
            ary.meminfo = ir.Constant(ary.meminfo.type, None)
            ary.parent = ir.Constant(ary.parent.type, None)
            return ary._getvalue()

        return sig, codegen

    @njit(cache=True, fastmath=False, nogil=True)
    def physics(ids, fn, addr, dims, substeps, accel, qpos, qvel, ctrl, site_xpos, site_xmat,
                warn, time, x_h, ee):  # type: ignore[no-untyped-def]  # fmt: skip
        """One period of physics for trials ``ids``: ``Plant.advance`` after the ZOH.

        fn: (mj_step, mj_kinematics, mj_getState) addresses; addr[i]: trial i's model, data,
        qpos, qvel, ctrl, site_xpos, site_xmat, warning (lastinfo, number) pairs, ``time[i]``,
        userdata (0: no friction) and qfrc_applied addresses; dims: (nq, nv, nu, nsite,
        nwarning, nuserdata). Writes ``ctrl[i]`` into the data, steps (a trial with friction
        as :func:`hule_viz.sim.friction.steps` does), reads the handle position h before the
        end (``accel[i]``), computes the positions, and copies the state the kernel reads back
        into the stacked arrays.
        """
        nq, nv, nu, nsite, nwarn = dims[0], dims[1], dims[2], dims[3], dims[4]
        for j in range(ids.shape[0]):
            i = ids[j]
            a = addr[i]
            d_ctrl = carray(_f64(a[4]), (nu,))
            for k in range(nu):
                d_ctrl[k] = ctrl[i, k]
            if a[9] != 0:
                ud = carray(_f64(a[9]), (dims[5],))
                d_qv = carray(_f64(a[3]), (nv,))
                qfrc = carray(_f64(a[10]), (nv,))
                for _ in range(substeps):
                    call_state(fn[2], a[0], a[1], a[8], STATE_TIME)
                    friction.apply(ud, d_qv, qfrc, time[i])
                    call_md(fn[0], a[0], a[1])
            else:
                for _ in range(substeps):
                    call_md(fn[0], a[0], a[1])
            sx = carray(_f64(a[5]), (nsite, 3))
            if accel[i]:
                for k in range(3):
                    x_h[i, k] = sx[ee, k]
            call_md(fn[1], a[0], a[1])
            d_qpos = carray(_f64(a[2]), (nq,))
            d_qvel = carray(_f64(a[3]), (nv,))
            for k in range(nq):
                qpos[i, k] = d_qpos[k]
            for k in range(nv):
                qvel[i, k] = d_qvel[k]
            sm = carray(_f64(a[6]), (nsite, 9))
            for r in range(nsite):
                for k in range(3):
                    site_xpos[i, r, k] = sx[r, k]
                for k in range(9):
                    site_xmat[i, r, k] = sm[r, k]
            w = carray(_i32(a[7]), (nwarn, 2))
            for k in range(nwarn):
                warn[i, k] = w[k, 1]
            call_state(fn[2], a[0], a[1], a[8], STATE_TIME)  # d.time into time[i]

    @njit(cache=True, fastmath=False, nogil=True)
    def periods(  # type: ignore[no-untyped-def]
        budget, flags, ids, stepped, t_tab, p0, gidx, g_first, fn, addr, dims, substeps, accel,
        guard, limits_on, r_mode, r_x, r_R, r_xd, r_q, r_qd,
        qpos, qvel, ctrl, site_xpos, site_xmat, warn, time,
        qadr, vadr, act, lim_qadr, ee, hand, res, tau_max, lim_lo, lim_hi, pp,
        ring, q_prev, qd_f, tau_app, fs_state, fs_ring, fs_noise,
        acc, v_end, x_h, acc_noise, chain_R, chain_p, chain_ax,
        frame_R, frame_p,
        wp, ws, cp, K_d, B_d, f_d, inv_g_rb, inv_g_act, q_start, g0, place_R, place_p, axes,
        int_eV, int_ea, qdd_r, qd_r_prev, e_V, e_a, X_r_dot, cs, C_rb, C_act,
        g_mode, g_x, g_R, g_xd, g_q, g_qd, ist, code, val, s_B_out, s_a_out, tau_out,
        pend, pend_R, rows, out,
    ):  # fmt: skip
        """Up to ``budget`` periods of trials ``ids``: the kernel pass (``_period.period``),
        then :func:`physics`, each period, while nothing needs Python.

        The reference of group g at period p is row ``p - p0`` of the tables ``r_*`` if
        ``time`` of its first trial ``g_first[g]`` equals ``t_tab`` there; it is copied into
        ``g_*`` (what the kernel reads). flags: bit 0, stop after the first kernel pass (no
        physics); bit 1, the first pass uses ``g_*`` as they are (set by the caller); bit 2
        (:data:`PENDING`), first the physics of the pass the last call left pending. Returns
        the stop reason (:data:`BUDGET`, :data:`EVENT`, :data:`LIMIT`, :data:`NOREF`);
        ``out[0]`` the periods run with their physics, ``out[1]`` 1 if the last kernel pass
        is pending its physics (the caller steps it).
        """
        out[0] = 0
        out[1] = 0
        # the arguments without their owners (the caller holds them): no atomic reference
        # counts for the views and calls of the kernel pass and the physics
        ids, fn, addr, dims = _borrow(ids), _borrow(fn), _borrow(addr), _borrow(dims)
        accel, guard = _borrow(accel), _borrow(guard)
        limits_on, qpos, qvel = _borrow(limits_on), _borrow(qpos), _borrow(qvel)
        ctrl, site_xpos, site_xmat = _borrow(ctrl), _borrow(site_xpos), _borrow(site_xmat)
        warn, time, qadr, vadr = _borrow(warn), _borrow(time), _borrow(qadr), _borrow(vadr)
        act, lim_qadr, res = _borrow(act), _borrow(lim_qadr), _borrow(res)
        tau_max, lim_lo, lim_hi = _borrow(tau_max), _borrow(lim_lo), _borrow(lim_hi)
        pp, ring, q_prev, qd_f = _borrow(pp), _borrow(ring), _borrow(q_prev), _borrow(qd_f)
        tau_app, fs_state, fs_ring = _borrow(tau_app), _borrow(fs_state), _borrow(fs_ring)
        fs_noise, acc, v_end, x_h = _borrow(fs_noise), _borrow(acc), _borrow(v_end), _borrow(x_h)
        acc_noise, chain_R, chain_p = _borrow(acc_noise), _borrow(chain_R), _borrow(chain_p)
        chain_ax, frame_R, frame_p = _borrow(chain_ax), _borrow(frame_R), _borrow(frame_p)
        wp, ws, cp, K_d, B_d = _borrow(wp), _borrow(ws), _borrow(cp), _borrow(K_d), _borrow(B_d)
        f_d, inv_g_rb, inv_g_act = _borrow(f_d), _borrow(inv_g_rb), _borrow(inv_g_act)
        q_start, g0, place_R = _borrow(q_start), _borrow(g0), _borrow(place_R)
        place_p, axes, int_eV = _borrow(place_p), _borrow(axes), _borrow(int_eV)
        int_ea, qdd_r, qd_r_prev = _borrow(int_ea), _borrow(qdd_r), _borrow(qd_r_prev)
        e_V, e_a, X_r_dot, cs = _borrow(e_V), _borrow(e_a), _borrow(X_r_dot), _borrow(cs)
        C_rb, C_act, gidx, g_mode = _borrow(C_rb), _borrow(C_act), _borrow(gidx), _borrow(g_mode)
        g_x, g_R, g_xd, g_q = _borrow(g_x), _borrow(g_R), _borrow(g_xd), _borrow(g_q)
        g_qd, ist, code, val = _borrow(g_qd), _borrow(ist), _borrow(code), _borrow(val)
        s_B_out, s_a_out, tau_out = _borrow(s_B_out), _borrow(s_a_out), _borrow(tau_out)
        pend, pend_R, rows = _borrow(pend), _borrow(pend_R), _borrow(rows)
        if flags & PENDING:
            physics(ids, fn, addr, dims, substeps, accel, qpos, qvel, ctrl, site_xpos,
                    site_xmat, warn, time, x_h, ee)  # fmt: skip
        for step in range(budget):
            p = p0 + step
            if step == 0 and flags & 2:
                G = 0  # the caller's reference
            elif p >= t_tab.shape[0]:
                return NOREF
            else:
                G = g_first.shape[0]
            for g in range(G):
                i0 = g_first[g]
                if i0 < 0:
                    continue
                if time[i0] != t_tab[p, g]:
                    return NOREF
                g_mode[g] = r_mode[p, g]
                for k in range(3):
                    g_x[g, k] = r_x[p, g, k]
                    for c in range(3):
                        g_R[g, k, c] = r_R[p, g, k, c]
                for k in range(6):
                    g_xd[g, k] = r_xd[p, g, k]
                for k in range(g_q.shape[1]):
                    g_q[g, k] = r_q[p, g, k]
                    g_qd[g, k] = r_qd[p, g, k]
            period(
                ids, stepped, qpos, qvel, ctrl, site_xpos, site_xmat, warn, time,
                qadr, vadr, act, lim_qadr, ee, hand, res, tau_max, lim_lo, lim_hi, pp,
                ring, q_prev, qd_f, tau_app, fs_state, fs_ring, fs_noise,
                acc, v_end, x_h, acc_noise, chain_R, chain_p, chain_ax,
                frame_R, frame_p,
                wp, ws, cp, K_d, B_d, f_d, inv_g_rb, inv_g_act, q_start, g0, place_R,
                place_p, axes, int_eV, int_ea, qdd_r, qd_r_prev, e_V, e_a, X_r_dot, cs,
                C_rb, C_act, gidx, g_mode, g_x, g_R, g_xd, g_q, g_qd, ist, code, val,
                s_B_out, s_a_out, tau_out, pend, pend_R, rows,
            )  # fmt: skip
            ready = True
            for j in range(ids.shape[0]):
                if code[ids[j]] != READY:
                    ready = False
            stepped = True
            if not ready:
                out[1] = 1
                return EVENT
            if flags & 1:
                out[1] = 1
                return BUDGET
            for j in range(ids.shape[0]):
                i = ids[j]
                if guard[i] and ist[i, pk.I_WANTLIM] != limits_on[i]:
                    out[1] = 1
                    return LIMIT
            physics(ids, fn, addr, dims, substeps, accel, qpos, qvel, ctrl, site_xpos,
                    site_xmat, warn, time, x_h, ee)  # fmt: skip
            out[0] = step + 1
        return BUDGET


class RefTable:
    """The reference of one trial group tabulated at its future sample times (per process).

    Rows are periods from the group's start time t0; row p holds the time the trials reach
    after p periods (``substeps`` additions of the timestep each, as MuJoCo's ``time +=
    timestep``) and ``Session.reference`` there.
    """

    _CACHE: ClassVar[OrderedDict[tuple[Any, ...], RefTable]] = OrderedDict()

    def __init__(self, session: Any, n: int) -> None:
        m, substeps = session.plant.m, session.plant.cfg.substeps
        h = float(m.opt.timestep)
        t = float(session.plant.time)
        robot_n = session.robot.n
        self.t = np.empty(n)
        self.mode = np.zeros(n, dtype=np.int64)
        self.x, self.R, self.xd = np.empty((n, 3)), np.empty((n, 3, 3)), np.empty((n, 6))
        self.q, self.qd = np.empty((n, robot_n)), np.empty((n, robot_n))
        self.stacked: dict[int, tuple[np.ndarray, ...]] = {}
        """:func:`stack_tables` of this table alone, by row count (read-only)."""
        for p in range(n):
            ref = session.reference(t)
            self.t[p] = t
            self.mode[p] = 0 if ref.mode == "joint" else 1
            self.x[p], self.R[p], self.xd[p] = ref.x, ref.R, ref.xd
            self.q[p], self.qd[p] = ref.q, ref.qd
            for _ in range(substeps):
                t = t + h

    @classmethod
    def of(cls, key: tuple[Any, ...], session: Any, n: int) -> RefTable:
        """The table of reference group ``key`` with at least ``n`` rows (cached, 4 groups)."""
        hit = cls._CACHE.get(key)
        if hit is not None and hit.t.shape[0] >= n:
            cls._CACHE.move_to_end(key)
            return hit
        table = cls(session, n)
        cls._CACHE[key] = table
        while len(cls._CACHE) > 4:
            cls._CACHE.popitem(last=False)
        return table


def stack_tables(tables: list[RefTable], n: int) -> tuple[np.ndarray, ...]:
    """The groups' tables as (n, G, ...) arrays: (t, mode, x, R, xd, q, qd).

    One group (every trial of a sweep's batch branches from one snapshot): kept with its
    table, so the trials of a worker share one stacked copy (:func:`periods` only reads it).
    """
    if len(tables) == 1:
        hit = tables[0].stacked.get(n)
        if hit is None:
            hit = tables[0].stacked[n] = _stack(tables, n)
        return hit
    return _stack(tables, n)


def _stack(tables: list[RefTable], n: int) -> tuple[np.ndarray, ...]:
    return tuple(
        np.ascontiguousarray(np.stack([getattr(tb, f)[:n] for tb in tables], axis=1))
        for f in ("t", "mode", "x", "R", "xd", "q", "qd")
    )
