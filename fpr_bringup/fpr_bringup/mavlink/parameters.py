"""The MAVLink bridge's parameter schema: one ParameterSpec per key, named exactly as in config/mavlink_bridge.yaml.

Three tables of the suite's one spec class (`fpr_control.common.parameter_spec.ParameterSpec`, with a default
and a kind per key): `BRIDGE_SCHEMA` (top-level keys), `VEHICLE_SCHEMA` (keys under `vehicleN.`,
N = 1..vehicle_count) and `THRUST_MODEL_SCHEMA` (keys under `vehicleN.thrust_model.`). The node
declares every ROS parameter from them, `config.BridgeConfig` validates with them, and
`ParameterSpec.check` is the one refusal: a `ParameterError` naming the key and what it accepts.
"""
from __future__ import annotations

import math

from fpr_control.common.parameter_spec import ParameterSpec, integer_spec, number_spec

MAX_VEHICLES = 3  # the robot has three drones; topics are /drone1 .. /drone3


SETPOINT_MODES = ("attitude", "attitude_rates")
FAILSAFE_ACTIONS = ("land", "hold")

# Top-level keys, in the order of the YAML file. `vehicle_count` and the global `signing_key_file` shape
# the `vehicles` of the config; every other key is the BridgeConfig field of the same name.
BRIDGE_SCHEMA: dict[str, ParameterSpec] = {
    "vehicle_count": integer_spec("vehicles", "number of vehicles, drones 1..vehicle_count", 1, MAX_VEHICLES,
                                  MAX_VEHICLES),
    # --- setpoint stream
    "setpoint_rate_hz": number_spec("setpoint_rate_hz", "SET_ATTITUDE_TARGET stream rate per vehicle (Hz; PX4 needs "
                                    "more than 2 Hz, 5 Hz leaves margin)", 5.0, 250.0, 50.0),
    "setpoint_mode": ParameterSpec(
        "setpoint_mode", "'attitude': attitude + thrust (type_mask 7); 'attitude_rates': also the world-z yaw-rate "
        "part of omega = T(eta_desired) @ eta_dot_desired (type_mask 3; PX4 takes no roll or pitch rate beside an "
        "attitude)", default="attitude", kind="choice", choices=SETPOINT_MODES),
    "max_tilt_rad": number_spec("max_tilt_rad", "commands whose desired attitude tilts the thrust axis more than this "
                                "are rejected (rad)", 0.05, 1.5, 1.0),
    "max_body_rate_rad_s": number_spec("max_body_rate_rad_s", "'attitude_rates': commands with a larger body-rate "
                                       "feedforward are rejected (rad/s)", 0.1, 50.0, 8.0),
    "implausible_thrust_normalised": number_spec(
        "implausible_thrust_normalised", "thrust commands above this fraction of full throttle are rejected "
        "(between 1 and this they are clamped to full throttle and counted)", 1.0, 10.0, 2.0),
    # --- link
    "heartbeat_rate_hz": number_spec("heartbeat_rate_hz", "rate of the bridge's own HEARTBEAT (MAV_TYPE_ONBOARD_"
                                     "CONTROLLER; the MAVLink heartbeat protocol needs at least 1 Hz) (Hz)",
                                     1.0, 10.0, 1.0),
    "link_timeout_s": number_spec("link_timeout_s", "a vehicle whose last HEARTBEAT is older is 'link lost' (s; PX4's "
                                  "own MAVLink module uses 3 s for 'connected')", 0.2, 30.0, 3.0),
    "arm_max_heartbeat_age_s": number_spec("arm_max_heartbeat_age_s", "arm is refused unless a HEARTBEAT arrived this "
                                           "recently (s; PX4 beats at 1 Hz); at most link_timeout_s", 0.1, 30.0, 1.5),
    "sim_clock_backstop_s": number_spec(
        "sim_clock_backstop_s", "use_sim_time only: a vehicle whose HEARTBEAT still arrives this many wall seconds "
        "after the simulation clock last moved runs on a clock of its own, and the bridge then times everything on "
        "the wall clock until the simulation clock moves again (docs/px4.md, One clock) (s)", 0.5, 60.0, 3.0),
    "source_system": integer_spec("source_system", "the bridge's own MAVLink system id (must differ from every "
                                  "vehicle's)", 1, 255, 245),
    "source_component": integer_spec("source_component", "the bridge's own MAVLink component id "
                                     "(191 = MAV_COMP_ID_ONBOARD_COMPUTER)", 1, 255, 191),
    "configure_streams": ParameterSpec(
        "configure_streams", "ask each vehicle (SET_MESSAGE_INTERVAL) for the streams the bridge uses and stop the "
        "others", default=True, kind="boolean"),
    "telemetry_stream_rate_hz": number_spec("telemetry_stream_rate_hz", "configure_streams: rate asked for "
                                            "ATTITUDE_QUATERNION and LOCAL_POSITION_NED (Hz)", 1.0, 250.0, 50.0),
    # --- commands
    "ack_timeout_s": number_spec("ack_timeout_s", "wait this long for a COMMAND_ACK before re-sending the COMMAND_LONG "
                                 "(s; vehicle commands and stream requests)", 0.05, 10.0, 1.0),
    "command_attempts": integer_spec("command_attempts", "COMMAND_LONG attempts before a command times out (a stream "
                                     "request is given up)", 1, 10, 3),
    "stream_before_offboard_s": number_spec("stream_before_offboard_s", "offboard_start is refused unless fresh "
                                            "setpoints streamed longer than this (s; PX4 needs more than 1 s)",
                                            1.0, 10.0, 1.2),
    # --- failsafe (commands from ROS stale)
    "command_stale_ms": number_spec("command_stale_ms", "commands older than this are stale: stop forwarding, hover, "
                                    "then land or hold (ms)", 5.0, 5000.0, 200.0),
    "failsafe_hover_s": number_spec("failsafe_hover_s", "how long the failsafe streams a level hover setpoint before "
                                    "asking to land or hold (s)", 0.0, 60.0, 2.0),
    "failsafe_action": ParameterSpec(
        "failsafe_action", "what the failsafe asks for after the hover: 'land' (NAV_LAND) or 'hold' (AUTO_LOITER)",
        default="land", kind="choice", choices=FAILSAFE_ACTIONS),
    # --- node
    "telemetry_rate_hz": number_spec("telemetry_rate_hz", "highest rate of the /droneN/telemetry/* topics (a sample "
                                     "is published once, when it is new) (Hz)", 1.0, 500.0, 50.0),
    "status_rate_hz": number_spec("status_rate_hz", "rate of /droneN/link_status (a change of state is also "
                                  "published at once) (Hz)", 0.5, 50.0, 5.0),
    "diagnostics_period_s": number_spec("diagnostics_period_s", "period of /diagnostics (s)", 0.1, 60.0, 1.0),
    "frame_id": ParameterSpec("frame_id", "frame_id of the telemetry (the ENU world frame)", default="world",
                              kind="name"),
    # --- signing
    "signing_key_file": ParameterSpec(
        "vehicles", "MAVLink 2 signing key file (64 hex digits or 32 raw bytes) for every vehicle without a "
        "signing_key_file of its own; '' = signing off. Keys come from files only: parameters are readable by "
        "every node of the graph", default="", kind="string"),
}

