"""Plant profiles and fields: one source of truth, bad input refused naming the field."""

from __future__ import annotations

import dataclasses
import math

import pytest

from hule_viz.errors import ParamError
from hule_viz.plant_config import (
    PLANT_PROFILES,
    PlantConfig,
    make_plant_config,
    parse_plant_set,
    plant_fields,
)


def test_ideal_profile_is_the_defaults() -> None:
    assert PLANT_PROFILES["ideal"] == {}
    assert make_plant_config("ideal") == PlantConfig()
    assert make_plant_config().profile == "ideal"


def test_every_profile_is_valid_and_inside_the_field_ranges() -> None:
    fields = plant_fields()
    for name, values in PLANT_PROFILES.items():
        cfg = make_plant_config(name)
        assert cfg.profile == name
        for key, value in values.items():
            assert getattr(cfg, key) == value
            rng = fields[key]["range"]
            if rng is not None:
                assert rng[0] <= value <= rng[1], (name, key)


def test_fields_come_from_the_dataclass_metadata() -> None:
    fields = plant_fields()
    names = {f.name for f in dataclasses.fields(PlantConfig)} - {"profile"}
    assert set(fields) == names
    for name, meta in fields.items():
        assert set(meta) >= {"unit", "range", "default", "doc"}, name
        assert meta["default"] == getattr(PlantConfig(), name)
        assert meta["doc"]
        if meta["range"] is None:
            assert meta["default"] in meta["choices"]
        else:
            lo, hi = meta["range"]
            assert lo <= meta["default"] <= hi, name


def test_overrides_apply_on_top_of_a_profile() -> None:
    cfg = make_plant_config("able", {"delay": 3, "accel_estimator": "kalman"})
    assert cfg.delay == 3 and isinstance(cfg.delay, int)
    assert cfg.accel_estimator == "kalman"
    assert cfg.k_j == PLANT_PROFILES["able"]["k_j"]


@pytest.mark.parametrize(
    ("profile", "overrides", "name", "text"),
    [
        ("nope", {}, "plant", "ideal, able"),
        ("ideal", {"nope": 1}, "nope", "tau_a"),
        ("ideal", {"tau_a": "fast"}, "tau_a", "not a number"),
        ("ideal", {"tau_a": math.nan}, "tau_a", "not finite"),
        ("ideal", {"tau_a": 1.0}, "tau_a", "[0, 0.01] s"),
        ("ideal", {"delay": 1.5}, "delay", "not an integer"),
        ("ideal", {"v_max": 0.0}, "v_max", "(0, 1000]"),
        ("ideal", {"accel_estimator": "guess"}, "accel_estimator", "accelerometer"),
        ("ideal", {"vel_filter_hz": 6000.0}, "vel_filter_hz", "[0, 5000] Hz"),
    ],
)
def test_bad_input_names_the_field_and_its_range(
    profile: str, overrides: dict[str, object], name: str, text: str
) -> None:
    with pytest.raises(ParamError) as exc:
        make_plant_config(profile, overrides)
    assert exc.value.name == name
    assert text in str(exc.value)


def test_parse_plant_set() -> None:
    assert parse_plant_set(["delay=2", " tau_a = 3e-4 ", "accel_estimator=kalman"]) == {
        "delay": 2.0,
        "tau_a": 3e-4,
        "accel_estimator": "kalman",
    }
    with pytest.raises(ParamError) as exc:
        parse_plant_set(["delay"])
    assert exc.value.name == "plant_set"
    with pytest.raises(ParamError) as exc:
        parse_plant_set(["k_j=stiff"])
    assert exc.value.name == "k_j"
    with pytest.raises(ParamError) as exc:
        parse_plant_set(["k_j=-1"])
    assert exc.value.name == "k_j" and "out of range" in str(exc.value)


def test_validate_names_the_field() -> None:
    cfg = PlantConfig(k_cuff=-1.0)
    with pytest.raises(ParamError) as exc:
        cfg.validate()
    assert exc.value.name == "k_cuff"
