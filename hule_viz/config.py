"""Typed configuration of one experiment (no MuJoCo state here).

Every field carries its unit. Defaults are the paper's (Hejrati & Mattila 2023, Sec. VI) where
the paper gives a number, and a documented assumption otherwise.

:func:`apply_params` and :func:`params_of` are the one mapping between the parameter table's
names (:data:`hule_viz.params.TABLE`, each with its ``path`` in :class:`SessionConfig`) and a
configuration; the command line, the HTTP API, the live loop and recordings all use them. The
choice types (:data:`~hule_viz.params.Element`, :data:`~hule_viz.params.Scenario`,
:data:`~hule_viz.params.ModelName`) are the table's, so each choice list is written once.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hule_viz.params import (
    TABLE,
    Element,
    ModelName,
    ParamError,
    Scenario,
    validate_param,
    validate_params,
)
from hule_viz.plant_config import PLANT_PROFILES, PlantConfig, make_plant_config, plant_fields

__all__ = [
    "EnvConfig",
    "HumanConfig",
    "ImpedanceConfig",
    "PlantConfig",
    "SessionConfig",
    "VdcGains",
    "apply_params",
    "params_of",
    "plant_overrides",
    "set_param",
]


def _diag(*v: float) -> np.ndarray:
    return np.array(v, dtype=float)


@dataclass(kw_only=True)
class HumanConfig:
    """The person holding the handle (eq. 22): the hand body, its intent.

    The hand's mass M_h, damping to ground B_h and grip stiffness K_h live in the MJCF (they
    are physics); here is only the person's intent: a Cartesian spring pulling the hand toward
    a target, off by default (the hand then follows the handle as a passive load).
    """

    intent_stiffness: float = 0.0
    """Stiffness of the pull toward the hand target [N/m] (0 = relaxed, no intent)."""
    intent_target: tuple[float, float, float] | None = None
    """Hand target in world coordinates [m]; None = no intent."""


@dataclass(kw_only=True)
class EnvConfig:
    """Virtual environment: a unilateral planar wall with a damping element (eq. 27-33)."""

    k_e: float = 1000.0
    """Wall stiffness [N/m] (eq. 28)."""
    element: Element = "mass"
    """Damping element: none, damping (b_e, eq. 31 n = 2), mass (m_d, eq. 29), tdpa."""
    b_e: float = 5.0
    """Virtual damping [Ns/m] (used when element = damping)."""
    m_d: float = 0.14
    """Varying virtual mass [kg] (used when element = mass)."""
    z_e: float | None = None
    """Wall position along its normal [m]; None = the scenario's default."""
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    """Outward unit normal of the wall (points from the wall into free space)."""
    accel_filter_hz: float = 50.0
    """Low-pass cut-off for the sampled acceleration used by the varying mass [Hz]."""
    tdpa_alpha_max: float = 200.0
    """TDPA passivity-controller damping saturation [Ns/m]."""
    eps_fraction: float = 0.02
    """Passivity tolerance eps as a fraction of the peak stored spring energy [-]."""
    eps_min: float = 1e-5
    """Floor of the passivity tolerance [J]."""


@dataclass(kw_only=True)
class ImpedanceConfig:
    """Desired impedance (eq. 20): diagonal K_d, B_d in the order x, y, z, rx, ry, rz."""

    K_d: np.ndarray = field(default_factory=lambda: 100.0 * _diag(2, 2, 1, 1, 1, 1))
    """Desired stiffness [N/m, N m/rad] (paper: 100 diag(2,2,1,1,1,1))."""
    B_d: np.ndarray = field(default_factory=lambda: 40.0 * _diag(1, 1, 1, 1, 1, 1))
    """Desired damping [Ns/m, N m s/rad] (paper: 40 I)."""
    f_d: float = 0.0
    """Desired contact force along the wall normal [N]."""


