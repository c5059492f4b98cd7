"""The setpoint stream of one vehicle with its failsafe state machine, and the validation of the commands it carries.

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

Streaming: each vehicle's stream starts with its first valid command and keeps the configured
rate on average (see `SetpointStream.setpoint_due`): a new command goes out as soon as the schedule allows,
the latest one is repeated when none came for a period, and the schedule locks onto commands
that arrive at the rate, so they leave on arrival.

Paced by the simulation (`paced`, the core on a `clock.SimulationClock`): the ticks are the multiples of
the period P in simulated time, read from the commands' stamps (the simulated time of the state each
answers). The first command whose stamp reaches a new tick leaves at once, whatever the clock says, so
the setpoint of tick n carries the command answering the state at n P on every run; the commands
between ticks are not sent. The latest command is repeated on the clock, P after the last send, only
when the stamps stopped moving (the plant held on its stand before PX4 arms, dead controllers) and in
the failsafe hover. `progress` says how far the stream has come: every state stamped before its
`clear_until_ns` has had its setpoint sent (the HIL physics waits for that before it integrates on).
"""
from __future__ import annotations

import enum
import logging
import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from fpr_control.maths.rotations import bryant_rotation

from fpr_control.interface import frames
from .commands import CommandResult, Resolutions, VehicleCommand
from .config import BridgeConfig, VehicleConfig
from .link import MavlinkLink
from .telemetry import as_tuple

TYPE_MASK_IGNORE_BODY_RATES = 1 | 2 | 4  # attitude + thrust
TYPE_MASK_ATTITUDE_YAW_RATE = 1 | 2  # attitude + thrust + world-z yaw-rate feedforward (never 0: see above)
MAX_ANGLE_RAD = 2.0 * math.pi


class FailsafeState(enum.StrEnum):
    NO_COMMAND = "no_command"
    NONE = "none"
    STALE_HOVER = "stale_hover"
    LAND_REQUESTED = "land_requested"
    LANDING = "landing"
    HOLD_REQUESTED = "hold_requested"
    HOLDING = "holding"
    EMERGENCY_STOP = "emergency_stop"


STREAMING_STATES = {FailsafeState.NONE, FailsafeState.STALE_HOVER, FailsafeState.LAND_REQUESTED,
                    FailsafeState.HOLD_REQUESTED}
HOVER_STATES = {FailsafeState.STALE_HOVER, FailsafeState.LAND_REQUESTED, FailsafeState.HOLD_REQUESTED}
# The failsafe states that follow the vehicle, and the PX4 mode each one waits for (None: not engaged yet).
_ENGAGED_MODES = {FailsafeState.LAND_REQUESTED: None, FailsafeState.HOLD_REQUESTED: None,
                  FailsafeState.LANDING: "AUTO_LAND", FailsafeState.HOLDING: "AUTO_LOITER"}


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
class Setpoint:
    q_ned_frd: tuple[float, float, float, float]
    thrust: float
    rate_fields: tuple[float, float, float]  # see SetpointRecord
    type_mask: int


@dataclass(frozen=True)
class AcceptedCommand:
    received_at: float  # when it reached the bridge (core clock)
    stamp_s: float | None
    setpoint: Setpoint
    heading_enu: float
    vertical_thrust_N: float
    step: int | None = None  # the state step it answers (lockstep), if given


@dataclass(frozen=True)
class StreamProgress:
    """How far one paced stream has come: its last forwarded command, and the stamp before which every state's
    setpoint has been sent (the next tick)."""

    forwarding: bool  # failsafe state none: commands are forwarded
    step: int | None  # state step of the last command sent (None: nothing sent, or no step given)
    sent_stamp_ns: int | None
    clear_until_ns: int  # 0 while nothing was sent


