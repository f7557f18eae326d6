"""Lockstep batch of sessions: one compiled call for many control periods, or one per period.

:func:`run_sessions` does for N sessions what ``session.run()`` does for one (step each to its
scenario's end or until it diverges), with the same numbers, in one of two modes:

* ``fused`` (the default where it applies, :mod:`hule_viz.batch.fused`): one compiled call
  runs period after period for every active trial, :func:`hule_viz.batch._period._trial`
  (the end of the period just simulated and the next one up to the physics) and then MuJoCo's
  ``mj_step`` x ``substeps`` and ``mj_kinematics`` on the session's own model and data through
  the C API, returning to Python only for a period that needs it (:mod:`.lockstep_fused`);
* ``threads``: per control period one call of :func:`hule_viz.batch._period.period` computes
  every active trial up to the physics, then ``mujoco.batch.Batch`` steps every active trial
  ``substeps`` times and computes its positions (``mjSTAGE_POS``: what the plant's
  ``mj_kinematics`` gives) on its threads, outside the interpreter lock, each trial on its own
  model (the session's, whose joint-limit flag the guard switches).

Trials that finish or diverge drop out of the batch. Rare events are finished in Python exactly
as the serial path does: a NAL step outside the Taylor range goes through
:meth:`NaturalAdaptation.step`, divergences get the serial path's messages.

Afterwards every session holds the state and the trace rows a serial run leaves, so
``session.summary()`` and everything built on it judge a batched trial as a serial one.
Sessions the batch does not support (:func:`hule_viz.batch.support.unsupported_reason`) run
serially, in the same call.

Where the batch differs from the serial path (none of it reaches the trajectory, the trace or
a verdict): the controller's telemetry ``p_T7`` (task mode) and ``X_r_dot`` (joint mode) are
computed from J qd with a plain loop where the serial path calls BLAS, so their last bits may
differ; in the threads mode a MuJoCo error inside a trial ends that trial as diverged ("MuJoCo
error: ...") where the serial path raises (the fused mode runs only models without an error
path, :func:`hule_viz.batch.fused.model_ok`); after the run each session's MjData holds the
final state with its positions computed.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from hule_viz.batch import _period as pk
from hule_viz.batch.lockstep_fused import FusedLoop, fused_reason
from hule_viz.batch.state import (
    Packed,
    load_physics,
    pack,
    reference_key,
    set_factor,
    structure_key,
    unpack,
)
from hule_viz.batch.support import unsupported_reason
from hule_viz.control._kernels import nal_taylor_step
from hule_viz.control._kernels_linalg import SINGULAR_REASON
from hule_viz.control.nal import TAYLOR_THETA
from hule_viz.control.regressor import G0
from hule_viz.sim.plant import Divergence

__all__ = ["BatchOutcome", "measured_after", "run_sessions"]

log = logging.getLogger(__name__)



@dataclass(slots=True)
class BatchOutcome:
    """How one session of :func:`run_sessions` was run."""

    batched: bool
    """Stepped by the lockstep batch (False: serially, see ``fallback``)."""
    fallback: str
    """Why the session ran serially ("" if batched)."""
    wall_time_s: float
    """Wall time of the batch it ran in, divided by the batch size [s] (serial: its own)."""
    cpu_s: float
    """Process CPU time of its batch divided by the batch size [s] (serial: its own)."""
    mode: str = ""
    """The batch's mode, "fused" or "threads" ("" if run serially)."""


