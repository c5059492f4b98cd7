"""ROS-free core of the MAVLink bridge: the I/O loop running link, setpoints, commands and telemetry of N vehicles.

The ROS node (`node`) is a thin shell around one `BridgeCore`:

    core = BridgeCore(BridgeConfig.from_parameters(params))
    core.start()                                   # background I/O thread on the monotonic clock
    core.on_command(i, u1, eta_desired, omega_flu, stamp_s)   # per DroneCommand, i = 1..N
    future = core.request(i or ALL_DRONES, "arm")  # concurrent.futures.Future -> CommandResult
    core.telemetry(i), core.link_status(i)         # snapshots for PoseStamped, BatteryState, ...
    core.command_timing(i)                         # command age and gap percentiles (diagnostics)
    core.close()

Each vehicle is one `MavlinkLink` (link), one `SetpointStream` with its failsafe (setpoints), one
`CommandTransactions` (commands) and one `StreamRequests` (message_streams); this module owns what
joins them: the heartbeat state (connected, armed, flight mode, offboard drops), the pre-checks of
vehicle commands, the dispatch of received messages, and the snapshots.

Threading: every public method may be called from any thread. Each vehicle has its own lock,
socket and state; sockets are non-blocking, so a dead, slow or flooding link never holds up the
others. `request` never blocks: it sends the COMMAND_LONG and returns a Future that the I/O loop
(`start`, or the caller's own `tick` calls) resolves on COMMAND_ACK or after the retries time out.
Do not wait on such a Future in the thread that calls `tick`. All times come from the core's
clock: time.monotonic by default (real vehicles), or a `clock.SimulationClock` in a lockstep SITL
stack, set by the node from the simulator's clock (docs/px4.md, "One clock"): the setpoint ticks,
staleness, link and heartbeat timeouts, arming freshness and command transactions are then in
simulated seconds, the streams are paced by the commands' stamps (setpoints module docstring,
"Paced") and `setpoint_progress` says how far they have come; a vehicle heard while the simulated time
stands still puts that clock on its wall backstop (clock module docstring).

Command age: `on_command` takes the time the command reached the bridge (`received_at_s`, the
node's callback entry; else the call), and the failsafe measures the age from it, so time spent
queued before that (middleware, executor) is not in the age. `command_timing` reports the
distribution (p50, p95, max over AGE_WINDOW_S) of the age of each command when it left in a
setpoint, the gaps between arrivals, and the gaps between the commands' own stamps (the
publisher's side): arrival gaps much larger than stamp gaps mean the commands queued on the way
in, not that the controllers were late.
"""
from __future__ import annotations

import logging
import math
import operator
import select
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import Future
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from .commands import CommandOutcome, CommandResult, CommandTransactions, PendingCommand, Resolutions, VehicleCommand
from .clock import SimulationClock
from .config import BridgeConfig, VehicleConfig
from .link import LinkCounters, MavlinkLink, read_heartbeat
from .message_streams import USED_MESSAGES, StreamRequests
from .setpoints import CommandVerdict, FailsafeState, SetpointRecord, SetpointStream, StreamProgress, prepare_command
from .telemetry import TELEMETRY_MESSAGES, Telemetry, with_message

LOGGER = logging.getLogger("fpr_bringup.mavlink_bridge")

ALL_DRONES = 0  # request() target meaning every vehicle (fpr_msgs/VehicleCommand: drone_index 0)
AGE_WINDOW_S = 10.0
_REJECT_LOG_INTERVAL_S = 1.0  # commands may come at 1 kHz: log rejections at most this often
_STATUSTEXT_LEVELS = {severity: logging.ERROR for severity in range(4)} | {4: logging.WARNING}
_RATE_WINDOW_S = 1.0
_MAX_IDLE_S = 0.02  # the I/O thread wakes at least this often (stop requests, timeouts)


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
class SetpointProgress:
    """How far the paced streams have come over the vehicles that forward commands (`setpoint_progress`)."""

    forwarding: bool  # some vehicle forwards commands; False: nothing to wait for
    step: int | None  # the state step of the last command sent to every forwarding vehicle (None: unknown)
    clear_until_ns: int  # every state stamped before this has had its setpoint sent to every forwarding vehicle


@dataclass(frozen=True)
class CommandTiming:
    """How one drone's commands came and left (module docstring): (p50, p95, max) in ms over the last
    AGE_WINDOW_S, None before two samples."""

    age_ms: tuple[float, float, float] | None  # from reaching the bridge to leaving in a setpoint
    arrival_gap_ms: tuple[float, float, float] | None  # between arrivals at the bridge
    stamp_gap_ms: tuple[float, float, float] | None  # between the commands' own stamps


