"""The simulator node: integrates the plant at the control rate and publishes state, poses, markers and /clock.

A thin ROS shell (parameters, topics, timers) around `fpr_sim.loop.simulator_core.SimulatorCore`, which
holds the plant and decides everything below without ROS.

Only the critical path runs at the control rate: the measured state /fpr/state goes out every
step. The ground truth goes out every `truth_every_steps` steps, /clock and the drones' states
every `telemetry_every_steps` steps (both also at the last step of a `max_steps` run), poses and
markers at their own lower rates (all 100 Hz or less by default). A recorder that evaluates a run
asks for /fpr/plant_log (`plant_log_steps`): every step's truth and the inputs integrated from it,
a block of steps per message, so every step is recorded at a fraction of the message rate.
Lockstep (default): the state of step k goes out, and the plant integrates to k + 1 only once the
three commands answering step k are in, so a run is the same on a loaded machine as on an idle one.
Commands missing after `resend_after_s` (a message lost, or a reader that matched late at the
start) make the state of step k go out again, quietly (counted on
diagnostics); missing after `command_timeout_s` they are reported (log and diagnostics), and the
state keeps being re-sent, so a restarted controller picks up where the loop stopped; the simulator
never integrates on missing commands. The plant, its noise and
drag come from the shared parameters, with the keys of `plant_params_file` (a partial override: the
true world where it differs from the controllers' model) replaced for the simulator only. Free-running mode
(`lockstep: false`): once the controllers listen and every drone has answered the first state (re-sent
every simulator_core.FIRST_COMMAND_RESEND_S until then), a wall timer steps the plant on each drone's newest command
(held until a newer one comes; `fpr_control.interface.lockstep.HeldCommands`); diagnostics report the
achieved step rate, the deadlines missed (timer periods skipped), the steps on a held command and
the command ages. After
`max_steps` steps (either mode) the plant holds at that step and /clock is re-sent every
simulator_core.HELD_CLOCK_PERIOD_S at the held time, so a reader that matched late still learns where it stopped.

The true world's scene (`scene`: a scene file or the name of a shipped one, fpr_sim/config/scenes/; empty by
default) is the plant's alone: a missing or malformed file refuses the start (exit 2, naming the key). It goes
out once, latched, when the run starts (the controllers connected), as markers (/fpr/scene_markers,
`fpr_sim.nodes.scene_markers`), with the static TF platform -> tool where tf2_msgs is installed. When the
tool can touch it, the true contact wrench of the step integrated from step k (every `truth_every_steps`
steps, stamped with step k: the in-process RunRecord.contact_wrench row k) goes out on
/fpr/contact_wrench_truth, a WrenchStamped in the tool frame (`fpr_control.interface.wrench_messages`),
and the plant log carries it for every step.

Faults: a second simulator refuses to start when another node already publishes the suite's
state (checked for `peer_check_s` after start). A reset to a state beyond the limits of
`fpr_control.interface.state_limits` is refused with the reason, and an integration step that would leave
them is not taken (the state is kept, the fault is on /diagnostics as an ERROR), so no state beyond
them is ever published. A reset moves the step counter `fpr_control.interface.lockstep.RESET_STEP_GAP`
steps ahead and, as the start does, sends its first state twice: the controllers see a new
sequence, clear what they hold, and answers computed before the reset can never be integrated.
"""
from __future__ import annotations

