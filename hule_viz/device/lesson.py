"""The lesson "Your cable's delay": stable wall stiffness on the simulated paddle at link delays
of 0, 1, 2 and 4 ms against (b + B) / (T (1/2 + d)), and local mode recovering it.

:data:`CABLE_DELAY_LESSON` has the fields of the course's lessons (``assets/lessons.json``: id,
title, question, watch, answer, expect); :func:`run_cable_delay_lesson` measures what it shows
(:func:`hule_viz.device.stability.delay_table`) and checks it against ``expect``.
"""

from __future__ import annotations

from itertools import pairwise
from typing import Any

from hule_viz.device.stability import delay_table

__all__ = ["CABLE_DELAY_LESSON", "run_cable_delay_lesson"]

CABLE_DELAY_LESSON: dict[str, Any] = {
    "id": "cable_delay",
    "title": "Your cable's delay",
    "question": "A USB cable adds a few milliseconds between the paddle and the computer. Does "
    "that change how stiff a wall the paddle can render?",
    "watch": "The largest stable k_e of a wall rendered by the host in hand mode at link delays of "
    "0, 1, 2 and 4 ms, against the closed form K < (b + B) / (T (1/2 + d)); then the same wall "
    "rendered by the paddle's own firmware (local mode) over the 4 ms link.",
    "answer": "Yes, by 1 + 2d. In hand mode the host's answer reaches the paddle one period "
    "after the sample even on a perfect link, so d = 1 + the delay in periods: the stable "
    "stiffness falls from about 670 N/m at 0 ms to about 180 N/m at 4 ms on this paddle "
    "(m = 0.1 kg, b = 1 N s/m), each within 1 % of the closed form. Local mode renders the wall "
    "at 1 kHz on the paddle itself (d = 0) and gets the full 2 b / T = 2000 N/m back over the "
    "same slow link.",
    "expect": {
        "ratio_within": 0.10,
        "hand_decreasing": True,
        "local_over_hand_at_4ms": {"gt": 5.0},
    },
}
"""The lesson, in the course's format (its ``expect`` keys are this module's)."""


def run_cable_delay_lesson(rel_tol: float = 0.02) -> dict[str, Any]:
    """``{"id", "shows", "expect", "differs"}``: the measured table and what differs from the
    lesson's expectation (empty: it holds)."""
    rows = delay_table((0, 1, 2, 4), rel_tol=rel_tol)
    hand = [r for r in rows if r.mode == "hand"]
    local = next(r for r in rows if r.mode == "local")
    shows = {
        "rows": [{"mode": r.mode, "delay_ms": r.delay_ms, "d": r.d, "k_measured": r.k_measured,
                  "k_closed_form": r.k_closed_form, "ratio": r.ratio} for r in rows],
        "ratio_max_error": max(abs(r.ratio - 1.0) for r in rows),
        "hand_decreasing": all(a.k_measured > b.k_measured for a, b in pairwise(hand)),
        "local_over_hand_at_4ms": local.k_measured / hand[-1].k_measured,
    }  # fmt: skip
    exp = CABLE_DELAY_LESSON["expect"]
    differs = []
    if shows["ratio_max_error"] > exp["ratio_within"]:
        differs.append(f"a ratio is off by {shows['ratio_max_error']:.3f} > {exp['ratio_within']}")
    if shows["hand_decreasing"] != exp["hand_decreasing"]:
        differs.append("the hand-mode stiffness does not fall with the delay")
    if not shows["local_over_hand_at_4ms"] > exp["local_over_hand_at_4ms"]["gt"]:
        differs.append(f"local mode recovers only {shows['local_over_hand_at_4ms']:.2f}x")
    return {"id": CABLE_DELAY_LESSON["id"], "shows": shows, "expect": exp, "differs": differs}
