"""The MAVLink bridge node (`mavlink_bridge`): a thin ROS 2 shell around `core.BridgeCore`.

It flies the suite's controllers on up to three PX4 autopilots (SITL first, then real vehicles):

    /droneN/command (fpr_msgs/DroneCommand, CONTROL_QOS)  --validate--> BridgeCore.on_command
        --> SET_ATTITUDE_TARGET to vehicle N (attitude from eta_desired, thrust from u1 through the
            vehicle's thrust model; in setpoint_mode 'attitude_rates' also the world-z yaw-rate part of
            omega_FLU = T(eta_desired) @ eta_dot_desired, eq. 20, PX4's only rate beside an attitude)
    vehicle N telemetry (HEARTBEAT, ATTITUDE_QUATERNION, LOCAL_POSITION_NED / ODOMETRY, SYS_STATUS)
        --> /droneN/telemetry/pose      geometry_msgs/PoseStamped   ENU position, FLU-body attitude, frame 'world'
            /droneN/telemetry/twist     geometry_msgs/TwistStamped  frame 'world': linear = ENU velocity,
                                                                    angular = angular velocity in the world frame
                                                                    (R @ omega_FLU), so both parts are in one frame
            /droneN/telemetry/battery   sensor_msgs/BatteryState    (current < 0 when discharging, the ROS sign)
            /droneN/telemetry/state     fpr_msgs/DroneState         position, velocity, eta, eta_dot = T(eta)^-1 omega;
                                                                    step = running count per drone
            /droneN/link_status         fpr_msgs/LinkStatus         at status_rate_hz, and at once on a change of
                                                                    connection, arming, mode or failsafe state;
                                                                    heartbeat_age = inf before the first heartbeat
            /diagnostics                one status per vehicle (link, mode, failsafe, rate, counters) + the node's
    /fpr/vehicle_command (fpr_msgs/srv/VehicleCommand): arm, disarm, offboard_start, offboard_stop, land,
        emergency_stop for drone 1..3 or 0 = all; answers when every addressed vehicle's COMMAND_ACK arrived
        (or the core's retries timed out). `force` forces disarm / turns emergency_stop into a forced disarm;
        the core's pre-checks (fresh link for arm, > stream_before_offboard_s of fresh setpoints for offboard)
        are never skipped.
    /fpr/emergency_stop (fpr_msgs/srv/VehicleCommand, `command` empty or 'emergency_stop'): the same
        emergency_stop, on a service and executor of its own, so it never waits behind other calls.

Executors (why this node does not use `ros_interface.run_node` as is): a service answer must wait for
COMMAND_ACKs, up to ack_timeout_s * command_attempts (3 s by default), while the commands must keep flowing --
the bridge's failsafe trips after command_stale_ms (200 ms). rclpy's EventsExecutor (run_node's choice) supports
neither coroutine service callbacks (it sends the coroutine object back as the response: TypeError) nor guard
conditions ("Guard conditions not supported"), so "an async callback awaiting an rclpy Future completed from the
core's done-callback" cannot work there; and one MultiThreadedExecutor for everything was measured too slow: the
Python executor rebuilds its wait set of ~40 entities (publishers' event handlers included) for every callback,
which delayed 100 Hz commands by more than 200 ms now and then on a loaded 2-core machine, tripping the failsafe.
So `main` runs two executors: this node (commands, telemetry, status, diagnostics) on the EventsExecutor in the
main thread, exactly as run_node does, and the service on a small helper node (`<name>_commands`, no parameters,
no command-line remapping) on a MultiThreadedExecutor in a second thread, in a reentrant callback group, where a
callback may block on the core's concurrent.futures (bounded wait) without holding up the command path. Each
waiting call holds one of that executor's 3 threads, so a 4th call, an emergency_stop too, would queue until one
answers (up to ack_timeout_s * command_attempts + 2 s). /fpr/emergency_stop therefore lives on a helper node of
its own (`<name>_emergency`) with an executor of its own whose pool has EMERGENCY_STOP_THREADS threads, made on
demand and used by nothing else: the stream stops the moment a call is received, and only that many emergency
stops waiting at once could delay another. Not async callbacks: rclpy's executor re-runs a waiting coroutine on
every pass of its wait loop (Executor._wait_for_ready_callbacks yields every task not done), so a coroutine
awaiting the ACKs would busy-spin a core for seconds, in an emergency, on a 2-core vehicle computer.

Time: link timing (heartbeat age, stale commands, setpoint schedule) is the core's monotonic clock, never ROS
time; this node's timers run on the steady clock too, so status and telemetry keep flowing when the rest of
the stack runs on a paused simulated clock. Header stamps use the node clock (ROS time, honours use_sim_time),
back-dated by the sample's age on the monotonic clock.

Parameters (all read-only): the schema of `parameters` (BRIDGE_SCHEMA, and VEHICLE_SCHEMA under
`vehicleN.` for N = 1..vehicle_count), declared under those names with their descriptions and ranges; the
shipped values are fpr_bringup/config/mavlink_bridge.yaml (`fpr-mavlink-bridge --help` lists them and prints
that file's installed path). A missing or implausible value -- above all a missing or implausible thrust
scaling -- is a start-up refusal: exit status 2 and one line on stderr naming the parameter and what it
accepts, before anything is published or sent. So is a key, in the file or on the command line, that the
bridge does not declare (named with the closest declared one): a typo never leaves a default in force.

Signing keys are read from files only: a ROS parameter is readable by every node of the graph through the
parameter services, so a key given as a parameter would be no secret.
"""
from __future__ import annotations

