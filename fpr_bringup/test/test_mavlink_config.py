"""The bridge's parameters (fpr_bringup.mavlink.parameters, .config): one schema, the YAML file's names, one refusal.

The spec class itself (kinds, conversions, refusals) is tested with the other schemas in
fpr_control/test/test_parameter_spec.py."""
import pytest
import yaml

from fpr_control.common.parameter_spec import ParameterError, ParameterSpec, flatten
from fpr_bringup.mavlink.config import BridgeConfig, VehicleConfig, parameters_help, shipped_parameter_file
from fpr_bringup.mavlink.parameters import BRIDGE_SCHEMA, VEHICLE_SCHEMA
from fpr_bringup.mavlink.thrust_model import ThrustModel

KEY_HEX = "2b" * 32
THRUST = {"vehicle1.thrust_model.model": "max_thrust", "vehicle1.thrust_model.max_thrust_N": 60.0}
ONE_VEHICLE = {"vehicle_count": 1, **THRUST}


def shipped_parameters():
    document = yaml.safe_load(shipped_parameter_file().read_text())
    return flatten(document["/**"]["ros__parameters"])


def test_every_spec_is_a_parameter_spec_of_the_suite():
    for spec in [*BRIDGE_SCHEMA.values(), *VEHICLE_SCHEMA.values()]:
        assert isinstance(spec, ParameterSpec) and spec.description


def test_the_shipped_yaml_uses_exactly_the_schema_names():
    names = set(shipped_parameters())
    count = shipped_parameters()["vehicle_count"]
    vehicle_names = {f"vehicle{n}.{key}" for n in range(1, count + 1) for key in VEHICLE_SCHEMA}
    assert names - set(BRIDGE_SCHEMA) <= vehicle_names  # nothing the schema does not know
    assert set(BRIDGE_SCHEMA) <= names  # every top-level key is in the file, with its value
    for key, spec in BRIDGE_SCHEMA.items():
        if spec.default is not None:
            assert shipped_parameters()[key] == spec.default, key


def test_the_shipped_yaml_builds_three_sitl_vehicles():
    config = BridgeConfig.from_parameters(shipped_parameters())
    assert [vehicle.connection for vehicle in config.vehicles] == [
        "udpin:127.0.0.1:14540", "udpin:127.0.0.1:14541", "udpin:127.0.0.1:14542"]
    assert [vehicle.system_id for vehicle in config.vehicles] == [1, 2, 3]
    assert all(vehicle.thrust_model.model == "hover" for vehicle in config.vehicles)
    assert config.vehicles[0].thrust_model.full_throttle_force_N == pytest.approx(2.433 * 9.81 / 0.60)


def test_defaults_fit_px4_multi_vehicle_sitl():
    config = BridgeConfig.from_parameters({
        "vehicle_count": 3, **{f"vehicle{n}.{key.split('.', 1)[1]}": value for n in (1, 2, 3)
                               for key, value in THRUST.items()}})
    assert [vehicle.connection for vehicle in config.vehicles] == [
        "udpin:127.0.0.1:14540", "udpin:127.0.0.1:14541", "udpin:127.0.0.1:14542"]
    assert [vehicle.system_id for vehicle in config.vehicles] == [1, 2, 3]
    assert config.setpoint_rate_hz == 50.0 and config.stream_before_offboard_s == 1.2


