"""Parameter validation: names, ranges, types."""

import math

import numpy as np
import pytest

from hule_viz.params import ParamError, validate_param, validate_params


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("k_e", -1.0),
        ("k_e", math.nan),
        ("k_e", math.inf),
        ("k_e", 1e9),
        ("b_e", "x"),
        ("m_d", True),
        ("K_d", [1, 2, 3]),
        ("B_d", [0.0] * 6),
        ("element", "foam"),
        ("zz", 1.0),
    ],
)
def test_bad_values_name_the_parameter(name: str, value: object) -> None:
    with pytest.raises(ParamError) as info:
        validate_param(name, value)
    assert info.value.name == name
    assert name in str(info.value)


def test_range_is_in_the_message() -> None:
    with pytest.raises(ParamError, match=r"range \[0, 100000\]"):
        validate_param("k_e", -5)


def test_vectors_and_scalars_normalise() -> None:
    assert validate_param("K_d", 10.0).tolist() == [10.0] * 6
    np.testing.assert_array_equal(validate_param("B_d", [1, 2, 3, 4, 5, 6]), [1, 2, 3, 4, 5, 6])
    assert validate_param("gamma", math.inf) == math.inf
    assert validate_params({"k_e": 2500, "element": "mass"}) == {"k_e": 2500.0, "element": "mass"}


# ---------------------------------------------------------------------------- one table
def test_every_surface_comes_from_the_table() -> None:
    from hule_viz import params
    from hule_viz.config import SessionConfig, apply_params, params_of
    from hule_viz.plant_config import make_plant_config

    live = params.live_params()
    assert live[:4] == ("k_e", "element", "b_e", "m_d") and "controller" in live
    assert "t_reg" not in live and "plant" not in live
    schema = params.param_schema()
    assert schema["k_e"]["unit"] == "N/m" and schema["k_e"]["range"] == [0.0, 1e5]
    assert schema["gamma"]["range"][1] == "inf"
    assert "delay" in schema["plant_set"]["fields"]  # every plant field, from plant_config
    assert set(params_of(SessionConfig())) == {n for n, s in params.TABLE.items() if s.path}
    cfg = apply_params(SessionConfig(), {"k_e": 2500, "plant": "able", "plant_set": {"tau_a": 0}})
    assert apply_params(SessionConfig(), params_of(cfg)).to_dict() == cfg.to_dict()
    able_delay = make_plant_config("able").delay
    assert params_of(cfg)["plant_set"] == {"tau_a": 0.0} and cfg.plant.delay == able_delay


def test_one_hand_target_limit() -> None:
    from hule_viz.params import HAND_TARGET_LIMIT

    validate_param("hand_target", [HAND_TARGET_LIMIT] * 3)
    with pytest.raises(ParamError, match="hand_target"):
        validate_param("hand_target", [0.0, 0.0, HAND_TARGET_LIMIT + 0.1])


def test_a_new_parameter_needs_the_table_only(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The proof of issue 11: one ParamSpec gives a flag, validation, the mapping to the
    configuration and back, a live command and the schema, with no other edit."""
    from hule_viz import params
    from hule_viz.cli import build_parser, session_config
    from hule_viz.commands import parse_command
    from hule_viz.config import SessionConfig, apply_params, params_of
    from hule_viz.session import Session

    spec = params.ParamSpec(
        "accel_filter_hz", "Hz", 1.0, 500.0, doc="acceleration low-pass cut-off (eq. 29)",
        path="env.accel_filter_hz", flags=("--accel-filter",), live=True,
    )  # fmt: skip
    monkeypatch.setitem(params.TABLE, spec.name, spec)
    # the command line
    args = build_parser().parse_args(["run", "--accel-filter", "80"])
    assert session_config(args).env.accel_filter_hz == 80.0
    with pytest.raises(SystemExit):
        build_parser().parse_args(["run", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert "--accel-filter ACCEL_FILTER_HZ acceleration low-pass cut-off (eq. 29) [Hz]" in help_text
    # validation, naming the parameter and its range
    with pytest.raises(ParamError, match=r"accel_filter_hz: 900 is out of range.*\[1, 500\]"):
        validate_param("accel_filter_hz", 900)
    # the mapping, both ways
    cfg = apply_params(SessionConfig(), {"accel_filter_hz": 20.0})
    assert cfg.env.accel_filter_hz == 20.0 and params_of(cfg)["accel_filter_hz"] == 20.0
    # live: the command model and a running session
    assert "accel_filter_hz" in params.live_params()
    assert params.param_schema()["accel_filter_hz"]["unit"] == "Hz"
    cmd = parse_command("set_params", {"accel_filter_hz": 30.0})
    s = Session(SessionConfig(controller="impedance"))
    s.apply(cmd)
    assert s.cfg.env.accel_filter_hz == 30.0 and s.params()["accel_filter_hz"] == 30.0


# ---------------------------------------------------------------------------- one source of choices
def test_every_choice_list_has_one_source() -> None:
    """The choices are the configuration's types and the controller registry, nothing else."""
    import typing

    from hule_viz import config, params
    from hule_viz.control import controller_names
    from hule_viz.model import MODEL_NAMES

    assert params.TABLE["controller"].choices == controller_names()
    assert params.TABLE["model"].choices == MODEL_NAMES
    for name, alias in (("element", params.Element), ("scenario", params.Scenario),
                        ("model", params.ModelName)):  # fmt: skip
        assert params.TABLE[name].choices == typing.get_args(alias)
    env = typing.get_type_hints(config.EnvConfig)
    top = typing.get_type_hints(config.SessionConfig)
    assert env["element"] is params.Element and top["scenario"] is params.Scenario
    assert top["model"] is params.ModelName and top["controller"] is str  # the registry's
    for alias in ("PARAMS", "CHOICES", "ControllerName"):
        assert not hasattr(params, alias) and not hasattr(config, alias), alias
