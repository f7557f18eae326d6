"""docs/classroom.md says what the code does: the limits, the quotas and a student's rates it
quotes are the ones the server applies."""

from __future__ import annotations

import re
from pathlib import Path

from hule_viz.server.api.application import CLASSROOM_READ_RATE, CLASSROOM_WRITE_RATE
from hule_viz.server.classroom.join import JoinDesk
from hule_viz.server.classroom.limits import BODY_LIMIT
from hule_viz.server.classroom.quotas import Quotas
from hule_viz.server.classroom.room import STUDENT_RATES

DOC = (Path(__file__).resolve().parents[1] / "docs" / "classroom.md").read_text()
TEXT = " ".join(DOC.split())  # one line: the quotes may wrap


def test_the_limits_it_quotes() -> None:
    assert f"over {BODY_LIMIT // 1024} KiB, 413" in TEXT
    w, wb = CLASSROOM_WRITE_RATE
    r, _ = CLASSROOM_READ_RATE
    assert f"more than {w:g} state-changing requests per second (bursts of {wb})" in TEXT
    assert f"or {r:g} reads per second" in TEXT
    desk = JoinDesk("ABC234")
    words = {10: "ten"}
    assert f"{words[desk.max_wrong]} wrong codes from one address lock it out for " in TEXT
    assert f"for {desk.lockout_s / 60:g} minutes" in TEXT


def test_the_quotas_it_quotes() -> None:
    q = Quotas()
    assert q.recordings == 1 and q.jobs == 1 and q.workers == 1
    assert "one recording and one Z-width job (one worker) at a time" in TEXT
    assert f"runs of at most {q.run_s:g} s at once" in TEXT


def test_a_student_s_rates_it_quotes() -> None:
    m = re.search(r"scene (\d+) Hz, traces (\d+) Hz, Subsystems (\d+) Hz, (\d+) points", TEXT)
    assert m is not None
    scene, trace, subsystems, points = (float(g) for g in m.groups())
    assert (scene, trace, subsystems, points) == (
        STUDENT_RATES["scene_hz"], STUDENT_RATES["trace_hz"], STUDENT_RATES["subsystems_hz"],
        STUDENT_RATES["trace_points"],
    )  # fmt: skip
    assert "SOAK" not in DOC and "CAPACITY" not in DOC  # no placeholder left