def test_from_parameters_reads_keys_and_signing(tmp_path):
    key_file = tmp_path / "key.hex"
    key_file.write_text(KEY_HEX)
    config = BridgeConfig.from_parameters({
        "vehicle_count": 1, "setpoint_rate_hz": 100, "failsafe_action": "hold", "command_attempts": 2,
        "vehicle1.connection": "udpout:127.0.0.1:14580", "vehicle1.system_id": 4,
        "vehicle1.signing_key_file": str(key_file), "vehicle1.thrust_model.model": "hover",
        "vehicle1.thrust_model.hover_throttle": 0.5, "vehicle1.thrust_model.mass_kg": 2.0})
    assert config.setpoint_rate_hz == 100.0 and config.failsafe_action == "hold" and config.command_attempts == 2
    assert isinstance(config.command_attempts, int)
    assert config.vehicles[0].connection == "udpout:127.0.0.1:14580" and config.vehicles[0].system_id == 4
    assert config.vehicles[0].signing_key == bytes.fromhex(KEY_HEX)
    assert config.vehicles[0].thrust_model.full_throttle_force_N == pytest.approx(2.0 * 9.81 / 0.5)


def test_the_global_signing_key_serves_vehicles_without_their_own(tmp_path):
    key_file = tmp_path / "key.hex"
    key_file.write_text(KEY_HEX)
    config = BridgeConfig.from_parameters({**ONE_VEHICLE, "signing_key_file": str(key_file)})
    assert config.vehicles[0].signing_key == bytes.fromhex(KEY_HEX)
    assert BridgeConfig.from_parameters(ONE_VEHICLE).vehicles[0].signing_key is None


@pytest.mark.faults
@pytest.mark.parametrize(("changes", "message"), [
    ({"setpoint_rate_hz": 1000}, r"'setpoint_rate_hz' = 1000 is out of range; expected a number in \[5.0, 250.0\]"),
    ({"setpoint_rate_hz": 1.0}, r"'setpoint_rate_hz' = 1.0 is out of range"),
    ({"command_stale_ms": -5}, r"'command_stale_ms' = -5 is out of range"),
    ({"stream_before_offboard_s": 0.5}, r"'stream_before_offboard_s' = 0.5 is out of range; expected a number in \[1"),
    ({"command_attempts": 1.5}, r"'command_attempts' = 1.5 has the wrong type; expected an integer in \[1, 10\]"),
    ({"setpoint_mode": "rates"}, r"'setpoint_mode' = 'rates' is not accepted; expected one of attitude, attitude_"),
    ({"failsafe_action": "rtl"}, r"'failsafe_action' = 'rtl' is not accepted; expected one of land, hold"),
    ({"max_tilt_rad": "big"}, r"'max_tilt_rad' = 'big' has the wrong type; expected a number"),
    ({"configure_streams": "yes"}, r"'configure_streams' = 'yes' has the wrong type; expected true or false"),
    ({"frame_id": ""}, r"'frame_id' = '' is not accepted; expected a non-empty string"),
    ({"telemetry_rate_hz": 0.0}, r"'telemetry_rate_hz' = 0.0 is out of range"),
    ({"source_system": 1}, r"'source_system' = 1 equals a vehicle's system_id"),
    ({"arm_max_heartbeat_age_s": 5.0}, r"'arm_max_heartbeat_age_s' = 5.0 must not exceed"),
    ({"setpont_rate_hz": 50}, r"unknown parameter .*'setpont_rate_hz' \(did you mean 'setpoint_rate_hz'\?\)"),
    ({"vehicle_count": 0}, r"'vehicle_count' = 0 is out of range; expected an integer in \[1, 3\]"),
    ({"vehicle_count": 2, "vehicle2.thrust_model.model": "max_thrust", "vehicle2.thrust_model.max_thrust_N": 60.0,
      "vehicle2.system_id": 1}, r"'vehicle2.system_id' = 1 is used by more than one vehicle"),
    ({"vehicle_count": 2}, r"'vehicle2.thrust_model' is missing: every vehicle needs a thrust scaling"),
    ({"vehicle1.thrust_model.model": "linear"}, r"'vehicle1.thrust_model.model' = 'linear' is not accepted"),
    ({"vehicle1.thrust_model.max_thrust_N": None}, r"'vehicle1.thrust_model.max_thrust_N' is missing; expected a num"),
    ({"vehicle1.thrust_model.max_thrust_N": 0.01}, r"'vehicle1.thrust_model.max_thrust_N' = 0.01 is out of range"),
    ({"vehicle1.system_id": 256}, r"'vehicle1.system_id' = 256 is out of range; expected an integer in \[1, 255\]"),
    ({"vehicle1.connection": ""}, r"'vehicle1.connection' = '' is not accepted"),
    ({"vehicle1.conection": "udpin:0.0.0.0:1"}, r"unknown parameter .*'vehicle1.conection' \(did you mean"),
    ({"vehicle2.connection": "udpin:0.0.0.0:1"}, r"unknown parameter .*'vehicle2.connection'"),  # count is 1
    ({"vehicle1.failsafe_hover_force_N": 500.0},
     r"'vehicle1.failsafe_hover_force_N' = 500.0 is out of range; expected a number in \[0.0, 60.0\]"),
])
def test_bad_configuration_is_refused_with_the_key_and_range(changes, message):
    with pytest.raises(ParameterError, match=message):
        BridgeConfig.from_parameters({**ONE_VEHICLE, **changes})


