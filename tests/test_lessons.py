"""The lesson course (assets/lessons.json, hule_viz.lessons): every lesson's expect holds when
it runs headless, the numbers its texts quote are the closed forms or the model's, docs/lessons.md
is generated from the JSON, and ``hule-viz lessons`` lists and checks them.

Claims that other tests check: p_T7 vanishes when the force obeys eq. 20 and the flows cancel
along the chain (tests/test_vdc.py, tests/test_telemetry.py); adaptation is slow with the
paper's integrators (docs/vdc.md).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from hule_viz import lessons
from hule_viz.analysis.paddle import closed_forms as cf
from hule_viz.cli import lessons as lessons_cli
from hule_viz.config import SessionConfig
from hule_viz.control.vdc import VdcController
from hule_viz.model import load_model
from hule_viz.plant_config import make_plant_config

ROOT = Path(__file__).resolve().parents[1]
COURSE = lessons.load_lessons()
IDS = [ls["id"] for ls in COURSE]
REQUIRED = {
    "sampled_wall_leaks", "colgate_bound", "virtual_damping", "varying_virtual_mass",
    "delay_and_the_device", "vdc_power_flows", "adaptation_on_off", "impedance_you_feel",
    "tdpa", "zwidth_map",
}  # fmt: skip


def _text(lesson_id: str) -> str:
    ls = lessons.get_lesson(lesson_id)
    return " ".join([ls["question"], ls["watch"], ls["answer"], ls.get("then", {}).get("text", "")])


def test_the_course_has_every_lesson_and_each_builds() -> None:
    assert set(IDS) >= REQUIRED and len(IDS) == len(set(IDS))
    for ls in COURSE:
        assert all(ls[k] for k in lessons.LESSON_KEYS if k != "expect") and ls["expect"]
        cfg = lessons.lesson_session_config(ls)
        assert isinstance(cfg, SessionConfig)
        if "then" in ls:
            assert ls["then"]["expect"] and ls["then"]["text"]
            lessons.lesson_session_config(ls, then=True)
    setup = lessons.lesson_setup("impedance_you_feel")
    json.dumps(setup)  # JSON-ready
    assert setup["params"]["scenario"] == "free" and setup["hand"]["stiffness"] == 300
    assert setup["then_params"]["K_d"][1] == 50.0 and setup["push"] == 0.0
    paddle = lessons.lesson_setup("tdpa")
    assert paddle["params"]["model"] == "paddle" and paddle["push"] == 1.0
    assert paddle["params"]["k_e"] == 3000 and paddle["then_params"]["element"] == "tdpa"
    # a lesson may name a shared preset too
    shared = {**COURSE[0], "preset": "default"}
    assert lessons.lesson_preset(shared)["id"] == "default"
    with pytest.raises(lessons.ParamError):
        lessons.get_lesson("no_such_lesson")


@pytest.mark.parametrize("lesson_id", IDS)
def test_lesson_shows_what_its_answer_says(lesson_id: str) -> None:
    result = lessons.run_lesson(lesson_id)
    assert result["differs"] == [], result["shows"]
    if "then" in result:
        assert result["then"]["differs"] == [], result["then"]["shows"]


def test_check_lesson_compares() -> None:
    shows = {"passive": False, "E_c_min": -0.002, "n": 3}
    assert lessons.check_lesson({"passive": False, "E_c_min": {"lt": -0.001}, "n": 3}, shows) == []
    differs = lessons.check_lesson({"passive": True, "E_c_min": {"gt": 0.0}, "x": 1}, shows)
    assert len(differs) == 3
    assert lessons.check_lesson({"n": {"approx": 3}}, shows)[0].startswith("n: unknown")


def test_quoted_bounds_are_the_closed_forms() -> None:
    T = make_plant_config("ideal").T
    assert T == 1e-3
    # sampled_wall_leaks, colgate_bound: B > K T / 2 = 0.5 Ns/m at k_e = 1000 N/m
    assert cf.k_passivity_port(0.5, T) == pytest.approx(1000.0)
    assert cf.k_passivity_port(0.75, T) > 1000.0 > cf.k_passivity_port(0.25, T)
    assert cf.k_passivity_port(2.0, T) > 1000.0
    assert "0.5 Ns/m" in _text("colgate_bound") and "0.5 Ns/m" in _text("sampled_wall_leaks")
    # delay_and_the_device: b_e > k_e T (d + 1/2) = 2.5 Ns/m with d = 2, the able profile's d
    assert make_plant_config("able").delay == 2
    assert cf.k_passivity_port(2.0, T, 2) < 1000.0 == pytest.approx(cf.k_passivity_port(2.5, T, 2))
    assert "2.5 Ns/m" in _text("delay_and_the_device")
    # virtual_damping: the paddle's rule at k_e = 30000 N/m asks 15 Ns/m
    assert cf.k_passivity_port(15.0, T) == pytest.approx(30000.0)
    # zwidth_map: k_e < 2 b_e / T = 2000 N/m with b_e = 1 Ns/m
    assert cf.k_passivity_port(1.0, T) == pytest.approx(2000.0)
    assert "2000 N/m" in _text("zwidth_map")
    # the paddle the course describes
    p = cf.paddle_params()
    assert (p.m, p.b) == (pytest.approx(0.2), pytest.approx(1.0))


def test_quoted_model_facts() -> None:
    robot = load_model("hule7")
    c = VdcController(robot, SessionConfig())
    extra = c.phi_true[:, 0] - c.phi_nominal[:, 0]
    assert int(extra.argmax()) == 2 and 1.9 < extra[2] < 2.1  # "link 3 carries 2 kg more"
    assert "2 kg more" in _text("adaptation_on_off")
    pr = lessons.lesson_preset("impedance_you_feel")
    assert pr["hand"]["stiffness"] == 300 and pr["hand"]["offset"] == [0.0, 0.05, 0.0]
    assert pr["params"]["scenario"] == "free"
    assert SessionConfig().impedance.K_d[1] == 200.0  # the rendered K_d along y


def test_docs_lessons_md_is_the_course() -> None:
    assert (ROOT / "docs" / "lessons.md").read_text(encoding="utf-8") == lessons.course_markdown()


def _cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser()
    lessons_cli.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return int(args.func(args))


def test_cli_lists_and_checks(capsys: pytest.CaptureFixture[str]) -> None:
    assert _cli(["lessons", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)["lessons"]
    assert [ls["id"] for ls in listed] == IDS
    assert all(set(lessons.LESSON_KEYS) <= set(ls) for ls in listed)
    assert _cli(["lessons"]) == 0
    assert "colgate_bound" in capsys.readouterr().out
    assert _cli(["lessons", "--check", "colgate_bound"]) == 0
    out = capsys.readouterr().out
    assert "run: holds" in out and "then: holds" in out


def test_where_energy_is_measured_the_motors_swing_more_than_the_links() -> None:
    """The lesson's answer: in the contact oscillation before the cut the measured penetration
    (motor-side encoders) swings more than the true one (the handle)."""
    s = lessons.lesson_session("where_energy_is_measured")
    s.run()
    assert s.safety_cut is not None
    tr = s.trace
    t = tr["t"][: s.cut_row]
    last = t >= t[-1] - 0.03
    measured = np.ptp(tr["delta"][: s.cut_row][last])
    true = np.ptp(tr["delta_true"][: s.cut_row][last])
    assert measured > 1.5 * true, (measured, true)
