"""What every fpr node shares: QoS profiles, topic names, declared robot parameters, diagnostics, input checks.

QoS, chosen by measurement (benchmarks/bench_ros_stack.py): the critical path (state, setpoints,
commands) is BEST_EFFORT, KEEP_LAST(10), VOLATILE. On loopback a loss is rare, and lockstep already
covers it (the simulator re-sends a state whose commands are missing, every reader answers a repeated
step again), while RELIABLE's acknowledgements cost the empty-work lockstep a third of its rate on
two cores. Telemetry (ground truth, reference, drone states: 100 Hz or less by default) is RELIABLE,
KEEP_LAST(10): a recorder or a plot loses nothing. Every reader drops anything older than what it
already used (each message carries its step). Diagnostics and status use the default QoS at low rate.
"""
from __future__ import annotations

import faulthandler
import math
import signal
import sys
import threading
import time
import numpy as np
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
import rclpy
from rclpy.signals import SignalHandlerOptions
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from fpr_control.common.parameter_spec import refuse_unknown_keys
from fpr_control.common.parameters import PARAMETER_SCHEMA, TUNABLE_KEYS, ParameterError, RobotParameters
from fpr_control.interface.state_limits import within_magnitude

CONTROL_QOS = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST, depth=10,
                         durability=DurabilityPolicy.VOLATILE)
# Free-running (a wall-clock simulator, vehicles): a controller that fell behind acts on the newest state, not on
# a queue of old ones whose answers would reach the drones late (CONTROL_QOS otherwise: lockstep sends one at a time).
LATEST_CONTROL_QOS = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST, depth=1,
                                durability=DurabilityPolicy.VOLATILE)
DEFAULT_MEASUREMENT_GAP_S = 0.05
TELEMETRY_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=10,
                           durability=DurabilityPolicy.VOLATILE)

# The end of a failed run (diagnostic_msgs/DiagnosticStatus, ERROR, the reason): latched, so a node that matches
# while the failing node lingers (RUN_FAILURE_LINGER_S) still learns why.
RUN_FAILURE_TOPIC = "/fpr/run_failure"
RUN_FAILURE_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)

# What is published once and holds (the scene): a reader that matches later still gets the last message.
LATCHED_QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

# Topic names (absolute ones are global; per-drone ones are relative to the /droneN namespace).
STATE_TOPIC = "/fpr/state"  # fpr_msgs/RobotState, measured (noisy)
TRUTH_TOPIC = "/fpr/state_truth"  # fpr_msgs/RobotState, ground truth
REFERENCE_TOPIC = "/fpr/reference"  # fpr_msgs/PassiveReference
PLANT_LOG_TOPIC = "/fpr/plant_log"  # fpr_msgs/PlantLog: every step's truth and inputs, a block per message
REFERENCE_LOG_TOPIC = "/fpr/reference_log"  # fpr_msgs/ReferenceLog: every step's reference, a block per message
STATUS_TOPIC = "/fpr/controller_status"  # fpr_msgs/ControllerStatus
# PX4 in the loop (docs/px4.md, "One clock"): PX4's lockstep time (rosgraph_msgs/Clock; it runs on while the plant
# is held before arming, when /clock stands), the MAVLink bridge's clock there, and how far the bridge's setpoints
# have come (fpr_msgs/SetpointProgress), which the HIL physics waits for.
PX4_CLOCK_TOPIC = "/fpr/px4_clock"
SETPOINT_PROGRESS_TOPIC = "/fpr/setpoint_progress"
MISSION_ACTION = "/fpr/run_mission"  # fpr_msgs/action/RunMission
RESET_SERVICE = "/fpr/reset"  # fpr_msgs/srv/ResetSimulation
PLATFORM_POSE_TOPIC = "/fpr/platform_pose"  # geometry_msgs/PoseStamped, ground truth
MARKERS_TOPIC = "/fpr/markers"  # visualization_msgs/MarkerArray
SCENE_MARKERS_TOPIC = "/fpr/scene_markers"  # visualization_msgs/MarkerArray, the true scene, latched (LATCHED_QOS)
CONTACT_WRENCH_TOPIC = "/fpr/contact_wrench_truth"  # geometry_msgs/WrenchStamped, ground truth, tool frame
CONTACT_ESTIMATE_TOPIC = "/fpr/contact_wrench_estimate"  # geometry_msgs/WrenchStamped, sensorless, tool frame
DIAGNOSTICS_TOPIC = "/diagnostics"


