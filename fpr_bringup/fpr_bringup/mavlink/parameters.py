"""The MAVLink bridge's parameter schema: one ParameterSpec per key, named exactly as in config/mavlink_bridge.yaml.

Three tables of one spec type (`BridgeParameterSpec`, a `fpr_control.parameters.ParameterSpec` that also
knows a default and non-float kinds): `BRIDGE_SCHEMA` (top-level keys), `VEHICLE_SCHEMA` (keys under
`vehicleN.`, N = 1..vehicle_count) and `THRUST_MODEL_SCHEMA` (keys under `vehicleN.thrust_model.`).
The node declares every ROS parameter from them, `config.BridgeConfig` validates with them, and
`checked` is the one refusal: a `BridgeParameterError` naming the key and what it accepts.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from fpr_control.parameters import ParameterError, ParameterSpec

KINDS = ("number", "integer", "boolean", "string", "name", "choice")  # name: a non-empty string
MAX_VEHICLES = 3  # the robot has three drones; topics are /drone1 .. /drone3


class BridgeParameterError(ParameterError):
    """A bridge parameter is missing, of the wrong type or out of range: the bridge refuses to start."""


@dataclass(frozen=True)
class BridgeParameterSpec(ParameterSpec):
    """A ParameterSpec plus a default (None: none) and a kind; `attribute` is the config field it sets."""

    default: Any = None
    kind: str = "number"
    choices: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind {self.kind!r} of '{self.attribute}': expected one of {', '.join(KINDS)}")

    def accepted(self) -> str:
        if self.kind == "integer":
            return f"an integer in [{self.low:g}, {self.high:g}]"
        if self.kind == "boolean":
            return "true or false"
        if self.kind == "choice":
            return "one of " + ", ".join(self.choices)
        if self.kind == "string":
            return "a string"
        if self.kind == "name":
            return "a non-empty string"
        return super().accepted()


def checked(name: str, spec: BridgeParameterSpec, value: Any) -> Any:
    """`value` as its kind (int, float, bool, str), else BridgeParameterError naming `name` and the accepted values."""
    expected = spec.accepted()
    if value is None:
        raise BridgeParameterError(f"parameter '{name}' is missing; expected {expected} ({spec.description})")
    wrong_type = BridgeParameterError(f"parameter '{name}' = {value!r} has the wrong type; expected {expected}")
    if spec.kind in ("number", "integer"):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise wrong_type
        if spec.kind == "integer" and not float(value).is_integer():
            raise wrong_type
        too_low = value < spec.low or (value == spec.low and not spec.low_inclusive)
        if not math.isfinite(value) or too_low or value > spec.high:
            raise BridgeParameterError(f"parameter '{name}' = {value!r} is out of range; expected {expected}")
        return int(value) if spec.kind == "integer" else float(value)
    if spec.kind == "boolean":
        if not isinstance(value, bool):
            raise wrong_type
        return value
    if not isinstance(value, str):
        raise wrong_type
    if (spec.kind == "name" and not value) or (spec.kind == "choice" and value not in spec.choices):
        raise BridgeParameterError(f"parameter '{name}' = {value!r} is not accepted; expected {expected}")
    return value


def _number(attribute: str, description: str, low: float, high: float, default: float | None = None):
    return BridgeParameterSpec(attribute, description, low=low, high=high, default=default)


def _integer(attribute: str, description: str, low: int, high: int, default: int | None = None):
    return BridgeParameterSpec(attribute, description, low=low, high=high, default=default, kind="integer")


SETPOINT_MODES = ("attitude", "attitude_rates")
FAILSAFE_ACTIONS = ("land", "hold")

# Top-level keys, in the order of the YAML file. `vehicle_count` and the global `signing_key_file` shape
# the `vehicles` of the config; every other key is the BridgeConfig field of the same name.
BRIDGE_SCHEMA: dict[str, BridgeParameterSpec] = {
    "vehicle_count": _integer("vehicles", "number of vehicles, drones 1..vehicle_count", 1, MAX_VEHICLES,
                              MAX_VEHICLES),
    # --- setpoint stream
    "setpoint_rate_hz": _number("setpoint_rate_hz", "SET_ATTITUDE_TARGET stream rate per vehicle (Hz; PX4 needs "
                                "more than 2 Hz, 5 Hz leaves margin)", 5.0, 250.0, 50.0),
    "setpoint_mode": BridgeParameterSpec(
        "setpoint_mode", "'attitude': attitude + thrust (type_mask 7); 'attitude_rates': also the world-z yaw-rate "
        "part of omega = T(eta_desired) @ eta_dot_desired (type_mask 3; PX4 takes no roll or pitch rate beside an "
        "attitude)", default="attitude", kind="choice", choices=SETPOINT_MODES),
    "max_tilt_rad": _number("max_tilt_rad", "commands whose desired attitude tilts the thrust axis more than this "
                            "are rejected (rad)", 0.05, 1.5, 1.0),
    "max_body_rate_rad_s": _number("max_body_rate_rad_s", "'attitude_rates': commands with a larger body-rate "
                                   "feedforward are rejected (rad/s)", 0.1, 50.0, 8.0),
    "implausible_thrust_normalised": _number(
        "implausible_thrust_normalised", "thrust commands above this fraction of full throttle are rejected "
        "(between 1 and this they are clamped to full throttle and counted)", 1.0, 10.0, 2.0),
    # --- link
    "heartbeat_rate_hz": _number("heartbeat_rate_hz", "rate of the bridge's own HEARTBEAT (MAV_TYPE_ONBOARD_"
                                 "CONTROLLER; the MAVLink heartbeat protocol needs at least 1 Hz) (Hz)",
                                 1.0, 10.0, 1.0),
    "link_timeout_s": _number("link_timeout_s", "a vehicle whose last HEARTBEAT is older is 'link lost' (s; PX4's "
                              "own MAVLink module uses 3 s for 'connected')", 0.2, 30.0, 3.0),
    "arm_max_heartbeat_age_s": _number("arm_max_heartbeat_age_s", "arm is refused unless a HEARTBEAT arrived this "
                                       "recently (s; PX4 beats at 1 Hz); at most link_timeout_s", 0.1, 30.0, 1.5),
    "source_system": _integer("source_system", "the bridge's own MAVLink system id (must differ from every "
                              "vehicle's)", 1, 255, 245),
    "source_component": _integer("source_component", "the bridge's own MAVLink component id "
                                 "(191 = MAV_COMP_ID_ONBOARD_COMPUTER)", 1, 255, 191),
    "configure_streams": BridgeParameterSpec(
        "configure_streams", "ask each vehicle (SET_MESSAGE_INTERVAL) for the streams the bridge uses and stop the "
        "others", default=True, kind="boolean"),
    "telemetry_stream_rate_hz": _number("telemetry_stream_rate_hz", "configure_streams: rate asked for "
                                        "ATTITUDE_QUATERNION and LOCAL_POSITION_NED (Hz)", 1.0, 250.0, 50.0),
    # --- commands
    "ack_timeout_s": _number("ack_timeout_s", "wait this long for a COMMAND_ACK before re-sending the COMMAND_LONG "
                             "(s; vehicle commands and stream requests)", 0.05, 10.0, 1.0),
    "command_attempts": _integer("command_attempts", "COMMAND_LONG attempts before a command times out (a stream "
                                 "request is given up)", 1, 10, 3),
    "stream_before_offboard_s": _number("stream_before_offboard_s", "offboard_start is refused unless fresh "
                                        "setpoints streamed longer than this (s; PX4 needs more than 1 s)",
                                        1.0, 10.0, 1.2),
    # --- failsafe (commands from ROS stale)
    "command_stale_ms": _number("command_stale_ms", "commands older than this are stale: stop forwarding, hover, "
                                "then land or hold (ms)", 5.0, 5000.0, 200.0),
    "failsafe_hover_s": _number("failsafe_hover_s", "how long the failsafe streams a level hover setpoint before "
                                "asking to land or hold (s)", 0.0, 60.0, 2.0),
    "failsafe_action": BridgeParameterSpec(
        "failsafe_action", "what the failsafe asks for after the hover: 'land' (NAV_LAND) or 'hold' (AUTO_LOITER)",
        default="land", kind="choice", choices=FAILSAFE_ACTIONS),
    # --- node
    "telemetry_rate_hz": _number("telemetry_rate_hz", "highest rate of the /droneN/telemetry/* topics (a sample "
                                 "is published once, when it is new) (Hz)", 1.0, 500.0, 50.0),
    "status_rate_hz": _number("status_rate_hz", "rate of /droneN/link_status (a change of state is also "
                              "published at once) (Hz)", 0.5, 50.0, 5.0),
    "diagnostics_period_s": _number("diagnostics_period_s", "period of /diagnostics (s)", 0.1, 60.0, 1.0),
    "frame_id": BridgeParameterSpec("frame_id", "frame_id of the telemetry (the ENU world frame)", default="world",
                                    kind="name"),
    # --- signing
    "signing_key_file": BridgeParameterSpec(
        "vehicles", "MAVLink 2 signing key file (64 hex digits or 32 raw bytes) for every vehicle without a "
        "signing_key_file of its own; '' = signing off. Keys come from files only: parameters are readable by "
        "every node of the graph", default="", kind="string"),
}

# Keys under vehicleN.thrust_model. (thrust_model.ThrustModel): which keys each model needs.
THRUST_MODEL_SCHEMA: dict[str, BridgeParameterSpec] = {
    "model": BridgeParameterSpec(
        "model", "thrust scaling of this vehicle: 'max_thrust' (u1 / max_thrust_N) or 'hover' "
        "(hover_throttle * u1 / (mass_kg * g)); required, there is no default", kind="choice",
        choices=("max_thrust", "hover")),
    "max_thrust_N": _number("full_throttle_force_N", "model 'max_thrust': collective thrust at full throttle (N)",
                            1.0, 1000.0),
    "hover_throttle": _number("full_throttle_force_N", "model 'hover': normalised thrust that hovers mass_kg "
                              "(PX4's MPC_THR_HOVER)", 0.05, 0.95),
    "mass_kg": _number("full_throttle_force_N", "model 'hover': mass the drone lifts at hover_throttle (kg; its own "
                       "mass plus its share of the platform and legs when the hover throttle was identified on "
                       "the assembled robot)", 0.05, 100.0),
}
THRUST_MODEL_KEYS = {"max_thrust": ("max_thrust_N",), "hover": ("hover_throttle", "mass_kg")}

# Keys under vehicleN. (config.VehicleConfig). Defaults that depend on N (PX4 SITL instance N - 1) are
# given by config.vehicle_default.
VEHICLE_SCHEMA: dict[str, BridgeParameterSpec] = {
    "connection": BridgeParameterSpec(
        "connection", "'udpin:HOST:PORT' (listen where PX4 sends; SITL instance i sends its offboard link to "
        "14540 + i) or 'udpout:HOST:PORT'; default: SITL instance N - 1", kind="name"),
    "system_id": _integer("system_id", "the vehicle's MAVLink system id (PX4 MAV_SYS_ID; SITL instance i has "
                          "i + 1); default N", 1, 255),
    "component_id": _integer("component_id", "the autopilot's component id", 1, 255, 1),
    "signing_key_file": BridgeParameterSpec("signing_key", "this vehicle's signing key file; '' = the global "
                                            "signing_key_file", default="", kind="string"),
    "failsafe_hover_force_N": _number(
        "failsafe_hover_force_N", "thrust of the failsafe's hover setpoint (N, at most the vehicle's full throttle); "
        "unset = the vertical part of the last valid command's thrust", 0.0, math.inf),
    **{f"thrust_model.{key}": spec for key, spec in THRUST_MODEL_SCHEMA.items()},
}