def run_sessions(
    sessions: Sequence[Any],
    *,
    threads: int | None = None,
    kernel_threads: int = 1,
    chunk: int = 512,
    mode: str = "auto",
) -> list[BatchOutcome]:
    """Run every session to its scenario's end (``session.run()``), batched where supported.

    Args:
        sessions: sessions to run (typically branched from one pre-contact snapshot, each with
            its own k_e, element and value). Sessions of different models or sample periods
            are run as separate batches.
        threads: MuJoCo threads (default: the CPU count).
        kernel_threads: numba threads of the period kernel (1: the calling thread only; more
            runs the trials of a period in parallel, between MuJoCo's steps).
        chunk: trace rows buffered per trial before they are appended to its trace.
        mode: "fused" (the periods in compiled code, :mod:`hule_viz.batch.fused`), "threads"
            (``mujoco.batch.Batch`` on ``threads`` threads, a Python round trip per period)
            or "auto": fused where :func:`.lockstep_fused.fused_reason` allows it (the same
            numbers either way).

    Returns:
        One :class:`BatchOutcome` per session, in order. The sessions themselves carry the
        results (trace, wall energy, ``diverged``/``reason``, ``safety_cut``), as after
        ``run()`` with ``stop_on_cut`` (which this sets on every session). A
        ValueError or ArithmeticError from a controller outside ``Session.step``'s own
        handling ends that session as diverged, reason "controller error: ...", as the
        Z-width trial records it.
    """
    out: list[BatchOutcome | None] = [None] * len(sessions)
    groups: dict[tuple[Any, ...], list[int]] = {}
    for s in sessions:  # trials: each ends at its safety cut (:func:`safety_after`)
        s.stop_on_cut = True
    for i, s in enumerate(sessions):
        why = unsupported_reason(s)
        if not why:
            try:
                groups.setdefault(structure_key(s), []).append(i)
                continue
            except (AttributeError, ValueError) as exc:  # e.g. a chain the batch cannot map
                why = str(exc)
        out[i] = _serial_outcome(s, why)
    if mode not in ("auto", "fused", "threads"):
        raise ValueError(f"mode must be auto, fused or threads; got {mode!r}")
    for idx in groups.values():
        t0, c0 = time.perf_counter(), time.process_time()
        members = [sessions[i] for i in idx]
        why_not = fused_reason(members, kernel_threads) if mode != "threads" else "asked"
        if mode == "fused" and why_not:
            raise ValueError(f"the fused mode cannot run these sessions: {why_not}")
        if why_not and members[0].plant._fric.size:  # the thread pool steps substeps in C
            why = f"friction between the physics steps runs in the fused mode only ({why_not})"
            for i in idx:
                out[i] = _serial_outcome(sessions[i], why)
            continue
        try:
            start = [len(m.trace) for m in members]
            lk = _Lockstep(members, threads or os.cpu_count() or 1, chunk, not why_not)
            lk.run(kernel_threads)
            for m, n0 in zip(members, start, strict=True):
                safety_after(m, n0)
                measured_after(m, n0)
        except ValueError as exc:  # the kinematic chain is not one the batch can map
            for i in idx:
                out[i] = _serial_outcome(sessions[i], str(exc))
            continue
        wall, cpu = (time.perf_counter() - t0) / len(idx), (time.process_time() - c0) / len(idx)
        for i in idx:
            sessions[i].wall_time += wall
            out[i] = BatchOutcome(True, "", wall, cpu, "threads" if why_not else "fused")
    return [o for o in out if o is not None]


def safety_after(session: Any, n0: int) -> None:
    """The safety layer on the rows a batched trial appended from row ``n0`` on, with the
    state the session's own steps left (:mod:`hule_viz.sim.safety`): at a cut the trial ends
    there, as a serial trial with ``stop_on_cut`` does (its later rows and a later divergence
    are dropped)."""
    if session.safety_cut is not None:
        return
    rows = session.trace.table()[n0:]
    hit = session.safety.check(rows, *session._cols)
    if hit is None:
        return
    k, why = hit
    session.trace.truncate(n0 + k + 1)
    session.diverged, session.reason = False, ""
    session.cut(float(rows[k, 0]), why)