@dataclass
class _Vehicle:
    """One vehicle's parts and the state that joins them; guarded by `lock`."""

    index: int
    config: VehicleConfig
    link: MavlinkLink
    stream: SetpointStream = field(init=False)  # the parts, made by BridgeCore._assemble
    commands: CommandTransactions = field(init=False)
    streams: StreamRequests = field(init=False)
    lock: threading.Lock = field(default_factory=threading.Lock)
    next_heartbeat_due: float = 0.0
    last_heartbeat_at: float | None = None
    connected: bool = False
    armed: bool = False
    offboard: bool = False
    flight_mode: str = "UNKNOWN"
    expect_offboard: bool = False
    offboard_drops: int = 0
    commands_accepted: int = 0
    commands_rejected: int = 0
    last_reject_reason: str = ""
    last_reject_logged_at: float = -math.inf
    thrust_clamped: int = 0
    unused_messages: int = 0
    last_event: str = ""
    telemetry: Telemetry = field(default_factory=Telemetry)
    notices: deque = field(default_factory=lambda: deque(maxlen=32))  # (time, STATUSTEXT) from the vehicle
    arrival_gaps: deque = field(default_factory=lambda: deque(maxlen=4096))  # (time, gap)
    stamp_gaps: deque = field(default_factory=lambda: deque(maxlen=4096))  # (time, gap)


