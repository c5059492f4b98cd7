"""ROS-free core of the MAVLink bridge: per-vehicle setpoint streaming, link state, failsafe, commands and telemetry.

The ROS node (mavlink_bridge_node) is a thin shell around one `BridgeCore`:

    core = BridgeCore(BridgeConfig.from_mapping(params))
    core.start()                                   # background I/O thread on the monotonic clock
    core.on_command(i, u1, eta_desired, omega_flu, stamp_s)   # per DroneCommand, i = 1..N
    future = core.request(i or ALL_DRONES, "arm")  # concurrent.futures.Future -> CommandResult
    core.telemetry(i), core.link_status(i)         # snapshots for PoseStamped, BatteryState, ...
    core.command_timing(i)                         # command age and gap percentiles (diagnostics)
    core.close()

Threading: every public method may be called from any thread. Each vehicle has its own lock,
socket and state; sockets are non-blocking, so a dead, slow or flooding link never holds up the
others. `request` never blocks: it sends the COMMAND_LONG and returns a Future that the I/O loop
(`start`, or the caller's own `tick` calls) resolves on COMMAND_ACK or after the retries time out.
Do not wait on such a Future in the thread that calls `tick`. All times come from the core's
clock (time.monotonic by default), never from ROS time: link timing concerns real packets, also
when the rest of the stack runs on simulated time.

What is sent (MAVLink common.xml #82 SET_ATTITUDE_TARGET; PX4 mavlink_receiver.cpp,
handle_message_set_attitude_target):
- target_system/target_component = the vehicle's ids: PX4 takes external setpoints only when
  they are addressed to it (or broadcast) and MAV_FWDEXTSP is enabled.
- q = desired attitude, (w, x, y, z), LOCAL_NED -> BODY_FRD, from the drone's desired absolute
  Bryant angles through `frames` (the one ENU/FLU <-> NED/FRD module); thrust = u1 normalised by
  the vehicle's `ThrustModel`, clamped to [0, 1].
- type_mask (common.xml ATTITUDE_TARGET_TYPEMASK): 1 ignore body roll rate, 2 pitch rate, 4 yaw
  rate, 64 thrust, 128 attitude. What PX4 does with them (PX4-Autopilot
  src/modules/mavlink/mavlink_receiver.cpp, handle_message_set_attitude_target, read in the
  version with the 2012-2021 copyright header (v1.12/v1.13 era), whose structure is
  `if (attitude) {...} else if (body_rates) {...}`; modules/mc_att_control/AttitudeControl):
  * attitude bit (128) clear: publishes vehicle_attitude_setpoint (q, thrust) in OFFBOARD, and
    offboard_control_mode.attitude; its attitude controller turns that into rate setpoints.
  * yaw-rate bit (4) clear: body_yaw_rate becomes the attitude setpoint's yaw_sp_move_rate, which
    AttitudeControl adds as a feedforward rotation about the *world* z (down) axis,
    rate_sp += R^T e_z * yaw_rate; set, it is NaN (no feedforward).
  * roll- and pitch-rate bits (1, 2): used only when the attitude is ignored (the else branch:
    vehicle_rates_setpoint from the rate fields, offboard_control_mode.body_rate). Beside an
    attitude, that source ignores the roll and pitch rates whatever these bits say. The bridge
    still never clears them: with them clear, SITL measured a slower response (roll 0 -> 9 deg
    in 0.51-0.63 s instead of 0.40-0.44 s, issue 14), which that source does not explain; other
    PX4 versions may differ, so the bits say what is meant.
  Mode "attitude" sends 1|2|4 (attitude + thrust). Mode "attitude_rates" sends 1|2 (attitude +
  thrust + yaw-rate feedforward): body_yaw_rate = the world-z (NED down) component of the desired
  angular velocity, (R_NED<-FRD omega_FRD)_z, the only rate PX4 can take beside an attitude; the
  roll and pitch rate fields are sent as 0 and ignored. Thrust is always sent, so every setpoint
  is a complete attitude + thrust setpoint, whatever a PX4 version counts as offboard signal.
- Mapping from the suite's attitude controller: PX4's own attitude and rate loops replace the
  sliding-mode attitude controller on a real vehicle. The bridge forwards that controller's
  *inputs* (the attitude setpoint eta_desired and, in "attitude_rates", the yaw part of its rates)
  and the collective thrust u1; the torques u2..u4 are not sent (no MAVLink setpoint takes torques).

Streams (MAVLink common.xml MAV_CMD_SET_MESSAGE_INTERVAL, 511: param1 message id, param2 interval
in us, -1 stop, 0 default rate; PX4 mavlink_receiver.cpp set_message_interval answers FAILED for
HEARTBEAT or a message it has no stream for, and configures only the link the command came in on):
PX4's onboard link streams about 430 messages/s, most of them unused here. With configure_streams
the bridge asks, once the link is up, for ATTITUDE_QUATERNION and LOCAL_POSITION_NED at
telemetry_stream_rate_hz and SYS_STATUS at 1 Hz, and stops every other stream the first time one
of its messages arrives (again after STREAM_RETRY_S if it keeps coming), one request at a time
(a COMMAND_ACK names only the command, not the message). A request without an ACK within
ack_timeout_s is asked again, up to command_attempts times; after such a timeout nothing is sent
for another ack_timeout_s, and an ACK arriving while nothing is in flight or after the request's
deadline is ignored, so a late answer is never credited to the next request. A refused request
is not repeated.

Refusal reasons: PX4 reports them as events (EVENT, #410, whose text lives in PX4's component
metadata) and, for ground stations without the events interface, sends every event also as a
STATUSTEXT ending in a tab (PX4 docs "Events Interface", v1.13 to main); older PX4 sends
STATUSTEXT only. pymavlink (2.4.50) has no EVENT in its dialects, so the bridge reads the
STATUSTEXT twin: every STATUSTEXT is logged, and those that arrived between sending a command and
REASON_WAIT_S after its refusing COMMAND_ACK are added to the command's result (EVENTs count as
`unknown_messages` on the link). A refused command leaves the commands in flight the moment its
ACK arrives and waits for its reason apart (`_Vehicle.refused`): a new request of the same
MAV_CMD (an emergency_stop after a refused land, a forced disarm after a refused disarm) is sent
anew and gets its own answer; only a command still awaiting its ACK is shared.

Offboard (PX4 user guide, Offboard mode; Commander.cpp): PX4 needs a setpoint stream above 2 Hz
for more than 1 s before it enables offboard, and falls back after COM_OF_LOSS_T (default 1 s)
without it. The mode switch is COMMAND_LONG MAV_CMD_DO_SET_MODE (176), param1 = 1 (custom mode
enabled), param2 = PX4 main mode (6 OFFBOARD; PX4 casts it to uint8, so it is the small number,
not the packed custom_mode word), param3 = sub mode; a refused switch is answered
MAV_RESULT_TEMPORARILY_REJECTED. Offboard stop switches to AUTO/LOITER (4, 3, "Hold").
Arming is MAV_CMD_COMPONENT_ARM_DISARM (400), param1 = 1 (0 disarm; param2 = 21196 forces),
landing MAV_CMD_NAV_LAND (21). Every command waits for COMMAND_ACK, is re-sent with an
increasing `confirmation` when none comes (the MAVLink command protocol), and treats
MAV_RESULT_IN_PROGRESS as "keep waiting".

Failsafe, per vehicle (state in `LinkStatus.failsafe_state`, every transition logged):
no_command -> none (forwarding) when a valid command arrives; none -> stale_hover when the
latest valid command is older than command_stale_ms: the bridge stops forwarding and streams a
level attitude with the last commanded heading and a hover thrust; after failsafe_hover_s it
asks the vehicle to land (land_requested -> landing) or to hold (hold_requested -> holding),
streaming the hover setpoint until the vehicle accepts, and retrying if it refuses. A fresh
command returns to none from any of these (the vehicle stays in the mode it was put in until
offboard is requested again). landing/holding follow what the vehicle reports: once it disarms
(landed), or leaves the land/hold mode after having been seen in it, the failsafe is over and the
state returns to no_command (PX4 reports its previous mode, e.g. OFFBOARD, again after a disarm;
`offboard` and `armed` always show the heartbeat). land_requested/hold_requested end the same way
when the vehicle disarms (nothing left to land). emergency_stop latches: nothing is streamed
until an accepted arm that was asked for after the emergency stop (an arm still in flight when
it came does not release it). An emergency_stop for all drones stops every addressed stream
first, then sends the commands, each vehicle on its own (an error on one costs the others nothing).

Command age: `on_command` takes the time the command reached the bridge (`received_at_s`, the
node's callback entry; else the call), and the failsafe measures the age from it, so time spent
queued before that (middleware, executor) is not in the age. `command_timing` reports the
distribution (p50, p95, max over AGE_WINDOW_S) of the age of each command when it left in a
setpoint, the gaps between arrivals, and the gaps between the commands' own stamps (the
publisher's side): arrival gaps much larger than stamp gaps mean the commands queued on the way
in, not that the controllers were late.

Streaming: each vehicle's stream starts with its first valid command and keeps the configured
rate on average (see `_setpoint_due`): a new command goes out as soon as the schedule allows,
the latest one is repeated when none came for a period, and the schedule locks onto commands
that arrive at the rate, so they leave on arrival.
"""
from __future__ import annotations