def drone_topic(index: int, name: str) -> str:
    """/droneN/<name>: state (DroneState), setpoint (AttitudeSetpoint), command (DroneCommand), pose."""
    return f"/drone{index}/{name}"


def declare_robot_parameters(node: Node) -> RobotParameters:
    """Declare every shared parameter with its description and range, then build RobotParameters.

    A missing, mistyped or out-of-range value raises ParameterError naming the key; the caller
    lets the node exit before it publishes anything, so no node runs half-configured.
    """
    values = {}
    for name, spec in PARAMETER_SCHEMA.items():
        descriptor = ParameterDescriptor(description=f"{spec.description}; {spec.accepted()}"
                                         + ("; tunable while the node runs" if spec.tunable else ""),
                                         dynamic_typing=True, read_only=not spec.tunable)
        if spec.kind == "number" and spec.length == 0 and math.isfinite(spec.low) and math.isfinite(spec.high):
            descriptor.floating_point_range = [FloatingPointRange(from_value=float(spec.low),
                                                                  to_value=float(spec.high), step=0.0)]
        # No default: a key missing from the parameter file must refuse the start, not fall back.
        # dynamic_typing lets a wrong type reach our own check, which names the accepted range.
        try:
            value = node.declare_parameter(name, None, descriptor).value
        except (InvalidParameterValueException, InvalidParameterTypeException) as error:
            raise ParameterError(f"parameter '{name}' refused: expected {spec.accepted()} ({error})") from error
        if value is not None:
            values[name] = value
    try:
        params = RobotParameters.from_flat(values)
    except ParameterError as error:
        if not values:
            raise ParameterError(f"{error} -- no shared parameters at all: start the node with --ros-args "
                                 "--params-file <install>/share/fpr_control/config/params.yaml") from error
        raise
    refuse_other_drone_counts(params, f"node '{node.get_name()}'")
    return params


def refuse_other_drone_counts(params: RobotParameters, who: str) -> None:
    """ParameterError unless geometry.drone_count is 3: the messages, nodes, launcher and bridge carry three drones
    (docs/n_drones.md); N drones run in process only (fpr-paper-sim) for now."""
    if params.drone_count != 3:
        raise ParameterError(f"geometry.drone_count = {params.drone_count}: the {who} runs 3 drones only for now "
                             "(its messages carry three); N drones run in process, fpr-paper-sim (docs/n_drones.md)")


def accept_live_tuning(node: Node, current, retune) -> None:
    """Let `ros2 param set` change the tunable shared parameters (TUNABLE_KEYS) of a running node.

    current() gives the node's RobotParameters; retune(new) applies a validated set (the controller's
    `retune`) or raises ValueError. A value the schema refuses, or that retune refuses, is answered
    with the reason and changes nothing. The callback runs on the node's executor between two
    message callbacks, so a change takes effect at a step boundary: the next step uses the new gains.
    """
    from rcl_interfaces.msg import SetParametersResult

    def on_set(parameters) -> SetParametersResult:
        changes = {p.name: p.value for p in parameters if p.name in TUNABLE_KEYS}
        if not changes:
            return SetParametersResult(successful=True)
        old = current()
        try:
            new = RobotParameters.from_flat({**old.to_flat(), **changes})
            changed = retune(new)
        except (ParameterError, ValueError) as error:
            node.get_logger().warning(f"parameter change refused: {error}")
            return SetParametersResult(successful=False, reason=str(error))
        before, after = old.to_flat(), new.to_flat()
        node.get_logger().info("retuned " + ", ".join(f"{name} {before[name]:g} -> {after[name]:g}"
                                                      for name in changed))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)


def values_text(params: RobotParameters, attributes) -> str:
    """'kp=4 kd=4 ...': some parameters' current values, for /diagnostics."""
    return " ".join(f"{name}={getattr(params, name):g}" for name in attributes)


