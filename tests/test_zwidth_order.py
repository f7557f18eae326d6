"""The order in which a sweep's trials run (the search trials' urgency) and a prepared pool.

No physics here: a verdict oracle answers the sweeps' trials, the pool's warm-up imports only.
"""

from __future__ import annotations

import concurrent.futures as cf

from hule_viz.analysis.zwidth import LocalExecutor, TrialResult, ZwidthSettings, run_sweeps


class _Oracle:
    """A prioritized executor answering from thresholds; finishes one trial per flush."""

    prioritized = True

    def __init__(self) -> None:
        self.workers = 2
        self.log: list[tuple[str, float, float, float]] = []
        self.queue: list[tuple[float, int, cf.Future[TrialResult], TrialResult]] = []

    def submit(
        self, s: ZwidthSettings, el: str, v: float, k: float, need: frozenset[str],
        priority: float = 0.0,
    ) -> cf.Future[TrialResult]:  # fmt: skip
        self.log.append((el, v, k, priority))
        self.futs: list[cf.Future[TrialResult]] = getattr(self, "futs", [])
        r = TrialResult(
            element=el, value=v, k_e=k, passive=k < 20000.0 / (1.0 + v),
            stable=k < 9000.0 - 100.0 * v, E_c_min=0.0, E_spring_peak=0.0, eps=0.0,
            diverged=False, reason="", wall_time_s=0.0,
        )  # fmt: skip
        fut: cf.Future[TrialResult] = cf.Future()
        self.queue.append((priority, len(self.log), fut, r))
        self.futs.append(fut)
        return fut

    def flush(self) -> None:
        live = sorted((q for q in self.queue if not q[2].cancelled()), key=lambda q: q[:2])
        if live:
            live[0][2].set_result(live[0][3])
            live = live[1:]
        self.queue = live

    def close(self) -> None:
        pass


def test_search_trials_go_first_and_the_longest_chain_first() -> None:
    ex = _Oracle()
    run_sweeps(ZwidthSettings(), {"damping": [0.0, 5.0, 10.0, 15.0], "mass": [0.14]},
               executor=ex, interval_points=1)  # fmt: skip
    search = [(el, v, p) for el, v, _, p in ex.log if p < 1]
    assert all(0.0 < p < 1.0 for _, _, p in search)
    assert {p for _, _, _, p in ex.log if p >= 1} == {1.0}  # the checks come after
    # both chains start cold; the damping one has three values more ahead of it
    first_damping = next(p for el, _, p in search if el == "damping")
    first_mass = next(p for el, _, p in search if el == "mass")
    assert first_damping < first_mass
    # within a chain, the last value's trials have the least ahead of them
    last = [p for el, v, p in search if el == "damping" and v == 15.0]
    assert min(last) > first_damping


def test_a_search_never_waits_behind_a_queued_look_ahead_trial() -> None:
    ex = _Oracle()
    jobs = {"damping": [0.0, 5.0, 10.0, 15.0]}
    out = run_sweeps(ZwidthSettings(), jobs, executor=ex, interval_points=1, lookahead=1)
    first_ask: dict[tuple[float, float], int] = {}
    again = []
    for i, (_, v, k, p) in enumerate(ex.log):
        if p == 2.0:
            first_ask.setdefault((v, k), i)
        elif (v, k) in first_ask and first_ask[(v, k)] < i:
            again.append((first_ask[(v, k)], i, p))
    assert again, "no look-ahead trial was asked for while still queued"
    for la, asked, p in again:
        assert ex.futs[la].cancelled()  # the queued look-ahead trial gave way ...
        assert p <= 1.0  # ... to the same trial at the asker's priority
        assert ex.futs[asked].done() and not ex.futs[asked].cancelled()
    # and the results are those of the sweep without look-ahead
    plain = run_sweeps(ZwidthSettings(), jobs, executor=_Oracle(), interval_points=1)
    assert out["damping"]["points"] == plain["damping"]["points"]
    assert out["damping"]["interval_checks"] == plain["damping"]["interval_checks"]


def test_prepare_starts_every_worker_once_per_settings() -> None:
    ex = LocalExecutor(2, batch=True)
    try:
        assert ex.pool is not None
        pool = ex.pool
        sent: list[object] = []
        submit = pool.submit
        pool.submit = lambda fn, *a, **kw: sent.append(fn) or submit(fn, *a, **kw)  # type: ignore[method-assign]
        s = ZwidthSettings(snapshot=False).resolved()  # the warm-up is the imports alone
        ex.prepare(s)
        assert len(sent) == 2
        assert len(pool._processes) == 2  # spawned now, not when a second trial runs
        ex.prepare(s)  # the same settings: the workers have them
        assert len(sent) == 2
        ex.prepare(ZwidthSettings(snapshot=False, t_f=4.0).resolved())
        assert len(sent) == 4
    finally:
        ex.close()