import enum
import logging
import math
import operator
import select
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future
from dataclasses import dataclass, field, fields, replace

import numpy as np
from fpr_control.rotations import bryant_rotation
from pymavlink.dialects.v20 import common as mavlink2

from fpr_control import frames
from .mavlink_link import (
    FORCE_ARM_DISARM_MAGIC,
    PX4_MAIN_MODE_AUTO,
    PX4_MAIN_MODE_OFFBOARD,
    PX4_SUB_MODE_AUTO_LOITER,
    LinkCounters,
    MavlinkLink,
    load_signing_key,
    mav_result_name,
    px4_flight_mode_name,
    px4_mode_parts,
)
from .thrust_model import ThrustModel

LOGGER = logging.getLogger("fpr_bringup.mavlink_bridge")

ALL_DRONES = 0  # request() target meaning every vehicle (fpr_msgs/VehicleCommand: drone_index 0)

TYPE_MASK_IGNORE_BODY_RATES = 1 | 2 | 4  # attitude + thrust
TYPE_MASK_ATTITUDE_YAW_RATE = 1 | 2  # attitude + thrust + world-z yaw-rate feedforward (never 0: see above)
SETPOINT_MODES = ("attitude", "attitude_rates")
FAILSAFE_ACTIONS = ("land", "hold")
PX4_SITL_OFFBOARD_PORT = 14540  # instance i sends its offboard link to 14540 + i


def px4_sitl_connection(instance: int) -> str:
    """Default connection of PX4 SITL instance i (0-based): listen where its offboard link sends."""
    return f"udpin:127.0.0.1:{PX4_SITL_OFFBOARD_PORT + instance}"


# --- configuration ------------------------------------------------------------------------------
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


# name: (low, high, unit) of every numeric bridge parameter; bounds are inclusive.
BRIDGE_RANGES: dict[str, tuple[float, float, str]] = {
    "setpoint_rate_hz": (5.0, 250.0, " Hz"),  # PX4 needs > 2 Hz; 5 Hz leaves margin
    "heartbeat_rate_hz": (1.0, 10.0, " Hz"),  # MAVLink heartbeat protocol: at least 1 Hz
    "link_timeout_s": (0.2, 30.0, " s"),
    "arm_max_heartbeat_age_s": (0.1, 30.0, " s"),
    "command_stale_ms": (5.0, 5000.0, " ms"),
    "failsafe_hover_s": (0.0, 60.0, " s"),
    "stream_before_offboard_s": (1.0, 10.0, " s"),  # PX4 needs more than 1 s of stream
    "ack_timeout_s": (0.05, 10.0, " s"),
    "command_attempts": (1, 10, ""),
    "max_tilt_rad": (0.05, 1.5, " rad"),
    "max_body_rate_rad_s": (0.1, 50.0, " rad/s"),
    "implausible_thrust_normalised": (1.0, 10.0, ""),
    "source_system": (1, 255, ""),
    "source_component": (1, 255, ""),
    "telemetry_stream_rate_hz": (1.0, 250.0, " Hz"),
}
INTEGER_KEYS = {"command_attempts", "source_system", "source_component"}
_PREFIX = "mavlink_bridge."


def _checked_number(value, key: str, low: float, high: float, unit: str, integer: bool = False) -> float:
    accepted = f"accepted range {low:g} <= {key} <= {high:g}{unit}"
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (integer and not float(value).is_integer()):
        raise ValueError(f"{key} = {value!r} is not {'an integer' if integer else 'a number'} ({accepted})")
    if not math.isfinite(value) or not low <= value <= high:
        raise ValueError(f"{key} = {value!r} is out of range: {accepted}")
    return int(value) if integer else float(value)


@dataclass(frozen=True)
class BridgeConfig:
    """Every bridge parameter, validated on construction (ValueError names the key and the range)."""

    vehicles: tuple[VehicleConfig, ...]
    setpoint_rate_hz: float = 50.0
    setpoint_mode: str = "attitude"
    heartbeat_rate_hz: float = 1.0
    link_timeout_s: float = 3.0  # what PX4's own MAVLink module uses for "connected" (mavlink_main.h)
    arm_max_heartbeat_age_s: float = 1.5  # "fresh link" for arming: PX4 beats at 1 Hz
    command_stale_ms: float = 200.0
    failsafe_hover_s: float = 2.0
    failsafe_action: str = "land"
    stream_before_offboard_s: float = 1.2
    ack_timeout_s: float = 1.0
    command_attempts: int = 3
    max_tilt_rad: float = 1.0
    max_body_rate_rad_s: float = 8.0
    # Thrust commands above this fraction of full throttle are rejected as implausible; between
    # 1 and this they are clamped to full throttle and the clamp is reported.
    implausible_thrust_normalised: float = 2.0
    source_system: int = 245  # the bridge's own ids, outside the vehicles' 1..N
    source_component: int = mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER
    configure_streams: bool = True  # ask the vehicle for the used streams only (SET_MESSAGE_INTERVAL)
    telemetry_stream_rate_hz: float = 50.0  # ATTITUDE_QUATERNION and LOCAL_POSITION_NED, with configure_streams

    def __post_init__(self) -> None:
        for key, (low, high, unit) in BRIDGE_RANGES.items():
            value = _checked_number(getattr(self, key), _PREFIX + key, low, high, unit, key in INTEGER_KEYS)
            object.__setattr__(self, key, value)
        if not isinstance(self.configure_streams, bool):
            raise ValueError(f"{_PREFIX}configure_streams = {self.configure_streams!r}: expected true or false")
        if self.setpoint_mode not in SETPOINT_MODES:
            raise ValueError(f"{_PREFIX}setpoint_mode = {self.setpoint_mode!r}: "
                             f"expected one of {', '.join(SETPOINT_MODES)}")
        if self.failsafe_action not in FAILSAFE_ACTIONS:
            raise ValueError(f"{_PREFIX}failsafe_action = {self.failsafe_action!r}: "
                             f"expected one of {', '.join(FAILSAFE_ACTIONS)}")
        if self.arm_max_heartbeat_age_s > self.link_timeout_s:
            raise ValueError(f"{_PREFIX}arm_max_heartbeat_age_s = {self.arm_max_heartbeat_age_s} must not exceed "
                             f"{_PREFIX}link_timeout_s = {self.link_timeout_s}")
        vehicles = []
        for number, vehicle in enumerate(self.vehicles, start=1):
            prefix = f"{_PREFIX}vehicles[{number}]."
            vehicles.append(replace(
                vehicle, system_id=_checked_number(vehicle.system_id, prefix + "system_id", 1, 255, "", integer=True),
                component_id=_checked_number(vehicle.component_id, prefix + "component_id", 1, 255, "", integer=True)))
        vehicles = tuple(vehicles)
        object.__setattr__(self, "vehicles", vehicles)
        if not vehicles:
            raise ValueError(f"{_PREFIX}vehicles is empty: configure at least one vehicle")
        system_ids = [vehicle.system_id for vehicle in vehicles]
        for number, vehicle in enumerate(vehicles, start=1):
            prefix = f"{_PREFIX}vehicles[{number}]."
            if not isinstance(vehicle.thrust_model, ThrustModel):
                raise ValueError(f"{prefix}thrust_model is missing: every vehicle needs a thrust scaling")
            if vehicle.failsafe_hover_force_N is not None:
                _checked_number(vehicle.failsafe_hover_force_N, prefix + "failsafe_hover_force_N", 0.0,
                                vehicle.thrust_model.full_throttle_force_N, " N")
            if vehicle.system_id in system_ids[:number - 1]:
                raise ValueError(f"{prefix}system_id = {vehicle.system_id} is used by more than one vehicle")
        if self.source_system in system_ids:
            raise ValueError(f"{_PREFIX}source_system = {self.source_system} equals a vehicle's system_id: "
                             f"the bridge needs an id of its own")

    @classmethod
    def from_mapping(cls, mapping: Mapping) -> BridgeConfig:
        """Build from plain data (YAML or ROS parameters): the bridge keys above plus
        `vehicles`, a list of {connection?, system_id?, component_id?, thrust_model,
        signing_key_hex?, signing_key_file?, failsafe_hover_force_N?}. Vehicle i (1-based) defaults
        to PX4 SITL instance i-1: connection udpin:127.0.0.1:(14539 + i), system_id i.
        Unknown keys are errors, so a typo cannot silently fall back to a default."""
        known = {item.name for item in fields(cls)}
        unknown = sorted(set(mapping) - known)
        if unknown:
            raise ValueError(f"unknown {_PREFIX[:-1]} parameter(s): {', '.join(unknown)}")
        vehicles_data = mapping.get("vehicles")
        if not isinstance(vehicles_data, Sequence) or isinstance(vehicles_data, (str, bytes)) or not vehicles_data:
            raise ValueError(f"{_PREFIX}vehicles must be a non-empty list of vehicle mappings")
        vehicles = tuple(_vehicle_from_mapping(data, number) for number, data in enumerate(vehicles_data, start=1))
        return cls(**{**mapping, "vehicles": vehicles})


_VEHICLE_KEYS = {"connection", "system_id", "component_id", "thrust_model", "signing_key_hex",
                 "signing_key_file", "failsafe_hover_force_N"}