def declare(node: Node, name: str, default, description: str, low: float | None = None,
            high: float | None = None):
    """Declare one node-specific parameter with a description (and a range for numbers); returns its value.

    A float parameter also takes an integer (`-p command_timeout_s:=2`), as a float. A value of
    another type or out of range raises ParameterError naming the parameter and what it accepts.
    """
    is_float = isinstance(default, float)
    descriptor = ParameterDescriptor(description=description, dynamic_typing=is_float)
    if low is not None and high is not None:
        descriptor.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)]
    kind = ("a number" if is_float else "an integer" if isinstance(default, int) and not isinstance(default, bool)
            else f"a {type(default).__name__}")
    expected = f"{kind} in [{low}, {high}]" if low is not None and high is not None else kind
    try:
        value = node.declare_parameter(name, default, descriptor).value
    except (InvalidParameterValueException, InvalidParameterTypeException) as error:
        raise ParameterError(f"parameter '{name}' refused: expected {expected} ({error})") from error
    if is_float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f"parameter '{name}' = {value!r} refused: expected {expected}")
        value = float(value)
    if low is not None and high is not None and not (low <= value <= high):
        raise ParameterError(f"parameter '{name}' = {value!r} is out of range; expected {expected}")
    return value


def control_qos(latest_only: bool) -> QoSProfile:
    """The critical path's subscription QoS: LATEST_CONTROL_QOS for a free-running loop, else CONTROL_QOS."""
    return LATEST_CONTROL_QOS if latest_only else CONTROL_QOS


def declare_latest_only(node: Node) -> bool:
    """A controller's `lockstep` parameter: False keeps only the newest input (`control_qos`)."""
    return not declare(node, "lockstep", True, "true: the state source waits for each step's answer, every "
                       "input is taken in turn; false (a free-running simulator, vehicles): only the newest input is "
                       "kept, so a controller that fell behind skips the backlog instead of answering old states")


def declare_measurement_gap(node: Node) -> float:
    """A controller's `max_measurement_gap_s` (fpr_control.controllers.measurement_clock)."""
    return declare(node, "max_measurement_gap_s", DEFAULT_MEASUREMENT_GAP_S, "longest interval between two "
                   "measurements (by their stamps) the observers and filters integrate over; after a longer one (a "
                   "stall) they hold and start again from the next measurement (counted on /diagnostics)",
                   0.001, 10.0)


def refuse_unknown_parameters(node: Node) -> None:
    """ParameterError naming every parameter given to the node (file or -p) that it does not declare.

    The shared keys (PARAMETER_SCHEMA) pass: the `/**` block reaches every node, also those that
    do not use it. rclpy's own `qos_overrides.*` pass too. Call it once every parameter is declared.
    """
    given = [name for name in node._parameter_overrides if not name.startswith("qos_overrides.")]
    declared = node.list_parameters([], 0).names
    refuse_unknown_keys(given, [*declared, *PARAMETER_SCHEMA], f"parameters of node '{node.get_name()}'")


def parameter_files(args) -> list[str]:
    """The `--params-file` paths of a ROS command line (inside `--ros-args`, as rcl reads them)."""
    files, inside = [], False
    tokens = list(args)
    for position, token in enumerate(tokens):
        if token == "--ros-args":
            inside = True
        elif token == "--":
            inside = False
        elif inside and token == "--params-file" and position + 1 < len(tokens):
            files.append(tokens[position + 1])
    return files


def check_parameter_files(args) -> None:
    """ParameterError in one line naming a `--params-file` that does not exist, cannot be read or is not YAML."""
    for path in parameter_files(args):
        try:
            with open(path, encoding="utf-8") as stream:
                yaml.safe_load(stream)
        except (OSError, UnicodeDecodeError, yaml.YAMLError) as error:
            reason = " ".join(str(getattr(error, "strerror", None) or error).split())
            raise ParameterError(f"cannot read parameter file {path}: {reason}") from error


def init_ros(args, program: str) -> bool:
    """rclpy.init (our signal handling), after checking the parameter files; False, with one line on stderr, if
    the command line cannot be used (rcl's own parse error is caught too: it parses YAML more strictly)."""
    try:
        check_parameter_files(sys.argv if args is None else args)
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except (ParameterError, rclpy_implementation.RCLError) as error:
        print(f"{program}: refusing to start: {' '.join(str(error).split())}", file=sys.stderr)
        return False
    return True


INPUT_LIMIT = 1e6  # larger magnitudes in a state, setpoint or command are refused as implausible


