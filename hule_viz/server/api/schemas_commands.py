"""The body of ``POST /api/sessions/{sid}/commands``: one command of :mod:`hule_viz.commands`,
its payload's fields declared per kind.

``kind`` picks the payload's schema (an OpenAPI discriminator), so the schema says exactly
what each command takes: ``set_params`` the live parameters, ``set_hand_target`` a target and
a stiffness, ``step`` ``n``, ``run_for`` ``duration``, ``set_options`` the fields of
:class:`hule_viz.commands.SetOptions`, ``device`` one of its four actions, and ``reset``,
``play`` and ``pause`` nothing. :func:`hule_viz.commands.parse_command` still has the last word
(a controller that is not available, for one).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, Field, create_model

from hule_viz.commands import DEVICE_MODES, TIME_SCALE_RANGE
from hule_viz.params import live_params
from hule_viz.server.api.fields import BODY, body_model, spec_field

__all__ = ["CommandRequest", "payload_dict"]

_Nothing = create_model("NoArguments", __config__=BODY, __doc__="No arguments.")


def _optional(name: str) -> tuple[Any, Any]:
    """A table parameter that may be left out or null (null: unchanged)."""
    t, f = spec_field(name)
    return t | None, f


def _command(kind: str, payload: Any, doc: str, required: bool = False) -> type[BaseModel]:
    body: Any = (payload, Field(...)) if required else (payload, Field(default_factory=payload))
    model: type[BaseModel] = create_model(
        f"Command_{kind}", __config__=BODY, __doc__=doc, kind=(Literal[kind], ...), payload=body
    )
    return model


_SetParams = body_model(
    "SetParamsPayload", "Live parameters, all or nothing (left out: unchanged).", live_params()
)
_HandTarget = create_model(
    "SetHandTargetPayload",
    __config__=BODY,
    __doc__="The person's intent (eq. 22): target (x, y, z) [m] or null (relax the arm), "
    "stiffness [N/m] (left out or null: unchanged).",
    target=_optional("hand_target"),
    stiffness=_optional("stiffness"),
)
_Step = body_model("StepPayload", "Advance n control periods.", ["n"])
_duration_t, _duration_f = spec_field("duration")
_RunFor = create_model(
    "RunForPayload",
    __config__=BODY,
    __doc__="Advance duration [s] of simulated time.",
    duration=(_duration_t, Field(..., description=_duration_f.description)),
)
_TimeScale = Annotated[float, Field(ge=TIME_SCALE_RANGE[0], le=TIME_SCALE_RANGE[1])]
_Options = create_model(
    "SetOptionsPayload",
    __config__=BODY,
    __doc__="What needs a new scene or session (left out or null: unchanged).",
    scenario=_optional("scenario"),
    controller=_optional("controller"),
    model=_optional("model"),
    plant=_optional("plant"),
    plant_set=_optional("plant_set"),
    loop_scenario=(bool | None, Field(None, description="live only: start again at the end")),
    time_scale=(
        _TimeScale | None,
        Field(None, description="live only: simulated time per wall-clock time, range [0.01, 1]"),
    ),
)
_Mode = Literal[DEVICE_MODES]  # type: ignore[valid-type]
_PORT = r"(6553[0-5]|655[0-2]\d|65[0-4]\d{2}|6[0-4]\d{3}|[1-5]\d{4}|[1-9]\d{0,3})"
_BAUD = r"(1[2-9]\d{2}|[2-9]\d{3}|[1-9]\d{4,6}|1[01]\d{6}|12000000)"
_HOST = r"[A-Za-z0-9]([A-Za-z0-9.-]*[A-Za-z0-9])?"
DEVICE_URL = (
    rf"^(serial://[A-Za-z0-9_./-]+(\?baud={_BAUD})?|udp://{_HOST}:{_PORT}"
    rf"|haply://{_HOST}(:{_PORT})?(\?axis=[xyz](&sign=(1|-1))?)?)$"
)
"""A device URL (docs/device_port.md): ``serial://PATH[?baud=N]`` (N in [1200, 12000000]),
``udp://HOST:PORT`` or ``haply://HOST[:PORT][?axis=x|y|z[&sign=1|-1]]``, PORT in [1, 65535]."""
_Url = Annotated[str, Field(pattern=DEVICE_URL, description="serial:///dev/ttyACM0[?baud=N], "
                            "udp://HOST:PORT or haply://HOST[:PORT][?axis=y]")]  # fmt: skip
_device_actions: list[type[BaseModel]] = [
    create_model("DeviceConnect", __config__=BODY, __doc__="Connect the device port.",
                 action=(Literal["connect"], ...), url=(_Url, ...),
                 mode=(_Mode | None, Field(None, description="default hand"))),
    create_model("DeviceDisconnect", __config__=BODY, __doc__="Disconnect it.",
                 action=(Literal["disconnect"], ...)),
    create_model("DeviceMode", __config__=BODY, __doc__="Switch the mode.",
                 action=(Literal["mode"], ...), mode=(_Mode, ...)),
    create_model("DeviceRearm", __config__=BODY, __doc__="Clear a latched fault.",
                 action=(Literal["rearm"], ...)),
]  # fmt: skip
_Device = Annotated[
    _device_actions[0] | _device_actions[1] | _device_actions[2] | _device_actions[3],
    Field(discriminator="action"),
]

_COMMANDS: list[type[BaseModel]] = [
    _command("set_params", _SetParams, "Change live parameters, all or nothing."),
    _command("reset", _Nothing, "Start the scenario again."),
    _command("set_hand_target", _HandTarget, "Pull the hand toward a target."),
    _command("step", _Step, "Advance n control periods."),
    _command("run_for", _RunFor, "Advance a duration of simulated time.", required=True),
    _command("play", _Nothing, "Live: step in real time (headless: nothing)."),
    _command("pause", _Nothing, "Live: stop stepping (headless: nothing)."),
    _command("set_options", _Options, "Scenario, controller, model, plant, options."),
    _command("device", _Device, "Live: the device port.", required=True),
]

CommandRequest = Annotated[
    _COMMANDS[0] | _COMMANDS[1] | _COMMANDS[2] | _COMMANDS[3] | _COMMANDS[4] | _COMMANDS[5]
    | _COMMANDS[6] | _COMMANDS[7] | _COMMANDS[8],
    Field(discriminator="kind"),
]  # fmt: skip
"""One command in its wire form: ``{"kind", "payload"}``."""


def payload_dict(body: Any) -> dict[str, Any]:
    """The payload a client sent (fields left out stay out), for ``parse_command``."""
    return dict(body.payload.model_dump(exclude_unset=True))