def prepare_command(config: BridgeConfig, vehicle: VehicleConfig, thrust_N, eta_desired,
                    body_rates_flu: Sequence[float] | None, stamp_s, received_at: float, step: int | None = None
                    ) -> tuple[AcceptedCommand | None, CommandVerdict]:
    """The setpoint of one attitude-controller command, or None and the reason it is rejected (non-finite,
    negative or implausible thrust, angles outside [-2 pi, 2 pi], too much tilt, bad or too large rates).
    TypeError or ValueError when the inputs are not numbers at all."""
    thrust = float(thrust_N)
    eta = np.asarray(eta_desired, dtype=float)
    if eta.shape != (3,):
        return None, CommandVerdict(False, f"eta_desired must have 3 elements, got shape {eta.shape}")
    if not (math.isfinite(thrust) and np.all(np.isfinite(eta))):
        return None, CommandVerdict(False, "non-finite thrust or eta_desired")
    if thrust < 0.0:
        return None, CommandVerdict(False, f"negative thrust {thrust:g} N")
    normalised = vehicle.thrust_model.normalise(thrust)
    if normalised.unclamped > config.implausible_thrust_normalised:
        return None, CommandVerdict(False, f"thrust {thrust:g} N is {normalised.unclamped:.2f} of full throttle "
                                           f"(limit {config.implausible_thrust_normalised:g}): implausible")
    if np.any(np.abs(eta) > MAX_ANGLE_RAD):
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
    setpoint = Setpoint(as_tuple(q_ned_frd), normalised.value, rate_fields, type_mask)
    accepted = AcceptedCommand(received_at=received_at, stamp_s=stamp, setpoint=setpoint,
                               heading_enu=frames.heading_enu(rotation), vertical_thrust_N=thrust * max(up_z, 0.0),
                               step=None if step is None else int(step))
    return accepted, CommandVerdict(True, thrust_normalised=normalised.value, thrust_clamped=normalised.clamped)


# request_action(command, now, resolutions, on_result) -> whether that command now awaits its COMMAND_ACK
RequestAction = Callable[[VehicleCommand, float, Resolutions, Callable[[CommandResult], None]], bool]


