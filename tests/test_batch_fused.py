"""The lockstep batch's fused mode (hule_viz.batch.fused): its own paths, against the serial run.

The fused mode runs many periods in one compiled call and leaves it only when a period needs
Python; these tests force the rare exits (a reference time the table lacks, a joint-limit
switch) and check the traces still equal the serial path's to the bit, and that models whose
``mj_step`` could raise are refused.
"""

from __future__ import annotations

import copy
from collections import OrderedDict

import mujoco
import numpy as np
import pytest

from hule_viz.analysis.zwidth import ZwidthSettings
from hule_viz.analysis.zwidth.trial import apply_element, precontact_session, share_robot
from hule_viz.batch import fused, run_sessions
from hule_viz.batch.engine import _Lockstep
from hule_viz.config import SessionConfig
from hule_viz.session import Session

SETTINGS = ZwidthSettings(t_f=2.0).resolved()


def _branches(n: int, duration: float) -> list[Session]:
    base, _ = precontact_session(SETTINGS)
    out = []
    for j in range(n):
        s = copy.deepcopy(base, share_robot(base))
        apply_element(s, ("mass", "damping")[j % 2], (0.28, 10.0)[j % 2], 2000.0 + 1500.0 * j)
        s.t_end = s.plant.time + duration
        out.append(s)
    return out


def _same(a: Session, b: Session) -> None:
    assert np.array_equal(a.trace.table(), b.trace.table(), equal_nan=True)
    assert (a.diverged, a.reason, a.wall.E_c, a.wall.E_min) == (
        b.diverged, b.reason, b.wall.E_c, b.wall.E_min,
    )  # fmt: skip
    assert np.array_equal(a.plant.d.qpos, b.plant.d.qpos)
    assert np.array_equal(a.plant.d.site_xpos, b.plant.d.site_xpos)
    assert a.plant.time == b.plant.time


def test_a_reference_time_the_table_lacks_falls_back_to_python(monkeypatch) -> None:
    serial = _branches(2, 0.4)
    for s in serial:
        s.run()
    make = fused.RefTable.__init__
    calls = []

    def shifted(self, session, n):  # type: ignore[no-untyped-def]
        make(self, session, n)
        self.t[150:] += 1e-9  # times no trial reaches: every later period misses its row

    def spy(self, active):  # type: ignore[no-untyped-def]
        calls.append(len(active))
        return real(self, active)

    real = _Lockstep._references
    monkeypatch.setattr(fused.RefTable, "__init__", shifted)
    monkeypatch.setattr(fused.RefTable, "_CACHE", OrderedDict())
    monkeypatch.setattr(_Lockstep, "_references", spy)
    batched = _branches(2, 0.4)
    outcomes = run_sessions(batched, mode="fused")
    assert all(o.batched for o in outcomes)
    assert len(calls) == 401 - 150  # the Python reference from the first missing row on
    for a, b in zip(serial, batched, strict=True):
        _same(a, b)


def test_joint_limit_switches_leave_the_compiled_loop() -> None:
    """A limit band the arm crosses back and forth: each switch is a period done in Python."""

    def sessions() -> list[Session]:
        cfg = SessionConfig(scenario="wall", t_f=1.0)
        cfg.env.k_e = 1000.0
        out = []
        for band in (0.34905, 0.3492):
            s = Session(cfg.validate(), channels=False)
            s.plant.limit_band = band  # [rad] the arm wanders across it (its dmin ~0.349 rad)
            s.t_end = 0.5
            out.append(s)
        return out

    serial = sessions()
    for s in serial:
        s.run()
    batched = sessions()
    lk = _Lockstep(batched, 1, 512, True)
    flips = []
    real = lk._guard_limits

    def count(active):  # type: ignore[no-untyped-def]
        before = lk.limits_on.copy()
        real(active)
        flips.append(int((lk.limits_on != before).sum()))

    lk._guard_limits = count  # type: ignore[method-assign]
    lk.run()
    assert sum(flips) >= 2  # the limits were switched inside the run
    for a, b in zip(serial, batched, strict=True):
        assert np.array_equal(a.trace.table(), b.trace.table())
        assert a.plant._limits_on == b.plant._limits_on


def test_models_that_can_collide_run_in_the_thread_pool() -> None:
    m = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><geom type='plane' size='1 1 1'/>"
        "<body><freejoint/><geom size='.1'/></body></worldbody></mujoco>"
    )
    assert "collide" in fused.model_ok(m)
    m.geom_contype[:] = 0
    assert fused.model_ok(m) == ""
    with pytest.raises(ValueError, match="kernel threads"):
        run_sessions(_branches(1, 0.01), kernel_threads=2, mode="fused")


def test_borrowed_arrays_share_the_data_without_an_owner() -> None:
    """fused._borrow: the same buffer, shape and strides, no reference taken or dropped."""
    import sys

    from numba import njit

    @njit
    def poke(a):  # type: ignore[no-untyped-def]
        b = fused._borrow(a)
        row = b[1]  # a view of the borrowed array
        row[2] = 7.0
        return b.shape[0], b.shape[1], b.strides[0], b[1, 2]

    a = np.zeros((3, 4))
    before = sys.getrefcount(a)
    for _ in range(100):
        assert poke(a) == (3, 4, 32, 7.0)
    assert sys.getrefcount(a) == before
    assert a[1, 2] == 7.0 and np.count_nonzero(a) == 1
    col = np.zeros((4, 3)).T  # strided: the strides are kept
    poke(col)
    assert col[1, 2] == 7.0 and col.base[2, 1] == 7.0


def test_a_borrowed_array_has_no_owner_and_the_original_keeps_its_own() -> None:
    """fused._borrow drops the meminfo (the owner that reference counting acts on)."""
    from numba import njit
    from numba.core import types as nbtypes
    from numba.extending import intrinsic

    @intrinsic
    def meminfo_address(typingctx, a):  # type: ignore[no-untyped-def]
        def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
            ary = context.make_array(a)(context, builder, value=args[0])
            return builder.ptrtoint(ary.meminfo, context.get_value_type(nbtypes.intp))

        return nbtypes.intp(a), codegen

    @njit
    def owners(a):  # type: ignore[no-untyped-def]
        return meminfo_address(a), meminfo_address(fused._borrow(a))

    own, borrowed = owners(np.zeros(5))
    assert own != 0 and borrowed == 0
