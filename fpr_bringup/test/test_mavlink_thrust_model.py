"""Thrust scaling of fpr_bringup.mavlink.thrust_model: both models, the clamp report, and start-up errors."""
import math

import pytest

from fpr_bringup.mavlink.thrust_model import GRAVITY, ThrustModel


def test_max_thrust_model_divides_by_full_throttle_force():
    model = ThrustModel.from_params({"model": "max_thrust", "max_thrust_N": 60.0})
    result = model.normalise(15.0)
    assert result.value == pytest.approx(0.25)
    assert not result.clamped


def test_hover_model_maps_the_weight_to_the_hover_throttle():
    model = ThrustModel.from_params({"model": "hover", "hover_throttle": 0.4, "mass_kg": 1.5})
    assert model.normalise(1.5 * GRAVITY).value == pytest.approx(0.4)
    assert model.normalise(2 * 1.5 * GRAVITY).value == pytest.approx(0.8)
    assert model.full_throttle_force_N == pytest.approx(1.5 * GRAVITY / 0.4)


@pytest.mark.parametrize(("force", "value", "unclamped"), [(90.0, 1.0, 1.5), (-6.0, 0.0, -0.1)])
def test_out_of_range_outputs_are_clamped_and_reported(force, value, unclamped):
    result = ThrustModel.from_params({"model": "max_thrust", "max_thrust_N": 60.0}).normalise(force)
    assert result.value == value
    assert result.unclamped == pytest.approx(unclamped)
    assert result.clamped


@pytest.mark.parametrize(("params", "key"), [
    ({"model": "max_thrust"}, "max_thrust_N"),
    ({"model": "max_thrust", "max_thrust_N": None}, "max_thrust_N"),
    ({"model": "hover", "mass_kg": 1.5}, "hover_throttle"),
    ({"model": "hover", "hover_throttle": 0.5}, "mass_kg"),
])
def test_a_missing_scaling_is_a_start_up_error_naming_the_key(params, key):
    with pytest.raises(ValueError, match=rf"'thrust_model\.{key}' is missing; expected a number in \["):
        ThrustModel.from_params(params)


@pytest.mark.parametrize(("params", "key"), [
    ({"model": "max_thrust", "max_thrust_N": 0.0}, "max_thrust_N"),
    ({"model": "max_thrust", "max_thrust_N": -30.0}, "max_thrust_N"),
    ({"model": "max_thrust", "max_thrust_N": 1e6}, "max_thrust_N"),
    ({"model": "max_thrust", "max_thrust_N": math.nan}, "max_thrust_N"),
    ({"model": "max_thrust", "max_thrust_N": math.inf}, "max_thrust_N"),
    ({"model": "max_thrust", "max_thrust_N": "60"}, "max_thrust_N"),
    ({"model": "max_thrust", "max_thrust_N": True}, "max_thrust_N"),
    ({"model": "hover", "hover_throttle": 1.0, "mass_kg": 1.5}, "hover_throttle"),
    ({"model": "hover", "hover_throttle": 0.0, "mass_kg": 1.5}, "hover_throttle"),
    ({"model": "hover", "hover_throttle": 0.5, "mass_kg": 0.0}, "mass_kg"),
])
def test_an_implausible_scaling_is_a_start_up_error_with_the_accepted_range(params, key):
    with pytest.raises(ValueError, match=rf"'thrust_model\.{key}' = .* (is out of range|has the wrong type); "
                                         rf"expected a number in \["):
        ThrustModel.from_params(params)


@pytest.mark.parametrize("params", [{}, {"model": "linear"}, None, "max_thrust"])
def test_an_unknown_or_absent_model_lists_the_models(params):
    with pytest.raises(ValueError, match="max_thrust, hover"):
        ThrustModel.from_params(params)


def test_errors_carry_the_callers_prefix():
    with pytest.raises(ValueError, match=r"'vehicle2\.thrust_model\.max_thrust_N' is missing"):
        ThrustModel.from_params({"model": "max_thrust"}, prefix="vehicle2.thrust_model.")


def test_an_unknown_key_is_refused_with_the_closest_name():
    with pytest.raises(ValueError, match=r"'max_thrust' \(did you mean 'max_thrust_N'\?\)"):
        ThrustModel.from_params({"model": "max_thrust", "max_thrust": 60.0})
