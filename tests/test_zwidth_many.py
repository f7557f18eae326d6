"""Several elements in one sweep (run_zwidth_many): the points and cache entries of one sweep
per element, with the value 0 searched once."""

from __future__ import annotations

from pathlib import Path

from hule_viz.analysis.zwidth import run_zwidth, run_zwidth_many

JOBS = {"damping": [0.0, 1.0, 2.0], "mass": [0.0, 0.05]}


def test_one_sweep_of_two_elements_equals_two_sweeps(tmp_path: Path) -> None:
    points: list[tuple[str, float]] = []
    both = run_zwidth_many(
        JOBS, model="paddle", use_cache=False, interval_points=0, cache_dir=tmp_path,
        on_point=lambda el, v, k, ks: points.append((el, v)),
    )  # fmt: skip
    for el, vals in JOBS.items():
        alone = run_zwidth(el, vals, model="paddle", use_cache=False, interval_points=0)
        assert both[el]["points"] == alone["points"]
        assert both[el]["cache"] == "miss"
    assert sorted(points) == sorted((el, v) for el, vals in JOBS.items() for v in vals)
    # the value 0 ran once for both elements
    assert both["damping"]["physical_trials"] < sum(
        p["trials"] for r in both.values() for p in r["points"]
    )
    # each element was stored under run_zwidth's own key
    hit = run_zwidth("mass", JOBS["mass"], model="paddle", interval_points=0, cache_dir=tmp_path)
    assert hit["cache"] == "hit" and hit["points"] == both["mass"]["points"]
