"""The PX4-in-the-loop parameters (rotor, sensors, home point, link, PX4's own): the `px4_sitl` block of fpr_bringup/config/px4_sitl.yaml.

Every key of rotor, sensors, home and link is required and checked (finite, in range); an unknown
key is refused naming the closest known one, so a typo never falls back to a default. The optional
`px4_parameters` block names PX4 parameters (NAME: number) that the launcher sets on the PX4
instances it starts (fpr_bringup.stack); names are checked for PX4's form (upper case, at most 16
characters), values for being finite numbers, and the rotor geometry is the rotor block's alone. ROS-free:
the simulator node, the launcher and the tests read the same file through `HilConfig.from_yaml`.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Mapping

import yaml

from fpr_control.parameters import ParameterError, flatten, refuse_unknown_keys

__all__ = ["RotorParameters", "SensorParameters", "HomePoint", "LinkParameters", "HilConfig", "ParameterError"]

BLOCK = "px4_sitl"
PX4_PARAMETERS = "px4_parameters"
_PX4_NAME = re.compile(r"[A-Z][A-Z0-9_]{0,15}")
_ROTOR_OWNED = re.compile(r"CA_ROTOR.*|THR_MDL_FAC")  # set from the rotor block (fpr_sim.rotor_model.px4_parameters)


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


# (low, high, low inclusive) per key; every value is a finite number.
_RANGES: dict[str, tuple[float, float, bool]] = {
    "rotor.arm_length": (0.0, 5.0, False),
    "rotor.max_rotor_thrust": (0.0, 1000.0, False),
    "rotor.thrust_curve": (0.0, 1.0, True),
    "rotor.drag_torque_coefficient": (0.0, 1.0, True),
    "rotor.motor_time_constant": (0.0, 1.0, True),
    "sensors.seed": (0.0, 2.0 ** 32 - 1, True),
    "sensors.imu_rate_hz": (0.0, 2000.0, False),
    "sensors.mag_rate_hz": (0.0, 2000.0, False),
    "sensors.baro_rate_hz": (0.0, 2000.0, False),
    "sensors.gps_rate_hz": (0.0, 2000.0, False),
    "sensors.state_rate_hz": (0.0, 2000.0, True),
    "sensors.accel_noise": (0.0, 10.0, True),
    "sensors.gyro_noise": (0.0, 10.0, True),
    "sensors.mag_noise": (0.0, 10.0, True),
    "sensors.baro_noise": (0.0, 1000.0, True),
    "sensors.gps_position_noise": (0.0, 100.0, True),
    "sensors.gps_velocity_noise": (0.0, 100.0, True),
    "sensors.mag_strength": (0.0, 10.0, False),
    "sensors.mag_inclination": (-math.pi / 2, math.pi / 2, True),
    "sensors.mag_declination": (-math.pi, math.pi, True),
    "home.latitude_deg": (-89.0, 89.0, True),
    "home.longitude_deg": (-180.0, 180.0, True),
    "home.altitude_m": (-500.0, 9000.0, True),
    "link.base_port": (1024.0, 65532.0, True),
    "link.connect_timeout_s": (0.0, 3600.0, False),
    "link.answer_timeout_s": (0.0, 600.0, False),
    "link.late_after_s": (0.0, 600.0, False),
}
_SECTIONS = {"rotor": RotorParameters, "sensors": SensorParameters, "home": HomePoint, "link": LinkParameters}
_INTEGERS = ("sensors.seed", "link.base_port")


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
        flat = flatten(block)
        refuse_unknown_keys(flat, _RANGES, source)
        missing = sorted(set(_RANGES) - set(flat))
        if missing:
            raise ParameterError(f"{source}: missing parameter(s) {', '.join(missing)}")
        for name, (low, high, low_inclusive) in _RANGES.items():
            value = flat[name]
            number = isinstance(value, (int, float)) and not isinstance(value, bool)
            in_range = number and math.isfinite(value) and (value >= low if low_inclusive else value > low) \
                and value <= high
            if name in _INTEGERS and number and float(value) != int(value):
                in_range = False
            if not in_range:
                kind = "an integer" if name in _INTEGERS else "a number"
                raise ParameterError(f"{source}: '{name}' = {value!r}; expected {kind} in "
                                     f"{'[' if low_inclusive else '('}{low:g}, {high:g}]")
        def typed(name: str):
            return int(flat[name]) if name in _INTEGERS else float(flat[name])

        sections = {section: kind(**{f.name: typed(f"{section}.{f.name}") for f in fields(kind)})
                    for section, kind in _SECTIONS.items()}
        return cls(**sections, px4_parameters=px4)

    @classmethod
    def from_yaml(cls, path: str | Path) -> "HilConfig":
        path = Path(path)
        try:
            document = yaml.safe_load(path.read_text())
        except (OSError, yaml.YAMLError) as error:
            raise ParameterError(f"cannot read PX4 SITL parameter file {path}: {error}") from error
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