import array
import sys
import time

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from fpr_msgs.msg import DroneCommand, DroneState, PlantLog, RobotState
from fpr_msgs.srv import ResetSimulation
from geometry_msgs.msg import Point, PoseStamped, WrenchStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import Marker, MarkerArray

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import ParameterError, load_plant_overrides, plant_parameters
from fpr_control.interface.ros_interface import (CONTACT_WRENCH_TOPIC, CONTROL_QOS, LATCHED_QOS, MARKERS_TOPIC,
                                                 PLANT_LOG_TOPIC, PLATFORM_POSE_TOPIC, RESET_SERVICE, RUN_FAILURE_QOS,
                                                 RUN_FAILURE_TOPIC, SCENE_MARKERS_TOPIC, STATE_TOPIC, STATUS_TOPIC,
                                                 TELEMETRY_QOS, TRUTH_TOPIC, Diagnostics, declare,
                                                 declare_robot_parameters, drone_topic, finite_vector, finite_xyz,
                                                 refuse_unknown_parameters, run_node)
from fpr_control.interface.scene_messages import (ACTUAL_PATH_TOPIC, DEFAULT_PATH_LENGTH, TF_STATIC_TOPIC, TF_TOPIC,
                                                  PathAccumulator, SceneTransforms)
from fpr_control.interface.wrench_messages import tool_rotation, wrench_in_frame, wrench_stamped
from fpr_control.maths.kinematics import leg_directions
from fpr_control.maths.rotations import bryant_rotation
from fpr_control.maths.trajectory import Mission, MissionError

from fpr_sim.loop.simulator_core import LockstepTiming, OutputSchedule, SimulatorCore, StepOutcome
from fpr_sim.nodes.scene_markers import scene_marker_array
from fpr_sim.plant.scene import load_scene
from fpr_sim.view.scene_shapes import scene_shapes


_NO_ROWS = array.array("d")  # the plant log's contact column when the plant cannot touch anything


def set_stamp(stamp: Time, step: int, rate_hz: float) -> Time:
    """Write the simulation time of `step`, step / rate to the nearest nanosecond (no drift at a rate that does
    not divide 1e9), into an existing Time message (no message built per step)."""
    stamp.sec, stamp.nanosec = divmod(round(step * 1e9 / rate_hz), 1_000_000_000)
    return stamp


