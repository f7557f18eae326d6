"""Classroom presets that keep their word (``assets/presets.json``).

A preset sets the live parameters (``params``: k_e [N/m], b_e [Ns/m], m_d [kg], element, K_d and
B_d as 6 diagonals, t_f [s], scenario), optionally the person's intent (``hand``: ``offset``
(3,) [m] from the hand's start, ``stiffness`` [N/m]), the plant it runs on (``plant``: a profile
of :data:`hule_viz.plant_config.PLANT_PROFILES`, with optional ``plant_set`` overrides), and
what the simulation shows when it runs to its scenario's end (``expect``: any of ``passive``,
``stable``, ``diverged`` with the value :meth:`Session.summary` reports). ``explain`` is the
text the live page shows; it says what the simulation does on the plant the preset names.

:func:`run_preset` runs one headless; :func:`check_expect` compares a summary with the preset's
``expect`` (``tests/test_presets.py`` does this for every preset).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from hule_viz.config import SessionConfig
from hule_viz.errors import ParamError
from hule_viz.plant_config import make_plant_config
from hule_viz.resources import asset_path
from hule_viz.session import Session

__all__ = [
    "EXPECT_KEYS",
    "build_session",
    "check_expect",
    "get_preset",
    "load_presets",
    "preset_config",
    "preset_session",
    "run_preset",
]

log = logging.getLogger(__name__)

EXPECT_KEYS: tuple[str, ...] = ("passive", "passive_measured", "stable", "diverged", "safety_cut")
"""Keys a preset's ``expect`` may hold (booleans of :meth:`Session.summary`; ``safety_cut``:
whether the device's safety layer cut the drives)."""

_ENV_PARAMS = ("k_e", "b_e", "m_d", "element")
_IMPEDANCE_PARAMS = ("K_d", "B_d", "f_d")
_TOP_PARAMS = ("t_f", "scenario", "controller")


def load_presets(path: Path | None = None) -> list[dict[str, Any]]:
    """Every preset of ``assets/presets.json`` (or ``path``), in file order.

    Raises:
        OSError, ValueError: the file is missing or not valid JSON.
    """
    p = path or asset_path("presets.json")
    data = json.loads(p.read_text(encoding="utf-8"))
    return [dict(pr) for pr in data["presets"]]


def get_preset(preset_id: str, presets: list[dict[str, Any]] | None = None) -> dict[str, Any]:
    """The preset with ``id`` ``preset_id``; ParamError naming ``preset`` and the valid ids."""
    presets = load_presets() if presets is None else presets
    for pr in presets:
        if pr.get("id") == preset_id:
            return pr
    valid = ", ".join(str(pr.get("id")) for pr in presets)
    raise ParamError("preset", f"unknown preset {preset_id!r}; valid: {valid}")


def preset_config(preset: Mapping[str, Any] | str) -> SessionConfig:
    """The SessionConfig a preset (or its id) describes: its params on its plant profile."""
    pr = get_preset(preset) if isinstance(preset, str) else preset
    cfg = SessionConfig(
        plant=make_plant_config(str(pr.get("plant", "ideal")), pr.get("plant_set") or {})
    )
    for key, value in dict(pr["params"]).items():
        if key in _ENV_PARAMS:
            setattr(cfg.env, key, value)
        elif key in _IMPEDANCE_PARAMS:
            value = np.asarray(value, dtype=float) if key != "f_d" else float(value)
            setattr(cfg.impedance, key, value)
        elif key in _TOP_PARAMS:
            setattr(cfg, key, value)
        elif key == "gamma":
            cfg.vdc.gamma = float(value)
        else:
            raise ParamError(f"params.{key}", "not a preset parameter")
    return cfg.validate()


def build_session(cfg: SessionConfig) -> Session:
    """The Session of ``cfg`` (its wall takes the plant's acceleration estimator)."""
    return Session(cfg)


def preset_session(preset: Mapping[str, Any] | str) -> Session:
    """A Session ready to run the preset (intent applied)."""
    pr = get_preset(preset) if isinstance(preset, str) else preset
    session = build_session(preset_config(pr))
    hand = pr.get("hand")
    if hand:
        target = session.x_start + np.asarray(hand.get("offset", (0.0, 0.0, 0.0)), dtype=float)
        session.set_hand_target(target, float(hand.get("stiffness", 300.0)))
    return session


def run_preset(preset: Mapping[str, Any] | str) -> dict[str, Any]:
    """Run the preset headless to its scenario's end; returns :meth:`Session.summary`."""
    return preset_session(preset).run()


def check_expect(preset: Mapping[str, Any], summary: Mapping[str, Any]) -> list[str]:
    """What differs between the preset's ``expect`` and ``summary`` (empty: it kept its word)."""
    out = []
    for key, want in dict(preset.get("expect", {})).items():
        if key not in EXPECT_KEYS:
            out.append(f"{key}: not an expect key (valid: {', '.join(EXPECT_KEYS)})")
        elif bool(summary.get(key)) != bool(want):
            out.append(f"{key}: expected {want}, got {summary.get(key)}")
    return out
