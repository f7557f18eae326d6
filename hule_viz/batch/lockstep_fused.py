"""The lockstep loop with the periods in compiled code (:mod:`.fused`): the engine's fused mode.

:class:`FusedLoop` is the part of :class:`hule_viz.batch.engine._Lockstep` that runs a batch
on the sessions' own ``mjData`` through :func:`.fused.periods`: Python sees the batch only
when a period needs it (a trial's event, a joint-limit switch, a full row buffer, a time the
reference table lacks) and then handles that period exactly as the thread-pool loop does
(the engine's ``_events``, ``_guard_limits``, ``_flush``); the physics of that period is
:func:`.fused.physics`. The per-period cost is then the kernel and the physics alone
(``docs/zwidth.md``, Speed).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from hule_viz.batch import _period as pk
from hule_viz.batch import fused as fz
from hule_viz.control.regressor import G0

__all__ = ["FusedLoop", "fused_reason"]


def fused_reason(sessions: list[Any], kernel_threads: int) -> str:
    """Why these sessions cannot run in the fused mode ("" if they can)."""
    if kernel_threads > 1:
        return "kernel threads asked for"
    if fz.c_functions() is None:
        return "MuJoCo's C library or numba not found"
    for s in sessions:
        why = fz.model_ok(s.plant.m)
        if why:
            return why
    d = sessions[0].plant.d
    lastinfo, number = d.warning.lastinfo, d.warning.number
    if number.ctypes.data - lastinfo.ctypes.data != 4 or lastinfo.strides != (8,):
        return "an mjWarningStat layout other than (int lastinfo, int number)"
    return ""


class FusedLoop:
    """The engine's fused mode (mixed into ``_Lockstep``; uses its attributes)."""

    # set by _Lockstep.__init__ (hule_viz.batch.engine)
    sessions: list[Any]
    N: int
    o: Any
    substeps: int
    chunk: int
    gidx: np.ndarray
    g_first: np.ndarray
    g_rep: list[Any]
    g_keys: list[tuple[Any, ...]]
    g_mode: np.ndarray
    g_x: np.ndarray
    g_R: np.ndarray
    g_xd: np.ndarray
    g_q: np.ndarray
    g_qd: np.ndarray
    code: np.ndarray
    val: np.ndarray
    s_B: np.ndarray
    s_a: np.ndarray
    tau: np.ndarray
    pend: np.ndarray
    pend_R: np.ndarray
    rows: np.ndarray
    limits_on: np.ndarray

    if TYPE_CHECKING:  # the thread-pool loop's handlers, defined by hule_viz.batch.engine

        def _flush(self, i: int) -> None: ...

        def _references(self, active: np.ndarray) -> None: ...

        def _events(self, active: np.ndarray) -> np.ndarray: ...

        def _guard_limits(self, active: np.ndarray) -> None: ...

    def _bind_fused(self) -> None:
        """Stacked copies of the MuJoCo fields the kernel reads, and every trial's addresses."""
        ss = self.sessions
        d0 = ss[0].plant.d
        self.qpos = np.array([s.plant.d.qpos for s in ss])
        self.qvel = np.array([s.plant.d.qvel for s in ss])
        self.ctrl = np.array([s.plant.d.ctrl for s in ss])
        self.site_xpos = np.array([s.plant.d.site_xpos for s in ss])
        self.site_xmat = np.array([s.plant.d.site_xmat for s in ss])
        self.time = np.array([s.plant.d.time for s in ss])
        self.warn = np.array([s.plant.d.warning.number for s in ss], dtype=np.int32)
        self.addr = np.array(
            [
                (
                    s.plant.m._address, s.plant.d._address, s.plant.d.qpos.ctypes.data,
                    s.plant.d.qvel.ctypes.data, s.plant.d.ctrl.ctypes.data,
                    s.plant.d.site_xpos.ctypes.data, s.plant.d.site_xmat.ctypes.data,
                    s.plant.d.warning.lastinfo.ctypes.data, self.time.ctypes.data + 8 * i,
                    s.plant.d.userdata.ctypes.data if s.plant._fric.size else 0,
                    s.plant.d.qfrc_applied.ctypes.data,
                )
                for i, s in enumerate(ss)
            ],
            dtype=np.int64,
        )  # fmt: skip
        funcs = fz.c_functions()
        assert funcs is not None
        self.fn = np.array([funcs["mj_step"], funcs["mj_kinematics"], funcs["mj_getState"]],
                           dtype=np.int64)  # fmt: skip
        self.dims = np.array(
            [d0.qpos.shape[0], d0.qvel.shape[0], d0.ctrl.shape[0], d0.site_xpos.shape[0],
             d0.warning.number.shape[0], d0.userdata.shape[0]], dtype=np.int64,
        )  # fmt: skip
        self.accel_i = np.array([bool(s.plant._accel) for s in ss])
        self.guard_i = np.array([bool(s.plant._limit_guard) for s in ss])
        self.fout = np.zeros(2, dtype=np.int64)

    def _tables(self) -> None:
        """The reference tables of the groups, as long as their longest trial, and the
        arguments of :func:`.fused.periods` that stay the same objects for the whole run."""
        steps = int(self.o.ist[:, pk.I_STEPS].max(initial=0)) + 1
        tabs = [
            fz.RefTable.of(key, rep, steps)
            for key, rep in zip(self.g_keys, self.g_rep, strict=True)
        ]
        self.tab = fz.stack_tables(tabs, steps)
        self.g_first = np.full(len(self.g_rep), -1, dtype=np.int64)
        o, ch, lk = self.o, self.o.chain, self
        _, mode, x, R, xd, q, qd = self.tab
        self._rest = (
            lk.gidx, lk.g_first, lk.fn, lk.addr, lk.dims,
            lk.substeps, lk.accel_i, lk.guard_i, lk.limits_on, mode, x, R, xd, q, qd,
            lk.qpos, lk.qvel, lk.ctrl, lk.site_xpos, lk.site_xmat, lk.warn, lk.time,
            o.qadr, o.vadr, o.act, o.lim_qadr, o.ee, o.hand, o.res, o.tau_max, o.lim_lo,
            o.lim_hi, o.pp, o.ring, o.q_prev, o.qd_f, o.tau_app, o.fs_state, o.fs_ring,
            o.fs_noise, o.acc, o.v_end, o.x_h, o.acc_noise, ch.place_R, ch.place_p, ch.axes,
            ch.frame_R, ch.frame_p,
            o.wp, o.ws, o.cp, o.K_d, o.B_d, o.f_d, o.inv_g_rb, o.inv_g_act, o.q_start, G0,
            o.place_R, o.place_p, o.axes, o.int_eV, o.int_ea, o.qdd_r, o.qd_r_prev, o.e_V,
            o.e_a, o.X_r_dot, o.cs, o.C_rb, o.C_act,
            lk.g_mode, lk.g_x, lk.g_R, lk.g_xd, lk.g_q, lk.g_qd, o.ist, lk.code, lk.val,
            lk.s_B, lk.s_a, lk.tau, lk.pend, lk.pend_R, lk.rows, lk.fout,
        )  # fmt: skip

    def _periods(self, active: np.ndarray, budget: int, stepped: bool, p: int, flags: int) -> int:
        # every array argument but ``active`` is fixed for the run (:meth:`_tables`): built
        # once, not looked up again per call
        return int(fz.periods(budget, flags, active, stepped, self.tab[0], p, *self._rest))

    def _fused_physics(self, ids: np.ndarray) -> None:
        fz.physics(ids, self.fn, self.addr, self.dims, self.substeps, self.accel_i, self.qpos,
                   self.qvel, self.ctrl, self.site_xpos, self.site_xmat, self.warn, self.time,
                   self.o.x_h, self.o.ee)  # fmt: skip

    def _first_of_groups(self, active: np.ndarray) -> None:
        """``g_first`` (in place: :func:`.fused.periods` holds it): each group's first trial
        among ``active``, -1 for a group without one."""
        self.g_first[:] = -1
        gs = self.gidx[active]
        live, at = np.unique(gs, return_index=True)
        self.g_first[live] = active[at]

    def _run_fused(self) -> None:
        """The loop of ``_Lockstep.run`` with the periods in :func:`.fused.periods`."""
        o = self.o
        self._tables()
        active = np.arange(self.N, dtype=np.int64)
        stepped, p = False, 0  # p: periods stepped since the start (the tables' row)
        pending = 0  # fz.PENDING: the last kernel pass's physics is due (run by the next call)
        grouped = -1  # the size of the active set g_first was computed for (it only shrinks)
        while active.size:
            rows = int(o.ist[active, pk.I_NROWS].max(initial=0))
            if rows >= self.chunk - 1:
                for i in active:
                    self._flush(int(i))
                rows = 0
            budget = self.chunk - rows
            if active.size != grouped:
                self._first_of_groups(active)
                grouped = active.size
            why = self._periods(active, budget, stepped, p, pending)
            pending = 0
            p += int(self.fout[0])
            stepped = stepped or bool(self.fout[0]) or bool(self.fout[1])
            if why == fz.NOREF:  # a time the table lacks: the reference from Python
                self._references(active)
                self._periods(active, 1, stepped, p, 3)
                stepped = True
            elif why == fz.BUDGET:
                continue
            # the kernel pass of period p is done, its physics pending
            code = self.code[active]
            if not (code == pk.READY).all():
                active = self._events(active)
            self._guard_limits(active)
            if active.size:  # its physics opens the next call (one dispatch fewer)
                pending = fz.PENDING
            p += 1

    def _kernel_redo(self, ids: np.ndarray) -> None:
        """The kernel pass again for ``ids`` (a noise block drawn), same period, no finish."""
        self._periods(ids, 1, False, 0, 3)

    def _unpack_fused(self, i: int) -> None:
        """What the fused mode keeps outside trial i's mjData: its last control."""
        self.sessions[i].plant.d.ctrl[:] = self.ctrl[i]
