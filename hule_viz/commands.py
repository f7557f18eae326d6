"""The command model: what any surface (CLI, HTTP API, page, live loop, recordings) asks a session.

Commands are frozen dataclasses. :func:`parse_command` is their one validation, driven by the
parameter table (:mod:`hule_viz.params`): a bad payload raises
:class:`~hule_viz.errors.ParamError` naming the field and its valid range.
:func:`command_to_dict` / :func:`command_from_dict` are their wire form (recordings' events,
the live loop's process pipe): ``{"kind": ..., "payload": {...}}``, JSON-ready.

:class:`SessionProtocol` is what the headless :class:`hule_viz.session.Session` and the live
runtime both implement, so a caller treats them alike.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from hule_viz.control import available_controllers
from hule_viz.errors import ParamError
from hule_viz.jsonable import to_json
from hule_viz.params import live_params, validate_param

__all__ = [
    "COMMAND_KINDS",
    "DEVICE_ACTIONS",
    "DEVICE_MODES",
    "TIME_SCALE_RANGE",
    "Command",
    "DeviceCommand",
    "Pause",
    "Play",
    "Reset",
    "RunFor",
    "SessionProtocol",
    "SetHandTarget",
    "SetOptions",
    "SetParams",
    "Step",
    "check_time_scale",
    "command_from_dict",
    "command_kind",
    "command_payload",
    "command_to_dict",
    "parse_command",
]


@dataclass(frozen=True)
class SetParams:
    """Change live parameters (names of :func:`hule_viz.params.live_params`), all or nothing.

    ``controller`` switches the controller in place (it resets from the current state);
    ``scenario`` resets the session; ``t_f`` takes effect at the next reset; the rest at once.
    """

    values: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Reset:
    """Start the scenario again from the start pose (adaptation restarts too)."""


@dataclass(frozen=True)
class SetHandTarget:
    """The person's intent (eq. 22): pull the hand toward ``target`` (x, y, z) [m].

    ``target`` None relaxes the arm; ``stiffness`` [N/m] None keeps the current stiffness.
    """

    target: tuple[float, float, float] | None = None
    stiffness: float | None = None


@dataclass(frozen=True)
class Step:
    """Advance ``n`` control periods (as fast as possible)."""

    n: int = 1


@dataclass(frozen=True)
class RunFor:
    """Advance ``duration`` [s] of simulated time as fast as possible (the wire key too)."""

    duration: float


@dataclass(frozen=True)
class Play:
    """Live runtime: step in real time. A headless session has no clock: a no-op there."""


@dataclass(frozen=True)
class Pause:
    """Live runtime: stop stepping. A headless session has no clock: a no-op there."""


@dataclass(frozen=True)
class SetOptions:
    """What needs a new scene or a new session; None = unchanged.

    ``scenario`` resets, ``controller`` switches in place, ``model``, ``plant`` (a profile) and
    ``plant_set`` (plant field overrides) rebuild the session from its configuration (the
    trace starts again). ``loop_scenario`` (live runtime only): start again at the end.
    ``time_scale`` (live runtime only): simulated time per wall-clock time, in
    :data:`TIME_SCALE_RANGE` (1 = real time, 0.05 = twenty times slower); the control steps
    are the same at any scale, only the wall clock between them changes.
    """

    scenario: str | None = None
    controller: str | None = None
    model: str | None = None
    plant: str | None = None
    plant_set: Mapping[str, Any] | None = None
    loop_scenario: bool | None = None
    time_scale: float | None = None

    def rebuilds(self) -> bool:
        """True when applying it needs a new session (model or plant changed)."""
        return self.model is not None or self.plant is not None or self.plant_set is not None


DEVICE_ACTIONS: tuple[str, ...] = ("connect", "disconnect", "mode", "rearm")
"""Actions of :class:`DeviceCommand`."""
DEVICE_MODES: tuple[str, ...] = ("hand", "local")
"""Modes of the device port (docs/device_port.md): the device is the hand, or its firmware
renders the wall itself."""


@dataclass(frozen=True)
class DeviceCommand:
    """Live runtime only: the device port (docs/device_port.md).

    ``action``: ``connect`` (``url``: ``serial:///dev/ttyACM0``, ``udp://HOST:PORT`` or
    ``haply://HOST:PORT``; ``mode`` :data:`DEVICE_MODES`, default hand), ``disconnect``,
    ``mode`` (``mode``) or ``rearm`` (clear a latched fault; the force returns through the
    soft start). A headless session has no device port and refuses it.
    """

    action: str
    url: str | None = None
    mode: str | None = None


TIME_SCALE_RANGE: tuple[float, float] = (0.01, 1.0)
"""Valid live time scales (simulated seconds per wall-clock second)."""


def check_time_scale(value: Any) -> float:
    """``value`` as a time scale in :data:`TIME_SCALE_RANGE`.

    Raises:
        ParamError: not a finite number in the range (the message gives the range).
    """
    lo, hi = TIME_SCALE_RANGE
    if not isinstance(value, (int, float, np.integer, np.floating)) or isinstance(value, bool):
        raise ParamError("time_scale", f"must be a number in [{lo:g}, {hi:g}], got {value!r}")
    x = float(value)
    if not (lo <= x <= hi):  # NaN fails too
        raise ParamError(
            "time_scale", f"{value!r} out of range [{lo:g}, {hi:g}] (simulated s per wall s)"
        )
    return x


Command = (
    SetParams | Reset | SetHandTarget | Step | RunFor | Play | Pause | SetOptions | DeviceCommand
)
"""Any command."""

_KINDS: dict[str, type[Any]] = {
    "set_params": SetParams,
    "reset": Reset,
    "set_hand_target": SetHandTarget,
    "step": Step,
    "run_for": RunFor,
    "play": Play,
    "pause": Pause,
    "set_options": SetOptions,
    "device": DeviceCommand,
}
COMMAND_KINDS: tuple[str, ...] = tuple(_KINDS)
"""The wire names of the commands."""
_NAMES = {cls: kind for kind, cls in _KINDS.items()}


def _check_controller(name: str) -> None:
    avail = available_controllers()
    if name not in avail:
        raise ParamError("controller", f"{name!r} is not available; available: {', '.join(avail)}")


def _frozen(value: Any) -> Any:
    """Vectors as tuples of floats (comparable, immutable) inside a frozen command."""
    if isinstance(value, np.ndarray):
        return tuple(float(v) for v in value)
    return value


def _set_params(payload: Mapping[str, Any]) -> SetParams:
    names = live_params()
    clean: dict[str, Any] = {}
    for name, value in payload.items():
        if name not in names:
            raise ParamError(name, f"not a live parameter; valid: {', '.join(names)}")
        clean[name] = _frozen(validate_param(name, value))
    if "controller" in clean:
        _check_controller(clean["controller"])
    return SetParams(clean)


def _hand_target(payload: Mapping[str, Any]) -> SetHandTarget:
    target = payload.get("target")
    stiffness = payload.get("stiffness")
    tgt = None
    if target is not None:
        try:
            arr = validate_param("hand_target", target)
        except ParamError as exc:
            raise ParamError("target", exc.message) from None
        tgt = (float(arr[0]), float(arr[1]), float(arr[2]))
    k = None if stiffness is None else float(validate_param("stiffness", stiffness))
    return SetHandTarget(tgt, k)


def _options(payload: Mapping[str, Any]) -> SetOptions:
    clean: dict[str, Any] = {
        k: None if v is None else check_time_scale(v) if k == "time_scale" else validate_param(k, v)
        for k, v in payload.items()
    }
    controller = clean.get("controller")
    if controller is not None:
        _check_controller(str(controller))
    return SetOptions(**clean)


def _device(payload: Mapping[str, Any]) -> DeviceCommand:
    action, url, mode = payload.get("action"), payload.get("url"), payload.get("mode")
    if not isinstance(action, str) or action not in DEVICE_ACTIONS:
        raise ParamError("action", f"{action!r}: one of {', '.join(DEVICE_ACTIONS)}")
    if action == "connect":
        if not isinstance(url, str) or not url.strip():
            raise ParamError(
                "url", "'connect' needs a device URL: serial:///dev/ttyACM0, udp://HOST:PORT "
                "or haply://HOST:PORT",
            )  # fmt: skip
        url = url.strip()
    elif url is not None:
        raise ParamError("url", f"only 'connect' takes a url, not {action!r}")
    if action == "mode" and mode is None:
        raise ParamError("mode", f"'mode' needs a mode: one of {', '.join(DEVICE_MODES)}")
    if mode is not None:
        if action not in ("connect", "mode"):
            raise ParamError("mode", f"only 'connect' and 'mode' take a mode, not {action!r}")
        if not isinstance(mode, str) or mode not in DEVICE_MODES:
            raise ParamError("mode", f"{mode!r}: one of {', '.join(DEVICE_MODES)}")
    return DeviceCommand(action, url, mode)


def parse_command(kind: str, payload: Mapping[str, Any] | None = None) -> Command:
    """The command ``kind`` (a wire name, :data:`COMMAND_KINDS`) with ``payload``, validated.

    Payload keys: ``set_params`` live parameter names; ``set_hand_target`` ``target`` (x, y, z)
    [m] or None and ``stiffness`` [N/m]; ``step`` ``n``; ``run_for`` ``duration`` [s];
    ``set_options`` the fields of :class:`SetOptions`; ``device`` ``action``, ``url``,
    ``mode`` (:class:`DeviceCommand`); the others none. JSON forms are
    accepted ("inf" for gamma, lists for vectors).

    Raises:
        ParamError: unknown kind, unknown payload key, or an invalid value (name and range).
    """
    cls = _KINDS.get(kind)
    if cls is None:
        raise ParamError("kind", f"unknown command {kind!r}; valid: {', '.join(COMMAND_KINDS)}")
    p = dict(payload or {})
    if cls is SetParams:
        return _set_params(p)
    allowed = {f.name for f in dataclasses.fields(cls)}
    extra = sorted(set(p) - allowed)
    if extra:
        valid = ", ".join(sorted(allowed)) if allowed else "none"
        raise ParamError(extra[0], f"'{kind}' takes no argument {extra[0]!r}; valid: {valid}")
    if cls is SetHandTarget:
        return _hand_target(p)
    if cls is Step:
        return Step(int(validate_param("n", p.get("n", 1))))
    if cls is RunFor:
        if "duration" not in p:
            raise ParamError("duration", "'run_for' needs a duration [s]")
        return RunFor(float(validate_param("duration", p["duration"])))
    if cls is SetOptions:
        return _options(p)
    if cls is DeviceCommand:
        return _device(p)
    return cls()  # type: ignore[no-any-return]


def command_kind(cmd: Command) -> str:
    """The wire name of ``cmd``."""
    return _NAMES[type(cmd)]


def command_payload(cmd: Command) -> dict[str, Any]:
    """The payload of ``cmd`` as :func:`parse_command` takes it (JSON-ready)."""
    if isinstance(cmd, SetParams):
        return to_json(dict(cmd.values))  # type: ignore[no-any-return]
    if isinstance(cmd, SetOptions):
        raw = {f.name: getattr(cmd, f.name) for f in dataclasses.fields(cmd)}
        kept = {k: dict(v) if k == "plant_set" else v for k, v in raw.items() if v is not None}
        return to_json(kept)  # type: ignore[no-any-return]
    if isinstance(cmd, DeviceCommand):
        return {k: v for k, v in dataclasses.asdict(cmd).items() if v is not None}
    if isinstance(cmd, SetHandTarget):
        return {
            "target": None if cmd.target is None else list(cmd.target),
            **({} if cmd.stiffness is None else {"stiffness": float(cmd.stiffness)}),
        }
    return to_json(dataclasses.asdict(cmd))  # type: ignore[no-any-return]


def command_to_dict(cmd: Command) -> dict[str, Any]:
    """``{"kind": wire name, "payload": {...}}``, JSON-ready (the inverse of
    :func:`command_from_dict`)."""
    return {"kind": command_kind(cmd), "payload": command_payload(cmd)}


def command_from_dict(d: Mapping[str, Any]) -> Command:
    """The command of a :func:`command_to_dict` dict, validated (ParamError if not valid)."""
    if "kind" not in d:
        raise ParamError("kind", "missing; a command is {'kind': ..., 'payload': {...}}")
    return parse_command(str(d["kind"]), d.get("payload") or {})


@runtime_checkable
class SessionProtocol(Protocol):
    """A session any surface can drive: the headless Session and the live runtime.

    ``apply`` applies a command and returns its result (JSON-ready); ``status`` is the state
    dict of :func:`hule_viz.session.session_status` (the live runtime adds its timing keys);
    ``params`` the live parameters by name.
    """

    def apply(self, cmd: Command) -> dict[str, Any]: ...

    def status(self) -> dict[str, Any]: ...

    def params(self) -> dict[str, Any]: ...