@pytest.mark.faults
def test_a_bad_signing_key_file_names_its_parameter(tmp_path):
    key_file = tmp_path / "short.hex"
    key_file.write_text("abcd")
    with pytest.raises(ParameterError, match=r"'vehicle1.signing_key_file' = .*short.hex.*32 bytes"):
        BridgeConfig.from_parameters({**ONE_VEHICLE, "vehicle1.signing_key_file": str(key_file)})
    with pytest.raises(ParameterError, match=r"parameter 'signing_key_file' = .*missing.hex"):
        BridgeConfig.from_parameters({**ONE_VEHICLE, "signing_key_file": str(tmp_path / "missing.hex")})


@pytest.mark.faults
@pytest.mark.parametrize(("key", "misspelt", "unknown", "closest"), [
    ("failsafe_hover_s", "failsafe_hover_sec", "failsafe_hover_sec", "failsafe_hover_s"),
    ("vehicle2.thrust_model", "thrust_modle", "vehicle2.thrust_modle.model", "vehicle2.thrust_model.model"),
])
def test_a_misspelt_key_of_the_shipped_file_is_refused_naming_the_closest(key, misspelt, unknown, closest):
    """Issue 25: the misspelt key used to leave the default in force without a word."""
    tree = yaml.safe_load(shipped_parameter_file().read_text())["/**"]["ros__parameters"]
    *groups, leaf = key.split(".")
    parent = tree
    for group in groups:
        parent = parent[group]
    parent[misspelt] = parent.pop(leaf)
    with pytest.raises(ParameterError) as refusal:
        BridgeConfig.from_parameters(flatten(tree))
    assert f"'{unknown}' (did you mean '{closest}'?)" in str(refusal.value)


def test_a_directly_built_config_is_validated_by_the_same_schema():
    model = ThrustModel.from_params({"model": "max_thrust", "max_thrust_N": 60.0})
    with pytest.raises(ParameterError, match=r"'setpoint_rate_hz' = 1000 is out of range"):
        BridgeConfig(vehicles=(VehicleConfig("udpin:127.0.0.1:0", 1, model),), setpoint_rate_hz=1000)
    with pytest.raises(ParameterError, match=r"'vehicle1.component_id' = 0 is out of range"):
        BridgeConfig(vehicles=(VehicleConfig("udpin:127.0.0.1:0", 1, model, component_id=0),))
    with pytest.raises(ParameterError, match=r"'vehicle1.thrust_model' is missing"):
        BridgeConfig(vehicles=(VehicleConfig("udpin:127.0.0.1:0", 1, None),))


def test_the_help_lists_every_parameter_with_what_it_accepts():
    text = parameters_help()
    for key, spec in BRIDGE_SCHEMA.items():
        assert f"  {key}: {spec.accepted()}" in text
    for key, spec in VEHICLE_SCHEMA.items():
        assert f"  vehicleN.{key}: {spec.accepted()}" in text