def _vehicle_from_mapping(data: Mapping, number: int) -> VehicleConfig:
    prefix = f"{_PREFIX}vehicles[{number}]."
    if not isinstance(data, Mapping):
        raise ValueError(f"{prefix[:-1]} must be a mapping, got {data!r}")
    unknown = sorted(set(data) - _VEHICLE_KEYS)
    if unknown:
        raise ValueError(f"unknown {prefix[:-1]} parameter(s): {', '.join(unknown)}")
    if data.get("thrust_model") is None:
        raise ValueError(f"{prefix}thrust_model is missing: every vehicle needs a thrust scaling "
                         f"(model 'max_thrust' with max_thrust_N, or model 'hover' with hover_throttle and mass_kg)")
    try:
        signing_key = load_signing_key(data.get("signing_key_hex") or None, data.get("signing_key_file") or None)
    except (ValueError, OSError) as error:
        raise ValueError(f"{prefix}signing key: {error}") from error
    return VehicleConfig(
        connection=data.get("connection") or px4_sitl_connection(number - 1),
        system_id=data.get("system_id", number),
        component_id=data.get("component_id", 1),
        thrust_model=ThrustModel.from_params(data.get("thrust_model"), prefix=prefix + "thrust_model."),
        signing_key=signing_key,
        failsafe_hover_force_N=data.get("failsafe_hover_force_N"),
    )


# --- results and snapshots ----------------------------------------------------------------------
class VehicleCommand(enum.StrEnum):
    ARM = "arm"
    DISARM = "disarm"
    OFFBOARD_START = "offboard_start"
    OFFBOARD_STOP = "offboard_stop"
    LAND = "land"
    EMERGENCY_STOP = "emergency_stop"


class CommandOutcome(enum.StrEnum):
    ACCEPTED = "accepted"  # COMMAND_ACK with MAV_RESULT_ACCEPTED
    DENIED = "denied"  # COMMAND_ACK with another result (see mav_result)
    TIMEOUT = "timeout"  # no final COMMAND_ACK after every attempt
    REFUSED = "refused"  # the bridge did not send it: a pre-check failed (see detail)


class FailsafeState(enum.StrEnum):
    NO_COMMAND = "no_command"
    NONE = "none"
    STALE_HOVER = "stale_hover"
    LAND_REQUESTED = "land_requested"
    LANDING = "landing"
    HOLD_REQUESTED = "hold_requested"
    HOLDING = "holding"
    EMERGENCY_STOP = "emergency_stop"


_STREAMING_STATES = {FailsafeState.NONE, FailsafeState.STALE_HOVER, FailsafeState.LAND_REQUESTED,
                     FailsafeState.HOLD_REQUESTED}
_HOVER_STATES = {FailsafeState.STALE_HOVER, FailsafeState.LAND_REQUESTED, FailsafeState.HOLD_REQUESTED}
# The failsafe states that follow the vehicle, and the PX4 mode each one waits for (None: not engaged yet).
_ENGAGED_MODES = {FailsafeState.LAND_REQUESTED: None, FailsafeState.HOLD_REQUESTED: None,
                  FailsafeState.LANDING: "AUTO_LAND", FailsafeState.HOLDING: "AUTO_LOITER"}


@dataclass(frozen=True)
class CommandResult:
    """Outcome of one vehicle command."""

    drone_index: int
    command: VehicleCommand
    outcome: CommandOutcome
    mav_result: int | None = None
    detail: str = ""

    @property
    def accepted(self) -> bool:
        return self.outcome is CommandOutcome.ACCEPTED

    @property
    def mav_result_name(self) -> str:
        return mav_result_name(self.mav_result) if self.mav_result is not None else ""


@dataclass(frozen=True)
class CommandVerdict:
    """What `on_command` did with one command."""

    accepted: bool
    reason: str = ""
    thrust_normalised: float | None = None
    thrust_clamped: bool = False


@dataclass(frozen=True)
class SetpointRecord:
    """One SET_ATTITUDE_TARGET as it left the socket (for diagnostics and benchmarks)."""

    drone_index: int
    sent_at_s: float
    q_ned_frd: tuple[float, float, float, float]
    thrust: float
    # (body_roll_rate, body_pitch_rate, body_yaw_rate) as sent: roll and pitch are always 0 and ignored
    # (type_mask); body_yaw_rate is the world-z (NED down) yaw rate PX4 takes as feedforward, or 0 and ignored.
    rate_fields: tuple[float, float, float]
    type_mask: int
    failsafe_state: str
    command_received_at_s: float | None  # None for failsafe hover setpoints
    first_send_of_command: bool


@dataclass(frozen=True)
class Telemetry:
    """Latest telemetry of one vehicle in the suite's frames (ENU world, FLU body), SI units.
    A group is None until its message has arrived; *_received_s are core clock times."""

    position_enu: tuple[float, float, float] | None = None
    velocity_enu: tuple[float, float, float] | None = None
    position_received_s: float | None = None
    attitude_quat_enu_flu: tuple[float, float, float, float] | None = None  # (w, x, y, z)
    attitude_bryant: tuple[float, float, float] | None = None  # absolute (phi, theta, psi)
    body_rates_flu: tuple[float, float, float] | None = None
    attitude_received_s: float | None = None
    battery_voltage_V: float | None = None
    battery_current_A: float | None = None
    battery_remaining: float | None = None  # fraction 0..1
    battery_received_s: float | None = None


@dataclass(frozen=True)
class LinkStatus:
    """Snapshot of one vehicle's link, mode and bridge state."""

    drone_index: int
    system_id: int
    connected: bool
    armed: bool
    offboard: bool
    flight_mode: str
    heartbeat_age_s: float | None
    failsafe_state: str
    setpoint_rate_hz: float  # measured over the last second
    streaming_for_s: float | None
    setpoints_sent: int
    commands_accepted: int
    commands_rejected: int
    last_reject_reason: str
    thrust_clamped: int
    offboard_drops: int
    last_event: str
    last_command_stamp_s: float | None
    local_address: str
    peer_address: str | None
    link: LinkCounters
    last_vehicle_notice: str = ""  # latest STATUSTEXT from the vehicle
    streams_configured: int = 0  # SET_MESSAGE_INTERVAL requests the vehicle accepted
    stream_requests_refused: int = 0
    unused_messages: int = 0  # messages received that the bridge does not use


@dataclass(frozen=True)
class CommandTiming:
    """How one drone's commands came and left (module docstring): (p50, p95, max) in ms over the last
    AGE_WINDOW_S, None before two samples."""

    age_ms: tuple[float, float, float] | None  # from reaching the bridge to leaving in a setpoint
    arrival_gap_ms: tuple[float, float, float] | None  # between arrivals at the bridge
    stamp_gap_ms: tuple[float, float, float] | None  # between the commands' own stamps


# --- per-vehicle state ----------------------------------------------------------------------------
@dataclass(frozen=True)
class _Setpoint:
    q_ned_frd: tuple[float, float, float, float]
    thrust: float
    rate_fields: tuple[float, float, float]  # see SetpointRecord
    type_mask: int


@dataclass(frozen=True)
class _AcceptedCommand:
    received_at: float  # when it reached the bridge (core clock)
    stamp_s: float | None
    setpoint: _Setpoint
    heading_enu: float
    vertical_thrust_N: float


@dataclass
class _PendingCommand:
    command: VehicleCommand
    mav_command: int
    params: tuple[float, ...]
    future: Future
    deadline: float
    attempts_left: int
    confirmation: int = 0
    on_result: Callable[[CommandResult], None] | None = None  # runs under the vehicle lock
    sent_at: float = 0.0
    refusal: CommandResult | None = None  # the refusing ACK's result, once it is in `_Vehicle.refused`
    releases_latch: bool = False  # an arm asked for while (or before) no emergency stop was in force


@dataclass
class _StreamRequest:
    message_id: int
    interval_us: float  # -1 stops the stream
    attempts_left: int
    deadline: float = math.inf  # of the attempt in flight


@dataclass
class _StreamRequests:
    """SET_MESSAGE_INTERVAL requests of one vehicle, one in flight at a time (module docstring)."""

    queue: deque = field(default_factory=deque)  # _StreamRequest still to send (again)
    in_flight: _StreamRequest | None = None
    quiet_until: float = -math.inf  # after an unanswered request: no new one, and stray ACKs are ignored
    stop_asked_at: dict = field(default_factory=dict)  # message id -> when its stop was last asked
    refused: set = field(default_factory=set)
    configured: int = 0
    refused_count: int = 0
    unused_messages: int = 0


