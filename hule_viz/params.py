"""The parameter table: every parameter's name, unit, range, doc, place and surfaces.

One table (:data:`TABLE`) drives every surface: validation (:func:`validate_param`), the
command line's flags (``hule_viz.cli.common.add_session_args``), the mapping to and from the
configuration (:func:`hule_viz.config.apply_params`, :func:`hule_viz.config.params_of`), the
live-parameter list (:func:`live_params`), the command model (:mod:`hule_viz.commands`) and
the schemas the HTTP API and the page build their fields and sliders from
(:func:`param_schema`). Adding a parameter means adding one :class:`ParamSpec` here. The
``controller`` parameter's choices are the controller registry's names
(:mod:`hule_viz.control.registry`), kept current when a controller is registered.

The paper's symbols are used as names: ``k_e`` (wall stiffness, eq. 28), ``b_e`` (virtual
damping, eq. 31 n = 2), ``m_d`` (varying virtual mass, eq. 29), ``K_d`` and ``B_d`` (the desired
impedance, eq. 20, 6-element diagonals: x, y, z, rx, ry, rz), ``gamma`` (NAL gain, Lemma 1).

The plant's fields are described by :func:`hule_viz.plant_config.plant_fields` (their one
source): the table reaches all of them through ``plant`` (a profile of
:data:`~hule_viz.plant_config.PLANT_PROFILES`) and ``plant_set`` (field overrides), and gives
two of them their own flags (``--delay``, ``--counts``) with the unit, range and doc taken from
there.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal, get_args

import numpy as np

from hule_viz.control.registry import controller_names, on_registry_change
from hule_viz.errors import ParamError
from hule_viz.plant_config import PLANT_PROFILES, make_plant_config, plant_fields

__all__ = [
    "HAND_TARGET_LIMIT",
    "TABLE",
    "Element",
    "ModelName",
    "ParamError",
    "ParamSpec",
    "Scenario",
    "live_params",
    "param_schema",
    "plant_spec",
    "validate_param",
    "validate_params",
]

Element = Literal["none", "damping", "mass", "tdpa"]
"""Damping element of the virtual wall: none, damping b_e (eq. 31, n = 2), varying mass m_d
(eq. 29), or the TDPA passivity controller (the ``element`` parameter's choices)."""

Scenario = Literal["wall", "square", "free"]
"""The scenario (the ``scenario`` parameter's choices)."""

ModelName = Literal["hule7", "paddle"]
"""The MJCF model (the ``model`` parameter's choices; :data:`hule_viz.model.MODEL_NAMES`)."""

Kind = Literal["float", "int", "vector", "choice", "bool", "profile", "overrides"]
"""How a value is checked: a number, an integer, a fixed-length vector, one of ``choices``,
true/false, a plant profile name, or a mapping of plant-field overrides."""

Effect = Literal["now", "next_reset", "resets", "switches", "rebuild", "command"]
"""When a change takes effect on a running session: at once; from the next reset; changing it
resets the session; it switches a component in place; it needs a new session (model, plant);
or it is a command's argument, not a configuration value."""


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: unit, closed range [lo, hi], size (1 = scalar), and its surfaces.

    ``path`` is its place in :class:`hule_viz.config.SessionConfig` (``"env.k_e"``; ``""`` for a
    command argument such as ``duration``). ``flags`` are its command-line flags (the first is
    the canonical one). ``live`` marks a parameter a running session accepts in ``SetParams``.
    ``optional``: None is a valid value (``z_e``: the scenario's default). ``controller``: a
    change is also handed to the controller's ``set_params`` (gains it caches).
    """

    name: str
    unit: str = ""
    lo: float = -math.inf
    hi: float = math.inf
    size: int = 1
    doc: str = ""
    allow_inf: bool = False
    """Only ``gamma``: +inf (or the string "inf") freezes adaptation."""
    kind: Kind = "float"
    choices: tuple[str, ...] = ()
    path: str = ""
    flags: tuple[str, ...] = ()
    live: bool = False
    optional: bool = False
    controller: bool = False
    effect: Effect = "now"

    def describe(self) -> str:
        """The doc, unit and valid range in one line (the text of every error and ``--help``)."""
        if self.kind in ("choice", "profile"):
            return f"{self.doc}; one of {', '.join(self.choices)}"
        if self.kind == "overrides":
            return self.doc
        if self.kind == "bool":
            return f"{self.doc} (true or false)"
        shape = "" if self.size == 1 else f" ({self.size} values)"
        fmt = "{:.0f}" if self.kind == "int" else "{:g}"
        hi = "inf" if self.allow_inf else fmt.format(self.hi)
        unit = f" [{self.unit}]" if self.unit else ""
        return f"{self.doc}{unit}, range [{fmt.format(self.lo)}, {hi}]{shape}"

    def schema(self) -> dict[str, Any]:
        """JSON-ready description: unit, range, size, kind, choices, doc, live, effect, flags."""
        out: dict[str, Any] = {
            "unit": self.unit,
            "kind": self.kind,
            "doc": self.doc,
            "live": self.live,
            "effect": self.effect,
            "flags": list(self.flags),
            "path": self.path,
        }
        if self.kind in ("float", "int", "vector"):
            out["range"] = [self.lo, "inf" if self.allow_inf else self.hi]
            out["size"] = self.size
        if self.choices:
            out["choices"] = list(self.choices)
        if self.optional:
            out["optional"] = True
        if self.kind == "overrides":
            out["fields"] = plant_fields()
        return out


def plant_spec(field: str, *, flags: tuple[str, ...] = (), name: str | None = None) -> ParamSpec:
    """The spec of plant field ``field`` (unit, range and doc from ``plant_fields()``)."""
    meta = plant_fields()[field]
    lo, hi = meta["range"]
    integer = isinstance(meta["default"], int) and not isinstance(meta["default"], bool)
    return ParamSpec(
        name or field,
        meta["unit"],
        float(lo),
        float(hi),
        doc=meta["doc"].rstrip("."),
        kind="int" if integer else "float",
        path=f"plant.{field}",
        flags=flags,
        effect="rebuild",
    )


_MAX_STEPS = 3_600_000
"""Largest ``Step`` n: one hour of control periods at 1 kHz."""

HAND_TARGET_LIMIT = 2.0
"""Largest |coordinate| of a hand target [m] (the arm reaches well under 1 m)."""

_SPECS: tuple[ParamSpec, ...] = (
    # --- the virtual wall (eq. 27-33)
    ParamSpec("k_e", "N/m", 0.0, 1e5, doc="virtual wall stiffness (eq. 28)", path="env.k_e",
              flags=("--ke",), live=True),
    ParamSpec("element", doc="damping element of the wall (none, damping b_e, varying mass m_d, "
              "tdpa)", kind="choice", choices=get_args(Element),
              path="env.element", flags=("--element",), live=True),
    ParamSpec("b_e", "Ns/m", 0.0, 500.0, doc="virtual damping (eq. 31, n = 2)", path="env.b_e",
              flags=("--be",), live=True),
    ParamSpec("m_d", "kg", 0.0, 20.0, doc="varying virtual mass (eq. 29)", path="env.m_d",
              flags=("--md",), live=True),
    ParamSpec("z_e", "m", -2.0, 2.0, doc="wall position along its normal (none: the "
              "scenario's)", path="env.z_e", live=True, optional=True),
    ParamSpec("tdpa_alpha_max", "Ns/m", 0.0, 1e4, doc="TDPA damping saturation",
              path="env.tdpa_alpha_max", live=True),
    # --- the desired impedance (eq. 20)
    ParamSpec("f_d", "N", -100.0, 100.0, doc="desired contact force along the wall normal",
              path="impedance.f_d", live=True),
    ParamSpec("K_d", "N/m, Nm/rad", 0.0, 1e5, size=6, doc="desired stiffness diagonal (eq. 20)",
              kind="vector", path="impedance.K_d", flags=("--kd",), live=True, controller=True),
    ParamSpec("B_d", "Ns/m, Nms/rad", 1e-3, 1e5, size=6, doc="desired damping diagonal "
              "(eq. 20)", kind="vector", path="impedance.B_d", flags=("--bd",), live=True,
              controller=True),
    # --- adaptation, reference, run
    ParamSpec("gamma", "-", 1e-3, 1e9, doc="NAL adaptation gain (Lemma 1; inf freezes the "
              "estimates at the nominal model)", allow_inf=True, path="vdc.gamma",
              flags=("--gamma",), live=True, controller=True),
    ParamSpec("t_f", "s", 0.2, 120.0, doc="duration of one 5th-order segment", path="t_f",
              flags=("--tf",), live=True, effect="next_reset"),
    ParamSpec("t_reg", "s", 0.0, 30.0, doc="joint regulation time", path="t_reg",
              flags=("--t-reg",), effect="next_reset"),
    ParamSpec("q_offset", "rad", -1.0, 1.0, doc="random initial joint offset the regulator "
              "removes", path="q_offset", flags=("--q-offset",), effect="next_reset"),
    ParamSpec("seed", "", 0.0, 2.0**32 - 1, doc="random seed", kind="int", path="seed",
              flags=("--seed",), effect="next_reset"),
    # --- what the session is made of
    ParamSpec("scenario", doc="wall: approach into a wall (Fig. 3-4); square: the square path "
              "of Fig. 5-7 with a wall in z; free: the square path without a wall",
              kind="choice", choices=get_args(Scenario), path="scenario",
              flags=("--scenario",), live=True, effect="resets"),
    ParamSpec("controller", doc="the controller: vdc is the paper's, impedance the classical "
              "baseline (hule-viz controllers lists each with its package)",
              kind="choice", choices=controller_names(), path="controller",
              flags=("--controller",), live=True, effect="switches"),
    ParamSpec("model", doc="MJCF model", kind="choice", choices=get_args(ModelName),
              path="model", flags=("--model",), effect="rebuild"),
    ParamSpec("plant", doc="plant profile", kind="profile", choices=tuple(PLANT_PROFILES),
              path="plant.profile", flags=("--plant",), effect="rebuild"),
    ParamSpec("plant_set", doc="plant field overrides FIELD=VALUE (hule-viz plant --json lists "
              "the fields)", kind="overrides", path="plant", flags=("--plant-set",),
              effect="rebuild"),
    plant_spec("delay", flags=("--delay",)),
    plant_spec("counts_per_rev", flags=("--counts",)),
    # --- the person's intent (eq. 22): set by SetHandTarget
    ParamSpec("hand_target", "m", -HAND_TARGET_LIMIT, HAND_TARGET_LIMIT, size=3,
              doc="hand target in world coordinates (none: relaxed)", kind="vector",
              path="human.intent_target", optional=True, effect="command"),
    ParamSpec("stiffness", "N/m", 0.0, 5000.0, doc="stiffness of the pull toward the hand "
              "target", path="human.intent_stiffness", effect="command"),
    # --- command arguments (no place in the configuration)
    ParamSpec("duration", "s", 0.0, 3600.0, doc="simulated time (default: to the end of the "
              "scenario)", flags=("--duration",), effect="command"),
    ParamSpec("n", "steps", 1.0, float(_MAX_STEPS), doc="control steps", kind="int",
              effect="command"),
    ParamSpec("loop_scenario", doc="live loop: start the scenario again at its end", kind="bool",
              effect="command"),
)  # fmt: skip

TABLE: dict[str, ParamSpec] = {spec.name: spec for spec in _SPECS}
"""Every parameter by name, in the order ``--help`` and the schemas list them."""


def _refresh_controller_choices() -> None:
    """Set the ``controller`` parameter's choices from the controller registry."""
    TABLE["controller"] = dataclasses.replace(TABLE["controller"], choices=controller_names())


on_registry_change(_refresh_controller_choices)


def live_params() -> tuple[str, ...]:
    """Names a running session accepts in ``SetParams`` (the one live-parameter list)."""
    return tuple(n for n, s in TABLE.items() if s.live)


def param_schema(names: tuple[str, ...] | None = None) -> dict[str, dict[str, Any]]:
    """``{name: ParamSpec.schema()}`` for ``names`` (default: every parameter)."""
    return {n: TABLE[n].schema() for n in (names or tuple(TABLE))}


def validate_param(name: str, value: Any) -> Any:
    """Return ``value`` checked and normalised for parameter ``name``.

    A float, an int, a (size,) float array, a choice string, a bool, a profile name, or a
    ``{field: value}`` dict of plant overrides (checked by
    :func:`hule_viz.plant_config.make_plant_config`). ``None`` only where ``optional``.

    Raises:
        ParamError: unknown name, wrong type, NaN, out of range (the message gives the range).
    """
    spec = TABLE.get(name)
    if spec is None:
        raise ParamError(name, f"unknown parameter; valid parameters: {', '.join(TABLE)}")
    if value is None and spec.optional:
        return None
    if spec.kind in ("choice", "profile"):
        if not isinstance(value, str) or value not in spec.choices:
            raise ParamError(name, f"must be one of {', '.join(spec.choices)}; got {value!r}")
        return value
    if spec.kind == "bool":
        if not isinstance(value, (bool, np.bool_)):
            raise ParamError(name, f"must be true or false, got {value!r}")
        return bool(value)
    if spec.kind == "overrides":
        if not isinstance(value, Mapping):
            raise ParamError(name, f"must be a mapping of plant fields to values, got {value!r}")
        make_plant_config("ideal", value)  # raises ParamError naming the field and its range
        fields = plant_fields()
        return {
            str(k): int(v) if isinstance(fields[k]["default"], int) else v for k, v in value.items()
        }
    if spec.kind == "vector":
        return _check_vector(spec, value)
    x = _check_scalar(spec, value)
    if spec.kind == "int":
        if not float(x).is_integer():
            raise ParamError(name, f"{value!r} is not an integer: {spec.describe()}")
        return int(x)
    return x


def _check_vector(spec: ParamSpec, value: Any) -> np.ndarray:
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        values = [value] * spec.size
    elif isinstance(value, (list, tuple, np.ndarray)):
        values = list(np.asarray(value, dtype=object).ravel())
    else:
        raise ParamError(spec.name, f"must be a number or a list of {spec.size}: {spec.describe()}")
    if len(values) != spec.size:
        raise ParamError(
            spec.name, f"needs {spec.size} values, got {len(values)}: {spec.describe()}"
        )
    return np.array([_check_scalar(spec, v) for v in values], dtype=float)


def _check_scalar(spec: ParamSpec, value: Any) -> float:
    if spec.allow_inf and value == "inf":
        return math.inf
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ParamError(spec.name, f"must be a number, got {value!r}: {spec.describe()}")
    x = float(value)
    if math.isnan(x):
        raise ParamError(spec.name, f"must not be NaN: {spec.describe()}")
    if spec.allow_inf and x == math.inf:
        return x
    if not (spec.lo <= x <= spec.hi):
        raise ParamError(spec.name, f"{x:g} is out of range: {spec.describe()}")
    return x


def validate_params(values: Mapping[str, Any]) -> dict[str, Any]:
    """Validate a mapping of parameters; the first bad one raises :class:`ParamError`."""
    return {name: validate_param(name, value) for name, value in values.items()}
