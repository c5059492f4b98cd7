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

Time (docs/px4.md, "One clock"): the core times the links, the commands' staleness and the setpoint stream on
its clock: the monotonic wall clock, or with use_sim_time (a lockstep SITL stack) a `clock.SimulationClock` set
from this node's /clock subscription (in the fast path's callback group, so commands and clock are taken in the
order they come; the stack remaps /clock to PX4's lockstep clock, fpr_control.interface.ros_interface.
PX4_CLOCK_TOPIC), with its wall backstop (sim_clock_backstop_s). On that clock the bridge also publishes how far
its setpoints have come (SETPOINT_PROGRESS_TOPIC, fpr_msgs/SetpointProgress: when it changes after a command, and
at status_rate_hz), which the HIL physics waits for. This node's timers run on the steady clock, so status and
telemetry keep flowing when the simulated clock stands. Header stamps use the node clock (ROS time, honours
use_sim_time), back-dated by the sample's age on the core's clock.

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

import logging
import math
import sys
import time
import traceback

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from fpr_msgs.msg import DroneCommand, DroneState, LinkStatus, SetpointProgress
from fpr_msgs.srv import VehicleCommand as VehicleCommandSrv
from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMessage
from sensor_msgs.msg import BatteryState

from fpr_control.common.parameter_spec import ParameterError
from fpr_control.interface.ros_interface import (CONTROL_QOS, DIAGNOSTICS_TOPIC, SETPOINT_PROGRESS_TOPIC,
                                                 TELEMETRY_QOS, drone_topic, refuse_unknown_parameters, run_node)

from .clock import SimulationClock
from .commands import VehicleCommand
from .config import BridgeConfig, parameters_help, shipped_parameter_file
from .core import BridgeCore
from .executors import SupervisedExecutor, vehicle_command_executors
from .node_inputs import (COMMAND_WAIT_MARGIN_S, InputCounters, answer_vehicle_command, command_inputs,
                          emergency_stop_refusal)
from .node_outputs import (Level, PublishedSamples, Report, battery_readings, bridge_report, bryant_rates, stamp_ns,
                           vehicle_report, world_angular_velocity)
from .node_parameters import declare_bridge_parameters

NODE_NAME = "mavlink_bridge"
VEHICLE_COMMAND_SERVICE = "/fpr/vehicle_command"  # fpr_msgs/srv/VehicleCommand
EMERGENCY_STOP_SERVICE = "/fpr/emergency_stop"  # fpr_msgs/srv/VehicleCommand, emergency_stop only
CORE_LOGGER = "fpr_bringup.mavlink_bridge"
_LEVELS = {Level.OK: DiagnosticStatus.OK, Level.WARN: DiagnosticStatus.WARN, Level.ERROR: DiagnosticStatus.ERROR}