def finite_vector(values, length: int, what: str) -> np.ndarray:
    """The message field as a float array, or ValueError saying why it was refused.

    One compiled pass on the hot path (it runs for every control message): NaN fails the
    comparison, so finite and within INPUT_LIMIT is one check; the reason is worked out only for a
    refused field.
    """
    array = np.asarray(values, dtype=float)
    if array.shape != (length,):
        raise ValueError(f"{what} has {array.size} values, expected {length}")
    if not within_magnitude(array, INPUT_LIMIT):
        if not np.all(np.isfinite(array)):
            raise ValueError(f"{what} holds NaN or infinite values")
        raise ValueError(f"{what} holds values beyond {INPUT_LIMIT:g}")
    return array


def finite_rows(block: np.ndarray, names) -> None:
    """ValueError naming the first row of `block` (one message field each) that finite_vector refuses:
    one compiled pass over the whole block when every field passes."""
    if not within_magnitude(block, INPUT_LIMIT):
        for row, name in zip(block, names):
            finite_vector(row, len(row), name)


def finite_xyz(x: float, y: float, z: float, what: str) -> np.ndarray:
    """A Vector3's components as a float array, or ValueError (finite_vector's check, without a numpy round trip)."""
    if not (-INPUT_LIMIT <= x <= INPUT_LIMIT and -INPUT_LIMIT <= y <= INPUT_LIMIT and -INPUT_LIMIT <= z <= INPUT_LIMIT):
        return finite_vector((x, y, z), 3, what)  # raises, with the reason
    return np.array((x, y, z))


class Diagnostics:
    """Counts rejected inputs and publishes one DiagnosticStatus per node at a low rate."""

    def __init__(self, node: Node, name: str, extra=None, period_s: float = 1.0) -> None:
        self.node = node
        self.name = name
        self.extra = extra or (lambda: ())  # callable -> iterable of (key, value) added to every status
        self.publisher = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self.rejected = 0
        self.last_rejection = ""
        self.problems: dict[str, str] = {}  # key -> message, cleared when resolved
        self._loop_count = 0
        self._loop_started = time.monotonic()
        self.timer = node.create_timer(period_s, self.publish)

    def reject(self, what: str, error: Exception) -> None:
        """Count and log (throttled) a refused input; the node keeps running."""
        self.rejected += 1
        self.last_rejection = f"{what}: {error}"
        self.node.get_logger().warning(f"rejected {what}: {error}", throttle_duration_sec=1.0)

    def loop_tick(self) -> None:
        self._loop_count += 1

    def problem(self, key: str, message: str | None) -> None:
        if message is None:
            self.problems.pop(key, None)
        elif self.problems.get(key) != message:
            self.problems[key] = message
            self.node.get_logger().error(message)

    def publish(self) -> None:
        now = time.monotonic()
        rate = self._loop_count / max(now - self._loop_started, 1e-9)
        self._loop_count, self._loop_started = 0, now
        level = DiagnosticStatus.ERROR if self.problems else (DiagnosticStatus.WARN if self.rejected else
                                                              DiagnosticStatus.OK)
        message = "; ".join(self.problems.values()) or (f"{self.rejected} inputs rejected, last: "
                                                        f"{self.last_rejection}" if self.rejected else "ok")
        values = [KeyValue(key="loop_rate_hz", value=f"{rate:.1f}"),
                  KeyValue(key="rejected_inputs", value=str(self.rejected))]
        values += [KeyValue(key=key, value=str(value)) for key, value in self.extra()]
        status = DiagnosticStatus(level=level, name=self.name, message=message,
                                  hardware_id=self.node.get_fully_qualified_name(), values=values)
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.node.get_clock().now().to_msg()
        self.publisher.publish(array)


def make_executor():
    """rclpy's EventsExecutor (C++, several times less overhead per message than the Python executors;
    experimental in Jazzy) where present, else the SingleThreadedExecutor."""
    try:
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    except ImportError:
        return SingleThreadedExecutor()


SHUTDOWN_GRACE_S = 5.0  # below fpr-launch's default SIGINT grace (10 s)
RUN_FAILED_EXIT = 3  # the exit status of a node whose run failed (`node.failure`)
RUN_FAILURE_LINGER_S = 0.3  # a failed node spins this long before it exits, so that its last messages go out
RUN_CHECK_PERIOD_S = 0.05  # how often the spin loop looks at rclpy.ok() and the nodes' refusals


