"""ParameterSpec.validate and resolve_parameters: types, ranges, no clamping."""

import math

import pytest
from pdsr_common.parameter_spec import ParameterSpec, resolve_parameters

RATE = ParameterSpec("rate", 1000.0, "a rate", "Hz", min_value=0.0, min_exclusive=True)
COUNT = ParameterSpec("count", 3, "a count", min_value=1, max_value=10)
FLAG = ParameterSpec("flag", False, "a flag")
MODE = ParameterSpec("mode", "a", "a mode", choices=("a", "b"))


def test_float_parameter_accepts_an_integer_and_returns_a_float():
    value = RATE.validate(80)  # YAML writes 80 for 80.0
    assert value == 80.0 and isinstance(value, float)


@pytest.mark.parametrize("value", [0.0, -1.0, math.inf, math.nan, True, "1"])
def test_float_parameter_refuses_out_of_range_non_finite_and_wrong_types(value):
    with pytest.raises(ValueError, match="'rate'"):
        RATE.validate(value)


def test_open_lower_bound_and_closed_bounds_in_the_range_text():
    assert RATE.range_text() == "(0.0, inf]"
    assert COUNT.range_text() == "[1, 10]"
    assert MODE.range_text() == "one of 'a', 'b'"


def test_integer_parameter_takes_integral_floats_and_refuses_fractions():
    assert COUNT.validate(4.0) == 4 and isinstance(COUNT.validate(4.0), int)
    with pytest.raises(ValueError, match="integer"):
        COUNT.validate(4.5)
    assert COUNT.validate(10) == 10  # the bound itself is allowed
    with pytest.raises(ValueError, match=r"outside the allowed range \[1, 10\]"):
        COUNT.validate(11)  # refused, not clamped to 10


def test_bool_and_string_parameters():
    assert FLAG.validate(True) is True
    with pytest.raises(ValueError, match="true or false"):
        FLAG.validate(1)
    assert MODE.validate("b") == "b"
    with pytest.raises(ValueError, match="not allowed"):
        MODE.validate("c")


def test_resolve_fills_defaults_and_names_the_bad_parameter():
    assert resolve_parameters((RATE, COUNT), {"count": 2}) == {"rate": 1000.0, "count": 2}
    with pytest.raises(ValueError, match="'count'"):
        resolve_parameters((RATE, COUNT), {"count": 0})
