"""Parameter validation: names, ranges, types."""

import math

import numpy as np
import pytest

from hule_viz.params import ParamError, validate_param, validate_params


@pytest.mark.parametrize(
    ("name", "value"),
    [("k_e", -1.0), ("k_e", math.nan), ("k_e", math.inf), ("k_e", 1e9), ("b_e", "x"),
     ("m_d", True), ("K_d", [1, 2, 3]), ("B_d", [0.0] * 6), ("element", "foam"), ("zz", 1.0)],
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