import concurrent.futures
import logging
import math
import os
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from fpr_msgs.msg import DroneCommand, DroneState, LinkStatus
from fpr_msgs.srv import VehicleCommand as VehicleCommandSrv
from geometry_msgs.msg import PoseStamped, TwistStamped
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import BatteryState

from fpr_control.common.parameter_spec import ParameterError, ParameterSpec
from fpr_control.interface.ros_interface import (CONTROL_QOS, DIAGNOSTICS_TOPIC, TELEMETRY_QOS, drone_topic,
                                       refuse_unknown_parameters, run_node)
from fpr_control.maths.rotations import angular_velocity_matrix, bryant_rotation

from .commands import CommandResult, VehicleCommand
from .config import BridgeConfig, parameters_help, shipped_parameter_file, vehicle_default
from .core import ALL_DRONES, BridgeCore
from .parameters import BRIDGE_SCHEMA, VEHICLE_SCHEMA

NODE_NAME = "mavlink_bridge"
VEHICLE_COMMAND_SERVICE = "/fpr/vehicle_command"  # fpr_msgs/srv/VehicleCommand
EMERGENCY_STOP_SERVICE = "/fpr/emergency_stop"  # fpr_msgs/srv/VehicleCommand, emergency_stop only
EMERGENCY_STOP_THREADS = 16  # emergency stops that may wait for their ACKs at once (module docstring)
_COMMAND_WAIT_MARGIN_S = 2.0
_ENGAGED_FAILSAFES = ("stale_hover", "land_requested", "landing", "hold_requested", "holding", "emergency_stop")