class SimulatorNode(Node):
    def __init__(self, **node_options) -> None:
        super().__init__("simulator", **node_options)
        self.params = declare_robot_parameters(self)
        core_options, mission_file, path_length, plant_file, peer_check = self.declare_own_parameters()
        self.declare_plant_parameters()
        refuse_unknown_parameters(self)
        self.refuse_a_second_simulator(peer_check)
        # From here on self.params is the true world's; the controllers keep the shared parameters.
        self.params = plant_parameters(self.params, load_plant_overrides(plant_file) if plant_file else None)
        mission = Mission.from_yaml(mission_file or config_path("mission_paper.yaml"))
        self.core = SimulatorCore(self.params, mission, send_plant_log=self.publish_plant_log,
                                  integrate=self.integrate, now=time.monotonic(), **core_options)
        self.plant = self.core.plant
        self.refusal = ""  # set while starting: run_node stops the node, exit 2
        radial, _ = leg_directions(self.params)
        self.attachments = self.params.platform_radius * radial
        self.create_topics(path_length)
        self.create_messages()
        lockstep = self.core.lockstep
        if lockstep:
            self.create_timer(0.05, self.watchdog)
        else:
            self.create_timer(self.params.dt, self.free_running_step)
        self.get_logger().info(f"simulator ready: {'lockstep' if lockstep else 'free-running'} at "
                               f"{self.params.control_rate_hz:g} Hz, noise amplitude {self.params.noise_amplitude:g}, "
                               f"drag {list(self.params.drag)} kg/s")

    # The core's state as the node's, read by tests and by run_node (failure).
    @property
    def state(self) -> np.ndarray:
        return self.core.state

    @property
    def step(self) -> int:
        return self.core.step

    @property
    def steps_taken(self) -> int:
        return self.core.steps_taken

    @property
    def held(self) -> bool:
        return self.core.held

    @property
    def failure(self) -> str:
        return self.core.failure

    def create_topics(self, path_length: int) -> None:
        """Publishers, the command subscriptions, the reset service and the diagnostics."""
        self.state_publisher = self.create_publisher(RobotState, STATE_TOPIC, CONTROL_QOS)
        self.truth_publisher = self.create_publisher(RobotState, TRUTH_TOPIC, TELEMETRY_QOS)
        self.plant_log_publisher = (self.create_publisher(PlantLog, PLANT_LOG_TOPIC, TELEMETRY_QOS)
                                    if self.core.plant_log is not None else None)
        self.drone_publishers = [self.create_publisher(DroneState, drone_topic(i, "state"), TELEMETRY_QOS)
                                 for i in (1, 2, 3)]
        self.pose_publishers = [self.create_publisher(PoseStamped, PLATFORM_POSE_TOPIC, 10)] + [
            self.create_publisher(PoseStamped, drone_topic(i, "pose"), 10) for i in (1, 2, 3)]
        self.marker_publisher = self.create_publisher(MarkerArray, MARKERS_TOPIC, 10)
        self.clock_publisher = self.create_publisher(Clock, "/clock", 10)
        self.failure_publisher = self.create_publisher(DiagnosticStatus, RUN_FAILURE_TOPIC, RUN_FAILURE_QOS)
        # RViz / Foxglove: TF where tf2_msgs is installed (a full ROS install), the path the platform flew.
        self.transforms = SceneTransforms()
        self.tf_publisher = (self.create_publisher(self.transforms.message_type, TF_TOPIC, 100)
                             if self.transforms.available else None)
        self.actual_path = PathAccumulator(path_length)
        self.path_publisher = self.create_publisher(Path, ACTUAL_PATH_TOPIC, 10)
        self.scene_publisher = self.create_publisher(MarkerArray, SCENE_MARKERS_TOPIC, LATCHED_QOS)
        self.tf_static_publisher = (self.create_publisher(self.transforms.message_type, TF_STATIC_TOPIC, LATCHED_QOS)
                                    if self.transforms.available else None)
        self.contact_publisher = (self.create_publisher(WrenchStamped, CONTACT_WRENCH_TOPIC, TELEMETRY_QOS)
                                  if self.core.plant.can_touch else None)
        for index in (1, 2, 3):
            self.create_subscription(DroneCommand, drone_topic(index, "command"),
                                     lambda message, i=index: self.on_command(i, message), CONTROL_QOS)
        self.create_service(ResetSimulation, RESET_SERVICE, self.on_reset)
        self.diagnostics = Diagnostics(self, "fpr simulator", extra=self.core.diagnostic_values)

    def create_messages(self) -> None:
        """The messages each step fills in and publishes again (no message built per step)."""
        self._plant_log_message = PlantLog()
        self._plant_log_message.header.frame_id = "world"
        self._measured = RobotState()
        self._measured.header.frame_id = "world"
        self._truth = RobotState()
        self._truth.header.frame_id = "world"
        self._clock_message = Clock()
        self._contact_message = WrenchStamped()
        self._drone_messages = [DroneState(drone_index=i) for i in (1, 2, 3)]
        self._markers: MarkerArray | None = None  # scene_markers builds it once
        self._pose_messages = [PoseStamped() for _ in self.pose_publishers]
        for pose in self._pose_messages:
            pose.header.frame_id = "world"

    def declare_own_parameters(self) -> tuple:
        """Declare the simulator's own parameters; returns the core's keyword arguments and the values only the
        constructor uses (mission_file, path_length, plant_params_file, peer_check_s)."""
        lockstep = declare(self, "lockstep", True, "true: wait for the three commands of each step "
                           "before integrating; false: free-running on a wall timer")
        seed = declare(self, "seed", 0, "measurement-noise seed", 0, 2**32 - 1)
        mission_file = declare(self, "mission_file", "", "mission YAML whose start is the initial configuration "
                               "(empty: fpr_control/config/mission_paper.yaml)")
        timing = self.declare_lockstep_timing()
        schedule, plant_log_steps = self.declare_output_rates()
        path_length = declare(self, "path_length", DEFAULT_PATH_LENGTH, "poses kept in the path", 1, 100000)
        max_steps = declare(self, "max_steps", 0, "stop stepping after N steps and hold there, /clock "
                            "re-sent at the held time (0: never)", 0, 10**12)
        self.min_truth_subscribers = declare(self, "min_truth_subscribers", 0, "lockstep starts only once this "
                                             "many subscribers listen to the ground truth (a recorder), so that "
                                             "a recording holds step 0", 0, 100)
        self.min_status_subscribers = declare(self, "min_status_subscribers", 0, "lockstep starts only once this "
                                              f"many nodes listen to {STATUS_TOPIC} (fpr-launch's monitor, so that "
                                              "a stop after a simulated duration comes on time)", 0, 100)

        plant_file = declare(self, "plant_params_file", "", "partial parameter file whose keys (masses, inertias, "
                             "geometry, joint offset, drag, noise) replace the shared ones for the plant only "
                             "(empty: the plant is the controllers' model)")
        peer_check = declare(self, "peer_check_s", 1.0, "seconds to look for another node publishing the suite's "
                             "state before starting (0: do not look)", 0.0, 30.0)
        scene = declare(self, "scene", "", "what the tool touches, the true world's: a scene YAML file or the name "
                        "of a shipped one (empty, wall, hole; fpr_sim/config/scenes/; empty: nothing)")
        core_options = dict(seed=seed, lockstep=lockstep, max_steps=max_steps, plant_log_steps=plant_log_steps,
                            timing=timing, schedule=schedule, scene=load_scene(scene) if scene else None)
        return core_options, mission_file, path_length, plant_file, peer_check

    def declare_lockstep_timing(self) -> LockstepTiming:
        command_timeout = declare(self, "command_timeout_s", 1.0, "lockstep: seconds without the commands "
                                  "of a step before it is reported (ERROR on diagnostics)", 0.01, 60.0)
        startup_grace = declare(self, "startup_grace_s", 5.0, "lockstep: seconds the first step may wait for "
                                "its commands before it is reported (the controllers' links to each other "
                                "may still be matching when the simulator sees them all)", 0.0, 600.0)
        resend_after = declare(self, "resend_after_s", 0.1, "lockstep: seconds without the commands of a "
                               "step before its state is re-sent (quietly: a lost message, or a reader that "
                               "matched late)", 0.01, 60.0)
        return LockstepTiming(resend_after_s=resend_after, command_timeout_s=command_timeout,
                              startup_grace_s=startup_grace)

    def declare_output_rates(self) -> tuple[OutputSchedule, int]:
        """Every how many steps each output goes out, and the plant log's block length (0: no plant log)."""
        truth_every = declare(self, "truth_every_steps", 10, f"publish the ground truth {TRUTH_TOPIC} every N "
                              "steps (a recorder that evaluates a run reads every step from the plant log)",
                              1, 100000)
        telemetry_every = declare(self, "telemetry_every_steps", 10, "publish /clock and the drone states every "
                                  "N steps", 1, 100000)
        plant_log_steps = declare(self, "plant_log_steps", 0, f"publish {PLANT_LOG_TOPIC} (every step's truth "
                                  "and inputs) once per N steps (0: not at all; a recorder that evaluates a "
                                  "run asks for it)", 0, 100000)
        pose_every = declare(self, "pose_every_steps", 10, "publish poses every N steps", 1, 100000)
        marker_every = declare(self, "marker_every_steps", 50, "publish RViz markers every N steps", 1, 100000)
        path_every = declare(self, "path_every_steps", 200, f"add the platform's pose to {ACTUAL_PATH_TOPIC} "
                             "and publish it every N steps", 1, 100000)
        schedule = OutputSchedule(truth_every=truth_every, telemetry_every=telemetry_every, pose_every=pose_every,
                                  path_every=path_every, marker_every=marker_every)
        return schedule, plant_log_steps

    def refuse_a_second_simulator(self, seconds: float) -> None:
        """ParameterError if, within `seconds`, another node is seen publishing the state or the ground truth."""
        deadline = time.monotonic() + seconds
        while True:
            others = self.other_state_publishers(own_publishers=False)
            if others:
                raise ParameterError(others)
            if time.monotonic() >= deadline:
                return
            time.sleep(0.05)

    def other_state_publishers(self, own_publishers: bool = True) -> str:
        """'' or why this simulator must not run: the other node(s) publishing the suite's state (a second
        simulator has the same name, so this node's own publisher, once it exists, is taken out by count)."""
        others = set()
        for topic in (STATE_TOPIC, TRUTH_TOPIC):
            names = sorted(f"{info.node_namespace.rstrip('/')}/{info.node_name}"
                           if "_UNKNOWN_" not in info.node_name else "a node not yet named by discovery"
                           for info in self.get_publishers_info_by_topic(topic))
            if own_publishers and self.get_fully_qualified_name() in names:
                names.remove(self.get_fully_qualified_name())
            others.update(names)
        if not others:
            return ""
        return (f"{', '.join(sorted(others))} already publish(es) {STATE_TOPIC} or {TRUTH_TOPIC} on this ROS "
                "domain: one simulator per domain (stop it, or use another ROS_DOMAIN_ID)")

    # ------------------------------------------------------------------ stepping
    def announce_state(self) -> None:
        """Publish the state of a new sequence (start, reset) twice, so the controllers follow it at once; its
        telemetry goes out too, whatever the step (a reset's first state is the state it was asked for)."""
        self.core.sequence_start = True
        self.publish_state()
        self.resend_state()

    def publish_state(self) -> None:
        """The measured state of this step (every step), and what else the core's schedule says is due."""
        core = self.core
        step = core.step
        measured_q, measured_rate = core.measure()  # one draw per step, telemetry or not
        measured = self._measured
        header_stamp = set_stamp(measured.header.stamp, step, self.params.control_rate_hz)
        measured.step, measured.q, measured.q_dot = step, measured_q, measured_rate
        self.state_publisher.publish(measured)  # first: the passive controller is on the critical path
        truth_due, telemetry_due, poses_due, path_due, markers_due = core.schedule.due(step, core.telemetry_forced())
        if truth_due:
            truth = self._truth
            truth.header.stamp, truth.step = header_stamp, step
            truth.q, truth.q_dot = core.paper_state()
            self.truth_publisher.publish(truth)
        if telemetry_due:
            self.publish_telemetry(measured_q, measured_rate)
        if poses_due or path_due or markers_due:
            self.publish_scene(core.plant.ground_truth(core.state), header_stamp, poses_due, path_due, markers_due)
        core.timer.sent(time.monotonic())

    def publish_scene(self, truth, header_stamp: Time, poses: bool, path: bool, markers: bool) -> None:
        """The poses (and TF), the path and the markers of the ground truth `truth`, those that are due."""
        if poses:
            self.publish_poses(truth, header_stamp)
            if self.tf_publisher is not None:
                self.tf_publisher.publish(self.transforms.build(header_stamp, truth.platform_position,
                                                                truth.platform_rotation, truth.drone_positions,
                                                                truth.drone_rotations))
        if path:
            self.path_publisher.publish(self.actual_path.append(header_stamp, truth.platform_position,
                                                                truth.platform_rotation))
        if markers:
            self.publish_markers(truth, header_stamp)

    def publish_telemetry(self, measured_q: np.ndarray, measured_rate: np.ndarray) -> None:
        """/clock and the drones' states as a sensor would see them (from the measured coordinates)."""
        header_stamp = self._measured.header.stamp
        positions, velocities = self.core.drone_motion(measured_q, measured_rate)
        step = self.core.step
        for index, (publisher, message) in enumerate(zip(self.drone_publishers, self._drone_messages)):
            message.header.stamp = header_stamp
            message.step = step
            message.eta = measured_q[9 + 3 * index:12 + 3 * index]
            message.eta_dot = measured_rate[9 + 3 * index:12 + 3 * index]
            message.position.x, message.position.y, message.position.z = positions[index].tolist()
            message.velocity.x, message.velocity.y, message.velocity.z = velocities[index].tolist()
            publisher.publish(message)
        self._clock_message.clock = header_stamp
        self.clock_publisher.publish(self._clock_message)

    def resend_state(self) -> None:
        """Publish the state of this step again, the same message (no new noise draw), for a lost one."""
        self.state_publisher.publish(self._measured)
        self.core.timer.sent_at = time.monotonic()

    # Extension hooks (fpr_sim.nodes.px4_sim_node): a plant driven by something other than the commands.
    def declare_plant_parameters(self) -> None:
        """Declare a subclass's own parameters (called before unknown parameters are refused)."""

    def integrate(self) -> bool:
        """The core's `integrate`: self.core.state one step into self.core.next_state; False: the plant is held,
        the same step is published and answered again. Raises PlantError or ValueError (state kept)."""
        return self.core.integrate_commands()

    def advance(self) -> bool:
        """Let the core take the step; False if the run ended (then reported)."""
        outcome = self.core.advance()
        if outcome is StepOutcome.REFUSED:
            self.report_failure()
            return False
        self.diagnostics.problem("plant", None)
        self.diagnostics.problem("lockstep", None)
        if outcome is StepOutcome.TAKEN:
            self.diagnostics.loop_tick()
            if self.contact_publisher is not None and self.core.contact_step % self.core.schedule.truth_every == 0:
                self.publish_contact_wrench()
        return True

    def publish_contact_wrench(self) -> None:
        """The true contact wrench of the step just taken, in the tool frame at the state it was taken from."""
        core = self.core
        rotation = tool_rotation(bryant_rotation(core.contact_coordinates[3:6]), self.params.tool_tip_orientation)
        message = self._contact_message
        wrench_stamped(set_stamp(message.header.stamp, core.contact_step, self.params.control_rate_hz),
                       wrench_in_frame(core.contact, rotation), message=message)
        self.contact_publisher.publish(message)

    def publish_scene_once(self) -> None:
        """The true scene's markers and the static platform -> tool transform, latched: sent once, at the start."""
        stamp = Time()
        self.scene_publisher.publish(scene_marker_array(scene_shapes(self.core.plant.scene), stamp))
        if self.tf_static_publisher is not None:
            self.tf_static_publisher.publish(self.transforms.static(stamp, self.params.tool_tip_position,
                                                                    self.params.tool_tip_orientation))

    def report_failure(self) -> None:
        """The run ended (the core's `failure`): the log, /diagnostics (ERROR) and RUN_FAILURE_TOPIC (latched: the
        passive controller aborts its mission with it); the node steps no more and its process exits with
        RUN_FAILED_EXIT (run_node), so a launcher stops the stack with a non-zero exit."""
        failure = self.core.failure
        self.get_logger().error(failure)
        self.diagnostics.problem("plant", failure)
        self.diagnostics.publish()
        status = DiagnosticStatus(level=DiagnosticStatus.ERROR, name="fpr simulator", message=failure,
                                  values=[KeyValue(key="step", value=str(self.core.step))])
        self.failure_publisher.publish(status)

    def publish_plant_log(self, first: int, count: int, columns: dict) -> None:
        """The core's `send_plant_log`: one PlantLog of `count` rows from step `first`."""
        message = self._plant_log_message
        set_stamp(message.header.stamp, first + count - 1, self.params.control_rate_hz)
        message.first_step, message.count = first, count
        message.q, message.q_dot = columns["q"], columns["q_dot"]
        message.thrust, message.torque = columns["thrust"], columns["torque"]
        message.eta_desired = columns["eta_desired"]
        message.contact_wrench = columns.get("contact_wrench", _NO_ROWS)
        self.plant_log_publisher.publish(message)

    def on_command(self, index: int, message: DroneCommand) -> None:
        try:
            if message.drone_index != index:
                raise ValueError(f"drone_index {message.drone_index} on the topic of drone {index}")
            torque = finite_xyz(message.torque.x, message.torque.y, message.torque.z, "torque")
            complete = self.core.offer_command(index, message.step, message.thrust, torque, message.eta_desired)
        except ValueError as error:
            self.diagnostics.reject(f"command of drone {index}", error)
            return
        if complete and self.advance():
            self.publish_state()

    def resend_held_clock(self, now: float) -> None:
        """While held, /clock at the held time every HELD_CLOCK_PERIOD_S (its last step's went out once only)."""
        if self.core.timer.held_clock_due(now):
            self.clock_publisher.publish(self._clock_message)

    def watchdog(self) -> None:
        """Lockstep: start once the controllers listen; re-send and report a step whose commands are late."""
        core = self.core
        if core.failure:
            return
        if not core.start_gate.started:
            if self.ready_to_start():
                self.announce_state()
            return
        now = time.monotonic()
        if core.held:
            self.resend_held_clock(now)
            return
        if not core.timer.resend_due(now):
            return
        lateness = core.timer.lateness(now, core.step, core.steps_taken == 0, core.answers.missing)
        if lateness:
            self.diagnostics.problem("lockstep", lateness)
        core.timer.resends += 1
        self.resend_state()

    def ready_to_start(self) -> bool:
        """Whether the controllers listen and answer (either mode starts only then: a real robot does not take off
        before its controllers run); starts, and says so, once they have for SETTLE_S."""
        # Discovery may show another simulator only now, on a loaded machine: refuse before publishing.
        self.refusal = self.other_state_publishers()
        if self.refusal:
            return False
        # The critical path: state -> passive controller -> setpoints -> attitude controllers -> commands.
        connected = (self.state_publisher.get_subscription_count() > 0
                     and all(self.count_subscribers(drone_topic(i, "setpoint")) > 0 for i in (1, 2, 3))
                     and self.truth_publisher.get_subscription_count() >= self.min_truth_subscribers
                     and self.count_subscribers(STATUS_TOPIC) >= self.min_status_subscribers
                     and all(self.count_publishers(drone_topic(i, "command")) > 0 for i in (1, 2, 3)))
        gate = self.core.start_gate
        was_started = gate.started
        if gate.update(connected, time.monotonic()) and not was_started:
            self.get_logger().info(f"controllers connected; starting {'lockstep' if self.core.lockstep else 'to step'}")
            self.publish_scene_once()   # here, not before: a simulator refused above publishes nothing
        return gate.started

    def free_running_step(self) -> None:
        """One wall-timer tick: publish this step's state, integrate on each drone's newest command (held until
        a newer one comes, as an actuator holds its input; `HeldCommands`)."""
        now = time.monotonic()
        core = self.core
        if core.failure:
            return
        if not core.start_gate.started:
            if self.ready_to_start():
                core.sequence_start = True  # the first state's telemetry goes out
                self.publish_state()
            return
        if not core.held_commands.complete:  # a robot waits on the ground for every drone's first command
            if core.timer.first_command_resend_due(now):
                self.resend_state()
            return
        if core.held:
            self.resend_held_clock(now)
            return
        core.free_running.tick(now)
        self.publish_state()
        step = core.step
        if self.advance():
            core.held_commands.step_integrated(step)
            if core.held:
                self.publish_state()  # the held step's state and telemetry, once

    # ------------------------------------------------------------------ services and visualisation
    def on_reset(self, request: ResetSimulation.Request, response: ResetSimulation.Response):
        try:
            if self.core.failure:
                raise ValueError(self.core.failure)
            if request.use_initial:
                q, q_dot = self.core.initial
            else:
                q, q_dot = finite_vector(request.q, 18, "q"), finite_vector(request.q_dot, 18, "q_dot")
            self.core.reset(q, q_dot)
        except ValueError as error:
            response.success, response.message = False, f"reset refused: {error}"
            self.diagnostics.reject("reset", error)
            return response
        self.actual_path.clear()
        self.diagnostics.problem("plant", None)
        response.success, response.message = True, f"state reset at step {self.core.step}"
        self.get_logger().info(response.message)
        if self.core.lockstep and self.core.start_gate.started:
            self.announce_state()
        return response

    def publish_poses(self, truth, header_stamp: Time) -> None:
        positions = [truth.platform_position, *truth.drone_positions]
        quaternions = [truth.platform_quaternion(), *truth.drone_quaternions()]
        for publisher, pose, position, quaternion in zip(self.pose_publishers, self._pose_messages, positions,
                                                         quaternions):
            pose.header.stamp = header_stamp
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = position.tolist()
            (pose.pose.orientation.x, pose.pose.orientation.y, pose.pose.orientation.z,
             pose.pose.orientation.w) = quaternion.tolist()
            publisher.publish(pose)

    def publish_markers(self, truth, header_stamp: Time) -> None:
        self.marker_publisher.publish(self.scene_markers(truth, header_stamp))

    def scene_markers(self, truth, header_stamp: Time) -> MarkerArray:
        """The platform's outline, the legs and the drones of `truth` as RViz markers: one message, built at the first
        call, whose points and poses each call moves (building a Marker costs tens of us)."""
        if self._markers is None:
            platform = Marker(ns="platform", id=0, type=Marker.LINE_STRIP, action=Marker.ADD)
            platform.points = [Point() for _ in range(len(self.attachments) + 1)]  # a closed outline
            platform.scale.x = 0.02
            platform.color.r, platform.color.a = 0.9, 1.0
            legs = Marker(ns="legs", id=1, type=Marker.LINE_LIST, action=Marker.ADD)
            legs.points = [Point() for _ in range(2 * len(self.attachments))]  # joint, leg tip of each leg
            legs.scale.x = 0.015
            legs.color.g = legs.color.b = 0.7
            legs.color.a = 1.0
            markers = [platform, legs]
            for index in range(3):
                drone = Marker(ns="drones", id=2 + index, type=Marker.CUBE, action=Marker.ADD)
                drone.scale.x = drone.scale.y = 0.35
                drone.scale.z = 0.05
                drone.color.b, drone.color.a = 0.9, 0.8
                markers.append(drone)
            for marker in markers:
                marker.header.frame_id = "world"
            self._markers = MarkerArray(markers=markers)
        platform, legs, *drones = self._markers.markers
        joints = truth.platform_position + self.attachments @ truth.platform_rotation.T
        for point, position in zip(platform.points, (*joints, joints[0])):
            point.x, point.y, point.z = position.tolist()
        for point, position in zip(legs.points, (p for pair in zip(joints, truth.joint_positions) for p in pair)):
            point.x, point.y, point.z = position.tolist()
        for drone, position, quaternion in zip(drones, truth.drone_positions, truth.drone_quaternions()):
            drone.pose.position.x, drone.pose.position.y, drone.pose.position.z = position.tolist()
            (drone.pose.orientation.x, drone.pose.orientation.y, drone.pose.orientation.z,
             drone.pose.orientation.w) = quaternion.tolist()
        for marker in self._markers.markers:
            marker.header.stamp = header_stamp
        return self._markers


def main(args=None) -> int:
    return run_node(SimulatorNode, (ParameterError, MissionError, FileNotFoundError), args)


if __name__ == "__main__":
    sys.exit(main())
