"""A preset or a lesson step as the commands that put a live session on it.

The same steps as the page's Presets and Lessons panels: the device (``set_options`` when it
differs), the live parameters, the person's pull toward the preset's hand target (or a relaxed
arm), reset, play.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from hule_viz.commands import Command, parse_command
from hule_viz.lessons import lesson_setup
from hule_viz.params import live_params
from hule_viz.presets import get_preset
from hule_viz.server.classroom.refusal import Refusal

__all__ = ["lesson_commands", "preset_commands", "setup_commands"]


def setup_commands(
    params: Mapping[str, Any],
    plant: tuple[str, dict[str, Any]],
    hand: Mapping[str, Any] | None,
    published: Mapping[str, Any],
    x_start: Any,
) -> list[Command]:
    """The commands of one setup: ``params`` (live ones kept), ``plant`` (profile, overrides),
    ``hand`` (``offset`` (3,) [m] from ``x_start``, ``stiffness`` [N/m]; None: relax)."""
    cmds: list[Command] = []
    if plant != (published.get("plant"), dict(published.get("plant_set") or {})):
        cmds.append(parse_command("set_options", {"plant": plant[0], "plant_set": plant[1]}))
    names = set(live_params())
    cmds.append(parse_command("set_params", {k: v for k, v in params.items() if k in names}))
    if hand:
        start = np.asarray(x_start, dtype=float)
        target = start + np.asarray(hand.get("offset", (0.0, 0.0, 0.0)), dtype=float)
        payload = {"target": [float(v) for v in target],
                   "stiffness": float(hand.get("stiffness", 300.0))}  # fmt: skip
        cmds.append(parse_command("set_hand_target", payload))
    else:
        cmds.append(parse_command("set_hand_target", {"target": None, "stiffness": 0.0}))
    cmds += [parse_command("reset"), parse_command("play")]
    return cmds


def preset_commands(preset_id: str, published: Mapping[str, Any], x_start: Any) -> list[Command]:
    """The commands of the classroom preset ``preset_id`` (``assets/presets.json``).

    Raises:
        ParamError: no such preset (its message lists the valid ids).
    """
    p = get_preset(preset_id)
    plant = (str(p.get("plant", "ideal")), dict(p.get("plant_set") or {}))
    return setup_commands(dict(p["params"]), plant, p.get("hand"), published, x_start)


def lesson_commands(
    lesson_id: str, then: bool, published: Mapping[str, Any], x_start: Any
) -> list[Command]:
    """The commands of lesson ``lesson_id`` (``then``: after its next step).

    Raises:
        ParamError: no such lesson.
        Refusal: 409, the lesson runs on another model than the live session's.
    """
    setup = lesson_setup(lesson_id)
    model = str(setup["params"].get("model", "hule7"))
    if model != str(published.get("model", "hule7")):
        raise Refusal(409, f"lesson: {lesson_id!r} runs on the {model} model; run it headless")
    p = setup["then_params"] if then and setup.get("then_params") else setup["params"]
    plant = (str(p.get("plant", "ideal")), dict(p.get("plant_set") or {}))
    return setup_commands(p, plant, setup.get("hand"), published, x_start)