class SetpointStream:
    """The SET_ATTITUDE_TARGET stream of one vehicle and its failsafe state (module docstring). Not
    thread-safe: the core calls it under the vehicle's lock. `event(text, level)` reports a transition
    (the vehicle's last_event and the log); `request_action` asks the vehicle to land or hold."""

    def __init__(self, index: int, config: BridgeConfig, vehicle: VehicleConfig, link: MavlinkLink, *,
                 clock: Callable[[], float], started_at: float, event: Callable[[str, int], None],
                 request_action: RequestAction,
                 on_setpoint_sent: Callable[[SetpointRecord], None] | None = None, paced: bool = False) -> None:
        self._index = index
        self._config = config
        self._vehicle = vehicle
        self._link = link
        self._clock = clock
        self._started_at = started_at
        self._event = event
        self._request_action = request_action
        self._on_setpoint_sent = on_setpoint_sent
        self._period = 1.0 / config.setpoint_rate_hz
        self._stale_s = config.command_stale_ms / 1000.0
        self.failsafe = FailsafeState.NO_COMMAND
        self.last_command: AcceptedCommand | None = None
        self._last_command_sent = False
        self._hover_started_at: float | None = None
        self._failsafe_request_pending = False
        self._engaged_mode_seen = False  # landing/holding: the vehicle has reported the land/hold mode
        self.streaming_since: float | None = None
        self._last_setpoint_nominal: float | None = None  # scheduled time of the last send (see setpoint_due)
        self._last_send_was_fresh = False  # it carried a command not sent before
        self._commands_since_send = 0  # valid commands taken since the last fresh send
        self.send_times: deque = deque(maxlen=1024)
        self.setpoints_sent = 0
        self.ages: deque = deque(maxlen=4096)  # (time, command age at send)
        self._pacing = _Pacing(config.setpoint_rate_hz) if paced else None  # module docstring, "Paced"

    @property
    def streaming(self) -> bool:
        return self.failsafe in STREAMING_STATES

    # -- commands and failsafe --
    def take(self, command: AcceptedCommand, resolutions: Resolutions) -> None:
        """A valid command arrived: it is the one to stream from now on (it may also end a failsafe)."""
        self.last_command = command
        self._last_command_sent = False
        self._commands_since_send += 1
        if self._pacing is not None:
            self._pacing.took(command)
        self.run_failsafe(command.received_at, resolutions)
        self.stream(command.received_at)

    def set_failsafe(self, state: FailsafeState, now: float, reason: str) -> None:
        if state is self.failsafe:
            return
        level = logging.INFO if state in (FailsafeState.NONE, FailsafeState.NO_COMMAND) else logging.WARNING
        self._event(f"failsafe {self.failsafe.value} -> {state.value}: {reason}", level)
        self.failsafe = state
        self._engaged_mode_seen = False
        if state is FailsafeState.STALE_HOVER:
            self._hover_started_at = now

    def release_emergency_stop(self, now: float) -> None:
        """An arm asked for after the emergency stop was accepted: only commands sent from now on may drive."""
        if self.failsafe is FailsafeState.EMERGENCY_STOP:
            self.last_command = None
            self.set_failsafe(FailsafeState.NO_COMMAND, now, "re-armed after emergency stop")

    def run_failsafe(self, now: float, resolutions: Resolutions) -> None:
        state = self.failsafe
        if state is FailsafeState.EMERGENCY_STOP or self.last_command is None:
            return
        age = now - self.last_command.received_at
        if age <= self._stale_s:
            if state is not FailsafeState.NONE:
                self.set_failsafe(FailsafeState.NONE, now, "fresh commands: forwarding")
            return
        if state is FailsafeState.NONE:
            reason = f"last command {1000 * age:.0f} ms old (command_stale_ms {self._config.command_stale_ms:g})"
            self.set_failsafe(FailsafeState.STALE_HOVER, now, reason)
        elif state is FailsafeState.STALE_HOVER and now - self._hover_started_at >= self._config.failsafe_hover_s:
            land = self._config.failsafe_action == "land"
            self.set_failsafe(FailsafeState.LAND_REQUESTED if land else FailsafeState.HOLD_REQUESTED, now,
                              f"hovered {self._config.failsafe_hover_s:g} s without fresh commands")
        requested = self.failsafe in (FailsafeState.LAND_REQUESTED, FailsafeState.HOLD_REQUESTED)
        if requested and not self._failsafe_request_pending:
            self._request_failsafe_action(now, resolutions)

    def _request_failsafe_action(self, now: float, resolutions: Resolutions) -> None:
        requested = self.failsafe
        command = VehicleCommand.LAND if requested is FailsafeState.LAND_REQUESTED else VehicleCommand.OFFBOARD_STOP
        engaged = FailsafeState.LANDING if requested is FailsafeState.LAND_REQUESTED else FailsafeState.HOLDING

        def on_result(result: CommandResult) -> None:
            self._failsafe_request_pending = False
            if self.failsafe is not requested:
                return  # fresh commands or an emergency stop took over meanwhile
            if result.accepted:
                self.set_failsafe(engaged, self._clock(), f"vehicle accepted {command.value}")
            else:
                self._event(f"failsafe {command.value} not accepted ({result.outcome.value}: "
                            f"{result.detail}); hovering and asking again", logging.ERROR)

        # Refused before sending (no link yet, another mode change in flight): ask again next tick.
        self._failsafe_request_pending = self._request_action(command, now, resolutions, on_result)

    def follow_vehicle(self, flight_mode: str, armed: bool, now: float) -> None:
        """land/hold requested, landing and holding last as long as the vehicle says so (module docstring)."""
        if self.failsafe not in _ENGAGED_MODES:
            return
        engaged_mode = _ENGAGED_MODES[self.failsafe]  # None while requested: only a disarm ends it then
        if engaged_mode is not None and flight_mode == engaged_mode:
            self._engaged_mode_seen = True
        if not armed:
            reason = f"vehicle disarmed ({flight_mode}): failsafe over"
        elif engaged_mode is not None and self._engaged_mode_seen and flight_mode != engaged_mode:
            reason = f"vehicle left {engaged_mode} for {flight_mode}: failsafe over"
        else:
            return
        self.last_command = None  # only commands sent from now on may drive the vehicle
        self.set_failsafe(FailsafeState.NO_COMMAND, now, reason)

    # -- streaming --
    def setpoint_due(self, fresh: bool) -> float:
        """When the next setpoint may go out, from the schedule time of the last one (period P),
        for a new command (`fresh`) or a repeat of the last one:
        - a new command after a new command: P, so commands faster than the rate are sent at
          exactly the rate, each send carrying the latest;
        - a new command after a repeat: 0.9 P, to catch up with the commands;
        - a repeat after a new command: 1.1 P, so that a command arriving at the rate, a little
          late, is not beaten by a repeat of its predecessor;
        - a repeat after a repeat: P (no commands, slower ones, or the failsafe hover).
        The average stays at the rate; `stream` also moves the schedule towards the commands'
        arrivals, so commands arriving at the rate mostly leave the moment they arrive."""
        if self._last_setpoint_nominal is None:
            return -math.inf
        if fresh:
            factor = 1.0 if self._last_send_was_fresh else 0.9
        else:
            factor = 1.1 if self._last_send_was_fresh else 1.0
        return self._last_setpoint_nominal + factor * self._period

    def _fresh_waiting(self) -> bool:
        return self.failsafe not in HOVER_STATES and not self._last_command_sent

    def next_wake(self, now: float) -> float:
        """When the I/O loop must look at this stream again."""
        if self._pacing is not None:
            return self._pacing.due(self.last_command, self._fresh_waiting(), self.failsafe in HOVER_STATES)
        fresh_due = self.setpoint_due(fresh=True)
        if self._fresh_waiting() or now < fresh_due:
            return fresh_due  # a command arriving before then waits for this moment
        return self.setpoint_due(fresh=False)

    def stream(self, now: float) -> None:
        """Send the setpoint if it is due: the latest command, or the hover setpoint in the failsafe."""
        if self.failsafe not in STREAMING_STATES:
            self.streaming_since = None
            return
        fresh_waiting = self._fresh_waiting()
        hovering = self.failsafe in HOVER_STATES
        if self._pacing is not None:
            due = self._pacing.due(self.last_command, fresh_waiting, hovering)
        else:
            due = self.setpoint_due(fresh_waiting)
        if now < due:
            return
        setpoint = self._hover_setpoint() if hovering else self.last_command.setpoint
        message = self._link.mav.set_attitude_target_encode(
            int(1000 * (now - self._started_at)) & 0xFFFFFFFF, self._vehicle.system_id, self._vehicle.component_id,
            setpoint.type_mask, setpoint.q_ned_frd, *setpoint.rate_fields, setpoint.thrust)
        sent_at = self._link.send(message)
        if sent_at is None:
            return
        if self.streaming_since is None:
            self.streaming_since = sent_at
        fresh = fresh_waiting
        self._last_command_sent = self._last_command_sent or not hovering
        if self._pacing is not None:
            self._pacing.sent(sent_at, None if hovering else self.last_command)
        else:
            self._schedule(now, due, fresh)
        self.send_times.append(sent_at)
        self.setpoints_sent += 1
        if fresh:
            self.ages.append((sent_at, sent_at - self.last_command.received_at))
        if self._on_setpoint_sent is not None:
            self._on_setpoint_sent(SetpointRecord(
                self._index, sent_at, setpoint.q_ned_frd, setpoint.thrust, setpoint.rate_fields,
                setpoint.type_mask, self.failsafe.value,
                None if hovering else self.last_command.received_at, fresh))

    def _schedule(self, now: float, due: float, fresh: bool) -> None:
        """The wall-clock schedule after a send (setpoint_due)."""
        if now - due >= 0.5 * self._period:
            nominal = now  # after a stall: restart the schedule, no burst to catch up
        elif fresh and self._commands_since_send == 1:
            # One command per period: lock the schedule onto the commands' arrivals. It follows an
            # early one (that waited) by up to 0.1 P and a late one by up to 0.05 P, so it settles
            # at the earliest arrivals and a jittery command stream mostly goes out on arrival.
            arrival = self.last_command.received_at
            if arrival <= due:
                nominal = max(arrival, due - 0.1 * self._period)
            else:
                nominal = min(arrival, due + 0.05 * self._period)
        else:
            nominal = due  # late ticks do not slow the average rate
        self._last_setpoint_nominal = nominal
        self._last_send_was_fresh = fresh
        if fresh:
            self._commands_since_send = 0

    def progress(self) -> StreamProgress:
        """How far the paced stream has come (ValueError for a stream on the wall clock's schedule)."""
        if self._pacing is None:
            raise ValueError("progress: this stream is not paced by the simulation")
        return self._pacing.progress(self.failsafe is FailsafeState.NONE)

    def _hover_setpoint(self) -> Setpoint:
        last = self.last_command
        force = self._vehicle.failsafe_hover_force_N
        force = last.vertical_thrust_N if force is None else force
        q_ned_frd = frames.bryant_to_quat_ned_frd(np.array([0.0, 0.0, last.heading_enu]))
        thrust = self._vehicle.thrust_model.normalise(force).value
        return Setpoint(as_tuple(q_ned_frd), thrust, (0.0, 0.0, 0.0), TYPE_MASK_IGNORE_BODY_RATES)


