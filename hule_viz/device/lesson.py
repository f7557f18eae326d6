"""The lesson "Your cable's delay": stable wall stiffness on the simulated paddle at link delays
of 0, 1, 2 and 4 ms against (b + B) / (T (1/2 + d)), and local mode recovering it.


:data:`CABLE_DELAY_LESSON` is the course's lesson (``assets/lessons.json`` holds it as it is:
id, title, preset, runner, question, watch, answer, expect); its ``runner``,
:func:`cable_delay_shows`, measures what it shows (:func:`hule_viz.device.stability.delay_table`),
and :func:`hule_viz.lessons.run_lesson` checks that against ``expect``
(:func:`hule_viz.lessons.check_lesson`); :func:`run_cable_delay_lesson` does both here.
The ``preset`` (the 1-DoF paddle pushed into a wall) is what the page's Apply puts on the live
session, where a device attached in hand mode is the hand.
"""

from __future__ import annotations

from itertools import pairwise
from typing import Any

from hule_viz.device.stability import delay_table
from hule_viz.lessons import check_lesson

__all__ = ["CABLE_DELAY_LESSON", "cable_delay_shows", "run_cable_delay_lesson"]

CABLE_DELAY_LESSON: dict[str, Any] = {
    "id": "cable_delay",
    "title": "Your cable's delay",
    "preset": "lesson_paddle",
    "runner": "hule_viz.device.lesson:cable_delay_shows",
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
        "ratio_max_error": {"lt": 0.01},  # "each within 1 % of the closed form"
        "hand_decreasing": True,
        "local_over_hand_at_4ms": {"gt": 5.0},
    },
}
"""The lesson, in the course's format (its ``expect`` keys are what :func:`cable_delay_shows`
shows)."""


def cable_delay_shows(rel_tol: float = 0.02) -> dict[str, Any]:
    """What the lesson shows: ``rows`` (mode, delay_ms [ms], d [periods], k_measured and
    k_closed_form [N/m], ratio), ``ratio_max_error`` (largest |ratio - 1|), ``hand_decreasing``
    (hand mode's stable k_e falls with each delay) and ``local_over_hand_at_4ms``; ``rel_tol``
    the bisection's relative tolerance."""
    rows = delay_table((0, 1, 2, 4), rel_tol=rel_tol)
    hand = [r for r in rows if r.mode == "hand"]
    local = next(r for r in rows if r.mode == "local")
    return {
        "rows": [{"mode": r.mode, "delay_ms": r.delay_ms, "d": r.d, "k_measured": r.k_measured,
                  "k_closed_form": r.k_closed_form, "ratio": r.ratio} for r in rows],
        "ratio_max_error": max(abs(r.ratio - 1.0) for r in rows),
        "hand_decreasing": all(a.k_measured > b.k_measured for a, b in pairwise(hand)),
        "local_over_hand_at_4ms": local.k_measured / hand[-1].k_measured,
    }  # fmt: skip


def run_cable_delay_lesson(rel_tol: float = 0.02) -> dict[str, Any]:
    """``{"id", "shows", "expect", "differs"}``: the measured table and what differs from the
    lesson's expectation (empty: it holds)."""
    shows = cable_delay_shows(rel_tol)
    exp = CABLE_DELAY_LESSON["expect"]
    return {"id": CABLE_DELAY_LESSON["id"], "shows": shows, "expect": exp,
            "differs": check_lesson(exp, shows)}  # fmt: skip