def measured_after(session: Any, n0: int) -> None:
    """The extremes ``Session.step`` keeps (the lowest measured energy ``E_meas_min`` [J], the
    deepest measured penetration in contact ``delta_meas_peak`` [m]) over rows n0 on."""
    tr = session.trace
    if len(tr) > n0:
        rows = tr.table()[n0:]
        session.E_meas_min = min(session.E_meas_min, float(rows[:, tr.channels["E_meas"]].min()))
        if session.wall.enabled:  # in contact: the measured penetration > 0
            peak = float(rows[:, tr.channels["delta"]].max())
            session.delta_meas_peak = max(session.delta_meas_peak, peak)


def _serial_outcome(session: Any, why: str) -> BatchOutcome:
    """``session.run()`` because of ``why``, timed; a controller error recorded as the Z-width
    trial records it."""
    log.info("a session runs serially: %s", why)
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        session.run()
    except (ValueError, ArithmeticError) as exc:
        session.diverged, session.reason = True, f"controller error: {exc}"
    return BatchOutcome(False, why, time.perf_counter() - t0, time.process_time() - c0)


class _Lockstep(FusedLoop):
    """N compatible sessions stepped together; see the module docstring."""

    def __init__(self, sessions: list[Any], threads: int, chunk: int, fused: bool) -> None:
        self.sessions = sessions
        self.N = N = len(sessions)
        self.o: Packed = pack(sessions)
        p0 = sessions[0].plant
        self.substeps = p0.cfg.substeps
        self.T = p0.cfg.T
        self.fused = fused
        self.b: Any = None
        if fused:  # the sessions' own MjData, stepped by hule_viz.batch.fused
            self._bind_fused()
        else:
            from mujoco.batch import Batch  # MuJoCo >= 4.1

            # persistent: one MjData per trial, and each step continues from the position
            # stage computed at the end of the last one (the plant's mj_kinematics)
            b = Batch(p0.m, N, nthread=max(1, min(threads, N)), persistent=True)
            b.set_models([s.plant.m for s in sessions])
            self.b = b
            # bind the outputs before the first call (a field bound later is zero until then)
            self.qpos, self.qvel, self.ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
            self.site_xpos, self.site_xmat = b.bind("site_xpos"), b.bind("site_xmat")
            self.time = b.bind("time")
            self.warn = b.warning[:, :, 1]
            for i, s in enumerate(sessions):
                load_physics(b, i, s)
            b.forward(stage=int(mujoco.mjtStage.mjSTAGE_POS))
        # trials sharing a reference (one snapshot, one path) get it computed once per period
        keys: dict[tuple[Any, ...], int] = {}
        self.gidx = np.array([keys.setdefault(reference_key(s), len(keys)) for s in sessions])
        self.g_rep = [sessions[int(np.flatnonzero(self.gidx == g)[0])] for g in range(len(keys))]
        self.g_keys = list(keys)
        G, n = len(keys), sessions[0].robot.n
        self.g_mode = np.zeros(G, dtype=np.int64)
        self.g_x, self.g_R, self.g_xd = np.zeros((G, 3)), np.zeros((G, 3, 3)), np.zeros((G, 6))
        self.g_q, self.g_qd = np.zeros((G, n)), np.zeros((G, n))
        self.code = np.zeros(N, dtype=np.int64)
        self.val = np.zeros(N)
        self.s_B, self.s_a, self.tau = np.zeros((N, n, 10)), np.zeros((N, n, 10)), np.zeros((N, n))
        self.pend = np.zeros((N, pk.ROW + 1))
        self.pend_R = np.zeros((N, 3, 3))
        self.chunk = chunk
        self.rows = np.zeros((N, chunk, pk.ROW))
        self.reasons: dict[int, str] = {}
        self.kernel: Any = pk.period
        self.guard = np.array([bool(s.plant._limit_guard) for s in sessions])
        self.any_guard = bool(self.guard.any())
        self.accel = np.array([bool(s.plant._accel) for s in sessions])
        self.any_accel = bool(self.accel.any())
        self.acc_rng_state: dict[int, Any] = {}
        self.limits_on = np.array([int(s.plant._limits_on) for s in sessions], dtype=np.int64)

    # ------------------------------------------------------------------ loop
    def run(self, kernel_threads: int = 1) -> None:
        if self.fused:
            self._run_fused()
            return
        o = self.o
        self.kernel = pk.period
        if kernel_threads > 1:
            import numba

            numba.set_num_threads(min(kernel_threads, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]
            self.kernel = pk.period_parallel
        active = np.arange(self.N, dtype=np.int64)
        stepped = False
        while active.size:
            self._references(active)
            self._call(active, stepped)
            code = self.code[active]
            if not (code == pk.READY).all():  # rare events: noise blocks, NAL, trials ending
                active = self._events(active)
            if o.ist[active, pk.I_NROWS].max(initial=0) >= self.chunk:
                for i in active:
                    self._flush(int(i))
            self._guard_limits(active)
            if active.size:
                failed = self._physics(active)
                if failed.size:
                    for i in failed:
                        self._end(int(i), -1)
                    active = np.setdiff1d(active, failed)
            stepped = True

    def _events(self, active: np.ndarray) -> np.ndarray:
        """Handle the trials whose status is not READY; returns the trials still active."""
        codes = self.code[active].tolist()
        if pk.NOISE in codes or pk.ACC_NOISE in codes:
            redo = active[(self.code[active] == pk.NOISE) | (self.code[active] == pk.ACC_NOISE)]
            while redo.size:  # a noise block used up: the next, drawn as the serial path does
                for i in redo:
                    self._draw(int(i), int(self.code[i]))
                self._call(redo, False)
                redo = redo[(self.code[redo] == pk.NOISE) | (self.code[redo] == pk.ACC_NOISE)]
            codes = self.code[active].tolist()
        ids = active.tolist()
        for i, c in zip(ids, codes, strict=True):
            if c == pk.NAL_RB:
                self._finish_nal(i, rb=True)
        for i, c in zip(ids, codes, strict=True):
            if c == pk.NAL_ACT:
                self._finish_nal(i, rb=False)
        codes = self.code[active].tolist()
        if all(c == pk.READY for c in codes):
            return active
        for i, c in zip(ids, codes, strict=True):
            if c != pk.READY:
                self._end(i, c)
        return active[self.code[active] == pk.READY]

    def _call(self, ids: np.ndarray, stepped: bool) -> None:
        if self.fused:  # a noise block drawn: the same period's kernel pass again
            assert not stepped
            self._kernel_redo(ids)
            return
        o, ch = self.o, self.o.chain
        self.kernel(
            ids, stepped, self.qpos, self.qvel, self.ctrl, self.site_xpos, self.site_xmat,
            self.warn, self.time, o.qadr, o.vadr, o.act, o.lim_qadr, o.ee, o.hand, o.res,
            o.tau_max, o.lim_lo, o.lim_hi, o.pp, o.ring, o.q_prev, o.qd_f, o.tau_app,
            o.fs_state, o.fs_ring, o.fs_noise,
            o.acc, o.v_end, o.x_h, o.acc_noise, ch.place_R, ch.place_p, ch.axes, ch.frame_R,
            ch.frame_p,
            o.wp, o.ws, o.cp, o.K_d, o.B_d, o.f_d, o.inv_g_rb, o.inv_g_act, o.q_start, G0,
            o.place_R, o.place_p, o.axes, o.int_eV, o.int_ea, o.qdd_r, o.qd_r_prev, o.e_V,
            o.e_a, o.X_r_dot, o.cs, o.C_rb, o.C_act, self.gidx, self.g_mode, self.g_x,
            self.g_R, self.g_xd, self.g_q, self.g_qd, o.ist, self.code, self.val, self.s_B,
            self.s_a, self.tau, self.pend, self.pend_R, self.rows,
        )  # fmt: skip

    def _references(self, active: np.ndarray) -> None:
        """Each group's reference at its trials' sample time (Session.reference)."""
        if len(self.g_rep) == 1:  # one snapshot, one path: the common case
            first = {0: int(active[0])}
        else:
            gs = self.gidx[active]
            live, at = np.unique(gs, return_index=True)
            first = {int(g): int(active[k]) for g, k in zip(live, at, strict=True)}
        for g, i in first.items():
            ref = self.g_rep[g].reference(float(self.time[i]))
            self.g_mode[g] = 0 if ref.mode == "joint" else 1
            self.g_x[g], self.g_R[g], self.g_xd[g] = ref.x, ref.R, ref.xd
            self.g_q[g], self.g_qd[g] = ref.q, ref.qd

    def _guard_limits(self, active: np.ndarray) -> None:
        """Switch the joint-limit constraints of the trials whose guard asks for it."""
        if not self.any_guard:
            return
        o = self.o
        flip = active[(o.ist[active, pk.I_WANTLIM] != self.limits_on[active]) & self.guard[active]]
        for i in flip:
            want = bool(o.ist[i, pk.I_WANTLIM])
            self.sessions[int(i)].plant._set_limits(want)
            self.limits_on[i] = want
        self._stale(flip)

    def _stale(self, ids: np.ndarray) -> None:
        """The models of trials ``ids`` changed where the position stage reads them (limits,
        friction levels): recompute that stage before their next step."""
        if ids.size and self.b is not None:  # (the fused mode's mj_step starts afresh)
            self.b.forward(ids=ids, stage=int(mujoco.mjtStage.mjSTAGE_POS))

    def _physics(self, active: np.ndarray) -> np.ndarray:
        """Step the active trials one period; returns the ids MuJoCo raised an error in (they
        kept their state; the serial path would have raised). Trials with the accelerometer
        stop one substep short to read the handle position h before the period's end (the
        persistent batch continues from there at no extra cost)."""
        if not self.any_accel:
            return self._step(active, self.substeps)
        acc = self.accel[active]
        failed = [self._step(active[~acc], self.substeps)]
        ids = active[acc]
        if ids.size:
            if self.substeps > 1:
                bad = self._step(ids, self.substeps - 1)
                failed.append(bad)
                ids = np.setdiff1d(ids, bad)
            self.o.x_h[ids] = self.site_xpos[ids, self.o.ee]
            failed.append(self._step(ids, 1))
        return np.concatenate(failed)

    def _step(self, ids: np.ndarray, nstep: int) -> np.ndarray:
        from mujoco.batch import SimulationError

        if not ids.size:
            return ids
        try:
            self.b.step(ids=ids, nstep=nstep, stage=int(mujoco.mjtStage.mjSTAGE_POS))
        except SimulationError as exc:
            for i in exc.ids:
                self.reasons[int(i)] = f"MuJoCo error: {self.b.error(int(i))}"
            return np.asarray(exc.ids, dtype=np.int64)
        return np.zeros(0, dtype=np.int64)

    def _draw(self, i: int, code: int) -> None:
        """The next noise block of trial i's force sensor (NOISE) or accelerometer."""
        o = self.o
        if code == pk.NOISE:
            p = self.sessions[i].plant
            o.fs_noise[i] = p._fs_rng.standard_normal((o.fs_noise.shape[1], 3))
            o.ist[i, pk.I_FSK], o.ist[i, pk.I_FSLEN] = 0, o.fs_noise.shape[1]
        else:
            rng = self.sessions[i].wall._acc_rng
            self.acc_rng_state[i] = rng.bit_generator.state  # rewound at the end (_end)
            o.acc_noise[i] = rng.standard_normal(o.acc_noise.shape[1])
            o.ist[i, pk.I_AK], o.ist[i, pk.I_ALEN] = 0, o.acc_noise.shape[1]

    # ------------------------------------------------------------------ Python tails
    def _finish_nal(self, i: int, *, rb: bool) -> None:
        """NaturalAdaptation.step's exact branch, then the ZOH, for trial i."""
        o, ctl = self.o, self.sessions[i].controller
        try:
            if rb:
                set_factor(ctl.rb, o.C_rb[i])
                ctl.rb.step(self.s_B[i].copy(), ctl.T)
                o.C_rb[i] = ctl.rb.factor
            if not (rb and self._act_taylor(i, ctl.T)):
                set_factor(ctl.act, o.C_act[i])
                ctl.act.step(self.s_a[i].copy(), ctl.T)
                o.C_act[i] = ctl.act.factor
        except (Divergence, np.linalg.LinAlgError, FloatingPointError) as exc:
            self.code[i] = -1
            self.reasons[i] = str(exc)
            return
        except (ValueError, ArithmeticError) as exc:
            self.code[i] = -2
            self.reasons[i] = f"controller error: {exc}"
            return
        self.code[i] = pk.hold(
            i, self.tau[i], self.qpos, self.ctrl, o.act, o.tau_max, o.tau_app, o.lim_qadr,
            o.lim_lo, o.lim_hi, o.pp, o.ist, self.pend,
        )  # fmt: skip

    def _act_taylor(self, i: int, T: float) -> bool:
        """The actuators' step of trial i (the links' one just done) by the Taylor kernel
        ``NaturalAdaptation.step`` tries first, on the packed factor; False if it does not
        apply (the caller then runs ``step`` itself: the exact branch, the same numbers)."""
        o = self.o
        if o.cp[i, pk.C_FROZEN_ACT] != 0.0:
            return True  # frozen: step() leaves the factor as it is
        C_new, ok = nal_taylor_step(o.C_act[i], self.s_a[i], 0.5 * T * o.inv_g_act[i],
                                    TAYLOR_THETA)  # fmt: skip
        if ok:
            o.C_act[i] = C_new
        return bool(ok)

    def _reason(self, i: int, code: int) -> str:
        t = float(self.time[i])
        if code == pk.SPEED:
            v_max = self.sessions[i].plant.cfg.v_max
            return (
                f"joint speed {self.val[i]:.1f} rad/s exceeds the bound {v_max:g} rad/s"
                f" at t = {t:.4f} s"
            )
        if code == pk.NONFINITE:
            return f"non-finite state at t = {t:.4f} s"
        if code == pk.WARNING:
            number = self.warn[i]
            names = [mujoco.mjtWarning(k).name for k in range(len(number)) if number[k] > 0]
            return f"MuJoCo warning {', '.join(names)} at t = {t:.4f} s"
        if code == pk.ENERGY:
            return f"non-finite wall energy at t = {self.pend[i, 0]:.4f} s"
        if code == pk.SINGULAR:
            return SINGULAR_REASON
        if code == pk.TORQUE:
            return "controller produced a non-finite torque"
        return self.reasons.get(i, f"batch status {code}")

    def _flush(self, i: int) -> None:
        o = self.o
        k = int(o.ist[i, pk.I_NROWS])
        self.sessions[i].trace.extend(self.rows[i, :k])  # as k commits would
        o.ist[i, pk.I_NROWS] = 0

    def _end(self, i: int, code: int) -> None:
        """Trial i leaves the batch: its rows, its state, and its verdict's inputs."""
        s = self.sessions[i]
        self._flush(i)
        unpack(self.o, i, s, self.b)
        if self.fused:
            self._unpack_fused(i)
        if i in self.acc_rng_state:  # the accelerometer's generator as after the draws used
            rng = s.wall._acc_rng
            rng.bit_generator.state = self.acc_rng_state[i]
            rng.standard_normal(int(self.o.ist[i, pk.I_AK]))
        if len(s.trace):
            s._x_d = s.trace["x_d"][-1].copy()
        if code == -2:
            s.diverged, s.reason = True, self.reasons[i]
        elif code != pk.DONE:
            s.diverge(self._reason(i, code))