class BridgeCore:
    """The bridge for N vehicles; drone indices are 1..N (the suite's drone numbering)."""

    def __init__(self, config: BridgeConfig, *, clock: Callable[[], float] | SimulationClock = time.monotonic,
                 on_setpoint_sent: Callable[[SetpointRecord], None] | None = None) -> None:
        """Open one socket per vehicle (OSError names the connection that failed). `on_setpoint_sent`
        is called, with the vehicle's lock held, for every setpoint that left a socket. A SimulationClock
        paces the streams by the simulation (module docstring)."""
        self.config = config
        self._clock = clock
        self._simulation = clock if isinstance(clock, SimulationClock) else None
        self._on_wall = False  # the simulation clock's backstop, as last logged
        started_at = clock()
        self._vehicles: list[_Vehicle] = []
        try:
            for number, vehicle_config in enumerate(config.vehicles, start=1):
                link = MavlinkLink(vehicle_config.connection, expected_system=vehicle_config.system_id,
                                   expected_component=vehicle_config.component_id,
                                   source_system=config.source_system, source_component=config.source_component,
                                   signing_key=vehicle_config.signing_key, signing_link_id=number, clock=clock)
                self._vehicles.append(self._assemble(_Vehicle(index=number, config=vehicle_config, link=link),
                                                     started_at, on_setpoint_sent))
        except Exception:
            for vehicle in self._vehicles:
                vehicle.link.close()
            raise
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._closed = False

    def _assemble(self, vehicle: _Vehicle, started_at: float,
                  on_setpoint_sent: Callable[[SetpointRecord], None] | None) -> _Vehicle:
        config, ids = self.config, (vehicle.config.system_id, vehicle.config.component_id)

        def request_action(command: VehicleCommand, now: float, resolutions: Resolutions, on_result) -> bool:
            self._request_locked(vehicle, command, False, now, resolutions, on_result=on_result)
            return vehicle.commands.awaits(on_result)

        vehicle.stream = SetpointStream(
            vehicle.index, config, vehicle.config, vehicle.link, clock=self._clock, started_at=started_at,
            event=lambda text, level: self._event(vehicle, text, level), request_action=request_action,
            on_setpoint_sent=on_setpoint_sent, paced=self._simulation is not None)
        vehicle.commands = CommandTransactions(
            vehicle.index, vehicle.link, *ids, ack_timeout_s=config.ack_timeout_s, attempts=config.command_attempts,
            notices=vehicle.notices, on_finished=lambda pending, result: self._on_finished(vehicle, pending, result))
        vehicle.streams = StreamRequests(vehicle.index, vehicle.link, *ids, ack_timeout_s=config.ack_timeout_s,
                                         attempts=config.command_attempts,
                                         telemetry_rate_hz=config.telemetry_stream_rate_hz)
        return vehicle

    # -- lifecycle --
    def start(self) -> None:
        """Run the I/O loop (`tick`) in a daemon thread until `close`."""
        if self._thread is not None or self._closed:
            raise RuntimeError("BridgeCore.start(): already started, or closed")
        self._thread = threading.Thread(target=self._run, name="mavlink-bridge-io", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        simulation = self._simulation
        sockets = [vehicle.link.fileno() for vehicle in self._vehicles]
        if simulation is not None:
            sockets.append(simulation.fileno())  # readable once the simulated time reaches next_due
        while not self._stop.is_set():
            try:
                next_due = self.tick()
                if self._stop.is_set():  # close() ran meanwhile (e.g. from a Future callback)
                    break
                timeout = min(max(next_due - self._clock(), 0.0), _MAX_IDLE_S)
                if simulation is not None:
                    simulation.wake_at(next_due)
                select.select(sockets, [], [], timeout)  # wakes on any packet, or when the next send is due
                if simulation is not None:
                    simulation.drain()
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
        resolutions: Resolutions = []
        for vehicle in self._vehicles:
            with vehicle.lock:
                vehicle.commands.close(resolutions)
                vehicle.link.close()
        self._resolve(resolutions)

    def __enter__(self) -> BridgeCore:
        return self

    def __exit__(self, *_exc) -> None:
        self.close()

    # -- commands from the ROS side --
    def on_command(self, drone_index: int, thrust_N: float, eta_desired: Sequence[float],
                   body_rates_flu: Sequence[float] | None = None, stamp_s: float | None = None,
                   received_at_s: float | None = None, step: int | None = None) -> CommandVerdict:
        """Take the attitude controller's command for one drone: collective thrust u1 [N], desired
        absolute Bryant angles (ENU/FLU) [rad], and in "attitude_rates" mode the desired body rates
        omega = T(eta) eta_dot in FLU [rad/s] (fpr_control.maths.rotations.angular_velocity_matrix).
        A non-finite, wrongly sized or out-of-range command is rejected, counted and reported; the
        previous valid command stays in use until it goes stale. ValueError for an unknown drone.
        `received_at_s`: when the command reached the bridge on the core's clock (default: now); `step`: the state
        step it answers (lockstep), reported by `setpoint_progress`."""
        received_at = self._clock() if received_at_s is None else float(received_at_s)
        vehicle = self._vehicle(drone_index)
        try:
            accepted, verdict = prepare_command(self.config, vehicle.config, thrust_N, eta_desired, body_rates_flu,
                                                stamp_s, received_at, step)
        except (TypeError, ValueError) as error:  # not numbers at all
            accepted, verdict = None, CommandVerdict(False, f"malformed command: {error}")
        resolutions: Resolutions = []
        with vehicle.lock:
            if accepted is None:
                self._count_rejection(vehicle, verdict.reason, received_at)
                return verdict
            vehicle.commands_accepted += 1
            vehicle.thrust_clamped += verdict.thrust_clamped
            previous = vehicle.stream.last_command
            if previous is not None:
                vehicle.arrival_gaps.append((received_at, received_at - previous.received_at))
                if previous.stamp_s is not None and accepted.stamp_s is not None:
                    vehicle.stamp_gaps.append((received_at, accepted.stamp_s - previous.stamp_s))
            vehicle.stream.take(accepted, resolutions)
        self._resolve(resolutions)
        return verdict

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
        than stream_before_offboard_s. These pre-checks cannot be forced. An emergency_stop latches
        (setpoints module docstring): every addressed stream stops before any command goes out."""
        command = VehicleCommand(command)
        vehicles = self._vehicles if drone_index == ALL_DRONES else [self._vehicle(drone_index)]
        if command is VehicleCommand.EMERGENCY_STOP:
            for vehicle in vehicles:
                with vehicle.lock:
                    vehicle.stream.set_failsafe(FailsafeState.EMERGENCY_STOP, self._clock(), "emergency stop requested")
                    vehicle.commands.release_no_latch()  # only an arm asked for from now on may release it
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

    def _request_locked(self, vehicle: _Vehicle, command: VehicleCommand, force: bool, now: float,
                        resolutions: Resolutions, on_result: Callable[[CommandResult], None] | None = None) -> Future:
        future, sent = vehicle.commands.request(command, force, self._precheck(vehicle, command, now), now,
                                                resolutions, on_result)
        if sent and command not in (VehicleCommand.OFFBOARD_START, VehicleCommand.ARM):
            vehicle.expect_offboard = False  # we asked for a mode change: leaving offboard is no drop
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
            failsafe = vehicle.stream.failsafe
            if failsafe is not FailsafeState.NONE:
                return f"not forwarding fresh commands (failsafe state {failsafe.value})"
            since = vehicle.stream.streaming_since
            streamed = 0.0 if since is None else now - since
            if streamed <= self.config.stream_before_offboard_s:
                return (f"setpoints have streamed for {streamed:.2f} s; PX4 needs more than 1 s, the bridge "
                        f"waits for stream_before_offboard_s = {self.config.stream_before_offboard_s:g} s")
        return ""

    def _on_finished(self, vehicle: _Vehicle, pending: PendingCommand, result: CommandResult) -> None:
        """A command's final answer, before its own on_result: offboard expected, an emergency stop released."""
        if result.accepted and result.command is VehicleCommand.OFFBOARD_START:
            vehicle.expect_offboard = True
        if result.accepted and result.command is VehicleCommand.ARM and pending.releases_latch:
            vehicle.stream.release_emergency_stop(self._clock())

    # -- the I/O loop --
    def tick(self) -> float:
        """Receive, update link state, resolve or retry commands, run the failsafe, send due setpoints
        and heartbeats, for every vehicle. Returns the clock time of the next scheduled event."""
        resolutions: Resolutions = []
        next_due = self._clock() + _MAX_IDLE_S
        for vehicle in self._vehicles:
            with vehicle.lock:
                now = self._clock()
                for message in vehicle.link.poll():
                    self._handle_message(vehicle, message, now, resolutions)
                self._update_connection(vehicle, now)
                vehicle.commands.expire(now, resolutions)
                vehicle.stream.run_failsafe(now, resolutions)
                vehicle.stream.stream(now)
                if now >= vehicle.next_heartbeat_due:
                    vehicle.next_heartbeat_due = now + 1.0 / self.config.heartbeat_rate_hz
                    vehicle.link.send_heartbeat()
                if self.config.configure_streams:
                    vehicle.streams.poll(now)
                next_due = min(next_due, vehicle.next_heartbeat_due)
                if vehicle.stream.streaming:
                    next_due = min(next_due, vehicle.stream.next_wake(now))
        self._resolve(resolutions)
        self._report_backstop()
        return next_due

    def _report_backstop(self) -> None:
        """Log the simulation clock's moves onto and off its wall backstop (clock module docstring)."""
        simulation = self._simulation
        if simulation is None or simulation.on_wall == self._on_wall:
            return
        self._on_wall = simulation.on_wall
        if self._on_wall:
            LOGGER.error("the simulation clock has stood still for %.1f s of wall time while a vehicle still sends "
                         "heartbeats: it runs on a clock of its own, so the bridge times everything on the wall clock "
                         "until the simulation clock moves again (stale commands now hover and land it)",
                         simulation.stopped_for_s())
        else:
            LOGGER.warning("the simulation clock moves again: the bridge times everything on it")

    @staticmethod
    def _resolve(resolutions: Resolutions) -> None:
        # Futures are resolved outside the vehicle locks: their callbacks may call back into the core.
        for future, result in resolutions:
            if not future.done():
                future.set_result(result)

    def _handle_message(self, vehicle: _Vehicle, message, now: float, resolutions: Resolutions) -> None:
        kind = message.get_type()
        if kind not in USED_MESSAGES:
            vehicle.unused_messages += 1
            if self.config.configure_streams:
                vehicle.streams.stop(message.get_msgId(), now)
        elif kind == "HEARTBEAT":
            self._handle_heartbeat(vehicle, message, now)
        elif kind == "COMMAND_ACK":
            if message.target_system not in (0, self.config.source_system):
                return
            if message.command == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
                vehicle.streams.on_ack(message.result, now)
            else:
                vehicle.commands.on_ack(message, now, resolutions)
        elif kind in TELEMETRY_MESSAGES:
            vehicle.telemetry = with_message(vehicle.telemetry, message, now)
        elif kind == "STATUSTEXT":
            text = message.text.rstrip("\x00").rstrip()  # PX4 ends an event's STATUSTEXT twin with a tab
            notice = f"STATUSTEXT {text!r}"
            vehicle.notices.append((now, notice))
            LOGGER.log(_STATUSTEXT_LEVELS.get(message.severity, logging.INFO), "drone %d: vehicle says %s",
                       vehicle.index, notice)

    def _handle_heartbeat(self, vehicle: _Vehicle, message, now: float) -> None:
        if self._simulation is not None:
            self._simulation.heartbeat_seen()
        vehicle.last_heartbeat_at = now
        heartbeat = read_heartbeat(message)
        vehicle.armed = heartbeat.armed
        if heartbeat.flight_mode != vehicle.flight_mode:
            LOGGER.info("drone %d: flight mode %s -> %s", vehicle.index, vehicle.flight_mode, heartbeat.flight_mode)
        if vehicle.offboard and not heartbeat.offboard and vehicle.expect_offboard:
            vehicle.offboard_drops += 1
            vehicle.expect_offboard = False
            self._event(vehicle, f"vehicle left offboard unasked (now {heartbeat.flight_mode})", logging.WARNING)
        vehicle.flight_mode, vehicle.offboard = heartbeat.flight_mode, heartbeat.offboard
        vehicle.stream.follow_vehicle(vehicle.flight_mode, vehicle.armed, now)

    def _update_connection(self, vehicle: _Vehicle, now: float) -> None:
        last = vehicle.last_heartbeat_at
        connected = last is not None and now - last <= self.config.link_timeout_s
        if connected != vehicle.connected:
            vehicle.connected = connected
            if connected:
                self._event(vehicle, f"link up: heartbeat from system {vehicle.config.system_id}", logging.INFO)
                if self.config.configure_streams:
                    vehicle.streams.ask_for_wanted()
            else:
                self._event(vehicle, f"link lost: no heartbeat for {now - last:.2f} s", logging.WARNING)

    @staticmethod
    def _event(vehicle: _Vehicle, text: str, level: int) -> None:
        vehicle.last_event = text
        LOGGER.log(level, "drone %d: %s", vehicle.index, text)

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
            stream = vehicle.stream
            recent = [sent for sent in stream.send_times if now - sent <= _RATE_WINDOW_S]
            rate = (len(recent) - 1) / (recent[-1] - recent[0]) if len(recent) >= 2 and recent[-1] > recent[0] else 0.0
            host, port = vehicle.link.local_address
            peer = vehicle.link.peer_address
            return LinkStatus(
                drone_index=vehicle.index, system_id=vehicle.config.system_id, connected=vehicle.connected,
                armed=vehicle.armed, offboard=vehicle.offboard, flight_mode=vehicle.flight_mode,
                heartbeat_age_s=None if vehicle.last_heartbeat_at is None else now - vehicle.last_heartbeat_at,
                failsafe_state=stream.failsafe.value, setpoint_rate_hz=rate,
                streaming_for_s=None if stream.streaming_since is None else now - stream.streaming_since,
                setpoints_sent=stream.setpoints_sent, commands_accepted=vehicle.commands_accepted,
                commands_rejected=vehicle.commands_rejected, last_reject_reason=vehicle.last_reject_reason,
                thrust_clamped=vehicle.thrust_clamped, offboard_drops=vehicle.offboard_drops,
                last_event=vehicle.last_event,
                last_command_stamp_s=None if stream.last_command is None else stream.last_command.stamp_s,
                local_address=f"{host}:{port}", peer_address=None if peer is None else f"{peer[0]}:{peer[1]}",
                link=vehicle.link.counters(),
                last_vehicle_notice=vehicle.notices[-1][1] if vehicle.notices else "",
                streams_configured=vehicle.streams.configured,
                stream_requests_refused=vehicle.streams.refused_count,
                unused_messages=vehicle.unused_messages)

    def setpoint_progress(self) -> SetpointProgress:
        """How far the paced streams have come (setpoints module docstring, "Paced"); ValueError on the wall clock."""
        if self._simulation is None:
            raise ValueError("setpoint_progress: the bridge is not on a simulation clock")
        forwarding: list[StreamProgress] = []
        for vehicle in self._vehicles:
            with vehicle.lock:
                progress = vehicle.stream.progress()
            if progress.forwarding:
                forwarding.append(progress)
        if not forwarding:
            return SetpointProgress(False, None, 0)
        behind = min(forwarding, key=lambda progress: progress.clear_until_ns)
        return SetpointProgress(True, behind.step, behind.clear_until_ns)

    def command_timing(self, drone_index: int) -> CommandTiming:
        """The command age and gap distributions of one drone. The samples are copied under the vehicle's
        lock and the percentiles computed outside it, so the I/O loop and on_command never wait for them;
        meant for the low-rate diagnostics, not for every telemetry tick."""
        vehicle = self._vehicle(drone_index)
        with vehicle.lock:
            now = self._clock()
            samples = (list(vehicle.stream.ages), list(vehicle.arrival_gaps), list(vehicle.stamp_gaps))
        return CommandTiming(*(_distribution_ms(values, now) for values in samples))


def _distribution_ms(samples: list, now: float) -> tuple[float, float, float] | None:
    """(p50, p95, max) in ms of the (time, seconds) samples of the last AGE_WINDOW_S."""
    values = [value for at, value in samples if now - at <= AGE_WINDOW_S]
    if len(values) < 2:
        return None
    p50, p95 = np.percentile(values, [50, 95])
    return 1000.0 * float(p50), 1000.0 * float(p95), 1000.0 * max(values)
