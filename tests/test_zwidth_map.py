"""The page's map searches the criterion it draws only: a k_max with the guarantee of a sweep
of both (a 2 % bracket around the same boundary), in fewer trials; a cached sweep of both
answers it.

In a sweep of both criteria every trial narrows both brackets, so the k_e tried (and k_max
within its bracket) differ from a sweep of the passivity criterion alone.
"""

from __future__ import annotations

import concurrent.futures as cf
from pathlib import Path

from hule_viz.analysis.zwidth import (
    MAP_CRITERIA,
    TrialResult,
    ZwidthSettings,
    run_sweeps,
    run_zwidth,
)


class _Oracle:
    """Trials answered from thresholds (no physics), each value's k_e recorded."""

    workers = 1

    def __init__(self) -> None:
        self.asked: list[tuple[float, float]] = []

    def submit(
        self, s: ZwidthSettings, el: str, v: float, k: float, need: frozenset[str]
    ) -> cf.Future[TrialResult]:
        self.asked.append((v, k))
        fut: cf.Future[TrialResult] = cf.Future()
        fut.set_result(TrialResult(
            element=el, value=v, k_e=k, passive=k < 20000.0 * 0.5 ** v + 200.0,
            stable=k < 9000.0 - 700.0 * v, E_c_min=0.0, E_spring_peak=0.0, eps=0.0,
            diverged=False, reason="", wall_time_s=0.0,
        ))  # fmt: skip
        return fut

    def close(self) -> None:
        pass


def test_the_map_criterion_alone_finds_the_brackets_of_both() -> None:
    jobs = {"mass": [0.0, 0.14, 0.28, 0.42, 0.56, 0.7]}
    both = run_sweeps(ZwidthSettings(), jobs, executor=_Oracle())["mass"]["points"]
    alone_ex = _Oracle()
    alone = run_sweeps(ZwidthSettings(criteria=MAP_CRITERIA), jobs, executor=alone_ex)
    pts = alone["mass"]["points"]
    for a, b in zip(pts, both, strict=True):
        k_true = 20000.0 * 0.5 ** a["value"] + 200.0
        for lo, hi in (a["k_max_bracket"], b["k_max_bracket"]):
            assert lo < k_true <= hi and hi / lo - 1.0 <= 0.02
    assert all(p["k_max_stable"] is None for p in pts)
    assert sum(p["trials"] for p in pts) < sum(p["trials"] for p in both)


def test_a_cached_sweep_of_both_answers_the_map(tmp_path: Path) -> None:
    s = ZwidthSettings(model="paddle", rel_tol=0.05)
    values = [0.0, 1.0]
    full = run_zwidth("damping", values, model="paddle", settings=s, cache_dir=tmp_path,
                      interval_points=0)  # fmt: skip
    assert full["cache"] == "miss"
    trials: list[float] = []
    hit = run_zwidth(
        "damping", values, model="paddle", settings=ZwidthSettings(model="paddle", rel_tol=0.05,
        criteria=MAP_CRITERIA), cache_dir=tmp_path, interval_points=0,
        on_trial=lambda r: trials.append(r.k_e),
    )  # fmt: skip
    assert hit["cache"] == "hit" and not trials
    assert [p["k_max"] for p in hit["points"]] == [p["k_max"] for p in full["points"]]
    # the other way round does not hold: a sweep of the map's criterion lacks k_max_stable
    again = run_zwidth(
        "damping", [2.0], model="paddle",
        settings=ZwidthSettings(model="paddle", rel_tol=0.05, criteria=MAP_CRITERIA),
        cache_dir=tmp_path, interval_points=0,
    )  # fmt: skip
    assert again["cache"] == "miss"
    rerun = run_zwidth("damping", [2.0], model="paddle", settings=s, cache_dir=tmp_path,
                       interval_points=0)  # fmt: skip
    assert rerun["cache"] == "miss" and rerun["points"][0]["k_max_stable"] is not None