@dataclass
class _Vehicle:
    index: int
    config: VehicleConfig
    link: MavlinkLink
    lock: threading.Lock = field(default_factory=threading.Lock)
    failsafe: FailsafeState = FailsafeState.NO_COMMAND
    last_command: _AcceptedCommand | None = None
    last_command_sent: bool = False
    hover_started_at: float | None = None
    failsafe_request_pending: bool = False
    streaming_since: float | None = None
    last_setpoint_nominal: float | None = None  # scheduled time of the last send (see _setpoint_due)
    last_send_was_fresh: bool = False  # it carried a command not sent before
    commands_since_send: int = 0  # valid commands taken since the last fresh send
    send_times: deque = field(default_factory=lambda: deque(maxlen=1024))
    setpoints_sent: int = 0
    next_heartbeat_due: float = 0.0
    last_heartbeat_at: float | None = None
    connected: bool = False
    armed: bool = False
    offboard: bool = False
    flight_mode: str = "UNKNOWN"
    expect_offboard: bool = False
    offboard_drops: int = 0
    pending: dict[int, _PendingCommand] = field(default_factory=dict)  # MAV_CMD -> awaiting its COMMAND_ACK
    refused: list[_PendingCommand] = field(default_factory=list)  # refused, waiting REASON_WAIT_S for a reason
    commands_accepted: int = 0
    commands_rejected: int = 0
    last_reject_reason: str = ""
    last_reject_logged_at: float = -math.inf
    thrust_clamped: int = 0
    last_event: str = ""
    telemetry: Telemetry = field(default_factory=Telemetry)
    engaged_mode_seen: bool = False  # landing/holding: the vehicle has reported the land/hold mode
    notices: deque = field(default_factory=lambda: deque(maxlen=32))  # (time, STATUSTEXT) from the vehicle
    ages: deque = field(default_factory=lambda: deque(maxlen=4096))  # (time, command age at send)
    arrival_gaps: deque = field(default_factory=lambda: deque(maxlen=4096))  # (time, gap)
    stamp_gaps: deque = field(default_factory=lambda: deque(maxlen=4096))  # (time, gap)
    streams: _StreamRequests = field(default_factory=_StreamRequests)


_REJECT_LOG_INTERVAL_S = 1.0  # commands may come at 1 kHz: log rejections at most this often
REASON_WAIT_S = 0.25  # a refusing COMMAND_ACK waits this long for the vehicle's STATUSTEXT / EVENT
AGE_WINDOW_S = 10.0
STREAM_RETRY_S = 5.0
# Messages the bridge reads (never stopped) and the streams it asks for (name -> rate, None =
# telemetry_stream_rate_hz); HEARTBEAT cannot be configured in PX4.
_USED_MESSAGES = {"HEARTBEAT", "COMMAND_ACK", "STATUSTEXT", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED",
                  "ODOMETRY", "SYS_STATUS"}
_WANTED_STREAMS = {"ATTITUDE_QUATERNION": None, "LOCAL_POSITION_NED": None, "SYS_STATUS": 1.0}
_STATUSTEXT_LEVELS = {severity: logging.ERROR for severity in range(4)} | {4: logging.WARNING}
_RATE_WINDOW_S = 1.0
_MAX_IDLE_S = 0.02  # the I/O thread wakes at least this often (stop requests, timeouts)
_MAX_ANGLE_RAD = 2.0 * math.pi


def _tuple(values: np.ndarray) -> tuple[float, ...]:
    return tuple(float(value) for value in values)


