"""The figures' titles give a diverged run's verdict as the divergence, not as an energy verdict."""

from __future__ import annotations

from hule_viz.analysis.plots import _verdict


def test_a_diverged_run_is_titled_diverged() -> None:
    s = {"diverged": True, "passive": False, "stable": False}
    assert _verdict(s) == "diverged (neither passive nor stable)"


def test_a_settled_run_is_titled_with_both_verdicts() -> None:
    assert _verdict({"diverged": False, "passive": True, "stable": False}) == (
        "passive yes, stable no"
    )