class _Pacing:
    """The ticks of a stream paced by the simulation (module docstring, "Paced"): tick n is [n P, (n + 1) P) of
    the commands' stamps in integer nanoseconds (a stamp is the simulated time of a step, exact to the ns)."""

    def __init__(self, rate_hz: float) -> None:
        self.period_ns = round(1e9 / rate_hz)
        self._period_s = self.period_ns * 1e-9
        self._sent_tick: int | None = None  # tick of the last command sent
        self._sent: AcceptedCommand | None = None
        self._last_send_at: float | None = None  # clock time of the last send (command or hover)
        self._newest_stamp_ns = -1
        self._moved_at = -math.inf  # clock time the commands' stamps last moved on

    def _pace_ns(self, command: AcceptedCommand) -> int:
        """A command's place on the ticks: its stamp; an unstamped one's arrival on the clock."""
        return round(1e9 * (command.received_at if command.stamp_s is None else command.stamp_s))

    def took(self, command: AcceptedCommand) -> None:
        pace = self._pace_ns(command)
        if command.stamp_s is None or pace > self._newest_stamp_ns:
            self._newest_stamp_ns = max(pace, self._newest_stamp_ns)
            self._moved_at = command.received_at

    def due(self, command: AcceptedCommand | None, fresh_waiting: bool, hovering: bool) -> float:
        """Clock time the next setpoint may go out: at once for a new command reaching a new tick, else a repeat P
        after the last send (and, forwarding, P after the stamps last moved)."""
        if self._last_send_at is None:
            return -math.inf
        if hovering:
            return self._last_send_at + self._period_s
        if fresh_waiting and command is not None and (
                self._sent_tick is None or self._pace_ns(command) // self.period_ns > self._sent_tick):
            return -math.inf
        return max(self._last_send_at, self._moved_at) + self._period_s

    def sent(self, sent_at: float, command: AcceptedCommand | None) -> None:
        """A setpoint left at `sent_at`, carrying `command` (None: the failsafe's hover)."""
        self._last_send_at = sent_at
        if command is not None:
            tick = self._pace_ns(command) // self.period_ns
            if self._sent_tick is None or tick >= self._sent_tick:
                self._sent_tick, self._sent = tick, command

    def progress(self, forwarding: bool) -> StreamProgress:
        sent = self._sent
        if sent is None or self._sent_tick is None:
            return StreamProgress(forwarding, None, None, 0)
        stamp = None if sent.stamp_s is None else round(1e9 * sent.stamp_s)
        return StreamProgress(forwarding, sent.step, stamp, (self._sent_tick + 1) * self.period_ns)
