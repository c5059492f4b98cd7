"""The suite's three parameter files (shared, MAVLink bridge, PX4 SITL): one spec class for every key, the same
one-line refusal of a misspelt key naming the closest known one, and the shipped files' values."""
import pytest
import yaml

from fpr_bringup.mavlink.config import BridgeConfig
from fpr_bringup.mavlink.parameters import BRIDGE_SCHEMA, THRUST_MODEL_SCHEMA, VEHICLE_SCHEMA
from fpr_control.common.config_files import config_path
from fpr_control.common.parameter_spec import ParameterError, ParameterSpec, flatten
from fpr_control.common.parameters import PARAMETER_SCHEMA, RobotParameters
from fpr_sim.px4.hil_config import (
    PX4_SITL_SCHEMA,
    HilConfig,
    HomePoint,
    LinkParameters,
    RotorParameters,
    SensorParameters,
)


def bridge_config(path):
    return BridgeConfig.from_parameters(flatten(yaml.safe_load(path.read_text())["/**"]["ros__parameters"]))


LOADERS = {"params.yaml": RobotParameters.from_yaml, "mavlink_bridge.yaml": bridge_config,
           "px4_sitl.yaml": HilConfig.from_yaml}


def test_every_key_of_every_schema_is_a_described_parameter_spec():
    for schema in (PARAMETER_SCHEMA, BRIDGE_SCHEMA, VEHICLE_SCHEMA, THRUST_MODEL_SCHEMA, PX4_SITL_SCHEMA):
        for name, spec in schema.items():
            assert type(spec) is ParameterSpec and spec.description and spec.accepted(), name


@pytest.mark.faults
@pytest.mark.parametrize(("file", "line", "misspelt", "unknown", "closest"), [
    ("params.yaml", "      drag_model:", "      drag_modle:", "control.drag_modle", "control.drag_model"),
    ("mavlink_bridge.yaml", "    failsafe_hover_s:", "    failsafe_hover_sec:", "failsafe_hover_sec",
     "failsafe_hover_s"),
    ("px4_sitl.yaml", "    late_after_s:", "    late_after:", "link.late_after", "link.late_after_s"),
])
def test_a_misspelt_key_is_refused_in_one_line_naming_the_closest_known_one(tmp_path, file, line, misspelt, unknown,
                                                                             closest):
    text = config_path(file, "fpr_bringup", "fpr_sim", "fpr_control").read_text()
    assert text.count(line) == 1, line
    path = tmp_path / file
    path.write_text(text.replace(line, misspelt))
    with pytest.raises(ParameterError) as refusal:
        LOADERS[file](path)
    message = str(refusal.value)
    assert f"'{unknown}' (did you mean '{closest}'?)" in message and "\n" not in message


def test_the_shipped_px4_sitl_file_gives_its_values_with_integers_as_integers():
    config = HilConfig.from_yaml(config_path("px4_sitl.yaml", "fpr_sim"))
    assert config == HilConfig(
        rotor=RotorParameters(arm_length=0.25, max_rotor_thrust=15.0, thrust_curve=0.0, drag_torque_coefficient=0.05,
                              motor_time_constant=0.02),
        sensors=SensorParameters(seed=0, imu_rate_hz=250.0, mag_rate_hz=50.0, baro_rate_hz=20.0, gps_rate_hz=10.0,
                                 state_rate_hz=50.0, accel_noise=0.02, gyro_noise=0.002, mag_noise=0.002,
                                 baro_noise=1.0, gps_position_noise=0.02, gps_velocity_noise=0.02, mag_strength=0.48,
                                 mag_inclination=1.0996, mag_declination=0.0524),
        home=HomePoint(latitude_deg=47.397742, longitude_deg=8.545594, altitude_m=488.0),
        link=LinkParameters(base_port=4560, connect_timeout_s=60.0, answer_timeout_s=2.0, late_after_s=0.05,
                            bridge_timeout_s=2.0),
        px4_parameters=(("MC_ROLL_P", 12.0), ("MC_PITCH_P", 12.0)))
    assert type(config.sensors.seed) is int and type(config.link.base_port) is int
    assert type(config.rotor.thrust_curve) is float and type(config.home.altitude_m) is float