def run_node(node_class, refusals: tuple[type[Exception], ...] = (ParameterError,), args=None,
             background=None) -> int:
    """Build and spin one node; a configuration error (`refusals`) exits 2 with one clear line, before any output.

    A node that finds a reason to refuse only once it runs, but before it publishes (e.g. another
    simulator discovered late), sets `node.refusal` to it: the node stops the same way, exit 2.
    A node whose run failed (the simulator's plant refused to step) sets `node.failure` to why: the
    process spins RUN_FAILURE_LINGER_S more (its last messages go out), then exits RUN_FAILED_EXIT.

    SIGINT and SIGTERM only raise a flag that the spin loop checks between callbacks: rclpy's own
    handlers shut the context down at once, in the middle of whatever callback is running, which
    then fails on an invalid context (exit 1 instead of a clean 0). `background(node)` may return
    further executors (with their nodes added) to spin in daemon threads, e.g. for blocking services.
    A teardown (rclpy, DDS) still running SHUTDOWN_GRACE_S after the signal is cut short by
    faulthandler's watchdog, a C thread that needs no GIL (a hang there may hold it): the process
    prints every thread's traceback on stderr, to show where it hung, and exits 1, rather than
    wait for a launcher's SIGKILL.
    """
    return run_nodes(lambda: [node_class()], node_class.__name__, refusals, args, background)


def run_nodes(build, program: str, refusals: tuple[type[Exception], ...] = (ParameterError,), args=None,
              background=None) -> int:
    """run_node for several nodes of one process (a composed executable) on one executor.

    build() returns the nodes, in start order; a refusal by any of them stops all of them (exit 2),
    before any publishes. `background` is called with the first node.
    """
    if not init_ros(args, program):
        return 2
    stop = _stop_flag_on_signals()
    try:
        nodes = build()
    except refusals as error:
        print(f"{program}: refusing to start: {error}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor = make_executor()
    for node in nodes:
        executor.add_node(node)
    extra = list(background(nodes[0])) if background else []
    threads = [threading.Thread(target=_spin_quietly, args=(other,), daemon=True) for other in extra]
    for thread in threads:
        thread.start()
    try:
        return _spin_until_stopped(executor, nodes, program, stop)
    finally:
        for node in nodes:
            executor.remove_node(node)
            node.destroy_node()  # first: a node may have to stop output (a link, a stream) before anything else
        for other in extra:
            other.shutdown(timeout_sec=1.0)
        for thread in threads:
            thread.join(timeout=2.0)
        rclpy.try_shutdown()


def _stop_flag_on_signals() -> threading.Event:
    """An event that SIGINT and SIGTERM set (run_node's docstring), arming the teardown watchdog."""
    stop = threading.Event()

    def on_signal(*_) -> None:
        if not stop.is_set():
            stop.set()
            faulthandler.dump_traceback_later(SHUTDOWN_GRACE_S, exit=True)

    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, on_signal)
    return stop


def _spin_until_stopped(executor, nodes: list, program: str, stop: threading.Event) -> int:
    """Spin until `stop`, a ROS shutdown, a node's refusal (2) or failure (RUN_FAILED_EXIT, once it lingered)."""
    next_check = 0.0
    failed_at = None
    try:
        while not stop.is_set():
            executor.spin_once(timeout_sec=RUN_CHECK_PERIOD_S if failed_at else 0.2)
            now = time.monotonic()
            if now < next_check:  # the checks below cost a few us: not after each of 7+ callbacks per step
                continue
            next_check = now + RUN_CHECK_PERIOD_S
            if not rclpy.ok():
                break
            refusal = next((node.refusal for node in nodes if getattr(node, "refusal", None)), None)
            if refusal:  # found while starting, before the node published anything (it waits for the start)
                print(f"{program}: refusing to start: {refusal}", file=sys.stderr)
                return 2
            failure = next((node.failure for node in nodes if getattr(node, "failure", None)), None)
            if failure and failed_at is None:
                failed_at = now
            elif failure and now - failed_at >= RUN_FAILURE_LINGER_S:
                print(f"{program}: {failure}", file=sys.stderr)
                return RUN_FAILED_EXIT
    except ExternalShutdownException:
        pass
    return 0


def _spin_quietly(executor) -> None:
    try:
        executor.spin()
    except ExternalShutdownException:
        pass
    except Exception as error:  # reported; the main node keeps running
        print(f"background executor stopped: {error!r}", file=sys.stderr)
