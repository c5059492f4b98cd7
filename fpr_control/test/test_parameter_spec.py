"""ParameterSpec, the one spec class of every parameter file: what each kind accepts, converts and refuses, by name."""
import math

import numpy as np
import pytest

from fpr_control.common.parameter_spec import ParameterError, ParameterSpec, check_parameters, flatten


@pytest.mark.parametrize(("spec", "value", "expected"), [
    (ParameterSpec("x", "d", low=1, high=3, kind="integer"), 2.0, 2),
    (ParameterSpec("x", "d", low=0.0, high=1.0), 1, 1.0),
    (ParameterSpec("x", "d", length=3, low=-1.0, high=1.0), [0, 0.5, np.float64(-1.0)], (0.0, 0.5, -1.0)),
    (ParameterSpec("x", "d", kind="boolean"), False, False),
    (ParameterSpec("x", "d", kind="string"), "", ""),
    (ParameterSpec("x", "d", kind="name"), "world", "world"),
    (ParameterSpec("x", "d", kind="choice", choices=("a", "b")), "b", "b"),
])
def test_check_converts_accepted_values_to_their_kind(spec, value, expected):
    result = spec.check("x", value)
    assert result == expected and type(result) is type(expected)
    if spec.length:
        assert all(type(number) is float for number in result)


@pytest.mark.parametrize("value", [True, float("nan"), float("inf"), -0.1, 1.1, "0.5", None])
def test_check_refuses_what_a_number_spec_does_not_accept(value):
    with pytest.raises(ParameterError, match=r"parameter 'x'"):
        ParameterSpec("x", "d", low=0.0, high=1.0).check("x", value)


@pytest.mark.parametrize(("spec", "value", "message"), [
    (ParameterSpec("x", "d", low=0.0, low_inclusive=False, high=5.0), 0.0,
     r"^parameter 'rotor.x' = 0.0 is out of range; expected a number in \(0.0, 5.0\]$"),
    (ParameterSpec("x", "d", low=1024, high=65532, kind="integer"), 4560.5,
     r"^parameter 'rotor.x' = 4560.5 has the wrong type; expected an integer in \[1024, 65532\]$"),
    (ParameterSpec("x", "d", low=0, high=2 ** 32 - 1, kind="integer"), -1,
     r"expected an integer in \[0, 4294967295\]$"),
    (ParameterSpec("x", "d", length=3, low=0.0, high=1.0), [1.0, 2.0],
     r"= \[1.0, 2.0\] has the wrong type; expected a list of 3 numbers, each in \[0.0, 1.0\]$"),
    (ParameterSpec("x", "d", length=3, low=0.0, high=1.0), [1.0, math.nan, 1.0], r"is out of range"),
    (ParameterSpec("x", "d", kind="name"), "", r"= '' is not accepted; expected a non-empty string$"),
    (ParameterSpec("x", "d", kind="choice", choices=("land", "hold")), "rtl",
     r"= 'rtl' is not accepted; expected one of land, hold$"),
    (ParameterSpec("x", "d", kind="boolean"), "yes", r"= 'yes' has the wrong type; expected true or false$"),
    (ParameterSpec("x", "the meaning of x (m)", low=0.0, high=1.0), None,
     r"^parameter 'rotor.x' is missing; expected a number in \[0.0, 1.0\] \(the meaning of x \(m\)\)$"),
])
def test_a_refusal_is_one_line_naming_the_key_and_what_it_accepts(spec, value, message):
    with pytest.raises(ParameterError, match=message):
        spec.check("rotor.x", value)


def test_a_spec_of_unknown_kind_or_a_list_of_words_is_a_programming_error():
    with pytest.raises(ValueError, match="kind 'float'"):
        ParameterSpec("x", "d", kind="float")
    with pytest.raises(ValueError, match="only a number may be a list"):
        ParameterSpec("x", "d", length=3, kind="string")


SCHEMA = {
    "link.port": ParameterSpec("port", "a port", low=1, high=65535, kind="integer"),
    "link.timeout_s": ParameterSpec("timeout_s", "a timeout (s)", low=0.0, high=60.0, default=3.0),
}


def test_check_parameters_checks_every_key_in_the_schemas_order_and_fills_defaults():
    checked = check_parameters(flatten({"link": {"timeout_s": 2, "port": 4560.0}}), SCHEMA, "test file")
    assert list(checked.items()) == [("link.port", 4560), ("link.timeout_s", 2.0)]
    assert check_parameters({"link.port": 1}, SCHEMA, "test file")["link.timeout_s"] == 3.0


def test_check_parameters_refuses_a_missing_key_without_default_and_every_unknown_key():
    with pytest.raises(ParameterError, match=r"^parameter 'link.port' is missing"):
        check_parameters({"link.timeout_s": 1.0}, SCHEMA, "test file")
    with pytest.raises(ParameterError, match=r"^unknown parameters in the test file: 'link.prot' \(did you mean "
                                             r"'link.port'\?\), 'wind' *$"):
        check_parameters({"link.prot": 1, "link.port": 1, "wind": 2.0}, SCHEMA, "test file")