class BridgeCore:
    """The bridge for N vehicles; drone indices are 1..N (the suite's drone numbering)."""

    def __init__(self, config: BridgeConfig, *, clock: Callable[[], float] = time.monotonic,
                 on_setpoint_sent: Callable[[SetpointRecord], None] | None = None) -> None:
        """Open one socket per vehicle (OSError names the connection that failed). `on_setpoint_sent`
        is called, with the vehicle's lock held, for every setpoint that left a socket."""
        self.config = config
        self._clock = clock
        self._on_setpoint_sent = on_setpoint_sent
        self._started_at = clock()
        self._period = 1.0 / config.setpoint_rate_hz
        self._stale_s = config.command_stale_ms / 1000.0
        self._vehicles: list[_Vehicle] = []
        try:
            for number, vehicle_config in enumerate(config.vehicles, start=1):
                link = MavlinkLink(vehicle_config.connection, expected_system=vehicle_config.system_id,
                                   expected_component=vehicle_config.component_id,
                                   source_system=config.source_system, source_component=config.source_component,
                                   signing_key=vehicle_config.signing_key, signing_link_id=number, clock=clock)
                self._vehicles.append(_Vehicle(index=number, config=vehicle_config, link=link))
        except Exception:
            for vehicle in self._vehicles:
                vehicle.link.close()
            raise
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._closed = False

    # -- lifecycle --
    def start(self) -> None:
        """Run the I/O loop (`tick`) in a daemon thread until `close`."""
        if self._thread is not None or self._closed:
            raise RuntimeError("BridgeCore.start(): already started, or closed")
        self._thread = threading.Thread(target=self._run, name="mavlink-bridge-io", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        sockets = [vehicle.link.fileno() for vehicle in self._vehicles]
        while not self._stop.is_set():
            try:
                next_due = self.tick()
                if self._stop.is_set():  # close() ran meanwhile (e.g. from a Future callback)
                    break
                timeout = min(max(next_due - self._clock(), 0.0), _MAX_IDLE_S)
                select.select(sockets, [], [], timeout)  # wakes on any packet, or when the next send is due
            except Exception:  # a bug in one tick must not stop the bridge for good
                if self._stop.is_set():
                    break
                LOGGER.exception("mavlink bridge I/O loop error")
                self._stop.wait(_MAX_IDLE_S)

    def close(self) -> None:
        """Stop the I/O thread, resolve pending commands as refused, close the sockets. Idempotent."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        resolutions = []
        for vehicle in self._vehicles:
            with vehicle.lock:
                for pending in vehicle.pending.values():
                    resolutions.append((pending.future, CommandResult(vehicle.index, pending.command,
                                                                      CommandOutcome.REFUSED, detail="bridge closed")))
                for pending in vehicle.refused:
                    resolutions.append((pending.future, self._with_reasons(vehicle, pending)))
                vehicle.pending.clear()
                vehicle.refused.clear()
                vehicle.link.close()
        self._resolve(resolutions)

    def __enter__(self) -> BridgeCore:
        return self

    def __exit__(self, *_exc) -> None:
        self.close()

    # -- commands from the ROS side --
    def on_command(self, drone_index: int, thrust_N: float, eta_desired: Sequence[float],
                   body_rates_flu: Sequence[float] | None = None, stamp_s: float | None = None,
                   received_at_s: float | None = None) -> CommandVerdict:
        """Take the attitude controller's command for one drone: collective thrust u1 [N], desired
        absolute Bryant angles (ENU/FLU) [rad], and in "attitude_rates" mode the desired body rates
        omega = T(eta) eta_dot in FLU [rad/s] (fpr_control.rotations.angular_velocity_matrix).
        A non-finite, wrongly sized or out-of-range command is rejected, counted and reported; the
        previous valid command stays in use until it goes stale. ValueError for an unknown drone.
        `received_at_s`: when the command reached the bridge on the core's clock (default: now)."""
        received_at = self._clock() if received_at_s is None else float(received_at_s)
        vehicle = self._vehicle(drone_index)
        try:
            accepted, verdict = self._prepare_command(vehicle, thrust_N, eta_desired, body_rates_flu, stamp_s,
                                                      received_at)
        except (TypeError, ValueError) as error:  # not numbers at all
            accepted, verdict = None, CommandVerdict(False, f"malformed command: {error}")
        resolutions: list = []
        with vehicle.lock:
            if accepted is None:
                self._count_rejection(vehicle, verdict.reason, received_at)
                return verdict
            vehicle.commands_accepted += 1
            vehicle.thrust_clamped += verdict.thrust_clamped
            previous = vehicle.last_command
            if previous is not None:
                vehicle.arrival_gaps.append((received_at, received_at - previous.received_at))
                if previous.stamp_s is not None and accepted.stamp_s is not None:
                    vehicle.stamp_gaps.append((received_at, accepted.stamp_s - previous.stamp_s))
            vehicle.last_command = accepted
            vehicle.last_command_sent = False
            vehicle.commands_since_send += 1
            self._run_failsafe(vehicle, received_at, resolutions)
            self._stream(vehicle, received_at)
        self._resolve(resolutions)
        return verdict

    def _prepare_command(self, vehicle: _Vehicle, thrust_N, eta_desired, body_rates_flu, stamp_s,
                         received_at: float) -> tuple[_AcceptedCommand | None, CommandVerdict]:
        config = self.config
        thrust = float(thrust_N)
        eta = np.asarray(eta_desired, dtype=float)
        if eta.shape != (3,):
            return None, CommandVerdict(False, f"eta_desired must have 3 elements, got shape {eta.shape}")
        if not (math.isfinite(thrust) and np.all(np.isfinite(eta))):
            return None, CommandVerdict(False, "non-finite thrust or eta_desired")
        if thrust < 0.0:
            return None, CommandVerdict(False, f"negative thrust {thrust:g} N")
        normalised = vehicle.config.thrust_model.normalise(thrust)
        if normalised.unclamped > config.implausible_thrust_normalised:
            return None, CommandVerdict(False, f"thrust {thrust:g} N is {normalised.unclamped:.2f} of full throttle "
                                               f"(limit {config.implausible_thrust_normalised:g}): implausible")
        if np.any(np.abs(eta) > _MAX_ANGLE_RAD):
            return None, CommandVerdict(False, f"eta_desired {eta.tolist()} outside [-2 pi, 2 pi] rad")
        rotation = bryant_rotation(eta)
        up_z = rotation[2, 2]  # world-z component of the body z axis
        tilt = math.acos(min(max(up_z, -1.0), 1.0))
        if tilt > config.max_tilt_rad:
            return None, CommandVerdict(False, f"tilt {tilt:.3f} rad exceeds max_tilt_rad {config.max_tilt_rad:g}")
        rate_fields = (0.0, 0.0, 0.0)
        type_mask = TYPE_MASK_IGNORE_BODY_RATES
        if config.setpoint_mode == "attitude_rates":
            if body_rates_flu is None:
                return None, CommandVerdict(False, "body_rates_flu is required in setpoint_mode 'attitude_rates'")
            rates = np.asarray(body_rates_flu, dtype=float)
            if rates.shape != (3,) or not np.all(np.isfinite(rates)):
                return None, CommandVerdict(False, "body_rates_flu must be 3 finite values")
            if np.linalg.norm(rates) > config.max_body_rate_rad_s:
                return None, CommandVerdict(False, f"body rate {np.linalg.norm(rates):.2f} rad/s exceeds "
                                                   f"max_body_rate_rad_s {config.max_body_rate_rad_s:g}")
            # PX4 takes only a world-z yaw rate beside an attitude (module docstring): the down component of
            # the desired angular velocity in the world, R omega.
            yaw_rate_down = float(frames.enu_to_ned(rotation @ rates)[2])
            rate_fields = (0.0, 0.0, yaw_rate_down)
            type_mask = TYPE_MASK_ATTITUDE_YAW_RATE
        stamp = float(stamp_s) if stamp_s is not None and math.isfinite(float(stamp_s)) else None
        q_ned_frd = frames.quat_enu_flu_to_ned_frd(frames.rotation_to_quat(rotation))
        setpoint = _Setpoint(_tuple(q_ned_frd), normalised.value, rate_fields, type_mask)
        accepted = _AcceptedCommand(received_at=received_at, stamp_s=stamp, setpoint=setpoint,
                                    heading_enu=frames.heading_enu(rotation), vertical_thrust_N=thrust * max(up_z, 0.0))
        return accepted, CommandVerdict(True, thrust_normalised=normalised.value, thrust_clamped=normalised.clamped)

    def _count_rejection(self, vehicle: _Vehicle, reason: str, now: float) -> None:
        vehicle.commands_rejected += 1
        vehicle.last_reject_reason = reason
        if now - vehicle.last_reject_logged_at >= _REJECT_LOG_INTERVAL_S:
            vehicle.last_reject_logged_at = now
            LOGGER.warning("drone %d: command rejected (%d so far): %s",
                           vehicle.index, vehicle.commands_rejected, reason)

    # -- vehicle commands --
    def request(self, drone_index: int, command: VehicleCommand | str, force: bool = False) -> Future | list[Future]:
        """Send a vehicle command; returns a Future of CommandResult (a list of them, in drone order,
        for drone_index = ALL_DRONES). Never blocks. `force` only matters for disarm and
        emergency_stop: it forces the disarm (param2 = 21196), also in flight; emergency_stop
        without force lands. arm is refused unless a heartbeat arrived within
        arm_max_heartbeat_age_s; offboard_start unless fresh commands have been streamed for more
        than stream_before_offboard_s. These pre-checks cannot be forced."""
        command = VehicleCommand(command)
        vehicles = self._vehicles if drone_index == ALL_DRONES else [self._vehicle(drone_index)]
        if command is VehicleCommand.EMERGENCY_STOP:
            # Every addressed stream stops before any command goes out, whatever happens to the commands.
            for vehicle in vehicles:
                with vehicle.lock:
                    self._latch_emergency_stop(vehicle, self._clock())
        futures, resolutions = [], []
        for vehicle in vehicles:
            future: Future = Future()
            try:
                with vehicle.lock:
                    future = self._request_locked(vehicle, command, force, self._clock(), resolutions)
            except Exception as error:  # one vehicle's failure must not cost the others their command
                LOGGER.exception("drone %d: %s failed in the bridge", vehicle.index, command.value)
                resolutions.append((future, CommandResult(vehicle.index, command, CommandOutcome.REFUSED,
                                                          detail=f"bridge error {error!r}")))
            futures.append(future)
        self._resolve(resolutions)
        return futures if drone_index == ALL_DRONES else futures[0]

    def _latch_emergency_stop(self, vehicle: _Vehicle, now: float) -> None:
        """Stop streaming; only an arm asked for from now on may release the latch (module docstring)."""
        self._set_failsafe(vehicle, FailsafeState.EMERGENCY_STOP, now, "emergency stop requested")
        for pending in vehicle.pending.values():
            pending.releases_latch = False

    def _request_locked(self, vehicle: _Vehicle, command: VehicleCommand, force: bool, now: float,
                        resolutions: list, on_result: Callable[[CommandResult], None] | None = None) -> Future:
        future: Future = Future()
        refusal = self._precheck(vehicle, command, now)
        mav_command, params = self._command_long_of(command, force)
        pending = vehicle.pending.get(mav_command)  # only commands still awaiting their COMMAND_ACK
        if not refusal and pending is not None:
            if _same_params(pending.params, params):
                # The same command is in flight: share its answer, which is not known yet.
                pending.on_result = pending.on_result or on_result
                pending.releases_latch = pending.releases_latch or command is VehicleCommand.ARM
                return pending.future
            if command is VehicleCommand.EMERGENCY_STOP:
                del vehicle.pending[mav_command]
                superseded = CommandResult(vehicle.index, pending.command, CommandOutcome.REFUSED,
                                           detail="superseded by emergency_stop")
                resolutions.append((pending.future, superseded))
            else:
                refusal = f"another MAV_CMD {mav_command} ({pending.command.value}) is awaiting its COMMAND_ACK"
        if refusal:
            LOGGER.warning("drone %d: %s refused: %s", vehicle.index, command.value, refusal)
            resolutions.append((future, CommandResult(vehicle.index, command, CommandOutcome.REFUSED, detail=refusal)))
            return future
        if command not in (VehicleCommand.OFFBOARD_START, VehicleCommand.ARM):
            vehicle.expect_offboard = False  # we asked for a mode change: leaving offboard is no drop
        vehicle.pending[mav_command] = _PendingCommand(
            command=command, mav_command=mav_command, params=params, future=future,
            deadline=now + self.config.ack_timeout_s, attempts_left=self.config.command_attempts - 1,
            on_result=on_result, sent_at=now, releases_latch=command is VehicleCommand.ARM)
        self._send_command_long(vehicle, vehicle.pending[mav_command])
        LOGGER.info("drone %d: %s sent (MAV_CMD %d, params %s)", vehicle.index, command.value, mav_command, params)
        return future

    def _precheck(self, vehicle: _Vehicle, command: VehicleCommand, now: float) -> str:
        if vehicle.link.peer_address is None:
            return "no link: nothing received from the vehicle yet, so there is no address to send to"
        if command is VehicleCommand.ARM:
            age = None if vehicle.last_heartbeat_at is None else now - vehicle.last_heartbeat_at
            if age is None or age > self.config.arm_max_heartbeat_age_s:
                seen = "no heartbeat yet" if age is None else f"last heartbeat {age:.2f} s ago"
                return f"link not fresh: {seen} (arming needs one within {self.config.arm_max_heartbeat_age_s:g} s)"
        if command is VehicleCommand.OFFBOARD_START:
            if not vehicle.connected:
                return "link lost: no heartbeat within link_timeout_s"
            if vehicle.failsafe is not FailsafeState.NONE:
                return f"not forwarding fresh commands (failsafe state {vehicle.failsafe.value})"
            streamed = 0.0 if vehicle.streaming_since is None else now - vehicle.streaming_since
            if streamed <= self.config.stream_before_offboard_s:
                return (f"setpoints have streamed for {streamed:.2f} s; PX4 needs more than 1 s, the bridge "
                        f"waits for stream_before_offboard_s = {self.config.stream_before_offboard_s:g} s")
        return ""

    @staticmethod
    def _command_long_of(command: VehicleCommand, force: bool) -> tuple[int, tuple[float, ...]]:
        nan = math.nan
        custom = float(mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
        arm_disarm = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM
        force_param = FORCE_ARM_DISARM_MAGIC if force else 0.0
        if command is VehicleCommand.ARM:
            return arm_disarm, (1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        if command is VehicleCommand.DISARM or (command is VehicleCommand.EMERGENCY_STOP and force):
            return arm_disarm, (0.0, force_param, 0.0, 0.0, 0.0, 0.0, 0.0)
        if command is VehicleCommand.OFFBOARD_START:
            return mavlink2.MAV_CMD_DO_SET_MODE, (custom, float(PX4_MAIN_MODE_OFFBOARD), 0.0, 0.0, 0.0, 0.0, 0.0)
        if command is VehicleCommand.OFFBOARD_STOP:
            return mavlink2.MAV_CMD_DO_SET_MODE, (custom, float(PX4_MAIN_MODE_AUTO), float(PX4_SUB_MODE_AUTO_LOITER),
                                                  0.0, 0.0, 0.0, 0.0)
        # LAND, and EMERGENCY_STOP without force. NaN yaw/lat/lon/alt: land here, keep the heading.
        return mavlink2.MAV_CMD_NAV_LAND, (0.0, 0.0, 0.0, nan, nan, nan, nan)

    def _send_command_long(self, vehicle: _Vehicle, pending: _PendingCommand) -> None:
        message = vehicle.link.mav.command_long_encode(vehicle.config.system_id, vehicle.config.component_id,
                                                       pending.mav_command, pending.confirmation, *pending.params)
        vehicle.link.send(message)

    # -- the I/O loop --
    def tick(self) -> float:
        """Receive, update link state, resolve or retry commands, run the failsafe, send due setpoints
        and heartbeats, for every vehicle. Returns the clock time of the next scheduled event."""
        resolutions: list = []
        next_due = self._clock() + _MAX_IDLE_S
        for vehicle in self._vehicles:
            with vehicle.lock:
                now = self._clock()
                for message in vehicle.link.poll():
                    self._handle_message(vehicle, message, now, resolutions)
                self._update_connection(vehicle, now)
                self._expire_commands(vehicle, now, resolutions)
                self._run_failsafe(vehicle, now, resolutions)
                self._stream(vehicle, now)
                self._send_heartbeat(vehicle, now)
                if self.config.configure_streams:
                    self._request_streams(vehicle, now)
                next_due = min(next_due, vehicle.next_heartbeat_due)
                if vehicle.failsafe in _STREAMING_STATES:
                    next_due = min(next_due, self._next_wake(vehicle, now))
        self._resolve(resolutions)
        return next_due

    @staticmethod
    def _resolve(resolutions: list) -> None:
        # Futures are resolved outside the vehicle locks: their callbacks may call back into the core.
        for future, result in resolutions:
            if not future.done():
                future.set_result(result)

    def _handle_message(self, vehicle: _Vehicle, message, now: float, resolutions: list) -> None:
        kind = message.get_type()
        if kind not in _USED_MESSAGES:
            vehicle.streams.unused_messages += 1
            if self.config.configure_streams:
                self._stop_stream(vehicle, message.get_msgId(), now)
        elif kind == "HEARTBEAT":
            self._handle_heartbeat(vehicle, message, now)
        elif kind == "COMMAND_ACK":
            self._handle_ack(vehicle, message, now, resolutions)
        elif kind == "ATTITUDE_QUATERNION":
            self._take_attitude(vehicle, (message.q1, message.q2, message.q3, message.q4),
                                (message.rollspeed, message.pitchspeed, message.yawspeed), now)
        elif kind == "LOCAL_POSITION_NED":
            self._take_position(vehicle, (message.x, message.y, message.z), (message.vx, message.vy, message.vz), now)
        elif kind == "ODOMETRY":
            self._handle_odometry(vehicle, message, now)
        elif kind == "SYS_STATUS":
            self._handle_sys_status(vehicle, message, now)
        elif kind == "STATUSTEXT":
            text = message.text.rstrip("\x00").rstrip()  # PX4 ends an event's STATUSTEXT twin with a tab
            self._take_notice(vehicle, now, f"STATUSTEXT {text!r}",
                              _STATUSTEXT_LEVELS.get(message.severity, logging.INFO))

    def _take_notice(self, vehicle: _Vehicle, now: float, text: str, level: int) -> None:
        vehicle.notices.append((now, text))
        LOGGER.log(level, "drone %d: vehicle says %s", vehicle.index, text)

    # -- stream configuration --
    def _queue_stream_request(self, vehicle: _Vehicle, message_id: int, interval_us: float) -> None:
        vehicle.streams.queue.append(_StreamRequest(message_id, interval_us, self.config.command_attempts))

    def _stop_stream(self, vehicle: _Vehicle, message_id: int, now: float) -> None:
        streams = vehicle.streams
        if message_id in streams.refused or now - streams.stop_asked_at.get(message_id, -math.inf) < STREAM_RETRY_S:
            return
        streams.stop_asked_at[message_id] = now
        self._queue_stream_request(vehicle, message_id, -1.0)

    def _ask_for_wanted_streams(self, vehicle: _Vehicle) -> None:
        for name, rate in _WANTED_STREAMS.items():
            self._queue_stream_request(vehicle, getattr(mavlink2, f"MAVLINK_MSG_ID_{name}"),
                                       1e6 / (rate or self.config.telemetry_stream_rate_hz))

    def _request_streams(self, vehicle: _Vehicle, now: float) -> None:
        streams = vehicle.streams
        request = streams.in_flight
        if request is not None:
            if now < request.deadline:
                return
            streams.in_flight = None
            streams.quiet_until = now + self.config.ack_timeout_s  # a late ACK may still come: let it pass
            retry = request.attempts_left > 0
            LOGGER.info("drone %d: no COMMAND_ACK for SET_MESSAGE_INTERVAL of message %d%s", vehicle.index,
                        request.message_id, "; asking again" if retry else f" after {self.config.command_attempts} "
                        f"attempt(s); not asked again")
            if retry:
                streams.queue.append(request)
        if not streams.queue or now < streams.quiet_until or vehicle.link.peer_address is None:
            return
        request = streams.queue.popleft()
        request.attempts_left -= 1
        request.deadline = now + self.config.ack_timeout_s
        streams.in_flight = request
        vehicle.link.send(vehicle.link.mav.command_long_encode(
            vehicle.config.system_id, vehicle.config.component_id, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
            float(request.message_id), request.interval_us, 0.0, 0.0, 0.0, 0.0, 0.0))

    def _handle_stream_ack(self, vehicle: _Vehicle, result: int, now: float) -> None:
        streams = vehicle.streams
        request = streams.in_flight
        if request is None or now > request.deadline:
            return  # nothing asked, or the answer to a request that already timed out: no one's to credit
        streams.in_flight = None
        if result == mavlink2.MAV_RESULT_ACCEPTED:
            streams.configured += 1
            return
        streams.refused.add(request.message_id)
        streams.refused_count += 1
        LOGGER.info("drone %d: SET_MESSAGE_INTERVAL of message %d to %g us refused (%s); not asked again",
                    vehicle.index, request.message_id, request.interval_us, mav_result_name(result))

    def _handle_heartbeat(self, vehicle: _Vehicle, message, now: float) -> None:
        vehicle.last_heartbeat_at = now
        vehicle.armed = bool(message.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED)
        is_px4_mode = (message.autopilot == mavlink2.MAV_AUTOPILOT_PX4
                       and message.base_mode & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
        flight_mode = px4_flight_mode_name(message.custom_mode) if is_px4_mode else "UNKNOWN"
        offboard = bool(is_px4_mode) and px4_mode_parts(message.custom_mode)[0] == PX4_MAIN_MODE_OFFBOARD
        if flight_mode != vehicle.flight_mode:
            LOGGER.info("drone %d: flight mode %s -> %s", vehicle.index, vehicle.flight_mode, flight_mode)
        if vehicle.offboard and not offboard and vehicle.expect_offboard:
            vehicle.offboard_drops += 1
            vehicle.expect_offboard = False
            self._event(vehicle, f"vehicle left offboard unasked (now {flight_mode})", logging.WARNING)
        vehicle.flight_mode, vehicle.offboard = flight_mode, offboard
        self._follow_engaged_failsafe(vehicle, now)

    def _follow_engaged_failsafe(self, vehicle: _Vehicle, now: float) -> None:
        """land/hold requested, landing and holding last as long as the vehicle says so (module docstring)."""
        if vehicle.failsafe not in _ENGAGED_MODES:
            return
        engaged_mode = _ENGAGED_MODES[vehicle.failsafe]  # None while requested: only a disarm ends it then
        if engaged_mode is not None and vehicle.flight_mode == engaged_mode:
            vehicle.engaged_mode_seen = True
        if not vehicle.armed:
            reason = f"vehicle disarmed ({vehicle.flight_mode}): failsafe over"
        elif engaged_mode is not None and vehicle.engaged_mode_seen and vehicle.flight_mode != engaged_mode:
            reason = f"vehicle left {engaged_mode} for {vehicle.flight_mode}: failsafe over"
        else:
            return
        vehicle.last_command = None  # only commands sent from now on may drive the vehicle
        self._set_failsafe(vehicle, FailsafeState.NO_COMMAND, now, reason)

    def _handle_ack(self, vehicle: _Vehicle, message, now: float, resolutions: list) -> None:
        if message.target_system not in (0, self.config.source_system):
            return
        if message.command == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
            self._handle_stream_ack(vehicle, message.result, now)
            return
        pending = vehicle.pending.get(message.command)
        if pending is None:
            return
        if message.result == mavlink2.MAV_RESULT_IN_PROGRESS:
            pending.deadline = now + self.config.ack_timeout_s
            return
        del vehicle.pending[message.command]  # answered: a new request of this MAV_CMD goes out anew
        detail = f"COMMAND_ACK {mav_result_name(message.result)}"
        if message.result != mavlink2.MAV_RESULT_ACCEPTED:
            # Hold the answer briefly: PX4's reason (STATUSTEXT / EVENT) may follow the ACK.
            pending.refusal = CommandResult(vehicle.index, pending.command, CommandOutcome.DENIED,
                                            int(message.result), detail=detail)
            pending.deadline = now + REASON_WAIT_S
            vehicle.refused.append(pending)
            return
        result = CommandResult(vehicle.index, pending.command, CommandOutcome.ACCEPTED, int(message.result),
                               detail=detail)
        self._finish_command(vehicle, pending, result, resolutions)

    @staticmethod
    def _with_reasons(vehicle: _Vehicle, pending: _PendingCommand) -> CommandResult:
        """A refusal with the vehicle's notices from the first send to the end of the reason wait."""
        result = pending.refusal
        reasons = [text for received_at, text in vehicle.notices if pending.sent_at <= received_at <= pending.deadline]
        if not reasons:
            return replace(result, detail=f"{result.detail}; the vehicle gave no reason")
        return replace(result, detail=f"{result.detail}; vehicle: {'; '.join(reasons)}")

    def _expire_commands(self, vehicle: _Vehicle, now: float, resolutions: list) -> None:
        waited = [pending for pending in vehicle.refused if now >= pending.deadline]
        for pending in waited:
            vehicle.refused.remove(pending)
            self._finish_command(vehicle, pending, self._with_reasons(vehicle, pending), resolutions)
        for mav_command, pending in list(vehicle.pending.items()):
            if now < pending.deadline:
                continue
            if pending.attempts_left > 0:
                pending.attempts_left -= 1
                pending.confirmation += 1
                pending.deadline = now + self.config.ack_timeout_s
                self._send_command_long(vehicle, pending)
                continue
            del vehicle.pending[mav_command]
            detail = f"no COMMAND_ACK after {pending.confirmation + 1} attempt(s) of {self.config.ack_timeout_s:g} s"
            result = CommandResult(vehicle.index, pending.command, CommandOutcome.TIMEOUT, detail=detail)
            self._finish_command(vehicle, pending, result, resolutions)

    def _finish_command(self, vehicle: _Vehicle, pending: _PendingCommand, result: CommandResult,
                        resolutions: list) -> None:
        level = logging.INFO if result.accepted else logging.WARNING
        LOGGER.log(level, "drone %d: %s %s: %s",
                   vehicle.index, result.command.value, result.outcome.value, result.detail)
        if result.accepted and result.command is VehicleCommand.OFFBOARD_START:
            vehicle.expect_offboard = True
        re_armed = result.accepted and result.command is VehicleCommand.ARM and pending.releases_latch
        if re_armed and vehicle.failsafe is FailsafeState.EMERGENCY_STOP:
            vehicle.last_command = None  # only commands sent after the re-arm may drive the vehicle
            self._set_failsafe(vehicle, FailsafeState.NO_COMMAND, self._clock(), "re-armed after emergency stop")
        if pending.on_result is not None:
            pending.on_result(result)
        resolutions.append((pending.future, result))

    def _update_connection(self, vehicle: _Vehicle, now: float) -> None:
        last = vehicle.last_heartbeat_at
        connected = last is not None and now - last <= self.config.link_timeout_s
        if connected != vehicle.connected:
            vehicle.connected = connected
            if connected:
                self._event(vehicle, f"link up: heartbeat from system {vehicle.config.system_id}", logging.INFO)
                if self.config.configure_streams:
                    self._ask_for_wanted_streams(vehicle)
            else:
                self._event(vehicle, f"link lost: no heartbeat for {now - last:.2f} s", logging.WARNING)

    # -- failsafe --
    def _set_failsafe(self, vehicle: _Vehicle, state: FailsafeState, now: float, reason: str) -> None:
        if state is vehicle.failsafe:
            return
        level = logging.INFO if state in (FailsafeState.NONE, FailsafeState.NO_COMMAND) else logging.WARNING
        self._event(vehicle, f"failsafe {vehicle.failsafe.value} -> {state.value}: {reason}", level)
        vehicle.failsafe = state
        vehicle.engaged_mode_seen = False
        if state is FailsafeState.STALE_HOVER:
            vehicle.hover_started_at = now

    def _event(self, vehicle: _Vehicle, text: str, level: int) -> None:
        vehicle.last_event = text
        LOGGER.log(level, "drone %d: %s", vehicle.index, text)

    def _run_failsafe(self, vehicle: _Vehicle, now: float, resolutions: list) -> None:
        state = vehicle.failsafe
        if state is FailsafeState.EMERGENCY_STOP or vehicle.last_command is None:
            return
        age = now - vehicle.last_command.received_at
        if age <= self._stale_s:
            if state is not FailsafeState.NONE:
                self._set_failsafe(vehicle, FailsafeState.NONE, now, "fresh commands: forwarding")
            return
        if state is FailsafeState.NONE:
            reason = f"last command {1000 * age:.0f} ms old (command_stale_ms {self.config.command_stale_ms:g})"
            self._set_failsafe(vehicle, FailsafeState.STALE_HOVER, now, reason)
        elif state is FailsafeState.STALE_HOVER and now - vehicle.hover_started_at >= self.config.failsafe_hover_s:
            land = self.config.failsafe_action == "land"
            self._set_failsafe(vehicle, FailsafeState.LAND_REQUESTED if land else FailsafeState.HOLD_REQUESTED, now,
                               f"hovered {self.config.failsafe_hover_s:g} s without fresh commands")
        requested = vehicle.failsafe in (FailsafeState.LAND_REQUESTED, FailsafeState.HOLD_REQUESTED)
        if requested and not vehicle.failsafe_request_pending:
            self._request_failsafe_action(vehicle, now, resolutions)

    def _request_failsafe_action(self, vehicle: _Vehicle, now: float, resolutions: list) -> None:
        requested = vehicle.failsafe
        command = VehicleCommand.LAND if requested is FailsafeState.LAND_REQUESTED else VehicleCommand.OFFBOARD_STOP
        engaged = FailsafeState.LANDING if requested is FailsafeState.LAND_REQUESTED else FailsafeState.HOLDING

        def on_result(result: CommandResult) -> None:
            vehicle.failsafe_request_pending = False
            if vehicle.failsafe is not requested:
                return  # fresh commands or an emergency stop took over meanwhile
            if result.accepted:
                self._set_failsafe(vehicle, engaged, self._clock(), f"vehicle accepted {command.value}")
            else:
                self._event(vehicle, f"failsafe {command.value} not accepted ({result.outcome.value}: "
                                     f"{result.detail}); hovering and asking again", logging.ERROR)

        self._request_locked(vehicle, command, False, now, resolutions, on_result=on_result)
        # Refused before sending (no link yet, another mode change in flight): ask again next tick.
        vehicle.failsafe_request_pending = any(pending.on_result is on_result for pending in vehicle.pending.values())

    # -- streaming --
    def _setpoint_due(self, vehicle: _Vehicle, fresh: bool) -> float:
        """When the next setpoint may go out, from the schedule time of the last one (period P),
        for a new command (`fresh`) or a repeat of the last one:
        - a new command after a new command: P, so commands faster than the rate are sent at
          exactly the rate, each send carrying the latest;
        - a new command after a repeat: 0.9 P, to catch up with the commands;
        - a repeat after a new command: 1.1 P, so that a command arriving at the rate, a little
          late, is not beaten by a repeat of its predecessor;
        - a repeat after a repeat: P (no commands, slower ones, or the failsafe hover).
        The average stays at the rate; `_stream` also moves the schedule towards the commands'
        arrivals, so commands arriving at the rate mostly leave the moment they arrive."""
        if vehicle.last_setpoint_nominal is None:
            return -math.inf
        if fresh:
            factor = 1.0 if vehicle.last_send_was_fresh else 0.9
        else:
            factor = 1.1 if vehicle.last_send_was_fresh else 1.0
        return vehicle.last_setpoint_nominal + factor * self._period

    def _fresh_waiting(self, vehicle: _Vehicle) -> bool:
        return vehicle.failsafe not in _HOVER_STATES and not vehicle.last_command_sent

    def _next_wake(self, vehicle: _Vehicle, now: float) -> float:
        """When the I/O loop must look at this vehicle again for its stream."""
        fresh_due = self._setpoint_due(vehicle, fresh=True)
        if self._fresh_waiting(vehicle) or now < fresh_due:
            return fresh_due  # a command arriving before then waits for this moment
        return self._setpoint_due(vehicle, fresh=False)

    def _stream(self, vehicle: _Vehicle, now: float) -> None:
        """Send the setpoint if it is due: the latest command, or the hover setpoint in the failsafe."""
        if vehicle.failsafe not in _STREAMING_STATES:
            vehicle.streaming_since = None
            return
        fresh_waiting = self._fresh_waiting(vehicle)
        due = self._setpoint_due(vehicle, fresh_waiting)
        if now < due:
            return
        hovering = vehicle.failsafe in _HOVER_STATES
        setpoint = self._hover_setpoint(vehicle) if hovering else vehicle.last_command.setpoint
        message = vehicle.link.mav.set_attitude_target_encode(
            int(1000 * (now - self._started_at)) & 0xFFFFFFFF, vehicle.config.system_id, vehicle.config.component_id,
            setpoint.type_mask, setpoint.q_ned_frd, *setpoint.rate_fields, setpoint.thrust)
        sent_at = vehicle.link.send(message)
        if sent_at is None:
            return
        if vehicle.streaming_since is None:
            vehicle.streaming_since = sent_at
        fresh = fresh_waiting
        vehicle.last_command_sent = vehicle.last_command_sent or not hovering
        if now - due >= 0.5 * self._period:
            nominal = now  # after a stall: restart the schedule, no burst to catch up
        elif fresh and vehicle.commands_since_send == 1:
            # One command per period: lock the schedule onto the commands' arrivals. It follows an
            # early one (that waited) by up to 0.1 P and a late one by up to 0.05 P, so it settles
            # at the earliest arrivals and a jittery command stream mostly goes out on arrival.
            arrival = vehicle.last_command.received_at
            if arrival <= due:
                nominal = max(arrival, due - 0.1 * self._period)
            else:
                nominal = min(arrival, due + 0.05 * self._period)
        else:
            nominal = due  # late ticks do not slow the average rate
        vehicle.last_setpoint_nominal = nominal
        vehicle.last_send_was_fresh = fresh
        if fresh:
            vehicle.commands_since_send = 0
        vehicle.send_times.append(sent_at)
        vehicle.setpoints_sent += 1
        if fresh:
            vehicle.ages.append((sent_at, sent_at - vehicle.last_command.received_at))
        if self._on_setpoint_sent is not None:
            self._on_setpoint_sent(SetpointRecord(
                vehicle.index, sent_at, setpoint.q_ned_frd, setpoint.thrust, setpoint.rate_fields,
                setpoint.type_mask, vehicle.failsafe.value,
                None if hovering else vehicle.last_command.received_at, fresh))

    def _hover_setpoint(self, vehicle: _Vehicle) -> _Setpoint:
        last = vehicle.last_command
        force = vehicle.config.failsafe_hover_force_N
        force = last.vertical_thrust_N if force is None else force
        q_ned_frd = frames.bryant_to_quat_ned_frd(np.array([0.0, 0.0, last.heading_enu]))
        thrust = vehicle.config.thrust_model.normalise(force).value
        return _Setpoint(_tuple(q_ned_frd), thrust, (0.0, 0.0, 0.0), TYPE_MASK_IGNORE_BODY_RATES)

    def _send_heartbeat(self, vehicle: _Vehicle, now: float) -> None:
        if now < vehicle.next_heartbeat_due:
            return
        vehicle.next_heartbeat_due = now + 1.0 / self.config.heartbeat_rate_hz
        message = vehicle.link.mav.heartbeat_encode(mavlink2.MAV_TYPE_ONBOARD_CONTROLLER,
                                                    mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, mavlink2.MAV_STATE_ACTIVE)
        vehicle.link.send(message)

    # -- telemetry in --
    def _take_attitude(self, vehicle: _Vehicle, q_ned_frd, rates_frd, now: float) -> None:
        values = np.array([*q_ned_frd, *rates_frd], dtype=float)
        if not np.all(np.isfinite(values)) or abs(np.linalg.norm(values[:4]) - 1.0) > 0.1:
            return  # an attitude that is not a unit quaternion is no attitude
        q_enu_flu = frames.quat_ned_frd_to_enu_flu(values[:4])
        vehicle.telemetry = replace(vehicle.telemetry, attitude_quat_enu_flu=_tuple(q_enu_flu),
                                     attitude_bryant=_tuple(frames.quat_enu_flu_to_bryant(q_enu_flu)),
                                     body_rates_flu=_tuple(frames.frd_to_flu(values[4:])), attitude_received_s=now)

    def _take_position(self, vehicle: _Vehicle, position_ned, velocity_ned, now: float) -> None:
        """Position and velocity (NED); a velocity that is None or not finite is reported as unknown."""
        position = np.array(position_ned, dtype=float)
        if not np.all(np.isfinite(position)):
            return
        velocity = None if velocity_ned is None else np.array(velocity_ned, dtype=float)
        known = velocity is not None and np.all(np.isfinite(velocity))
        velocity_enu = _tuple(frames.ned_to_enu(velocity)) if known else None
        vehicle.telemetry = replace(vehicle.telemetry, position_enu=_tuple(frames.ned_to_enu(position)),
                                     velocity_enu=velocity_enu, position_received_s=now)

    def _handle_odometry(self, vehicle: _Vehicle, message, now: float) -> None:
        # PX4 (streams/ODOMETRY.hpp) sends the pose in MAV_FRAME_LOCAL_NED (or LOCAL_FRD, which has no
        # known heading and is skipped) and the velocity in LOCAL_NED or BODY_FRD (child_frame_id).
        if message.frame_id != mavlink2.MAV_FRAME_LOCAL_NED:
            return
        q_ned_frd = np.array(message.q, dtype=float)
        velocity = np.array([message.vx, message.vy, message.vz], dtype=float)
        q_usable = np.all(np.isfinite(q_ned_frd)) and np.linalg.norm(q_ned_frd) > 0.5
        if message.child_frame_id == mavlink2.MAV_FRAME_BODY_FRD:
            velocity = frames.quat_to_rotation(q_ned_frd) @ velocity if q_usable else None
        elif message.child_frame_id != mavlink2.MAV_FRAME_LOCAL_NED:
            velocity = None
        self._take_position(vehicle, (message.x, message.y, message.z), velocity, now)
        self._take_attitude(vehicle, q_ned_frd, (message.rollspeed, message.pitchspeed, message.yawspeed), now)

    def _handle_sys_status(self, vehicle: _Vehicle, message, now: float) -> None:
        # SYS_STATUS: voltage in mV (UINT16_MAX unknown), current in cA (-1 unknown), remaining in % (-1 unknown).
        voltage = None if message.voltage_battery == 0xFFFF else message.voltage_battery / 1000.0
        current = None if message.current_battery == -1 else message.current_battery / 100.0
        remaining = None if message.battery_remaining == -1 else message.battery_remaining / 100.0
        vehicle.telemetry = replace(vehicle.telemetry, battery_voltage_V=voltage, battery_current_A=current,
                                     battery_remaining=remaining, battery_received_s=now)

    # -- snapshots --
    def _vehicle(self, drone_index: int) -> _Vehicle:
        try:
            index = operator.index(drone_index)
        except TypeError:
            index = None
        if index is None or isinstance(drone_index, bool) or not 1 <= index <= len(self._vehicles):
            raise ValueError(f"drone_index {drone_index!r}: expected 1..{len(self._vehicles)}")
        return self._vehicles[index - 1]

    @property
    def drone_count(self) -> int:
        return len(self._vehicles)

    def telemetry(self, drone_index: int) -> Telemetry:
        """Latest converted telemetry of one drone (groups are None until received)."""
        vehicle = self._vehicle(drone_index)
        with vehicle.lock:
            return vehicle.telemetry

    def link_status(self, drone_index: int) -> LinkStatus:
        """Snapshot of one drone's link state, mode, failsafe state and counters."""
        vehicle = self._vehicle(drone_index)
        with vehicle.lock:
            now = self._clock()
            recent = [sent for sent in vehicle.send_times if now - sent <= _RATE_WINDOW_S]
            rate = (len(recent) - 1) / (recent[-1] - recent[0]) if len(recent) >= 2 and recent[-1] > recent[0] else 0.0
            host, port = vehicle.link.local_address
            peer = vehicle.link.peer_address
            return LinkStatus(
                drone_index=vehicle.index, system_id=vehicle.config.system_id, connected=vehicle.connected,
                armed=vehicle.armed, offboard=vehicle.offboard, flight_mode=vehicle.flight_mode,
                heartbeat_age_s=None if vehicle.last_heartbeat_at is None else now - vehicle.last_heartbeat_at,
                failsafe_state=vehicle.failsafe.value, setpoint_rate_hz=rate,
                streaming_for_s=None if vehicle.streaming_since is None else now - vehicle.streaming_since,
                setpoints_sent=vehicle.setpoints_sent, commands_accepted=vehicle.commands_accepted,
                commands_rejected=vehicle.commands_rejected, last_reject_reason=vehicle.last_reject_reason,
                thrust_clamped=vehicle.thrust_clamped, offboard_drops=vehicle.offboard_drops,
                last_event=vehicle.last_event,
                last_command_stamp_s=None if vehicle.last_command is None else vehicle.last_command.stamp_s,
                local_address=f"{host}:{port}", peer_address=None if peer is None else f"{peer[0]}:{peer[1]}",
                link=vehicle.link.counters(),
                last_vehicle_notice=vehicle.notices[-1][1] if vehicle.notices else "",
                streams_configured=vehicle.streams.configured,
                stream_requests_refused=vehicle.streams.refused_count,
                unused_messages=vehicle.streams.unused_messages)

    def command_timing(self, drone_index: int) -> CommandTiming:
        """The command age and gap distributions of one drone. The samples are copied under the vehicle's
        lock and the percentiles computed outside it, so the I/O loop and on_command never wait for them;
        meant for the low-rate diagnostics, not for every telemetry tick."""
        vehicle = self._vehicle(drone_index)
        with vehicle.lock:
            now = self._clock()
            samples = (list(vehicle.ages), list(vehicle.arrival_gaps), list(vehicle.stamp_gaps))
        return CommandTiming(*(_distribution_ms(values, now) for values in samples))


def _distribution_ms(samples: list, now: float) -> tuple[float, float, float] | None:
    """(p50, p95, max) in ms of the (time, seconds) samples of the last AGE_WINDOW_S."""
    values = [value for at, value in samples if now - at <= AGE_WINDOW_S]
    if len(values) < 2:
        return None
    p50, p95 = np.percentile(values, [50, 95])
    return 1000.0 * float(p50), 1000.0 * float(p95), 1000.0 * max(values)


def _same_params(first: tuple[float, ...], second: tuple[float, ...]) -> bool:
    """Equal COMMAND_LONG parameters, NaN ("use current") equal to NaN."""
    return all(a == b or (math.isnan(a) and math.isnan(b)) for a, b in zip(first, second, strict=True))