def _stamp(seconds_ns: int) -> Time:
    return Time(sec=seconds_ns // 1_000_000_000, nanosec=seconds_ns % 1_000_000_000)


def _stamp_seconds(stamp: Time) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def _diagnostic_status(report: Report) -> DiagnosticStatus:
    return DiagnosticStatus(level=_LEVELS[report.level], name=report.name, message=report.message,
                            hardware_id=report.hardware_id,
                            values=[KeyValue(key=key, value=str(value)) for key, value in report.values.items()])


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
        declared = declare_bridge_parameters(self)
        refuse_unknown_parameters(self)  # before the config, which would report what the typo left missing
        self.config = BridgeConfig.from_parameters(declared)
        self.count = len(self.config.vehicles)
        self.frame_id = self.config.frame_id
        self.rates_mode = self.config.setpoint_mode == "attitude_rates"
        self.simulation = (SimulationClock(self.config.sim_clock_backstop_s)
                           if self.get_parameter("use_sim_time").value else None)
        self.core_clock = self.simulation or time.monotonic
        self.core = self._open_core()
        self.inputs = InputCounters(self.count)
        self.published = PublishedSamples(self.count)
        self.command_executors: list[SupervisedExecutor] = []  # set by vehicle_command_executors
        self._create_vehicle_topics()
        self.diagnostics_publisher = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self._create_service_nodes()
        if self.simulation is not None:
            self.progress_publisher = self.create_publisher(SetpointProgress, SETPOINT_PROGRESS_TOPIC, TELEMETRY_QOS)
            self._published_progress = None
            self.create_subscription(ClockMessage, "/clock", self.on_clock, 10, callback_group=self._io_group)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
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

    def _open_core(self) -> BridgeCore:
        """The core on the configured links, its Python log records sent to the ROS log."""
        self._log_handler = _RosLogHandler(self)
        core_logger = logging.getLogger(CORE_LOGGER)
        core_logger.addHandler(self._log_handler)
        core_logger.setLevel(logging.INFO)
        core_logger.propagate = False
        try:
            return BridgeCore(self.config, clock=self.core_clock)
        except (OSError, ValueError) as error:  # a connection string that does not parse, a port in use
            core_logger.removeHandler(self._log_handler)
            raise ParameterError(f"cannot open the vehicle links: {error} (check vehicleN.connection)") from None

    def _create_vehicle_topics(self) -> None:
        """Each vehicle's telemetry and link-status publishers and its command subscription."""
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

    def _create_service_nodes(self) -> None:
        """The services live on helper nodes of their own, spun by their own executors (module docstring)."""
        self.service_node = Node(f"{self.get_name()}_commands", namespace=self.get_namespace(),
                                 context=self.context, use_global_arguments=False,
                                 start_parameter_services=False)
        self.service_node.create_service(VehicleCommandSrv, VEHICLE_COMMAND_SERVICE, self.on_vehicle_command,
                                         callback_group=ReentrantCallbackGroup())  # may block, may overlap
        self.emergency_node = Node(f"{self.get_name()}_emergency", namespace=self.get_namespace(),
                                   context=self.context, use_global_arguments=False,
                                   start_parameter_services=False)
        self.emergency_node.create_service(VehicleCommandSrv, EMERGENCY_STOP_SERVICE, self.on_emergency_stop,
                                           callback_group=ReentrantCallbackGroup())

    # ------------------------------------------------------------------ commands in
    def on_command(self, index: int, message: DroneCommand) -> None:
        """Validate one DroneCommand and hand it to the core; bad input is rejected, counted and reported.
        Its age counts from this callback's entry (rclpy's EventsExecutor passes no MessageInfo, so the
        middleware's reception time is not available here)."""
        received_at = self.core_clock()
        self.inputs.received[index] += 1
        try:
            thrust, eta, rates = command_inputs(index, message.drone_index, message.thrust, message.eta_desired,
                                                message.eta_dot_desired, self.rates_mode)
        except (TypeError, ValueError) as error:
            total = self.inputs.reject(index, str(error), time.monotonic())
            if total is not None:
                self.get_logger().warning(f"drone {index}: command rejected ({total} so far): {error}")
            return
        # The core checks the rest (negative or implausible thrust, tilt, rate limits) and counts and logs
        # its own rejections; diagnostics report both counts.
        self.core.on_command(index, thrust, eta, rates, _stamp_seconds(message.header.stamp), received_at,
                             int(message.step))
        if self.simulation is not None:
            self.publish_progress(only_if_changed=True)

    def on_clock(self, message: ClockMessage) -> None:
        """The simulator's time (use_sim_time): the core's clock."""
        self.simulation.set(_stamp_seconds(message.clock))

    def publish_progress(self, only_if_changed: bool) -> None:
        """How far the setpoints have come (use_sim_time), for the HIL physics."""
        progress = self.core.setpoint_progress()
        if only_if_changed and progress == self._published_progress:
            return
        self._published_progress = progress
        message = SetpointProgress(forwarding=progress.forwarding, step=progress.step or 0,
                                   clear_until=_stamp(progress.clear_until_ns))
        message.header.stamp = self.get_clock().now().to_msg()
        self.progress_publisher.publish(message)

    # ------------------------------------------------------------------ vehicle commands
    def on_vehicle_command(self, request: VehicleCommandSrv.Request, response: VehicleCommandSrv.Response):
        """Answer every call, whatever happens inside: an exception is logged with its traceback and
        answered success = false with the reason (an unanswered call leaves the operator blind, and a
        callback that raises stops rclpy's executor; see SupervisedExecutor)."""
        self.inputs.count_service_call()
        try:
            return self._vehicle_command(request, response)
        except Exception as error:  # the answer must go out whatever the bug
            self.inputs.count_service_error()
            self.get_logger().error(f"vehicle command {request.command!r} for drone {request.drone_index}: "
                                    f"bridge error {error!r}\n{traceback.format_exc()}")
            response.success = False
            response.message = (f"{request.command}: bridge error {error!r}; the command may or may not have "
                                f"reached the vehicle, check /droneN/link_status")
            return response

    def on_emergency_stop(self, request: VehicleCommandSrv.Request, response: VehicleCommandSrv.Response):
        """/fpr/emergency_stop: `command` must be empty or 'emergency_stop'; then as on_vehicle_command."""
        refusal = emergency_stop_refusal(request.command, EMERGENCY_STOP_SERVICE, VEHICLE_COMMAND_SERVICE)
        if refusal:
            response.success, response.message = False, refusal
            return response
        request.command = VehicleCommand.EMERGENCY_STOP.value
        return self.on_vehicle_command(request, response)

    def _vehicle_command(self, request: VehicleCommandSrv.Request, response: VehicleCommandSrv.Response):
        """Send the command, then wait (in this reentrant callback's own thread) for every answer."""
        wait_s = self.config.ack_timeout_s * self.config.command_attempts + COMMAND_WAIT_MARGIN_S
        response.success, response.message = answer_vehicle_command(
            self.core, self.count, wait_s, request.command, int(request.drone_index), bool(request.force),
            self._announce_vehicle_command, self.core_clock)
        # One call site per severity: rclpy binds a logging call site to the severity of its first call
        # and raises ValueError('Logger severity cannot be changed between calls.') on another.
        if response.success:
            self.get_logger().info(response.message)
        else:
            self.get_logger().warning(response.message)
        return response

    def _announce_vehicle_command(self, line: str) -> None:
        self.get_logger().info(line)

    # ------------------------------------------------------------------ telemetry out
    def publish_telemetry(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        monotonic_now = self.core_clock()
        published = self.published
        for index in range(1, self.count + 1):
            telemetry = self.core.telemetry(index)
            position_new = published.is_new(index, "position", telemetry.position_received_s)
            attitude_new = published.is_new(index, "attitude", telemetry.attitude_received_s)
            have_pose = telemetry.position_enu is not None and telemetry.attitude_quat_enu_flu is not None
            latest = max(-math.inf if received is None else received  # 0.0 is a time (a simulated clock's)
                         for received in (telemetry.position_received_s, telemetry.attitude_received_s))
            if have_pose and (position_new or attitude_new):
                stamp = _stamp(stamp_ns(latest, now_ns, monotonic_now))
                self._publish_pose(index, telemetry, stamp)
                self._publish_twist(index, telemetry, stamp)
                self._publish_state(index, telemetry, stamp)
            if published.is_new(index, "battery", telemetry.battery_received_s):
                self._publish_battery(index, telemetry,
                                      _stamp(stamp_ns(telemetry.battery_received_s, now_ns, monotonic_now)))
            status = self.core.link_status(index)
            if published.status_changed(index, status):
                self.link_publishers[index].publish(self._link_status_message(index, status))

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
        message.twist.angular.x, message.twist.angular.y, message.twist.angular.z = \
            world_angular_velocity(telemetry).tolist()
        self.twist_publishers[index].publish(message)

    def _publish_state(self, index: int, telemetry, stamp: Time) -> None:
        """The suite's DroneState, where the telemetry gives one (`bryant_rates`)."""
        rates = bryant_rates(telemetry)
        if rates is None:
            return
        eta, eta_dot = rates
        message = DroneState()
        message.header.stamp, message.header.frame_id = stamp, self.frame_id
        message.step = self.published.next_state_step(index)
        message.drone_index = index
        message.position.x, message.position.y, message.position.z = telemetry.position_enu
        message.velocity.x, message.velocity.y, message.velocity.z = telemetry.velocity_enu
        message.eta = eta.tolist()
        message.eta_dot = eta_dot.tolist()
        self.state_publishers[index].publish(message)

    def _publish_battery(self, index: int, telemetry, stamp: Time) -> None:
        message = BatteryState()
        message.header.stamp, message.header.frame_id = stamp, f"drone{index}"
        message.voltage, message.current, message.percentage = battery_readings(telemetry)
        message.temperature = message.charge = message.capacity = message.design_capacity = math.nan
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

    def publish_link_status(self) -> None:
        if self.simulation is not None:
            self.publish_progress(only_if_changed=False)  # also for a reader that matched late
        for index in range(1, self.count + 1):
            status = self.core.link_status(index)
            self.published.status_changed(index, status)
            self.link_publishers[index].publish(self._link_status_message(index, status))

    def publish_diagnostics(self) -> None:
        vehicles = []
        for index in range(1, self.count + 1):
            rejected_here, last_here = self.inputs.rejections(index)
            vehicles.append(vehicle_report(index, self.core.link_status(index), self.core.command_timing(index),
                                           self.inputs.received[index], rejected_here, last_here,
                                           bool(self.config.vehicles[index - 1].signing_key)))
        rejected, calls, errors = self.inputs.totals()
        executors = self.command_executors
        node_report = bridge_report(
            vehicles, self.config, self.get_fully_qualified_name(), rejected, calls, errors,
            sum(executor.failures for executor in executors),
            next((executor.last_failure for executor in executors if executor.last_failure), ""))
        array = DiagnosticArray(status=[_diagnostic_status(report) for report in (node_report, *vehicles)])
        array.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_publisher.publish(array)

    # ------------------------------------------------------------------ shutdown
    def destroy_node(self) -> None:
        core = getattr(self, "core", None)
        if core is not None:
            core.close()
        simulation = getattr(self, "simulation", None)
        if simulation is not None:
            simulation.close()
        handler = getattr(self, "_log_handler", None)
        if handler is not None:
            logging.getLogger(CORE_LOGGER).removeHandler(handler)
        for helper in ("service_node", "emergency_node"):
            helper_node = getattr(self, helper, None)
            if helper_node is not None:
                helper_node.destroy_node()
        super().destroy_node()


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
