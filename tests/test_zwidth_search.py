"""The Z-width search against the reference bisection (one criterion at a time, from a fixed
start: :func:`hule_viz.analysis.paddle.bisect_boundary`): the same boundaries, each bracket
hi/lo - 1 <= 2 %, in fewer trials; on verdict oracles, on the hule7 and on the paddle."""

from __future__ import annotations

import concurrent.futures as cf
import math
import random
from pathlib import Path

import pytest

from hule_viz.analysis import paddle
from hule_viz.analysis.zwidth import TrialResult, ZwidthSettings, run_sweeps, run_trial, run_zwidth


class _Oracle:
    """Trials answered by thresholds per (element, value), counted."""

    def __init__(self, th: dict[tuple[str, float], tuple[float, float]]) -> None:
        self.th, self.runs = th, 0

    def submit(
        self, s: ZwidthSettings, el: str, v: float, k: float, need: frozenset[str]
    ) -> cf.Future[TrialResult]:
        self.runs += 1
        tp, ts = self.th[(el, v)]
        both = s.model == "hule7"
        fut: cf.Future[TrialResult] = cf.Future()
        fut.set_result(TrialResult(
            element=el, value=v, k_e=k,
            passive=k < tp if both or "passive" in need else None,
            stable=k < ts if both or "stable" in need else None,
            E_c_min=0.0, E_spring_peak=0.0, eps=0.0, diverged=False, reason="", wall_time_s=0.0,
        ))  # fmt: skip
        return fut

    def close(self) -> None:
        pass


def _reference_trials(k_true: float, s: ZwidthSettings) -> int:
    n = [0]

    def ok(k: float) -> bool:
        n[0] += 1
        return k < k_true

    paddle.bisect_boundary(ok, s.k_start, 2.0 * s.k_start, s.rel_tol)
    return n[0]


def _grid(seed: int) -> dict[tuple[str, float], tuple[float, float]]:
    """Smooth boundaries with a few percent of jitter, as the paper's grids have."""
    rng = random.Random(seed)
    th = {}
    for i in range(8):
        v = 5.0 * i
        jitter = [math.exp(rng.uniform(-0.03, 0.03)) for _ in range(2)]
        th[("damping", v)] = (22000.0 * math.exp(-v / 40.0) * jitter[0], 12000.0 * jitter[1])
    return th