@dataclass(kw_only=True)
class VdcGains:
    """VDC gains (eq. 11, 15) and the NAL gain (Lemma 1); the paper's values (Sec. VI)."""

    gamma: float = 10.0
    K_D: float = 0.5
    """Rigid-body velocity-error gain K_Di (eq. 11)."""
    K_I: float = 7.0
    """Rigid-body integral gain K_Ii (eq. 11)."""
    k_d: float = 0.05
    """Actuator velocity-error gain k_di (eq. 15)."""
    k_I: float = 7.0
    """Actuator integral gain k_Ii (eq. 15)."""


@dataclass(kw_only=True)
class SessionConfig:
    """One experiment. ``validate()`` raises :class:`ParamError` naming the bad field."""

    model: ModelName = "hule7"
    scenario: Scenario = "wall"
    controller: str = "vdc"
    """A registered controller (:func:`hule_viz.control.controller_names`; ``hule-viz
    controllers`` lists them)."""
    t_f: float = 5.0
    """Duration of one 5th-order trajectory segment [s]."""
    t_reg: float = 1.0
    """Duration of the joint-space regulation to the start pose [s]."""
    q_offset: float = 0.0
    """Initial joint offset from the start pose [rad] that the regulator removes (0 = none)."""
    seed: int = 0
    plant: PlantConfig = field(default_factory=PlantConfig)
    human: HumanConfig = field(default_factory=HumanConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    impedance: ImpedanceConfig = field(default_factory=ImpedanceConfig)
    vdc: VdcGains = field(default_factory=VdcGains)
    controller_params: dict[str, Any] = field(default_factory=dict)
    """Controller-specific overrides (for baselines), by name."""

    def validate(self) -> SessionConfig:
        """Check every field against the parameter table (:mod:`hule_viz.params`); vectors are
        normalised to float arrays. Raises :class:`ParamError` naming the first bad field."""
        for spec in TABLE.values():
            if not spec.path or spec.path.startswith("plant"):
                continue  # command arguments; the plant validates itself below
            value = validate_param(spec.name, _get(self, spec.path))
            if spec.kind == "vector" and value is not None:
                _put(self, spec.path, _stored(spec.name, value))
        n = np.asarray(self.env.normal, dtype=float)
        if n.shape != (3,) or not np.all(np.isfinite(n)) or np.linalg.norm(n) < 1e-9:
            raise ParamError("normal", "must be a finite non-zero 3-vector")
        for name in ("K_D", "K_I", "k_d", "k_I"):
            v = getattr(self.vdc, name)
            if not (math.isfinite(v) and 0.0 <= v <= 1e4):
                raise ParamError(name, f"{v:g} out of range [0, 1e4]")
        self.plant.validate()
        return self

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (arrays as lists)."""

        def conv(x: Any) -> Any:
            if isinstance(x, np.ndarray):
                return x.tolist()
            if isinstance(x, dict):
                return {k: conv(v) for k, v in x.items()}
            if isinstance(x, (list, tuple)):
                return [conv(v) for v in x]
            return x

        return conv(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SessionConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise :class:`ParamError`."""
        sub = {
            "plant": PlantConfig,
            "human": HumanConfig,
            "env": EnvConfig,
            "impedance": ImpedanceConfig,
            "vdc": VdcGains,
        }
        kwargs: dict[str, Any] = {}
        top = {f.name for f in dataclasses.fields(cls)}
        for key, value in d.items():
            if key not in top:
                raise ParamError(key, f"unknown configuration key; valid: {', '.join(top)}")
            if key in sub:
                names = {f.name for f in dataclasses.fields(sub[key])}
                bad = set(value) - names
                if bad:
                    raise ParamError(f"{key}.{sorted(bad)[0]}", f"unknown; valid: {sorted(names)}")
                v = dict(value)
                for arr in ("K_d", "B_d"):
                    if arr in v:
                        v[arr] = np.asarray(v[arr], dtype=float)
                for tup in ("normal", "intent_target"):
                    if tup in v and v[tup] is not None:
                        v[tup] = tuple(v[tup])
                kwargs[key] = sub[key](**v)
            else:
                kwargs[key] = value
        return cls(**kwargs)


# ---------------------------------------------------------------------------- the mapping
def _get(cfg: SessionConfig, path: str) -> Any:
    obj: Any = cfg
    for part in path.split("."):
        obj = getattr(obj, part)
    return obj


def _put(cfg: SessionConfig, path: str, value: Any) -> None:
    *head, last = path.split(".")
    obj: Any = cfg
    for part in head:
        obj = getattr(obj, part)
    setattr(obj, last, value)


def _stored(name: str, value: Any) -> Any:
    """A validated value in the type its configuration field holds."""
    if TABLE[name].kind == "vector" and value is not None:
        arr = np.asarray(value, dtype=float)
        # the hand target is stored as a tuple; the impedance diagonals as arrays
        return tuple(float(v) for v in arr) if name == "hand_target" else arr
    return value


def set_param(cfg: SessionConfig, name: str, value: Any) -> None:
    """Store one validated value of a non-plant parameter at its place in ``cfg`` (in place).

    Raises:
        ParamError: a command argument (no place in the configuration) or a plant parameter
            (the plant is rebuilt as a whole: :func:`apply_params`).
    """
    spec = TABLE[name]
    if not spec.path or spec.path.startswith("plant"):
        raise ParamError(name, "has no single place in the configuration to set in place")
    _put(cfg, spec.path, _stored(name, value))


def plant_overrides(plant: PlantConfig) -> dict[str, Any]:
    """The fields of ``plant`` that differ from its profile's values (``plant_set``)."""
    fields = plant_fields()
    base = PLANT_PROFILES[plant.profile]
    out: dict[str, Any] = {}
    for name, meta in fields.items():
        value = getattr(plant, name)
        if value != base.get(name, meta["default"]):
            out[name] = value
    return out


def apply_params(cfg: SessionConfig, values: Mapping[str, Any]) -> SessionConfig:
    """A validated copy of ``cfg`` with ``values`` (parameter names -> values) applied.

    Every name of :data:`hule_viz.params.TABLE` that has a place in the configuration is
    accepted; ``plant`` (a profile) starts the plant again from that profile, ``plant_set``
    (``{field: value}``) and the plant fields with their own names (``delay``,
    ``counts_per_rev``) override fields on top of it. All or nothing.

    Raises:
        ParamError: unknown name, a command argument, or an invalid value (name and range).
    """
    clean = validate_params(values)
    new = copy.deepcopy(cfg)
    profile: str | None = None
    plant_set: dict[str, Any] = {}
    for name, value in clean.items():
        spec = TABLE[name]
        if not spec.path:
            raise ParamError(name, "is a command argument, not a configuration parameter")
        if spec.kind == "profile":
            profile = value
        elif spec.kind == "overrides":
            plant_set.update(value)
        elif spec.path.startswith("plant."):
            plant_set[spec.path.removeprefix("plant.")] = value
        else:
            set_param(new, name, value)
    if profile is not None or plant_set:
        keep = profile is None or profile == new.plant.profile
        base = plant_overrides(new.plant) if keep else {}
        new.plant = make_plant_config(profile or new.plant.profile, {**base, **plant_set})
    return new.validate()


def params_of(cfg: SessionConfig) -> dict[str, Any]:
    """Every configuration parameter of ``cfg`` by name (JSON-ready apart from ``inf``).

    The inverse of :func:`apply_params`: ``apply_params(SessionConfig(), params_of(cfg))``
    equals ``cfg`` in every tabled field. ``plant`` is the profile's name, ``plant_set`` the
    fields that differ from it.
    """
    out: dict[str, Any] = {}
    for name, spec in TABLE.items():
        if not spec.path:
            continue
        if spec.kind == "overrides":
            out[name] = plant_overrides(cfg.plant)
            continue
        value = _get(cfg, spec.path)
        if spec.kind == "vector" and value is not None:
            value = [float(v) for v in np.asarray(value, dtype=float)]
        out[name] = value
    return out
