"""The command model: one validation from the parameter table, the wire form, Session.apply."""

from __future__ import annotations

import json
import math
from typing import Any

import pytest

from hule_viz.commands import (
    COMMAND_KINDS,
    Pause,
    Play,
    Reset,
    RunFor,
    SessionProtocol,
    SetHandTarget,
    SetOptions,
    SetParams,
    Step,
    command_from_dict,
    command_to_dict,
    parse_command,
)
from hule_viz.config import SessionConfig
from hule_viz.errors import Unsupported
from hule_viz.params import HAND_TARGET_LIMIT, ParamError, live_params
from hule_viz.plant_config import make_plant_config
from hule_viz.session import Session

EXAMPLES: list[tuple[str, dict[str, Any]]] = [
    ("set_params", {"k_e": 2500.0, "gamma": math.inf, "K_d": [150.0] * 6, "z_e": None}),
    ("set_params", {"scenario": "square", "controller": "impedance"}),
    ("reset", {}),
    ("set_hand_target", {"target": [0.3, 0.0, 0.1], "stiffness": 40.0}),
    ("set_hand_target", {"target": None}),
    ("step", {"n": 7}),
    ("run_for", {"duration": 0.25}),
    ("play", {}),
    ("pause", {}),
    ("set_options", {"plant": "able", "plant_set": {"delay": 2}, "loop_scenario": True}),
    ("device", {"action": "connect", "url": "udp://127.0.0.1:9000", "mode": "hand"}),
]


@pytest.mark.parametrize(("kind", "payload"), EXAMPLES)
def test_wire_form_round_trips_through_json(kind: str, payload: dict[str, Any]) -> None:
    cmd = parse_command(kind, payload)
    wire = json.loads(json.dumps(command_to_dict(cmd)))  # JSON-ready: inf as "inf"
    assert wire["kind"] == kind
    assert command_from_dict(wire) == cmd


def test_parse_gives_typed_frozen_commands() -> None:
    assert parse_command("step", {}) == Step(1)
    assert parse_command("run_for", {"duration": 2}) == RunFor(2.0)
    assert parse_command("reset") == Reset()
    assert parse_command("set_hand_target", {"target": (1, 2, 0)}) == SetHandTarget(
        (1.0, 2.0, 0.0), None
    )
    cmd = parse_command("set_params", {"gamma": "inf", "B_d": 50})
    assert isinstance(cmd, SetParams)
    assert cmd.values == {"gamma": math.inf, "B_d": (50.0,) * 6}
    with pytest.raises(AttributeError):
        cmd.values = {}  # type: ignore[misc]
    assert set(COMMAND_KINDS) == {k for k, _ in EXAMPLES}


@pytest.mark.parametrize(
    ("kind", "payload", "name", "needle"),
    [
        ("jump", {}, "kind", "valid: set_params"),
        ("set_params", {"k_e": -1.0}, "k_e", "range [0, 100000]"),
        ("set_params", {"t_reg": 0.5}, "t_reg", "not a live parameter"),
        ("set_params", {"controller": "pid"}, "controller", "one of"),
        ("step", {"n": 0}, "n", "range [1,"),
        ("step", {"n": 2.5}, "n", "not an integer"),
        ("step", {"steps": 2}, "steps", "valid: n"),
        ("run_for", {}, "duration", "needs a duration"),
        ("run_for", {"duration": -1.0}, "duration", "range [0, 3600]"),
        ("set_hand_target", {"target": [0.0, 0.0, 9.0]}, "target", f"{HAND_TARGET_LIMIT:g}"),
        ("set_hand_target", {"target": [0.0, math.nan, 0.0]}, "target", "NaN"),
        ("set_hand_target", {"target": [0.1, 0.1]}, "target", "needs 3 values"),
        ("set_hand_target", {"target": None, "stiffness": -5.0}, "stiffness", "N/m"),
        ("reset", {"hard": True}, "hard", "takes no argument"),
        ("set_options", {"plant": "shiny"}, "plant", "ideal, able"),
        ("set_options", {"plant_set": {"delay": 500}}, "delay", "out of range"),
        ("set_options", {"plant_set": {"warp": 1.0}}, "warp", "unknown plant field"),
        ("set_options", {"loop_scenario": "yes"}, "loop_scenario", "true or false"),
    ],
)
def test_one_validation_names_the_field_and_range(
    kind: str, payload: dict[str, Any], name: str, needle: str
) -> None:
    with pytest.raises(ParamError) as info:
        parse_command(kind, payload)
    assert info.value.name == name
    assert needle in str(info.value)


@pytest.fixture(scope="module")
def session() -> Session:
    return Session(SessionConfig(controller="impedance", scenario="wall", t_reg=0.2, t_f=1.0))


def test_session_implements_the_protocol(session: Session) -> None:
    assert isinstance(session, SessionProtocol)
    st = session.status()
    for key in ("t", "t_end", "diverged", "passive", "in_contact", "E_c", "E_min", "eps", "f_c"):
        assert key in st
    assert st["params"] == session.params()
    assert set(session.params()) == set(live_params())


def test_apply_every_command_to_a_headless_session(session: Session) -> None:
    session.apply(Reset())
    assert session.apply(Step(10)) == {"t": pytest.approx(0.01), "diverged": False}
    assert session.apply(RunFor(0.09))["t"] == pytest.approx(0.1)
    assert session.apply(parse_command("set_params", {"k_e": 1800.0})) == {"k_e": 1800.0}
    assert session.cfg.env.k_e == 1800.0 and session.params()["k_e"] == 1800.0
    r = session.apply(SetHandTarget((0.3, 0.0, 0.1), 40.0))
    assert r == {"target": [0.3, 0.0, 0.1], "stiffness": 40.0}
    assert session.apply(SetHandTarget((0.3, 0.0, 0.2)))["stiffness"] == 40.0  # kept
    session.apply(SetHandTarget(None, 0.0))
    assert session.cfg.human.intent_target is None
    # a headless session has no clock: play/pause change nothing
    t = session.plant.time
    assert session.apply(Play()) == {"paused": False, "headless": True}
    assert session.apply(Pause()) == {"paused": True, "headless": True}
    assert session.plant.time == t
    with pytest.raises(Unsupported, match="loop_scenario"):
        session.apply(SetOptions(loop_scenario=True))
    session.apply(SetOptions(scenario="square"))
    assert session.cfg.scenario == "square" and session.plant.time == 0.0  # it reset
    session.apply(Reset())
    assert session.plant.time == 0.0


def test_set_options_rebuilds_with_a_plant_profile() -> None:
    s = Session(SessionConfig(controller="impedance", t_reg=0.2, t_f=1.0))
    s.run(0.05)
    able = make_plant_config("able")
    delay = able.delay + 1  # an override of the profile's value
    out = s.apply(parse_command("set_options", {"plant": "able", "plant_set": {"delay": delay}}))
    assert out["plant"] == "able" and out["plant_set"] == {"delay": delay}
    assert out["delay"] == delay
    assert s.cfg.plant.profile == "able" and s.cfg.plant.k_j == able.k_j > 0
    assert s.plant.time == 0.0 and len(s.trace) == 0  # a new session
    assert not s.run(0.05)["diverged"]