# Keys under vehicleN.thrust_model. (thrust_model.ThrustModel): which keys each model needs.
THRUST_MODEL_SCHEMA: dict[str, ParameterSpec] = {
    "model": ParameterSpec(
        "model", "thrust scaling of this vehicle: 'max_thrust' (u1 / max_thrust_N) or 'hover' "
        "(hover_throttle * u1 / (mass_kg * g)); required, there is no default", kind="choice",
        choices=("max_thrust", "hover")),
    "max_thrust_N": number_spec("full_throttle_force_N", "model 'max_thrust': collective thrust at full throttle (N)",
                                1.0, 1000.0),
    "hover_throttle": number_spec("full_throttle_force_N", "model 'hover': normalised thrust that hovers mass_kg "
                                  "(PX4's MPC_THR_HOVER)", 0.05, 0.95),
    "mass_kg": number_spec("full_throttle_force_N", "model 'hover': mass the drone lifts at hover_throttle (kg; its "
                           "own mass plus its share of the platform and legs when the hover throttle was identified "
                           "on the assembled robot)", 0.05, 100.0),
}
THRUST_MODEL_KEYS = {"max_thrust": ("max_thrust_N",), "hover": ("hover_throttle", "mass_kg")}

# Keys under vehicleN. (config.VehicleConfig). Defaults that depend on N (PX4 SITL instance N - 1) are
# given by config.vehicle_default.
VEHICLE_SCHEMA: dict[str, ParameterSpec] = {
    "connection": ParameterSpec(
        "connection", "'udpin:HOST:PORT' (listen where PX4 sends; SITL instance i sends its offboard link to "
        "14540 + i) or 'udpout:HOST:PORT'; default: SITL instance N - 1", kind="name"),
    "system_id": integer_spec("system_id", "the vehicle's MAVLink system id (PX4 MAV_SYS_ID; SITL instance i has "
                              "i + 1); default N", 1, 255),
    "component_id": integer_spec("component_id", "the autopilot's component id", 1, 255, 1),
    "signing_key_file": ParameterSpec("signing_key", "this vehicle's signing key file; '' = the global "
                                      "signing_key_file", default="", kind="string"),
    "failsafe_hover_force_N": number_spec(
        "failsafe_hover_force_N", "thrust of the failsafe's hover setpoint (N, at most the vehicle's full throttle); "
        "unset = the vertical part of the last valid command's thrust", 0.0, math.inf),
    **{f"thrust_model.{key}": spec for key, spec in THRUST_MODEL_SCHEMA.items()},
}
