"""The PX4-in-the-loop parameters (rotor, sensors, home, link, PX4's own): the `px4_sitl` block of px4_sitl.yaml.

The file is fpr_sim/config/px4_sitl.yaml. Every key of rotor, sensors, home and link is described,
ranged and required by `PX4_SITL_SCHEMA` (the suite's one spec class, `fpr_control.common.parameter_spec`);
an unknown key is refused naming the closest known one, so a typo never falls back to a default. The optional
`px4_parameters` block names PX4 parameters (NAME: number) that the launcher sets on the PX4
instances it starts (fpr_bringup.stack); PX4 owns those names, so they are checked for PX4's form (upper case,
at most 16 characters) rather than against a schema, values for being finite numbers, and the rotor geometry
is the rotor block's alone. ROS-free: the simulator node, the launcher and the tests read the same file
through `HilConfig.from_yaml`.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from fpr_control.common.parameter_spec import (ParameterError, ParameterSpec, check_parameters, flatten, integer_spec,
                                       number_spec, read_yaml_file)

__all__ = ["RotorParameters", "SensorParameters", "HomePoint", "LinkParameters", "HilConfig", "ParameterError",
           "PX4_SITL_SCHEMA"]

BLOCK = "px4_sitl"
PX4_PARAMETERS = "px4_parameters"
_PX4_NAME = re.compile(r"[A-Z][A-Z0-9_]{0,15}")
_ROTOR_OWNED = re.compile(
    r"CA_ROTOR.*|THR_MDL_FAC"
)  # set from the rotor block (fpr_sim.px4.rotor_model.px4_parameters)


@dataclass(frozen=True)
class RotorParameters:
    arm_length: float
    max_rotor_thrust: float
    thrust_curve: float
    drag_torque_coefficient: float
    motor_time_constant: float


@dataclass(frozen=True)
class SensorParameters:
    seed: int
    imu_rate_hz: float
    mag_rate_hz: float
    baro_rate_hz: float
    gps_rate_hz: float
    state_rate_hz: float
    accel_noise: float
    gyro_noise: float
    mag_noise: float
    baro_noise: float
    gps_position_noise: float
    gps_velocity_noise: float
    mag_strength: float
    mag_inclination: float
    mag_declination: float


@dataclass(frozen=True)
class HomePoint:
    latitude_deg: float
    longitude_deg: float
    altitude_m: float


@dataclass(frozen=True)
class LinkParameters:
    base_port: int
    connect_timeout_s: float
    answer_timeout_s: float
    late_after_s: float
    bridge_timeout_s: float


# Dotted key of the px4_sitl block -> spec, in the order of the YAML file; `attribute` is the field of the
# section's dataclass (_SECTIONS) that the key sets. Every key is required: none has a default.
PX4_SITL_SCHEMA: dict[str, ParameterSpec] = {
    "rotor.arm_length": number_spec("arm_length", "centre of mass to each rotor axis of the quad-X (m)", 0.0, 5.0,
                                    low_inclusive=False),
    "rotor.max_rotor_thrust": number_spec("max_rotor_thrust", "thrust of one rotor at normalised output 1 (N)",
                                          0.0, 1000.0, low_inclusive=False),
    "rotor.thrust_curve": number_spec("thrust_curve", "PX4's THR_MDL_FAC f: thrust / max = (1 - f) u + f u^2; 0 is "
                                      "linear", 0.0, 1.0),
    "rotor.drag_torque_coefficient": number_spec("drag_torque_coefficient", "reaction torque over thrust of a rotor, "
                                                 "PX4's CA_ROTORn_KM (m)", 0.0, 1.0),
    "rotor.motor_time_constant": number_spec("motor_time_constant", "first-order lag of each rotor's thrust (s)",
                                             0.0, 1.0),
    "sensors.seed": integer_spec("seed", "seed of the sensor noise generator (numpy PCG64)", 0, 2 ** 32 - 1),
    "sensors.imu_rate_hz": number_spec("imu_rate_hz", "rate of HIL_SENSOR accelerometer and gyroscope samples (Hz)",
                                       0.0, 2000.0, low_inclusive=False),
    "sensors.mag_rate_hz": number_spec("mag_rate_hz", "rate of HIL_SENSOR magnetometer fields (Hz)", 0.0, 2000.0,
                                       low_inclusive=False),
    "sensors.baro_rate_hz": number_spec("baro_rate_hz", "rate of HIL_SENSOR pressure fields (Hz)", 0.0, 2000.0,
                                        low_inclusive=False),
    "sensors.gps_rate_hz": number_spec("gps_rate_hz", "rate of HIL_GPS (Hz)", 0.0, 2000.0, low_inclusive=False),
    "sensors.state_rate_hz": number_spec("state_rate_hz", "rate of HIL_STATE_QUATERNION, 0 to send none (Hz)",
                                         0.0, 2000.0),
    "sensors.accel_noise": number_spec("accel_noise", "standard deviation of the accelerometer noise per axis "
                                       "(m/s^2)", 0.0, 10.0),
    "sensors.gyro_noise": number_spec("gyro_noise", "standard deviation of the gyroscope noise per axis (rad/s)",
                                      0.0, 10.0),
    "sensors.mag_noise": number_spec("mag_noise", "standard deviation of the magnetometer noise per axis (gauss)",
                                     0.0, 10.0),
    "sensors.baro_noise": number_spec("baro_noise", "standard deviation of the barometer noise (Pa)", 0.0, 1000.0),
    "sensors.gps_position_noise": number_spec("gps_position_noise", "standard deviation of the GPS position noise "
                                              "per axis (m)", 0.0, 100.0),
    "sensors.gps_velocity_noise": number_spec("gps_velocity_noise", "standard deviation of the GPS velocity noise "
                                              "per axis (m/s)", 0.0, 100.0),
    "sensors.mag_strength": number_spec("mag_strength", "strength of the Earth's magnetic field at home (gauss)",
                                        0.0, 10.0, low_inclusive=False),
    "sensors.mag_inclination": number_spec("mag_inclination", "inclination of that field, positive down (rad)",
                                           -math.pi / 2, math.pi / 2),
    "sensors.mag_declination": number_spec("mag_declination", "declination of that field, positive east of north "
                                           "(rad)", -math.pi, math.pi),
    "home.latitude_deg": number_spec("latitude_deg", "latitude of the world frame's origin (deg)", -89.0, 89.0),
    "home.longitude_deg": number_spec("longitude_deg", "longitude of the world frame's origin (deg)", -180.0, 180.0),
    "home.altitude_m": number_spec("altitude_m", "altitude of the world frame's origin above mean sea level (m)",
                                   -500.0, 9000.0),
    "link.base_port": integer_spec("base_port", "PX4 instance i connects to TCP port base_port + i", 1024, 65532),
    "link.connect_timeout_s": number_spec("connect_timeout_s", "how long to wait for each PX4 to connect (s)",
                                          0.0, 3600.0, low_inclusive=False),
    "link.answer_timeout_s": number_spec("answer_timeout_s", "a PX4 that has not answered a HIL_SENSOR for this long "
                                         "is reported dead (s)", 0.0, 600.0, low_inclusive=False),
    "link.late_after_s": number_spec("late_after_s", "an answer slower than this counts as late (s)", 0.0, 600.0,
                                     low_inclusive=False),
    "link.bridge_timeout_s": number_spec("bridge_timeout_s", "the plant waits at most this long (wall s) for the "
                                         "MAVLink bridge to report a step's setpoints sent, then goes on without "
                                         "waiting for it (fpr_sim.px4.setpoint_gate)", 0.0, 600.0,
                                         low_inclusive=False),
}
_SECTIONS = {"rotor": RotorParameters, "sensors": SensorParameters, "home": HomePoint, "link": LinkParameters}


@dataclass(frozen=True)
class HilConfig:
    rotor: RotorParameters
    sensors: SensorParameters
    home: HomePoint
    link: LinkParameters
    px4_parameters: tuple[tuple[str, float], ...] = ()  # PX4 parameter name -> value, in the file's order

    @classmethod
    def from_mapping(cls, block: Mapping[str, Any], source: str = BLOCK) -> "HilConfig":
        """From the contents of the `px4_sitl` block; ParameterError naming the key and what is accepted."""
        if not isinstance(block, Mapping):
            raise ParameterError(f"{source}: the '{BLOCK}' block must be a mapping")
        block = dict(block)
        px4 = _px4_parameters(block.pop(PX4_PARAMETERS, {}), source)
        try:
            checked = check_parameters(flatten(block), PX4_SITL_SCHEMA, "PX4 SITL parameters")
        except ParameterError as error:
            raise ParameterError(f"{source}: {error}") from None
        sections = {section: kind(**{spec.attribute: checked[name] for name, spec in PX4_SITL_SCHEMA.items()
                                     if name.startswith(section + ".")})
                    for section, kind in _SECTIONS.items()}
        return cls(**sections, px4_parameters=px4)

    @classmethod
    def from_yaml(cls, path: str | Path) -> "HilConfig":
        document = read_yaml_file(path, "PX4 SITL parameter file")
        if not isinstance(document, Mapping) or BLOCK not in document:
            raise ParameterError(f"{path}: no '{BLOCK}:' block")
        return cls.from_mapping(document[BLOCK], f"{path} ({BLOCK})")


def _px4_parameters(block: Any, source: str) -> tuple[tuple[str, float], ...]:
    """The checked `px4_parameters` block: ((NAME, value), ...)."""
    if block is None:
        return ()
    if not isinstance(block, Mapping):
        raise ParameterError(f"{source}: '{PX4_PARAMETERS}' must be a mapping of PX4 parameter names to numbers")
    checked = []
    for name, value in block.items():
        if not isinstance(name, str) or not _PX4_NAME.fullmatch(name):
            raise ParameterError(f"{source}: '{PX4_PARAMETERS}.{name}' is not a PX4 parameter name (upper case "
                                 "letters, digits and '_', at most 16 characters)")
        if _ROTOR_OWNED.fullmatch(name):
            raise ParameterError(f"{source}: '{PX4_PARAMETERS}.{name}' is set from the rotor block; change the "
                                 "rotor block instead")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ParameterError(f"{source}: '{PX4_PARAMETERS}.{name}' = {value!r}; expected a finite number")
        checked.append((name, value))
    return tuple(checked)
