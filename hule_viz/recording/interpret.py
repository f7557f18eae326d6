"""Recorded events as commands (:mod:`hule_viz.commands`), and applying them at replay.

A recording's events are the commands applied to the session, each before the control step it
is logged at, in their wire form (:func:`hule_viz.commands.command_to_dict`) plus the step,
sim time, source and divergence flag. :func:`event_command` turns an event back into a
command; events of older recordings (format version 1) use the same kind names, and the two
kinds that no longer exist (``run``, ``start``) changed no state.

At replay, commands that only advance time or toggle the clock (``Step``, ``RunFor``,
``Play``, ``Pause``, ``SetOptions`` with only ``loop_scenario``) are not applied: the recorded
row count already says how far the session stepped. A session stepped by a caller (``driver``
"session") applies the others with :meth:`hule_viz.session.Session.apply`; the live loop
(``driver`` "runtime") keeps the person's hand intent itself and re-applies it after every
reset, so the replay keeps it the same way.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hule_viz.commands import (
    Command,
    Pause,
    Play,
    Reset,
    RunFor,
    SetHandTarget,
    SetOptions,
    SetParams,
    Step,
    parse_command,
)
from hule_viz.errors import ParamError
from hule_viz.recording.format import RecordingError, from_json
from hule_viz.session import Session

__all__ = [
    "LEGACY_PASSIVE_KINDS",
    "HandIntent",
    "apply_event",
    "apply_intent",
    "event_command",
    "is_passive",
    "resets_scenario",
    "settle_events",
]

LEGACY_PASSIVE_KINDS = ("run", "start")
"""Event kinds of format version 1 that are no command today; they changed no state."""
_CLOCK_KINDS = ("play", "pause", "step", "run_for")

HandIntent = list[Any]
"""The live loop's hand intent ``[target (3,) [m] or None, stiffness [N/m]]`` (mutable)."""


def is_passive(cmd: Command) -> bool:
    """True for commands that change no session state but its clock (replay skips them)."""
    if isinstance(cmd, (Step, RunFor, Play, Pause)):
        return True
    if isinstance(cmd, SetOptions):
        return cmd.scenario is None and cmd.controller is None and not cmd.rebuilds()
    return False


def resets_scenario(cmd: Command, scenario: str) -> bool:
    """True when ``cmd`` resets a session whose scenario is ``scenario``."""
    if isinstance(cmd, Reset):
        return True
    if isinstance(cmd, SetParams):
        new = cmd.values.get("scenario")
    elif isinstance(cmd, SetOptions):
        new = cmd.scenario
    else:
        return False
    return new is not None and new != scenario


def event_command(kind: str, payload: dict[str, Any] | None) -> Command | None:
    """The command of a recorded event; None for one that only advanced the clock.

    Raises:
        ParamError: the payload is not valid here (a parameter's range changed since).
        RecordingError: an unknown kind, or a device command (docs/device_port.md).
    """
    if kind in LEGACY_PASSIVE_KINDS or kind in _CLOCK_KINDS:
        return None  # run_for {} of format 1 had no duration: the rows say how far it ran
    if kind == "device":  # its forces came from a person's hand (the /device topic keeps them)
        raise RecordingError("a haptic device drove this recording's hand: a replay cannot "
                             "recompute what the device did (its stream is the /device topic)")
    try:
        cmd = parse_command(kind, from_json(dict(payload or {})))
    except ParamError as exc:
        if exc.name == "kind":
            raise RecordingError(f"unknown command {kind!r} in the recording") from exc
        raise
    return None if is_passive(cmd) else cmd


def apply_intent(session: Session, intent: HandIntent) -> None:
    """Pull the hand toward the intent's target (the live loop does so after every reset)."""
    target, stiffness = intent
    session.plant.set_intent(None if target is None else np.asarray(target, float), stiffness)


def apply_event(
    session: Session, cmd: Command, intent: HandIntent | None, *, legacy: bool = False
) -> None:
    """Apply a (non-passive) recorded command as the live loop (``intent`` kept) or a caller
    did.

    Args:
        intent: the live loop's hand intent, re-applied after every reset as the loop does;
            None for a session stepped by a caller.
        legacy: a format-1 recording of a caller's session, whose hand targets moved the hand
            without becoming part of the configuration (a reset dropped them).

    Raises:
        ParamError: the command's values are refused.
        RecordingError: the command rebuilds the session (a model or plant change), which a
            recording does not follow.
    """
    if isinstance(cmd, SetOptions) and cmd.rebuilds():
        raise RecordingError("the recording rebuilt its session (model or plant changed)")
    if isinstance(cmd, SetHandTarget) and (intent is not None or legacy):
        stiffness = cmd.stiffness
        if stiffness is None:
            stiffness = intent[1] if intent is not None else 0.0
        if intent is not None:
            intent[:] = [cmd.target, float(stiffness)]
        target = None if cmd.target is None else np.asarray(cmd.target, float)
        session.plant.set_intent(target, float(stiffness))
        return
    scenario = session.cfg.scenario
    session.apply(cmd)
    if intent is not None and resets_scenario(cmd, scenario):
        apply_intent(session, intent)


def settle_events(events: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The events of a recording in replay order: sorted by step (stable: arrival order kept),
    without the provisional resets (``auto``) that a command at the same step ``explains``,
    and without those two bookkeeping flags."""
    explained = {int(ev["step"]) for ev in events if ev.get("explains")}
    out = []
    for ev in sorted(events, key=lambda e: int(e["step"])):
        if ev.get("auto") and int(ev["step"]) in explained:
            continue
        out.append({k: v for k, v in ev.items() if k not in ("auto", "explains")})
    return out
