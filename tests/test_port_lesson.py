"""The lesson "Your cable's delay" in the course (assets/lessons.json): the same lesson as
hule_viz.device.lesson's, run through the course's own runner (hule_viz.lessons.run_lesson)
and holding; the course's "about" counts its lessons right."""

from __future__ import annotations

import pytest

from hule_viz import lessons
from hule_viz.device.lesson import CABLE_DELAY_LESSON, cable_delay_shows
from hule_viz.errors import ParamError

NUMBERS = (
    "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten", "eleven",
    "twelve", "thirteen", "fourteen", "fifteen", "sixteen",
)  # fmt: skip


def test_the_course_holds_the_device_lesson_as_it_is() -> None:
    course = lessons.load_lessons()
    by_id = {ls["id"]: ls for ls in course}
    assert by_id["cable_delay"] == CABLE_DELAY_LESSON
    # it follows the lesson on a device's delay
    ids = [ls["id"] for ls in course]
    assert ids.index("cable_delay") == ids.index("delay_and_the_device") + 1
    # the page can apply it (its preset builds)
    setup = lessons.lesson_setup("cable_delay")
    assert setup["params"]["model"] == "paddle"


def test_the_course_runs_the_lesson_and_it_holds() -> None:
    result = lessons.run_lesson("cable_delay")
    assert result["differs"] == [], result["shows"]
    shows = result["shows"]
    assert [r["d"] for r in shows["rows"]] == [1, 2, 3, 5, 0]
    assert shows["ratio_max_error"] < 0.01
    # a stricter expect than the measurement fails: the check is real
    strict = {"ratio_max_error": {"lt": shows["ratio_max_error"] / 2}}
    assert lessons.check_lesson(strict, shows) != []
    assert lessons.check_lesson({"local_over_hand_at_4ms": {"gt": 20.0}}, shows) != []


def test_the_runner_must_be_the_packages(monkeypatch: pytest.MonkeyPatch) -> None:
    bad = {**CABLE_DELAY_LESSON, "runner": "os:getcwd"}
    with pytest.raises(ParamError, match="runner"):
        lessons.run_lesson(bad)
    # a runner's own result is what the expect is checked against
    fake = {**CABLE_DELAY_LESSON, "runner": "hule_viz.device.lesson:cable_delay_shows"}
    monkeypatch.setattr(
        "hule_viz.device.lesson.cable_delay_shows",
        lambda: {"ratio_max_error": 0.5, "hand_decreasing": True, "local_over_hand_at_4ms": 11.0},
    )
    differs = lessons.run_lesson(fake)["differs"]
    assert len(differs) == 1 and differs[0].startswith("ratio_max_error")
    assert callable(cable_delay_shows)


def test_about_counts_the_lessons() -> None:
    about = lessons.load_lesson_file()["about"]
    count = len(lessons.load_lessons())
    assert f"A course of {NUMBERS[count - 1]} short lessons" in about
