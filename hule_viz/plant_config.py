"""The sampled-data plant: sampling, encoders, delay and the device non-idealities.

Kept apart from :mod:`hule_viz.config` because it grows with the device model
(docs/theory.md, "Sampled-data plant"; docs/device.md, every non-ideality with its model,
source and range). Every field carries its unit, valid range and default in its
``dataclasses.field`` metadata, the one source of truth for :meth:`PlantConfig.validate`,
:func:`plant_fields` (the CLI's ``hule-viz plant --json``, the API, the page's sliders) and
:func:`make_plant_config`.

Two named profiles (:data:`PLANT_PROFILES`):

- ``ideal``: every default, the rigid frictionless plant that the controllers assume (eq. 13),
  sampled at T behind a ZOH with 17-bit encoders. Its results are unchanged to the bit.
- ``able``: an ABLE-like device (Garrec et al., IROS 2008), every value inside a published range
  of comparable devices (docs/device.md lists each source), calibrated on the bare device only
  (``python benchmarks/calibrate.py``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from hule_viz.errors import ParamError

__all__ = [
    "ACCEL_ESTIMATORS",
    "PLANT_PROFILES",
    "PlantConfig",
    "make_plant_config",
    "parse_plant_set",
    "plant_fields",
    "plant_table",
]

ACCEL_ESTIMATORS: tuple[str, ...] = ("filtered", "kalman", "accelerometer")
"""Acceleration estimates for the varying virtual mass (eq. 29), docs/device.md."""


def _f(
    default: Any,
    unit: str,
    lo: float | None,
    hi: float | None,
    doc: str,
    *,
    lo_open: bool = False,
    choices: tuple[str, ...] | None = None,
    internal: bool = False,
) -> Any:
    """A PlantConfig field with its metadata (unit, range, doc): the one source of truth."""
    meta = {
        "unit": unit,
        "range": None if lo is None or hi is None else (lo, hi),
        "lo_open": lo_open,
        "choices": choices,
        "doc": doc,
        "internal": internal,
    }
    return field(default=default, metadata=meta)


@dataclass(kw_only=True)
class PlantConfig:
    """Sampled-data plant and device non-idealities (docs/theory.md; docs/device.md).

    The defaults are the ``ideal`` profile. Per-joint quantities of the 7-DoF model (k_j, c_j,
    friction) are given for a joint of the largest torque limit (the 60 N m shoulder joints)
    and scaled to every other joint by its torque limit tau_max,i / 60 N m: a smaller drive has a
    proportionally thinner screw and cable (assumption, docs/device.md). On the 1-DoF paddle the
    same k_j, c_j apply to its slide joint in N/m and N s/m.
    """

    profile: str = _f(
        "ideal", "", None, None, "Name of the profile these values started from.", internal=True
    )
    T: float = _f(1e-3, "s", 1e-4, 0.05, "Control and wall sample period (the paper: 1 ms).")
    substeps: int = _f(10, "", 1, 1000, "Physics steps per control period (step = T/substeps).")
    counts_per_rev: int = _f(
        2**17, "counts/rev", 0, 2**31 - 1,
        "Encoder resolution (17-bit absolute encoder; assumption); 0 = no quantization.",
    )  # fmt: skip
    linear_resolution: float = _f(
        1e-6, "m/count", 1e-9, 1e-2,
        "Encoder resolution of slide joints (the paddle; 1 um linear scale, assumption), "
        "used when counts_per_rev > 0.",
    )  # fmt: skip
    vel_filter_hz: float = _f(
        0.0, "Hz", 0.0, 5000.0,
        "Cut-off of the first-order low-pass on the backward-difference joint velocity; "
        "0 = unfiltered. Discretised exactly (a = 1 - exp(-2 pi f T)): above the Nyquist "
        "frequency 0.5/T it passes nearly everything.",
    )  # fmt: skip
    delay: int = _f(
        0, "samples", 0, 100,
        "Measurement delay d of the encoder readings (able: 2 = one sample of "
        "read-compute-write plus one of fieldbus transport, an assumption; docs/device.md).",
    )  # fmt: skip
    v_max: float = _f(
        50.0, "rad/s", 0.0, 1000.0,
        "Joint speed past which the simulation is declared diverged (> 0).", lo_open=True,
    )  # fmt: skip
    tau_a: float = _f(
        0.0, "s", 0.0, 0.01,
        "Time constant of the first-order torque (current-loop) lag, 1/(2 pi f_bw); 0 = none. "
        "Published range 0.05-0.4 ms: current loops of 0.4-3 kHz (ECP Motorlab MC4000 manual: "
        "about 400 Hz; Diolaiti et al., IEEE T-RO 2006; docs/device.md).",
    )  # fmt: skip
    k_j: float = _f(
        0.0, "N m/rad", 0.0, 1e6,
        "Transmission stiffness between motor (rotor inertia = the joint armature) and link, "
        "for a 60 N m joint (scaled by torque limit); 0 = rigid (no rotor state). Assumption "
        "(ABLE's is not published): 1e3-1e4 N m/rad puts the rotor modes at tens of Hz, the "
        "modes Diaz & Gil (IEEE T-RO 2010) find to set the critical stiffness (docs/device.md).",
    )  # fmt: skip
    compliant_joints: int = _f(
        7, "joints", 0, 7,
        "How many proximal joints (from the base) have the transmission compliance k_j; the "
        "others stay rigid (ABLE's screw-cable drives are its axes 1-4, docs/device.md).",
    )  # fmt: skip
    c_j: float = _f(
        0.0, "N m s/rad", 0.0, 100.0,
        "Transmission damping in parallel with k_j, for a 60 N m joint (scaled by torque limit).",
    )  # fmt: skip
    f_coulomb: float = _f(
        0.0, "-", 0.0, 0.2,
        "Coulomb friction of each joint as a fraction of its torque limit (LuGre model on "
        "the motor side, docs/device.md). Published 0.5-11 %: 2.3 % on a quasi-direct-drive hip "
        "exoskeleton (Yu et al. 2020), 11 % on a geared knee orthosis (docs/device.md).",
    )  # fmt: skip
    f_stiction: float = _f(
        0.0, "-", 0.0, 0.3,
        "Breakaway (static) friction as a fraction of the torque limit; 0 or <= f_coulomb = "
        "no stiction. Stribeck level f_c + (f_s - f_c) exp(-(v/v_s)^2) of the LuGre model.",
    )  # fmt: skip
    v_stribeck: float = _f(
        0.05, "rad/s", 1e-4, 10.0,
        "Stribeck velocity v_s of the stiction term (also where the LuGre bristle damping "
        "fades, Olsson et al. 1998).",
    )  # fmt: skip
    z_presliding: float = _f(
        1e-5, "rad", 1e-8, 1e-3,
        "LuGre presliding displacement z_ba = f_s / sigma0: how far the bristles deflect "
        "before the joint breaks away ([m] on a slide joint). Of the order of 1e-5 "
        "(Canudas de Wit et al., IEEE TAC 1995: sigma0 = 1e5 N/m at F_s = 1.5 N, 15 um; "
        "docs/device.md); below one encoder count (4.8e-5 rad at 17 bits). sigma0 is capped "
        "where the physics step could not integrate the bristle mode (docs/device.md).",
    )  # fmt: skip
    friction_comp: float = _f(
        0.0, "-", 0.0, 1.0,
        "Fraction of the nominal Coulomb + viscous friction that the drive compensates from "
        "the encoder velocity, added before saturation (0 = none, 1 = all).",
    )  # fmt: skip
    k_cuff: float = _f(
        0.0, "N/m", 0.0, 1e6,
        "Strap / soft-tissue stiffness between each arm cuff and the arm segment (three "
        "translations); 0 = rigid strap. Upper-arm interface: 2.1-4.5 N/mm (Schiebl et al., "
        "Sensors 25(15):4605, 2025; docs/device.md).",
    )  # fmt: skip
    c_cuff: float = _f(
        0.0, "N s/m", 0.0, 1000.0,
        "Strap / soft-tissue damping per translation of each cuff (assumption, docs/device.md).",
    )  # fmt: skip
    k_grip: float = _f(
        2000.0, "N/m", 1.0, 1e5,
        "Grip / palm stiffness K_h between hand and handle (eq. 22; models/hule7.xml).",
    )  # fmt: skip
    b_hand: float = _f(
        8.0, "N s/m", 0.0, 1000.0,
        "Hand damping B_h to ground behind the grip, per axis (eq. 22; Tsuji et al. 1995).",
    )  # fmt: skip
    fs_cutoff_hz: float = _f(
        0.0, "Hz", 0.0, 5000.0,
        "Cut-off of the handle force sensor's first-order low-pass; 0 = none (able: 200 Hz, an "
        "assumption, docs/device.md).",
    )  # fmt: skip
    fs_delay: int = _f(0, "samples", 0, 10, "Handle force sensor delay.")
    fs_noise: float = _f(
        0.0, "N", 0.0, 100.0, "Standard deviation of the force sensor's Gaussian noise.",
    )  # fmt: skip
    accel_estimator: str = _f(
        "filtered", "", None, None,
        "Acceleration estimate of the varying virtual mass (eq. 29): filtered (double "
        "difference + low-pass), kalman (steady-state Kalman filter on the sampled penetration, "
        "white-jerk model), accelerometer (true handle acceleration + noise and bias).",
        choices=ACCEL_ESTIMATORS,
    )  # fmt: skip
    kalman_jerk: float = _f(
        2000.0, "m/s^3", 1e-3, 1e9, "Jerk standard deviation of the kalman estimator's model.",
    )  # fmt: skip
    kalman_pos_noise: float = _f(
        1e-5, "m", 1e-9, 1e-2, "Measurement noise of the kalman estimator (std, penetration).",
    )  # fmt: skip
    accel_noise: float = _f(
        0.0, "m/s^2", 0.0, 100.0,
        "Accelerometer noise (std per sample); ADXL345 class: 290 ug/sqrt(Hz), about 0.08 m/s^2 "
        "rms over 500 Hz (data sheet).",
    )  # fmt: skip
    accel_bias: float = _f(
        0.0, "m/s^2", -10.0, 10.0,
        "Accelerometer bias along the normal (ADXL350 0 g offset +-50 mg typical before "
        "calibration; data sheet).",
    )  # fmt: skip
    noise_seed: int = _f(0, "", 0, 2**31 - 1, "Seed of the sensor noise (force, accelerometer).")
    f_cut: float = _f(
        60.0, "N", 0.0, 1000.0,
        "Safety layer: handle force limit; a commanded contact force above it cuts the drives "
        "(latched until a reset; docs/device.md, 'Safety layer'). Assumption: below the 140 N "
        "quasi-static limit for the hand and palm of ISO/TS 15066.", lo_open=True,
    )  # fmt: skip
    qd_cut: float = _f(
        10.0, "rad/s", 0.0, 100.0,
        "Safety layer: joint speed limit on the encoder speed averaged over 10 ms ([m/s] on a "
        "slide joint). Assumption: about 5x the 1.8 rad/s that ABLE's published 1 m/s "
        "Cartesian speed means at the hand of a 0.55 m arm (docs/device.md).", lo_open=True,
    )  # fmt: skip
    t_sat_cut: float = _f(
        0.05, "s", 0.001, 10.0,
        "Safety layer: time a drive may stay at its torque limit before the cut (a drive's "
        "I^2 t protection in its simplest form; assumption, docs/device.md).",
    )  # fmt: skip
    b_brake: float = _f(
        2.0, "N m s/rad", 0.0, 100.0,
        "Dynamic brake of a cut drive (shorted windings) for a 60 N m joint, scaled by torque "
        "limit ([N s/m] on a slide joint). Assumption (docs/device.md).",
    )  # fmt: skip

    def validate(self) -> None:
        """Raise :class:`ParamError` naming the first invalid field and its valid range."""
        for f in dataclasses.fields(self):
            setattr(self, f.name, _check(f, getattr(self, f.name)))
        if self.profile not in PLANT_PROFILES:
            raise ParamError("profile", f"{self.profile!r}; valid: {', '.join(PLANT_PROFILES)}")

    @property
    def rigid(self) -> bool:
        """No transmission compliance (no rotor states)."""
        return self.k_j == 0.0


_FIELDS: dict[str, dataclasses.Field[Any]] = {f.name: f for f in dataclasses.fields(PlantConfig)}
_USER_FIELDS = tuple(n for n, f in _FIELDS.items() if not f.metadata["internal"])


def _range_text(f: dataclasses.Field[Any]) -> str:
    lo, hi = f.metadata["range"]
    left = "(" if f.metadata["lo_open"] else "["
    unit = f" {f.metadata['unit']}" if f.metadata["unit"] not in ("", "-") else ""
    return f"{left}{lo:g}, {hi:g}]{unit}"


def _check(f: dataclasses.Field[Any], value: Any) -> Any:
    """The validated (and int-coerced) value of field ``f``; ParamError otherwise."""
    name = f.name
    meta = f.metadata
    if meta["choices"] is not None:
        if value not in meta["choices"]:
            raise ParamError(name, f"{value!r}; valid: {', '.join(meta['choices'])}")
        return value
    if meta["range"] is None:
        if not isinstance(value, str):
            raise ParamError(name, f"must be a string, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ParamError(name, f"{value!r} is not a number; range {_range_text(f)}") from None
    if isinstance(value, float) and not math.isfinite(value):
        raise ParamError(name, f"{value!r} is not finite; range {_range_text(f)}")
    if f.type in (int, "int"):
        if float(value) != int(value):
            raise ParamError(name, f"{value!r} is not an integer; range {_range_text(f)}")
        value = int(value)
    else:
        value = float(value) if not isinstance(value, float) else value
    lo, hi = meta["range"]
    bad_lo = value <= lo if meta["lo_open"] else value < lo
    if bad_lo or value > hi:
        raise ParamError(name, f"{value:g} out of range {_range_text(f)}")
    return value


PLANT_PROFILES: dict[str, dict[str, Any]] = {
    "ideal": {},
    # ABLE-like device; each value inside its range of docs/device.md. Calibrated by
    # benchmarks/calibrate.py on the bare device only (the bare wall at 2500 and 2000 N/m,
    # t_f 5 s, not passive; the square-path tracking bounds of Fig. 5-7 kept).
    "able": {
        "delay": 2,
        "tau_a": 1e-4,
        "k_j": 5000.0,
        "c_j": 3.0,
        "compliant_joints": 4,
        "f_coulomb": 0.01,
        "z_presliding": 1e-5,
        "k_cuff": 3000.0,
        "c_cuff": 10.0,
        "fs_cutoff_hz": 200.0,
        "fs_delay": 1,
        "fs_noise": 0.05,
        "accel_estimator": "accelerometer",
        "accel_noise": 0.08,
        "accel_bias": 0.05,
    },
}
"""Named plant profiles: field overrides of the :class:`PlantConfig` defaults."""


def plant_fields() -> dict[str, dict[str, Any]]:
    """Every user-settable field: ``{"unit", "range": [lo, hi], "default", "doc"}``.

    Choice fields have ``"range": None`` and ``"choices": [...]``; a ``(lo`` open lower bound
    is marked ``"lo_open": true``.
    """
    out: dict[str, dict[str, Any]] = {}
    for name in _USER_FIELDS:
        f = _FIELDS[name]
        m = f.metadata
        entry: dict[str, Any] = {
            "unit": m["unit"],
            "range": None if m["range"] is None else list(m["range"]),
            "default": f.default,
            "doc": m["doc"],
        }
        if m["choices"] is not None:
            entry["choices"] = list(m["choices"])
        if m["lo_open"]:
            entry["lo_open"] = True
        out[name] = entry
    return out


def make_plant_config(
    profile: str = "ideal", overrides: Mapping[str, Any] | None = None
) -> PlantConfig:
    """A validated PlantConfig: profile ``profile`` with ``overrides`` on top.

    Raises:
        ParamError: unknown profile (naming the valid ones), unknown field (listing them), a
            value that is not a number, NaN, or out of its range (naming the field and range).
    """
    if profile not in PLANT_PROFILES:
        valid = ", ".join(PLANT_PROFILES)
        raise ParamError("plant", f"unknown profile {profile!r}; valid: {valid}")
    values: dict[str, Any] = dict(PLANT_PROFILES[profile])
    for key, value in (overrides or {}).items():
        if key not in _USER_FIELDS:
            raise ParamError(key, f"unknown plant field; valid: {', '.join(_USER_FIELDS)}")
        values[key] = _check(_FIELDS[key], value)
    cfg = PlantConfig(profile=profile, **values)
    cfg.validate()
    return cfg


def parse_plant_set(items: Sequence[str]) -> dict[str, float | str]:
    """``["FIELD=VALUE", ...]`` (the CLI's repeatable ``--plant-set``) -> ``{field: value}``.

    Numbers become floats (integer fields are coerced by :func:`make_plant_config`); a choice
    field keeps its string. A missing ``=`` is a ParamError naming ``plant_set``; unknown fields
    and bad values raise ParamError naming the field.
    """
    out: dict[str, float | str] = {}
    for item in items:
        if "=" not in item:
            raise ParamError("plant_set", f"{item!r} is not FIELD=VALUE")
        key, _, text = item.partition("=")
        key, text = key.strip(), text.strip()
        if key not in _USER_FIELDS:
            raise ParamError(key, f"unknown plant field; valid: {', '.join(_USER_FIELDS)}")
        f = _FIELDS[key]
        if f.metadata["range"] is None:
            out[key] = _check(f, text)
            continue
        try:
            value = float(text)
        except ValueError:
            raise ParamError(key, f"{text!r} is not a number; range {_range_text(f)}") from None
        _check(f, value)
        out[key] = value
    return out


def plant_table() -> dict[str, Any]:
    """``{"profiles": {name: {field: value}}, "fields": {field: {"unit", "range", "default",
    "doc"}}}``: every profile with the full value of every field (``hule-viz plant --json``,
    ``GET /api/plant``)."""
    fields = plant_fields()
    profiles = {
        name: {f: getattr(make_plant_config(name), f) for f in fields} for name in PLANT_PROFILES
    }
    return {"profiles": profiles, "fields": fields}
