"""RobotParameters: the paper's defaults, the shipped YAML, and refusal of bad values with a message naming the key."""
from pathlib import Path

import numpy as np
import pytest
import yaml

from fpr_control.common.parameters import (PARAMETER_SCHEMA, PLANT_OVERRIDE_KEYS, TUNABLE_KEYS, ParameterError,
                                           RobotParameters, check_plant_overrides, plant_parameters)

PARAMS_YAML = Path(__file__).resolve().parents[2] / "fpr_control" / "config" / "params.yaml"


def test_defaults_are_the_papers_values(params):
    assert (params.platform_radius, params.leg_length) == (0.1, 0.8)
    assert (params.platform_mass, params.leg_mass, params.drone_mass) == (1.0, 0.6, 1.5)
    assert params.platform_inertia == (0.03, 0.03, 0.05)
    assert params.leg_inertia == (1e-5, 0.01, 0.01)
    assert params.drone_inertia == (0.015, 0.015, 0.03)
    assert (params.kp, params.kd, params.smc_lambda, params.smc_ks, params.smc_eps) == (4, 4, 15, 10, 1)
    assert params.drag == (1.0, 1.0, 1.0) and params.noise_amplitude == 1e-2
    assert params.dt == 1e-3


def test_shipped_yaml_holds_every_key_and_the_defaults():
    loaded = RobotParameters.from_yaml(PARAMS_YAML)
    assert loaded == RobotParameters()
    assert set(RobotParameters().to_flat()) == set(PARAMETER_SCHEMA)


def test_the_paper_controller_file_turns_the_three_additions_off_and_nothing_else():
    paper = RobotParameters.from_yaml(PARAMS_YAML, PARAMS_YAML.with_name("paper_controller.yaml"))
    assert RobotParameters().differences(paper) == ["control.feedback_smoothing_s", "control.observer_gain",
                                                    "control.attitude_observer_gain"]
    assert (paper.feedback_smoothing, paper.observer_gain, paper.attitude_observer_gain) == (0.0, 0.0, 0.0)
    assert paper.drag_model == (0.0, 0.0, 0.0)


def test_overlays_replace_their_keys_in_turn_and_an_unknown_key_is_refused(tmp_path):
    first, second, typo = tmp_path / "first.yaml", tmp_path / "second.yaml", tmp_path / "typo.yaml"
    first.write_text("/**:\n  ros__parameters:\n    control: {kp: 6.0, kd: 5.0}\n")
    second.write_text("/**:\n  ros__parameters:\n    control: {kp: 7.0}\n")
    typo.write_text("/**:\n  ros__parameters:\n    control: {kpp: 7.0}\n")
    layered = RobotParameters.from_yaml(PARAMS_YAML, first, second)
    assert (layered.kp, layered.kd) == (7.0, 5.0) and RobotParameters().differences(layered) == ["control.kp",
                                                                                             "control.kd"]
    with pytest.raises(ParameterError, match=r"unknown parameter in the parameter file .*typo.yaml: 'control.kpp' "
                                             r"\(did you mean 'control.kp'\?\)"):
        RobotParameters.from_yaml(PARAMS_YAML, typo)
    with pytest.raises(ParameterError, match="is missing"):   # an overlay alone is not a parameter file
        RobotParameters.from_yaml(second)


def _write(tmp_path, flat):
    tree = {}
    for name, value in flat.items():
        node = tree
        *groups, leaf = name.split(".")
        for group in groups:
            node = node.setdefault(group, {})
        node[leaf] = value
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": tree}}))
    return path


@pytest.mark.parametrize("key, value, words", [
    ("drone.mass", -1.5, "out of range"),
    ("geometry.leg_length", 0.05, "must exceed geometry.platform_radius"),
    ("control.kp", -4.0, "out of range"),
    ("platform.inertia", [0.03, 0.03], "wrong type"),
    ("control.smc_lambda", "fifteen", "wrong type"),
    ("leg.mass", True, "wrong type"),
    ("disturbance.drag", [1.0, float("nan"), 1.0], "out of range"),
    ("actuator.thrust_gain", [1.0, 0.0, 1.0], "out of range"),
    ("sensing.drop_probability", 1.5, "out of range"),
    ("wind.turbulence_length", [10.0, 10.0], "wrong type"),
])
def test_bad_values_are_refused_naming_the_key(tmp_path, key, value, words):
    flat = RobotParameters().to_flat()
    flat[key] = value
    with pytest.raises(ParameterError) as error:
        RobotParameters.from_yaml(_write(tmp_path, flat))
    assert words in str(error.value)
    assert key.split(".")[0] in str(error.value)


def test_missing_key_is_refused(tmp_path):
    flat = RobotParameters().to_flat()
    del flat["control.kd"]
    with pytest.raises(ParameterError, match=r"parameter 'control.kd' is missing; expected .*\(0.0, 10000.0\]"):
        RobotParameters.from_yaml(_write(tmp_path, flat))