@pytest.mark.parametrize("model", ["hule7", "paddle"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_search_finds_the_reference_boundaries_in_fewer_trials(model: str, seed: int) -> None:
    th = _grid(seed)
    s = ZwidthSettings(model=model)
    values = sorted(v for _, v in th)
    ex = _Oracle(th)
    out = run_sweeps(s, {"damping": values}, executor=ex, interval_points=0)["damping"]
    reference = 0
    for p in out["points"]:
        tp, ts = th[("damping", p["value"])]
        for key, k_true in (("k_max", tp), ("k_max_stable", ts)):
            lo, hi = p[f"{key}_bracket"]
            assert lo < k_true <= hi and hi / lo - 1.0 <= 0.02 + 1e-12, (p, key, k_true)
            reference += _reference_trials(k_true, s.resolved())
    assert ex.runs < 0.5 * reference, (ex.runs, reference)


def test_coarse_to_fine_reports_every_band_then_refines() -> None:
    th = _grid(3)
    values = sorted(v for _, v in th)
    bands: list[tuple[float, float]] = []
    s = ZwidthSettings(coarse=0.1)
    out = run_sweeps(
        s, {"damping": values}, executor=_Oracle(th), interval_points=0,
        on_band=lambda _el, p: bands.append((p["value"], p["resolution"])),
    )["damping"]  # fmt: skip
    coarse = [v for v, r in bands if r == 0.1]
    fine = [v for v, r in bands if r == 0.02]
    assert sorted(coarse) == values and sorted(fine) == values
    # every value's coarse band comes before any refinement
    assert max(i for i, b in enumerate(bands) if b[1] == 0.1) < min(
        i for i, b in enumerate(bands) if b[1] == 0.02
    )
    for p in out["points"]:
        tp, ts = th[("damping", p["value"])]
        for key, k_true in (("k_max", tp), ("k_max_stable", ts)):
            lo, hi = p[f"{key}_bracket"]
            assert lo < k_true <= hi and hi / lo - 1.0 <= 0.02 + 1e-12


def test_hule7_value_agrees_with_the_reference_bisection() -> None:
    """b_e = 5 Ns/m on the hule7: the search's brackets and the reference bisection's (its own
    trials, from 0.8 and 1.25 x the search's k_max) overlap, both criteria. (Where the ok set
    is not an interval they need not: at m_d = 0.56 kg the search's passivity bracket is
    [2022, 2044] N/m and the reference's [2138, 2168] N/m, both true transitions.)"""
    r = run_zwidth("damping", [5.0], interval_points=0, use_cache=False)
    (p,) = r["points"]
    s = ZwidthSettings().resolved()
    for c, key in (("passive", "k_max"), ("stable", "k_max_stable")):
        lo, hi = p[f"{key}_bracket"]

        def ok(k: float, c: str = c) -> bool:
            return bool(getattr(run_trial(s, "damping", 5.0, k), c))

        ref_lo, ref_hi = paddle.bisect_boundary(ok, 0.8 * lo, 1.25 * lo, 0.02)
        assert ref_lo < hi and lo < ref_hi, (c, (lo, hi), (ref_lo, ref_hi))


def test_paddle_boundaries_follow_the_closed_forms_and_the_reference() -> None:
    """Damping b_e = 0.5, 1, 2 Ns/m: k_max_stable within 5 % of (b + b_e) / (T / 2); k_max within
    5 % of the reference bisection of the bounce's verdict (and 10 % of 2 b_e / T)."""
    r = run_zwidth("damping", [0.5, 1.0, 2.0], model="paddle", interval_points=0, use_cache=False)
    for p in r["points"]:
        assert p["k_max_stable"] == pytest.approx(p["k_stability"], rel=0.05), p
        assert p["k_max"] == pytest.approx(p["k_passivity"], rel=0.10), p
        B = p["value"]

        def passive(K: float, B: float = B) -> bool:
            return paddle.bounce_energy(K, B, eps_fraction=0.005).passive

        lo, hi = paddle.bisect_boundary(passive, 0.8 * p["k_max"], 1.25 * p["k_max"], 0.02)
        assert p["k_max"] == pytest.approx(math.sqrt(lo * hi), rel=0.05), (p, lo, hi)


def test_run_zwidth_reports_bands_computed_and_from_the_cache(tmp_path: Path) -> None:
    s = ZwidthSettings(model="paddle", rel_tol=0.05, coarse=0.2)
    bands: list[dict] = []
    kw = {"model": "paddle", "settings": s, "cache_dir": tmp_path, "interval_points": 0}
    r = run_zwidth("damping", [1.0, 2.0], on_band=bands.append, **kw)
    assert r["cache"] == "miss"
    assert sorted((b["value"], b["resolution"]) for b in bands) == [
        (1.0, 0.05), (1.0, 0.2), (2.0, 0.05), (2.0, 0.2),
    ]  # fmt: skip
    for b in bands:
        lo, hi = b["k_max_stable_bracket"]
        assert hi / lo - 1.0 <= b["resolution"] + 1e-12
    again: list[dict] = []
    assert run_zwidth("damping", [1.0, 2.0], on_band=again.append, **kw)["cache"] == "hit"
    assert [b["k_max_bracket"] for b in again] == [p["k_max_bracket"] for p in r["points"]]


@pytest.mark.parametrize("model", ["hule7", "paddle"])
def test_no_finishing_order_changes_a_trial(model: str) -> None:
    """Trials finished in random orders and bunches, with and without look-ahead: the same
    points, trial counts and interval checks (a value's criteria start in one round)."""
    from test_zwidth_lookahead import OracleExecutor

    jobs = {"damping": [0.0, 5.0, 10.0, 15.0, 20.0, 30.0, 45.0, 60.0],
            "mass": [0.14, 0.28, 0.42, 0.7, 1.12, 1.4]}  # fmt: skip
    outs = []
    for seed in range(8):
        ex = OracleExecutor(seed)
        out = run_sweeps(ZwidthSettings(model=model), jobs, executor=ex, interval_points=2,
                         lookahead=seed % 3)  # fmt: skip
        outs.append({el: (r["points"], r["interval_checks"]) for el, r in out.items()})
    assert all(o == outs[0] for o in outs[1:])
