"""Look-ahead trials and the completion order change no result (a verdict oracle, no physics).

A criterion learns only from the k_e it asks for; look-ahead trials (the k_e it would ask next
after either verdict) are run before it asks and only save time. Here an executor answers from
a fixed verdict function and finishes the trials in flight in a random order.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import random

import pytest

from hule_viz.analysis.zwidth import TrialResult, ZwidthSettings, run_sweeps


def _k_pass(el: str, v: float) -> float:
    return 20000.0 * math.exp(-v / (30.0 if el == "damping" else 0.4)) + 150.0


def _k_stab(el: str, v: float) -> float:
    return 11000.0 + (25.0 * v if el == "damping" else -4000.0 * v)


class OracleExecutor:
    """Trials answered by :func:`_k_pass` / :func:`_k_stab`, finished in a random order."""

    def __init__(self, seed: int, batch: bool = True) -> None:
        self.workers, self.batch = 2, batch
        self.rng = random.Random(seed)
        self.pending: list[tuple[cf.Future[TrialResult], TrialResult]] = []
        self.runs = 0

    def submit(
        self, s: ZwidthSettings, el: str, v: float, k: float, need: frozenset[str]
    ) -> cf.Future[TrialResult]:
        both = s.model == "hule7"
        r = TrialResult(
            element=el, value=v, k_e=k,
            passive=(k < _k_pass(el, v)) if both or "passive" in need else None,
            stable=(k < max(_k_stab(el, v), 0.0)) if both or "stable" in need else None,
            E_c_min=0.0, E_spring_peak=0.0, eps=0.0, diverged=False, reason="", wall_time_s=0.0,
        )  # fmt: skip
        fut: cf.Future[TrialResult] = cf.Future()
        self.pending.append((fut, r))
        self.runs += 1
        return fut

    def flush(self) -> None:
        live = [p for p in self.pending if not p[0].cancelled()]
        self.rng.shuffle(live)
        n = self.rng.randint(1, len(live)) if live else 0
        for fut, r in live[:n]:
            fut.set_result(r)
        self.pending = live[n:]

    def close(self) -> None:
        self.pending.clear()


@pytest.mark.parametrize("model", ["hule7", "paddle"])
def test_lookahead_and_order_change_no_result(model: str) -> None:
    s = ZwidthSettings(model=model)
    jobs = {"damping": [0.0, 10.0, 20.0, 40.0], "mass": [0.14, 0.56, 1.12]}
    outs, runs = [], []
    for seed, depth in ((0, 0), (1, 0), (2, 1), (3, 2), (4, 2)):
        ex = OracleExecutor(seed)
        out = run_sweeps(s, jobs, executor=ex, interval_points=2, lookahead=depth)
        outs.append({el: (r["points"], r["interval_checks"], r["trials"]) for el, r in out.items()})
        runs.append(ex.runs)
    assert all(o == outs[0] for o in outs[1:])
    assert runs[3] > runs[0]  # the look-ahead ran trials nobody asked for


def test_lookahead_lists_the_ok_verdicts_next_k_first() -> None:
    """A pool with one worker to spare runs the first look-ahead k_e: the one after an ok
    verdict (a search climbs from its start while its verdicts are ok), level by level."""
    from hule_viz.analysis.zwidth.search import Searcher

    s = ZwidthSettings(criteria=("passive",)).resolved()
    x = Searcher("damping", 10.0, s)
    x.activate("passive", 5000.0)
    (k,) = x.requests()
    one = x.lookahead("passive", k, 1)
    assert len(one) == 2 and one[0] > k > one[1]  # ok: expand up; failed: step down
    two = x.lookahead("passive", k, 2)
    assert two[:2] == one and len(two) > 2  # level 1 before level 2
    assert x.requests() == {k: frozenset({"passive"})}  # computed on copies
