"""The bridge's validated configuration (BridgeConfig, VehicleConfig), built from the parameter schema.

`BridgeConfig.from_parameters` takes the parameters under the names of config/mavlink_bridge.yaml,
flat (`vehicle2.thrust_model.mass_kg`, as ROS declares them; `fpr_control.common.parameter_spec.flatten` turns
the YAML tree into that form); constructing a BridgeConfig directly validates it the same way. Every
refusal is a `fpr_control.common.parameter_spec.ParameterError` naming that key and what it accepts.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from fpr_control.common.config_files import config_path
from fpr_control.common.parameter_spec import ParameterError, refuse_unknown_keys

from .link import load_signing_key
from .parameters import BRIDGE_SCHEMA, VEHICLE_SCHEMA
from .thrust_model import ThrustModel

PX4_SITL_OFFBOARD_PORT = 14540  # instance i sends its offboard link to 14540 + i
PARAMETER_FILE = "mavlink_bridge.yaml"  # in the package's config/ (share directory, and source tree)


def px4_sitl_connection(instance: int) -> str:
    """Default connection of PX4 SITL instance i (0-based): listen where its offboard link sends."""
    return f"udpin:127.0.0.1:{PX4_SITL_OFFBOARD_PORT + instance}"


def vehicle_default(key: str, number: int) -> Any:
    """Default of `vehicle<number>.<key>`: vehicle N is PX4 SITL instance N - 1, system id N."""
    if key == "connection":
        return px4_sitl_connection(number - 1)
    if key == "system_id":
        return number
    return VEHICLE_SCHEMA[key].default


def _default(key: str) -> Any:
    return BRIDGE_SCHEMA[key].default


@dataclass(frozen=True)
class VehicleConfig:
    """One vehicle: where to reach it, its MAVLink ids, its thrust scaling, optional signing key."""

    connection: str
    system_id: int
    thrust_model: ThrustModel
    component_id: int = 1
    signing_key: bytes | None = None
    # Hover force of the failsafe; None = vertical component of the last valid command's thrust,
    # which keeps the robot's vertical force balance (each drone carries part of the platform).
    failsafe_hover_force_N: float | None = None


@dataclass(frozen=True)
class BridgeConfig:
    """Every bridge parameter (parameters.BRIDGE_SCHEMA, same names), validated on construction."""

    vehicles: tuple[VehicleConfig, ...]
    setpoint_rate_hz: float = _default("setpoint_rate_hz")
    setpoint_mode: str = _default("setpoint_mode")
    max_tilt_rad: float = _default("max_tilt_rad")
    max_body_rate_rad_s: float = _default("max_body_rate_rad_s")
    # Thrust commands above this fraction of full throttle are rejected as implausible; between
    # 1 and this they are clamped to full throttle and the clamp is reported.
    implausible_thrust_normalised: float = _default("implausible_thrust_normalised")
    heartbeat_rate_hz: float = _default("heartbeat_rate_hz")
    link_timeout_s: float = _default("link_timeout_s")
    arm_max_heartbeat_age_s: float = _default("arm_max_heartbeat_age_s")
    sim_clock_backstop_s: float = _default("sim_clock_backstop_s")  # wall seconds (clock.SimulationClock)
    source_system: int = _default("source_system")  # the bridge's own ids, outside the vehicles' 1..N
    source_component: int = _default("source_component")
    configure_streams: bool = _default("configure_streams")
    telemetry_stream_rate_hz: float = _default("telemetry_stream_rate_hz")
    ack_timeout_s: float = _default("ack_timeout_s")
    command_attempts: int = _default("command_attempts")
    stream_before_offboard_s: float = _default("stream_before_offboard_s")
    command_stale_ms: float = _default("command_stale_ms")
    failsafe_hover_s: float = _default("failsafe_hover_s")
    failsafe_action: str = _default("failsafe_action")
    telemetry_rate_hz: float = _default("telemetry_rate_hz")  # the node's publication rates
    status_rate_hz: float = _default("status_rate_hz")
    diagnostics_period_s: float = _default("diagnostics_period_s")
    frame_id: str = _default("frame_id")

    def __post_init__(self) -> None:
        for key, spec in BRIDGE_SCHEMA.items():
            if spec.attribute != "vehicles":
                object.__setattr__(self, key, spec.check(key, getattr(self, key)))
        if self.arm_max_heartbeat_age_s > self.link_timeout_s:
            raise ParameterError(f"parameter 'arm_max_heartbeat_age_s' = {self.arm_max_heartbeat_age_s} must "
                                 f"not exceed parameter 'link_timeout_s' = {self.link_timeout_s}")
        vehicles = tuple(self.vehicles)
        if not vehicles:
            raise ParameterError("parameter 'vehicle_count': no vehicles configured; expected at least one")
        checked_vehicles = []
        for number, vehicle in enumerate(vehicles, start=1):
            prefix = f"vehicle{number}."
            if not isinstance(vehicle.thrust_model, ThrustModel):
                raise ParameterError(f"parameter '{prefix}thrust_model' is missing: every vehicle needs a "
                                     f"thrust scaling")
            changes = {key: VEHICLE_SCHEMA[key].check(prefix + key, getattr(vehicle, key))
                       for key in ("connection", "system_id", "component_id")}
            if vehicle.failsafe_hover_force_N is not None:
                spec = replace(VEHICLE_SCHEMA["failsafe_hover_force_N"],
                               high=vehicle.thrust_model.full_throttle_force_N)
                changes["failsafe_hover_force_N"] = spec.check(prefix + "failsafe_hover_force_N",
                                                               vehicle.failsafe_hover_force_N)
            checked_vehicles.append(replace(vehicle, **changes))
        object.__setattr__(self, "vehicles", tuple(checked_vehicles))
        system_ids = [vehicle.system_id for vehicle in self.vehicles]
        for number, system_id in enumerate(system_ids, start=1):
            if system_id in system_ids[:number - 1]:
                raise ParameterError(f"parameter 'vehicle{number}.system_id' = {system_id} is used by more "
                                     f"than one vehicle")
        if self.source_system in system_ids:
            raise ParameterError(f"parameter 'source_system' = {self.source_system} equals a vehicle's "
                                 f"system_id: the bridge needs an id of its own")

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> BridgeConfig:
        """Build from flat parameters named as in config/mavlink_bridge.yaml; a key that is absent or None
        takes its default (vehicle_default for `vehicleN.*`). Unknown keys are refused (with the closest
        known name), so a typo cannot silently fall back to a default; vehicleN.thrust_model is required."""
        values = {key: value for key, value in values.items() if value is not None}
        count = BRIDGE_SCHEMA["vehicle_count"].check("vehicle_count",
                                                     values.get("vehicle_count", _default("vehicle_count")))
        known = [*BRIDGE_SCHEMA,
                 *(f"vehicle{number}.{key}" for number in range(1, count + 1) for key in VEHICLE_SCHEMA)]
        refuse_unknown_keys(values, known, f"mavlink bridge parameters (vehicle_count {count})")
        signing_key_file = BRIDGE_SCHEMA["signing_key_file"].check(
            "signing_key_file", values.get("signing_key_file", _default("signing_key_file")))
        vehicles = tuple(_vehicle_from_parameters(values, number, signing_key_file) for number in range(1, count + 1))
        settings = {key: values.get(key, spec.default) for key, spec in BRIDGE_SCHEMA.items()
                    if spec.attribute != "vehicles"}
        return cls(vehicles=vehicles, **settings)


def _vehicle_from_parameters(values: Mapping[str, Any], number: int, global_key_file: str) -> VehicleConfig:
    prefix = f"vehicle{number}."
    thrust = {key.removeprefix("thrust_model."): values[prefix + key] for key in VEHICLE_SCHEMA
              if key.startswith("thrust_model.") and prefix + key in values}
    if not thrust:
        raise ParameterError(
            f"parameter '{prefix}thrust_model' is missing: every vehicle needs a thrust scaling ({prefix}thrust_model."
            f"model 'max_thrust' with max_thrust_N, or 'hover' with hover_throttle and mass_kg)")
    own_key_file = VEHICLE_SCHEMA["signing_key_file"].check(prefix + "signing_key_file",
                                                            values.get(prefix + "signing_key_file", ""))
    key_name = prefix + "signing_key_file" if own_key_file else "signing_key_file"
    key_file = own_key_file or global_key_file
    try:
        signing_key = load_signing_key(key_file=key_file or None)
    except (ValueError, OSError) as error:
        raise ParameterError(f"parameter '{key_name}' = {key_file!r}: {error}") from error
    return VehicleConfig(
        connection=values.get(prefix + "connection", vehicle_default("connection", number)),
        system_id=values.get(prefix + "system_id", vehicle_default("system_id", number)),
        component_id=values.get(prefix + "component_id", vehicle_default("component_id", number)),
        thrust_model=ThrustModel.from_params(thrust, prefix=prefix + "thrust_model."),
        signing_key=signing_key,
        failsafe_hover_force_N=values.get(prefix + "failsafe_hover_force_N"),
    )


def shipped_parameter_file() -> Path:
    """config/mavlink_bridge.yaml of the installed package (its share directory), else of the source tree."""
    return config_path(PARAMETER_FILE, "fpr_bringup")


def parameters_help() -> str:
    """Every parameter with its default and accepted values, for `fpr-mavlink-bridge --help`."""
    lines = []
    for heading, schema, prefix in (("parameters", BRIDGE_SCHEMA, ""),
                                    ("per vehicle N = 1..vehicle_count", VEHICLE_SCHEMA, "vehicleN.")):
        lines.append(f"{heading}:")
        for key, spec in schema.items():
            default = "" if spec.default is None else f" [default {spec.default!r}]"
            lines.append(f"  {prefix}{key}: {spec.accepted()}{default}\n      {spec.description}")
    return "\n".join(lines)