def test_file_without_shared_block_is_refused(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("simulator:\n  ros__parameters: {}\n")
    with pytest.raises(ParameterError, match="no '/\\*\\*: ros__parameters:' block"):
        RobotParameters.from_yaml(path)


@pytest.mark.parametrize("typo, closest", [
    ("control.feedbak_smoothing_s", "control.feedback_smoothing_s"),
    ("drone.mas", "drone.mass"),
    ("disturbance.noise_amplitud", "disturbance.noise_amplitude"),
    ("failsafe.hover_s", None),
])
def test_an_unknown_key_in_the_shared_block_is_refused_naming_the_closest(tmp_path, typo, closest):
    flat = RobotParameters().to_flat()
    flat[typo] = 0.1
    with pytest.raises(ParameterError) as error:
        RobotParameters.from_yaml(_write(tmp_path, flat))
    message = str(error.value)
    assert f"unknown parameter in the shared parameters: '{typo}'" in message
    assert (f"did you mean '{closest}'?" in message) if closest else "did you mean" not in message


def test_the_kernel_record_holds_every_number_under_its_attribute_name():
    params = RobotParameters(kp=3.5, drag_model=(0.1, 0.2, 0.3), control_rate_hz=500.0)
    record = params.record()
    assert record.shape == (1,)
    assert set(record.dtype.names) == {spec.attribute for spec in PARAMETER_SCHEMA.values() if spec.kind == "number"}
    assert PARAMETER_SCHEMA["tool.geometry"].kind == "choice"   # a word: no kernel reads it
    assert record[0]["kp"] == 3.5 and record[0]["control_rate_hz"] == 500.0
    np.testing.assert_array_equal(record[0]["drag_model"], [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(record[0]["platform_inertia"], RobotParameters().platform_inertia)


def test_the_estimators_joint_offset_is_a_belief_of_its_own_apart_from_the_worlds():
    """control.joint_offset_model is the controllers' (like control.drag_model); drone.joint_offset the plant's."""
    shared = RobotParameters.from_yaml(PARAMS_YAML)
    assert shared.joint_offset_model == shared.joint_offset == (0.0, 0.0, 0.0)
    assert "drone.joint_offset" in PLANT_OVERRIDE_KEYS and "control.joint_offset_model" not in PLANT_OVERRIDE_KEYS
    plant = plant_parameters(shared, {"drone.joint_offset": [0.0, 0.0, 0.01]})
    assert plant.joint_offset == (0.0, 0.0, 0.01) and plant.joint_offset_model == (0.0, 0.0, 0.0)
    with pytest.raises(ParameterError, match=r"control.joint_offset_model \(controller parameters"):
        check_plant_overrides({"control.joint_offset_model": [0.0, 0.0, 0.01]})


def test_an_unknown_key_of_a_plant_override_is_refused_naming_the_closest():
    with pytest.raises(ParameterError, match=r"unknown parameter in the shared parameters of world.yaml: "
                                             r"'drone.joint_ofset' \(did you mean 'drone.joint_offset'\?\)"):
        check_plant_overrides({"drone.joint_ofset": [0.0, 0.0, 0.01]}, "world.yaml")


def test_the_true_world_of_a_real_robot_is_the_plants_only_and_off_by_default():
    """actuator.*, sensing.* and wind.*: plant override keys, never tuned live, and the defaults are off."""
    new = [name for name in PARAMETER_SCHEMA if name.split(".")[0] in ("actuator", "sensing", "wind")]
    assert len(new) == 14 and set(new) <= set(PLANT_OVERRIDE_KEYS) and not set(new) & set(TUNABLE_KEYS)
    defaults = RobotParameters()
    assert defaults.actuator_time_constant == (0.0,) * 3 and defaults.actuator_thrust_gain == (1.0,) * 3
    assert defaults.actuator_torque_gain == (1.0,) * 3 and defaults.actuator_max_thrust == (0.0,) * 3
    assert (defaults.sensing_latency, defaults.sensing_rate, defaults.sensing_drone_latency,
            defaults.sensing_drone_rate, defaults.sensing_drop_probability,
            defaults.sensing_outlier_probability) == (0.0,) * 6
    assert defaults.wind_velocity == (0.0,) * 3 and defaults.turbulence_intensity == (0.0,) * 3
    with pytest.raises(ParameterError, match=r"'sensing.latency' \(did you mean 'sensing.latency_s'\?\)"):
        check_plant_overrides({"sensing.latency": 0.01}, "world.yaml")


def test_per_drone_values_follow_the_drone_count_or_are_refused():
    three = RobotParameters(drone_mass_scale=(1.0, 1.1, 0.9))
    np.testing.assert_array_equal(three.drone_masses(), 1.5 * np.array([1.0, 1.1, 0.9]))
    alike = RobotParameters(drone_count=4, drone_mass_scale=(1.1,) * 3, joint_offset_per_drone=(0.0, 0.0, 0.01) * 3)
    np.testing.assert_array_equal(alike.drone_masses(), np.full(4, 1.5 * 1.1))
    np.testing.assert_array_equal(alike.joint_offsets(), np.tile([0.0, 0.0, 0.01], (4, 1)))
    with pytest.raises(ParameterError, match="same for every drone"):
        RobotParameters(drone_count=4, drone_mass_scale=(1.0, 1.1, 0.9))
    with pytest.raises(ParameterError, match="drone_count = 3"):
        RobotParameters(drone_count=4, drag_identification_memory=1.0)
