"""Sweeps in lockstep batches give the serial sweep's results, to the bit.

The serial path (one ``session.run()`` per trial) is the reference; the batch
(:mod:`hule_viz.batch`) reproduces its floating-point operations in the same order, so the
verdicts, brackets, k_max and the interval checks must be equal, not close.
"""

from __future__ import annotations

from typing import Any

from hule_viz.analysis.zwidth import LocalExecutor, ZwidthSettings, run_sweeps
from hule_viz.analysis.zwidth.batched import run_trials
from hule_viz.analysis.zwidth.trial import run_trial

SETTINGS = ZwidthSettings(t_f=2.0, rel_tol=0.05)
JOBS = {"damping": [0.0, 40.0], "mass": [0.56]}


def _strip(out: dict[str, dict[str, Any]]) -> dict[str, Any]:
    return {el: (r["points"], r["interval_checks"], r["trials"]) for el, r in out.items()}


def test_batched_sweep_equals_the_serial_sweep() -> None:
    serial = run_sweeps(SETTINGS, JOBS, interval_points=1, batch=False)
    batched = run_sweeps(SETTINGS, JOBS, interval_points=1, batch=True)
    assert _strip(batched) == _strip(serial)
    ex = LocalExecutor(2, batch=True)  # batches in two worker processes
    try:  # the mass chain alone: the same searches (value 0 is not in it)
        pooled = run_sweeps(SETTINGS, {"mass": JOBS["mass"]}, interval_points=1, executor=ex)
    finally:
        ex.close()
    assert pooled["mass"]["points"] == serial["mass"]["points"]
    assert pooled["mass"]["interval_checks"] == serial["mass"]["interval_checks"]


def test_a_batch_of_trials_equals_the_trials_one_by_one() -> None:
    s = SETTINGS.resolved()
    both = frozenset(("passive", "stable"))
    specs = [("damping", 0.0, 9000.0, both), ("mass", 0.56, 3000.0, both),
             ("damping", 40.0, 60000.0, both)]  # fmt: skip
    one = [run_trial(s, *spec) for spec in specs]
    many = run_trials(s, specs, threads=2)
    for a, b in zip(one, many, strict=True):
        assert (a.passive, a.stable, a.E_c_min, a.E_spring_peak, a.eps, a.diverged, a.reason) == (
            b.passive, b.stable, b.E_c_min, b.E_spring_peak, b.eps, b.diverged, b.reason,
        )  # fmt: skip
        assert a.extra["f_max"] == b.extra["f_max"]
        assert b.extra["batched"] == 1.0


def test_the_queue_hands_out_the_most_urgent_trials_first() -> None:
    """A pool's free worker gets a search's trial before a check's, a check's before a
    look-ahead's, and trials of one priority in the order they were asked for."""
    from hule_viz.analysis.zwidth.batched import TrialQueue

    q = TrialQueue()
    s = SETTINGS.resolved()
    both = frozenset(("passive", "stable"))
    futs = {
        name: q.add(s, ("mass", 0.56, k, both), priority)
        for name, k, priority in (
            ("look-ahead", 1.0, 2), ("check", 2.0, 1), ("search", 3.0, 0), ("search2", 4.0, 0),
            ("dropped", 5.0, 0),
        )
    }  # fmt: skip
    futs["dropped"].cancel()
    got = [spec[2] for _, spec, _ in q.take(3)]
    assert got == [3.0, 4.0, 2.0]
    assert [spec[2] for _, spec, _ in q.take(5)] == [1.0]
    assert len(q) == 0