def _stamp(seconds_ns: int) -> Time:
    seconds_ns = max(int(seconds_ns), 0)
    return Time(sec=seconds_ns // 1_000_000_000, nanosec=seconds_ns % 1_000_000_000)


def _distribution_text(distribution: tuple[float, float, float] | None) -> str:
    return "no data" if distribution is None else " ".join(f"{value:.1f}" for value in distribution)


def _stamp_seconds(stamp: Time) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


class _RosLogHandler(logging.Handler):
    """Sends the core's Python log records (link events, failsafe transitions, commands) to the ROS log."""

    def __init__(self, node: Node) -> None:
        super().__init__(level=logging.INFO)
        self._logger = node.get_logger()

    def emit(self, record: logging.LogRecord) -> None:
        try:
            text = record.getMessage()
            if record.levelno >= logging.ERROR:
                self._logger.error(text)
            elif record.levelno >= logging.WARNING:
                self._logger.warning(text)
            else:
                self._logger.info(text)
        except Exception:  # pragma: no cover - logging must never break the bridge
            pass


class MavlinkBridgeNode(Node):
    """Subscriptions, publishers, timers and the vehicle-command service around one BridgeCore."""

    def __init__(self, **node_options) -> None:
        super().__init__(NODE_NAME, **node_options)
        self._io_group = MutuallyExclusiveCallbackGroup()  # everything on the fast path: one at a time, in order
        self._service_group = ReentrantCallbackGroup()  # vehicle commands: may block, may overlap
        declared = self._declare_parameters()
        refuse_unknown_parameters(self)  # before the config, which would report what the typo left missing
        self.config = BridgeConfig.from_parameters(declared)
        self.count = len(self.config.vehicles)
        self.frame_id = self.config.frame_id
        self.rates_mode = self.config.setpoint_mode == "attitude_rates"
        self._log_handler = _RosLogHandler(self)
        core_logger = logging.getLogger("fpr_bringup.mavlink_bridge")
        core_logger.addHandler(self._log_handler)
        core_logger.setLevel(logging.INFO)
        core_logger.propagate = False
        try:
            self.core = BridgeCore(self.config)
        except (OSError, ValueError) as error:  # a connection string that does not parse, a port in use
            core_logger.removeHandler(self._log_handler)
            raise ParameterError(f"cannot open the vehicle links: {error} (check vehicleN.connection)") from None
        self._lock = threading.Lock()  # node-side counters, touched by the io group and the service threads
        self.rejected = [0] * (self.count + 1)  # per drone (index 0 unused): refused before reaching the core
        self.last_rejection = [""] * (self.count + 1)
        self._last_reject_log = [-math.inf] * (self.count + 1)
        self.commands_received = [0] * (self.count + 1)
        self.state_steps = [0] * (self.count + 1)
        self._published = [dict() for _ in range(self.count + 1)]  # last received_s published, per group
        self._last_status_key = [None] * (self.count + 1)
        self._service_calls = 0
        self._service_errors = 0
        self.command_executors: list[SupervisedExecutor] = []  # set by vehicle_command_executors

        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.pose_publishers, self.twist_publishers, self.battery_publishers = {}, {}, {}
        self.state_publishers, self.link_publishers = {}, {}
        for index in range(1, self.count + 1):
            self.pose_publishers[index] = self.create_publisher(PoseStamped, drone_topic(index, "telemetry/pose"), 10)
            self.twist_publishers[index] = self.create_publisher(TwistStamped, drone_topic(index, "telemetry/twist"),
                                                                 10)
            self.battery_publishers[index] = self.create_publisher(BatteryState,
                                                                   drone_topic(index, "telemetry/battery"), 10)
            self.state_publishers[index] = self.create_publisher(DroneState, drone_topic(index, "telemetry/state"),
                                                                 TELEMETRY_QOS)
            self.link_publishers[index] = self.create_publisher(LinkStatus, drone_topic(index, "link_status"), 10)
            self.create_subscription(DroneCommand, drone_topic(index, "command"),
                                     lambda message, index=index: self.on_command(index, message), CONTROL_QOS,
                                     callback_group=self._io_group)
        self.diagnostics_publisher = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        # The service lives on a helper node of its own, spun by its own executor (see the module docstring).
        self.service_node = Node(f"{self.get_name()}_commands", namespace=self.get_namespace(),
                                 context=self.context, use_global_arguments=False,
                                 start_parameter_services=False)
        self.service_node.create_service(VehicleCommandSrv, VEHICLE_COMMAND_SERVICE, self.on_vehicle_command,
                                         callback_group=self._service_group)
        self.emergency_node = Node(f"{self.get_name()}_emergency", namespace=self.get_namespace(),
                                   context=self.context, use_global_arguments=False,
                                   start_parameter_services=False)
        self.emergency_node.create_service(VehicleCommandSrv, EMERGENCY_STOP_SERVICE, self.on_emergency_stop,
                                           callback_group=ReentrantCallbackGroup())
        self.create_timer(1.0 / self.config.telemetry_rate_hz, self.publish_telemetry, callback_group=self._io_group,
                          clock=steady)
        self.create_timer(1.0 / self.config.status_rate_hz, self.publish_link_status, callback_group=self._io_group,
                          clock=steady)
        self.create_timer(self.config.diagnostics_period_s, self.publish_diagnostics, callback_group=self._io_group,
                          clock=steady)
        self.core.start()
        described = "; ".join(
            f"drone {index}: {vehicle.connection} system {vehicle.system_id}, thrust model "
            f"{vehicle.thrust_model.model} (full throttle {vehicle.thrust_model.full_throttle_force_N:.3g} N)"
            f"{', signed' if vehicle.signing_key else ''}"
            for index, vehicle in enumerate(self.config.vehicles, start=1))
        self.get_logger().info(f"mavlink bridge up, {self.count} vehicle(s), {self.config.setpoint_mode} setpoints at "
                               f"{self.config.setpoint_rate_hz:g} Hz: {described}")

    # ------------------------------------------------------------------ parameters
    def _declare(self, name: str, spec: ParameterSpec, default):
        """Declare one read-only parameter from its spec; returns its value (None if unset). Dynamic typing, so
        that a wrong type reaches the schema's own check (`ParameterSpec.check`), which names what it accepts;
        rclpy's range check failing is refused the same way."""
        accepted = spec.accepted()
        descriptor = ParameterDescriptor(description=f"{spec.description}; {accepted}", dynamic_typing=True,
                                         read_only=True, additional_constraints=accepted)
        if spec.kind == "integer":
            descriptor.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)]
        elif spec.kind == "number" and math.isfinite(spec.low) and math.isfinite(spec.high):
            descriptor.floating_point_range = [FloatingPointRange(from_value=float(spec.low),
                                                                  to_value=float(spec.high), step=0.0)]
        try:
            parameter = self.declare_parameter(name, default, descriptor)
        except ParameterException:
            override = self._parameter_overrides.get(name)
            value = override.value if override is not None else default
            raise ParameterError(f"parameter '{name}' = {value!r} is out of range; expected {accepted}") from None
        return None if parameter.type_ is Parameter.Type.NOT_SET else parameter.value

    def _declare_parameters(self) -> dict:
        """Declare every parameter of the schema (vehicleN.* for N = 1..vehicle_count); returns their values."""
        values = {name: self._declare(name, spec, spec.default) for name, spec in BRIDGE_SCHEMA.items()}
        count = BRIDGE_SCHEMA["vehicle_count"].check("vehicle_count", values["vehicle_count"])
        for number in range(1, count + 1):
            for key, spec in VEHICLE_SCHEMA.items():
                name = f"vehicle{number}.{key}"
                values[name] = self._declare(name, spec, vehicle_default(key, number))
        return values

    # ------------------------------------------------------------------ commands in
    def _reject(self, index: int, reason: str) -> None:
        with self._lock:
            self.rejected[index] += 1
            self.last_rejection[index] = reason
            now = time.monotonic()
            log = now - self._last_reject_log[index] >= 1.0
            if log:
                self._last_reject_log[index] = now
            total = self.rejected[index]
        if log:
            self.get_logger().warning(f"drone {index}: command rejected ({total} so far): {reason}")

    def on_command(self, index: int, message: DroneCommand) -> None:
        """Validate one DroneCommand and hand it to the core; bad input is rejected, counted and reported.
        Its age counts from this callback's entry (rclpy's EventsExecutor passes no MessageInfo, so the
        middleware's reception time is not available here)."""
        received_at = time.monotonic()  # the core's clock
        self.commands_received[index] += 1
        try:
            if message.drone_index != index:
                raise ValueError(f"drone_index {message.drone_index} on /drone{index}/command")
            thrust = float(message.thrust)
            if not math.isfinite(thrust):
                raise ValueError(f"thrust {thrust} is not finite")
            eta = np.asarray(message.eta_desired, dtype=float)
            eta_dot = np.asarray(message.eta_dot_desired, dtype=float)
            if eta.shape != (3,) or not np.all(np.isfinite(eta)):
                raise ValueError(f"eta_desired {eta.tolist()} is not 3 finite values")
            rates = None
            if self.rates_mode:
                if eta_dot.shape != (3,) or not np.all(np.isfinite(eta_dot)):
                    raise ValueError(f"eta_dot_desired {eta_dot.tolist()} is not 3 finite values")
                rates = angular_velocity_matrix(eta) @ eta_dot  # omega_FLU = T(eta) eta_dot, eq. (20)
        except (TypeError, ValueError) as error:
            self._reject(index, str(error))
            return
        # The core checks the rest (negative or implausible thrust, tilt, rate limits) and counts and logs
        # its own rejections; diagnostics report both counts.
        self.core.on_command(index, thrust, eta, rates, _stamp_seconds(message.header.stamp), received_at)

    # ------------------------------------------------------------------ vehicle commands
    def on_vehicle_command(self, request: VehicleCommandSrv.Request, response: VehicleCommandSrv.Response):
        """Answer every call, whatever happens inside: an exception is logged with its traceback and
        answered success = false with the reason (an unanswered call leaves the operator blind, and a
        callback that raises stops rclpy's executor; see SupervisedExecutor)."""
        with self._lock:
            self._service_calls += 1
        try:
            return self._vehicle_command(request, response)
        except Exception as error:  # the answer must go out whatever the bug
            with self._lock:
                self._service_errors += 1
            self.get_logger().error(f"vehicle command {request.command!r} for drone {request.drone_index}: "
                                    f"bridge error {error!r}\n{traceback.format_exc()}")
            response.success = False
            response.message = (f"{request.command}: bridge error {error!r}; the command may or may not have "
                                f"reached the vehicle, check /droneN/link_status")
            return response

    def on_emergency_stop(self, request: VehicleCommandSrv.Request, response: VehicleCommandSrv.Response):
        """/fpr/emergency_stop: `command` must be empty or 'emergency_stop'; then as on_vehicle_command."""
        if request.command.strip().lower() not in ("", VehicleCommand.EMERGENCY_STOP.value):
            response.success = False
            response.message = (f"{EMERGENCY_STOP_SERVICE} only stops: command {request.command!r} refused "
                                f"(give '' or 'emergency_stop'; other commands: {VEHICLE_COMMAND_SERVICE})")
            return response
        request.command = VehicleCommand.EMERGENCY_STOP.value
        return self.on_vehicle_command(request, response)

    def _vehicle_command(self, request: VehicleCommandSrv.Request, response: VehicleCommandSrv.Response):
        """Send the command, then wait (in this reentrant callback's own thread) for every answer."""
        try:
            command = VehicleCommand(request.command.strip().lower())
        except ValueError:
            response.success = False
            response.message = (f"unknown command {request.command!r}: expected one of "
                                f"{', '.join(item.value for item in VehicleCommand)}")
            return response
        index = int(request.drone_index)
        if index != ALL_DRONES and not 1 <= index <= self.count:
            response.success = False
            response.message = f"drone_index {index}: expected 1..{self.count}, or 0 for all"
            return response
        target = "all drones" if index == ALL_DRONES else f"drone {index}"
        self.get_logger().info(f"vehicle command {command.value} for {target}{' (force)' if request.force else ''}")
        try:
            futures = self.core.request(index, command, bool(request.force))
        except (ValueError, RuntimeError) as error:
            response.success, response.message = False, f"{command.value} refused: {error}"
            return response
        futures = futures if isinstance(futures, list) else [futures]
        bound = self.config.ack_timeout_s * self.config.command_attempts + _COMMAND_WAIT_MARGIN_S
        concurrent.futures.wait(futures, timeout=bound)
        results: list[str] = []
        success = True
        for number, future in zip(range(1, self.count + 1) if index == ALL_DRONES else [index], futures):
            if not future.done():  # the core always resolves its futures; this is the belt to its braces
                success = False
                results.append(f"drone {number}: no answer within {bound:g} s")
                continue
            result: CommandResult = future.result()
            success = success and result.accepted
            detail = f" ({result.detail})" if result.detail else ""
            results.append(f"drone {number}: {result.outcome.value}{detail}")
        response.success = success
        response.message = f"{command.value}: " + "; ".join(results)
        # One call site per severity: rclpy binds a logging call site to the severity of its first call
        # and raises ValueError('Logger severity cannot be changed between calls.') on another.
        if success:
            self.get_logger().info(response.message)
        else:
            self.get_logger().warning(response.message)
        return response

    # ------------------------------------------------------------------ telemetry out
    def _stamp_of(self, received_s: float | None, now_ns: int, monotonic_now: float) -> Time:
        age_s = 0.0 if received_s is None else max(monotonic_now - received_s, 0.0)
        return _stamp(now_ns - int(age_s * 1e9))

    def _is_new(self, index: int, group: str, received_s: float | None) -> bool:
        if received_s is None or self._published[index].get(group) == received_s:
            return False
        self._published[index][group] = received_s
        return True

    def publish_telemetry(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        monotonic_now = time.monotonic()
        for index in range(1, self.count + 1):
            telemetry = self.core.telemetry(index)
            position_new = self._is_new(index, "position", telemetry.position_received_s)
            attitude_new = self._is_new(index, "attitude", telemetry.attitude_received_s)
            have_pose = telemetry.position_enu is not None and telemetry.attitude_quat_enu_flu is not None
            latest = max(telemetry.position_received_s or -math.inf, telemetry.attitude_received_s or -math.inf)
            if have_pose and (position_new or attitude_new):
                stamp = self._stamp_of(latest, now_ns, monotonic_now)
                self._publish_pose(index, telemetry, stamp)
                self._publish_twist(index, telemetry, stamp)
                self._publish_state(index, telemetry, stamp)
            if self._is_new(index, "battery", telemetry.battery_received_s):
                self._publish_battery(index, telemetry,
                                      self._stamp_of(telemetry.battery_received_s, now_ns, monotonic_now))
            self._publish_link_status_if_changed(index)

    def _publish_pose(self, index: int, telemetry, stamp: Time) -> None:
        message = PoseStamped()
        message.header.stamp, message.header.frame_id = stamp, self.frame_id
        message.pose.position.x, message.pose.position.y, message.pose.position.z = telemetry.position_enu
        w, x, y, z = telemetry.attitude_quat_enu_flu
        message.pose.orientation.w, message.pose.orientation.x = w, x
        message.pose.orientation.y, message.pose.orientation.z = y, z
        self.pose_publishers[index].publish(message)

    def _publish_twist(self, index: int, telemetry, stamp: Time) -> None:
        if telemetry.velocity_enu is None and telemetry.body_rates_flu is None:
            return
        message = TwistStamped()
        message.header.stamp, message.header.frame_id = stamp, self.frame_id
        velocity = telemetry.velocity_enu if telemetry.velocity_enu is not None else (math.nan,) * 3
        message.twist.linear.x, message.twist.linear.y, message.twist.linear.z = velocity
        if telemetry.body_rates_flu is not None and telemetry.attitude_bryant is not None:
            omega_world = bryant_rotation(np.array(telemetry.attitude_bryant)) @ np.array(telemetry.body_rates_flu)
        else:
            omega_world = np.full(3, math.nan)
        message.twist.angular.x, message.twist.angular.y, message.twist.angular.z = omega_world.tolist()
        self.twist_publishers[index].publish(message)

    def _publish_state(self, index: int, telemetry, stamp: Time) -> None:
        """The suite's DroneState: needs position, velocity, attitude and body rates, and T(eta) invertible."""
        if telemetry.velocity_enu is None or telemetry.body_rates_flu is None or telemetry.attitude_bryant is None:
            return
        eta = np.array(telemetry.attitude_bryant)
        if abs(math.cos(eta[1])) < 1e-6:  # theta = +-pi/2: T(eta) is singular, eta_dot undefined
            return
        eta_dot = np.linalg.solve(angular_velocity_matrix(eta), np.array(telemetry.body_rates_flu))
        self.state_steps[index] += 1
        message = DroneState()
        message.header.stamp, message.header.frame_id = stamp, self.frame_id
        message.step = self.state_steps[index]
        message.drone_index = index
        message.position.x, message.position.y, message.position.z = telemetry.position_enu
        message.velocity.x, message.velocity.y, message.velocity.z = telemetry.velocity_enu
        message.eta = eta.tolist()
        message.eta_dot = eta_dot.tolist()
        self.state_publishers[index].publish(message)

    def _publish_battery(self, index: int, telemetry, stamp: Time) -> None:
        message = BatteryState()
        message.header.stamp, message.header.frame_id = stamp, f"drone{index}"
        nan = math.nan
        message.voltage = float(telemetry.battery_voltage_V) if telemetry.battery_voltage_V is not None else nan
        # MAVLink SYS_STATUS.current_battery is the consumption (> 0); sensor_msgs: negative when discharging.
        message.current = -float(telemetry.battery_current_A) if telemetry.battery_current_A is not None else nan
        message.percentage = float(telemetry.battery_remaining) if telemetry.battery_remaining is not None else nan
        message.temperature = message.charge = message.capacity = message.design_capacity = nan
        message.power_supply_status = BatteryState.POWER_SUPPLY_STATUS_UNKNOWN
        message.power_supply_health = BatteryState.POWER_SUPPLY_HEALTH_UNKNOWN
        message.power_supply_technology = BatteryState.POWER_SUPPLY_TECHNOLOGY_UNKNOWN
        message.present = True
        self.battery_publishers[index].publish(message)

    # ------------------------------------------------------------------ link status and diagnostics
    def _link_status_message(self, index: int, status) -> LinkStatus:
        message = LinkStatus()
        message.header.stamp = self.get_clock().now().to_msg()
        message.header.frame_id = f"drone{index}"
        message.drone_index = index
        message.system_id = status.system_id
        message.connected = status.connected
        message.armed = status.armed
        message.offboard = status.offboard
        message.flight_mode = status.flight_mode
        message.heartbeat_age = math.inf if status.heartbeat_age_s is None else float(status.heartbeat_age_s)
        message.failsafe_state = status.failsafe_state
        message.setpoint_rate = float(status.setpoint_rate_hz)
        return message

    @staticmethod
    def _status_key(status) -> tuple:
        return status.connected, status.armed, status.offboard, status.flight_mode, status.failsafe_state

    def _publish_link_status_if_changed(self, index: int) -> None:
        status = self.core.link_status(index)
        if self._status_key(status) != self._last_status_key[index]:
            self._last_status_key[index] = self._status_key(status)
            self.link_publishers[index].publish(self._link_status_message(index, status))

    def publish_link_status(self) -> None:
        for index in range(1, self.count + 1):
            status = self.core.link_status(index)
            self._last_status_key[index] = self._status_key(status)
            self.link_publishers[index].publish(self._link_status_message(index, status))

    def _vehicle_diagnostic(self, index: int) -> DiagnosticStatus:
        status = self.core.link_status(index)
        timing = self.core.command_timing(index)
        with self._lock:
            rejected_here, last_here = self.rejected[index], self.last_rejection[index]
        rejected = rejected_here + status.commands_rejected
        if not status.connected:
            level = DiagnosticStatus.ERROR
            message = "no heartbeat yet" if status.heartbeat_age_s is None else \
                f"link lost: last heartbeat {status.heartbeat_age_s:.1f} s ago"
        elif status.failsafe_state in _ENGAGED_FAILSAFES:
            level, message = DiagnosticStatus.ERROR, f"failsafe {status.failsafe_state}: {status.last_event}"
        elif rejected or status.offboard_drops or status.thrust_clamped:
            level = DiagnosticStatus.WARN
            message = (f"{rejected} commands rejected (last: {last_here or status.last_reject_reason}), "
                       f"{status.thrust_clamped} thrusts clamped, {status.offboard_drops} offboard drops")
        else:
            level, message = DiagnosticStatus.OK, f"connected, {status.flight_mode}, failsafe {status.failsafe_state}"
        link = status.link
        values = {
            "system_id": status.system_id, "connected": status.connected, "armed": status.armed,
            "offboard": status.offboard, "flight_mode": status.flight_mode,
            "failsafe_state": status.failsafe_state,
            "heartbeat_age_s": "never" if status.heartbeat_age_s is None else f"{status.heartbeat_age_s:.3f}",
            "setpoint_rate_hz": f"{status.setpoint_rate_hz:.1f}",
            "streaming_for_s": "no" if status.streaming_for_s is None else f"{status.streaming_for_s:.2f}",
            "setpoints_sent": status.setpoints_sent, "commands_received": self.commands_received[index],
            "commands_accepted": status.commands_accepted,
            "commands_rejected": rejected, "commands_rejected_by_node": rejected_here,
            "commands_rejected_by_core": status.commands_rejected,
            "last_reject_reason": last_here or status.last_reject_reason,
            "thrust_clamped": status.thrust_clamped, "offboard_drops": status.offboard_drops,
            "last_event": status.last_event,
            "local_address": status.local_address, "peer_address": status.peer_address or "none",
            "datagrams_received": link.datagrams_received, "messages_accepted": link.messages_accepted,
            "rejected_wrong_source": link.rejected_wrong_source, "rejected_signature": link.rejected_signature,
            "bad_data": link.bad_data, "garbage_datagrams": link.garbage_datagrams,
            "garbage_bytes": link.garbage_bytes, "messages_sent": link.messages_sent,
            "send_skipped_no_peer": link.send_skipped_no_peer, "send_errors": link.send_errors,
            "signing": bool(self.config.vehicles[index - 1].signing_key),
            "unknown_messages": link.unknown_messages, "unused_messages": status.unused_messages,
            "streams_configured": status.streams_configured,
            "stream_requests_refused": status.stream_requests_refused,
            "command_age_ms_p50_p95_max": _distribution_text(timing.age_ms),
            "command_arrival_gap_ms_p50_p95_max": _distribution_text(timing.arrival_gap_ms),
            "command_stamp_gap_ms_p50_p95_max": _distribution_text(timing.stamp_gap_ms),
            "last_vehicle_notice": status.last_vehicle_notice,
        }
        return DiagnosticStatus(level=level, name=f"fpr mavlink bridge drone {index}", message=message,
                                hardware_id=f"mavlink system {status.system_id}",
                                values=[KeyValue(key=key, value=str(value)) for key, value in values.items()])

    def publish_diagnostics(self) -> None:
        statuses = [self._vehicle_diagnostic(index) for index in range(1, self.count + 1)]
        with self._lock:
            rejected = sum(self.rejected)
            calls, errors = self._service_calls, self._service_errors
        executors = self.command_executors
        failures = sum(executor.failures for executor in executors)
        last_failure = next((executor.last_failure for executor in executors if executor.last_failure), "")
        worst = max(status.level for status in statuses)
        if errors or failures:
            worst = max(worst, DiagnosticStatus.WARN)
        node_status = DiagnosticStatus(
            level=worst, name="fpr mavlink bridge",
            message="; ".join(f"drone {i}: {s.message}" for i, s in enumerate(statuses, start=1)),
            hardware_id=self.get_fully_qualified_name(),
            values=[KeyValue(key="vehicles", value=str(self.count)),
                    KeyValue(key="setpoint_mode", value=self.config.setpoint_mode),
                    KeyValue(key="setpoint_rate_hz_configured", value=f"{self.config.setpoint_rate_hz:g}"),
                    KeyValue(key="rejected_inputs", value=str(rejected)),
                    KeyValue(key="vehicle_command_calls", value=str(calls)),
                    KeyValue(key="vehicle_command_errors", value=str(errors)),
                    KeyValue(key="vehicle_command_executor_failures", value=str(failures)),
                    KeyValue(key="vehicle_command_executor_last_failure", value=last_failure)])
        array = DiagnosticArray(status=[node_status, *statuses])
        array.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_publisher.publish(array)

    # ------------------------------------------------------------------ shutdown
    def destroy_node(self) -> None:
        core = getattr(self, "core", None)
        if core is not None:
            core.close()
        handler = getattr(self, "_log_handler", None)
        if handler is not None:
            logging.getLogger("fpr_bringup.mavlink_bridge").removeHandler(handler)
        for helper in ("service_node", "emergency_node"):
            helper_node = getattr(self, helper, None)
            if helper_node is not None:
                helper_node.destroy_node()
        super().destroy_node()


def exit_loudly(reason: str) -> None:
    """Take the bridge down at once with exit status 1 and the reason on stderr (SupervisedExecutor's last
    resort): PX4's own offboard-loss failsafe (COM_OF_LOSS_T) then takes over, as for a crash."""
    print(f"mavlink_bridge: {reason}; exiting with status 1", file=sys.stderr, flush=True)
    os._exit(1)


class SupervisedExecutor(MultiThreadedExecutor):
    """A MultiThreadedExecutor that survives its callbacks. rclpy's spin re-raises the exception of a
    finished callback (MultiThreadedExecutor._spin_once_impl: future.result()), which ends spin() for good:
    the service then stops answering. Here the exception is logged with its traceback, counted
    (`failures`, on /diagnostics) and spinning resumes; more than `max_failures` within `window_s`
    means the executor itself is broken, and `give_up` (default: exit_loudly) takes the node down."""

    def __init__(self, logger, num_threads: int = 3, max_failures: int = 5, window_s: float = 10.0,
                 give_up: Callable[[str], None] = exit_loudly, context=None) -> None:
        super().__init__(num_threads=num_threads, context=context)
        self._logger = logger
        self._recent_failures: deque = deque(maxlen=max_failures + 1)
        self._window_s = window_s
        self._give_up = give_up
        self._stopping = False
        self._last_error: Exception | None = None
        self.failures = 0
        self.last_failure = ""

    def spin(self) -> None:
        while not self._stopping and self.context.ok():
            try:
                self.spin_once()
            except ExternalShutdownException:
                return
            except Exception as error:  # a callback's bug: report it and keep serving
                self._record_failure(error)

    def _record_failure(self, error: Exception) -> None:
        if error is self._last_error:
            return  # rclpy may re-raise a failed callback's exception from a later spin_once too
        self._last_error = error
        now = time.monotonic()
        self.failures += 1
        self.last_failure = repr(error)
        self._recent_failures.append(now)
        self._logger.error(f"vehicle-command executor: a callback raised {error!r} (failure {self.failures}); "
                           f"spinning on\n{''.join(traceback.format_exception(error))}")
        window = self._recent_failures
        if len(window) == window.maxlen and now - window[0] <= self._window_s:
            self._stopping = True
            self._give_up(f"vehicle-command executor failed {len(window)} times within {self._window_s:g} s "
                          f"(last: {error!r})")

    def shutdown(self, timeout_sec: float | None = None) -> bool:
        self._stopping = True
        return super().shutdown(timeout_sec)


def vehicle_command_executors(node: MavlinkBridgeNode) -> list:
    """Each service's helper node on a SupervisedExecutor of its own, spun beside the node (module docstring)."""
    executors = []
    for helper, threads in ((node.service_node, 3), (node.emergency_node, EMERGENCY_STOP_THREADS)):
        executor = SupervisedExecutor(node.get_logger(), num_threads=threads, context=node.context)
        executor.add_node(helper)
        executors.append(executor)
    node.command_executors = executors
    return executors


def usage() -> str:
    """What `--help` prints: how to start the bridge with the shipped parameter file, and every parameter."""
    shipped = shipped_parameter_file()
    return (f"usage: fpr-mavlink-bridge [--help] --ros-args --params-file FILE [-p NAME:=VALUE ...]\n\n"
            f"The MAVLink bridge node ({NODE_NAME}): flies the suite's controllers on PX4 vehicles.\n"
            f"Shipped parameter file (PX4 SITL, three vehicles; copy and edit it for real vehicles):\n"
            f"  {shipped}\n"
            f"  fpr-mavlink-bridge --ros-args --params-file {shipped}\n\n{parameters_help()}")


def main(args=None) -> int:
    """The node on the EventsExecutor, the vehicle-command service on its own executor; a parameter problem
    exits 2 with one line on stderr, before anything is published or sent. `-h`/`--help` before any
    `--ros-args` prints `usage()` without starting ROS."""
    argv = sys.argv[1:] if args is None else list(args)
    own = argv[:argv.index("--ros-args")] if "--ros-args" in argv else argv
    if "-h" in own or "--help" in own:
        print(usage())
        return 0
    return run_node(MavlinkBridgeNode, (ParameterError,), args, background=vehicle_command_executors)


if __name__ == "__main__":
    sys.exit(main())
