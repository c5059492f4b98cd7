"""Passive-architecture controller node: runs the mission on the measured state, publishes the three attitude setpoints.

Missions come from the parameter `mission_file` (started at the first state, so the demo needs
no client) or from the RunMission action. A ROS 2 action cannot attach a reason to a rejection,
so a goal that fails the mission check is accepted and at once aborted, its result's message
giving the reason (segment, time, value); nothing moves. The mission's state, its time (in state
steps, never from a wall clock) and its error statistics are `mission_supervisor.MissionSupervisor`'s.

States are taken in sequence only (`fpr_control.interface.lockstep`): an out-of-sequence step (forged, or
far ahead) is dropped and counted; a confirmed new sequence (a restarted or reset simulator)
clears the controller's filters and observer, ends the mission (a goal in progress is aborted
with the reason) and holds the measured configuration. A goal whose start lies farther than
`goal_start_tolerance` from the measured configuration is refused (as MoveIt refuses a trajectory
whose start deviates from the current state): send `use_current_start` instead.

Besides the setpoints (every step), /fpr/reference and the status go out at lower rates; a recorder
that evaluates tracking errors asks for /fpr/reference_log (`reference_log_steps`): every step's
reference, a block of steps per message. With a tool in its parameters (tool.geometry not none) it publishes its
sensorless contact wrench estimate (the in-process `RunRecord.contact_estimate`) on /fpr/contact_wrench_estimate,
in the tool frame at the measured attitude, every `contact_estimate_every_steps` steps (as the simulator's truth).
"""
from __future__ import annotations

import sys

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from fpr_msgs.action import RunMission
from fpr_msgs.msg import AttitudeSetpoint, ControllerStatus, PassiveReference, ReferenceLog, RobotState
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Path
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.node import Node
from rclpy.task import Future

from fpr_control.common.config_files import config_path
from fpr_control.interface.lockstep import StepSequence, Verdict
from fpr_control.controllers.measurement_clock import MeasurementClock, stamp_nanoseconds
from fpr_control.controllers.contact_mission import ContactSchedule, check_contact_schedule, load_contact_mission
from fpr_control.controllers.contact_monitor import ContactMonitor
from fpr_control.controllers.mission_supervisor import MissionSupervisor
from fpr_control.common.parameters import ParameterError
from fpr_control.controllers.passive_controller import PassiveController
from fpr_control.maths.reduced_model import PASSIVE_COORDINATE_NAMES
from fpr_control.maths.rotations import bryant_rotation
from fpr_control.interface.ros_interface import (
    CONTACT_ESTIMATE_TOPIC,
    CONTROL_QOS,
    MISSION_ACTION,
    REFERENCE_LOG_TOPIC,
    REFERENCE_TOPIC,
    RUN_FAILURE_QOS,
    RUN_FAILURE_TOPIC,
    STATE_TOPIC,
    STATUS_TOPIC,
    TELEMETRY_QOS,
    Diagnostics,
    accept_live_tuning,
    control_qos,
    declare,
    declare_latest_only,
    declare_measurement_gap,
    declare_robot_parameters,
    drone_topic,
    finite_vector,
    refuse_unknown_parameters,
    run_node,
    values_text,
)
from fpr_control.interface.scene_messages import DEFAULT_PATH_LENGTH, DESIRED_PATH_TOPIC, PathAccumulator
from fpr_control.interface.step_log import REFERENCE_LOG_COLUMNS, StepBlock
from fpr_control.interface.wrench_messages import tool_rotation, wrench_in_frame, wrench_stamped
from fpr_control.maths.trajectory import Mission, MissionError, check_mission, concatenate_segments


MISSION_COMPLETED = "mission completed"
NEUTRAL_CONFIGURATION = np.array([0.0] * 6 + [-np.pi / 4] * 3)  # platform level, legs mid-workspace


# The tunable gains this node uses, shown on /diagnostics.
GAINS = ("kp", "kd", "feedback_smoothing", "observer_gain", "observer_limit")

class PassiveControllerNode(Node):
    def __init__(self, **node_options) -> None:
        super().__init__("passive_controller", **node_options)
        self.params = declare_robot_parameters(self)
        mission_file, reference_log_steps = self.declare_own_parameters()
        refuse_unknown_parameters(self)
        mission, contact = self.load_mission(mission_file)
        check_mission(mission, self.params)
        check_contact_schedule(mission, contact, self.params)
        self.controller = PassiveController(self.params, mission, contact=contact if contact.has_contact else None)
        accept_live_tuning(self, lambda: self.params, self.retune)
        self.states = StepSequence()
        self.last_passive = np.zeros(9)
        self.goal_handle = None
        self.goal_done: Future | None = None
        self.run_failure = ""  # why the run ended, if the simulator ended it (on_run_failure)

        self.create_topics(reference_log_steps)
        self._setpoints = [AttitudeSetpoint(drone_index=i) for i in (1, 2, 3)]
        self._reference = PassiveReference()
        self._status = ControllerStatus()

    def declare_own_parameters(self) -> tuple[str, int]:
        """Declare the node's own parameters: rates and tolerances become attributes; the values only the
        constructor uses are returned (mission_file, reference_log_steps)."""
        mission_file = declare(self, "mission_file", "", "mission YAML flown from the first state "
                               "(empty: fpr_control/config/mission_paper.yaml; 'none': wait for an action goal)")
        self.status_every = declare(self, "status_every_steps", 10, "publish ControllerStatus every N steps",
                                    1, 100000)
        self.reference_every = declare(self, "reference_every_steps", 10, f"publish {REFERENCE_TOPIC} every N steps "
                                       "(a recorder that evaluates tracking errors reads every step from the "
                                       "reference log)", 1, 100000)
        reference_log_steps = declare(self, "reference_log_steps", 0, f"publish {REFERENCE_LOG_TOPIC} (every step's "
                                      "reference) once per N steps (0: not at all; a recorder that evaluates "
                                      "tracking errors asks for it)", 0, 100000)
        self.path_every = declare(self, "path_every_steps", 200, f"add the reference's platform pose to "
                                  f"{DESIRED_PATH_TOPIC} and publish it every N steps", 1, 100000)
        self.desired_path = PathAccumulator(declare(self, "path_length", DEFAULT_PATH_LENGTH, "poses kept in the path",
                                                    1, 100000))
        self.estimate_every = declare(self, "contact_estimate_every_steps", 10, f"publish {CONTACT_ESTIMATE_TOPIC} "
                                      "every N steps (only with a tool)", 1, 100000)
        self.feedback_every = declare(self, "feedback_every_steps", 100, "action feedback every N steps", 1, 100000)
        self.start_tolerance = declare(self, "goal_start_tolerance", 0.05, "largest accepted distance (m or rad, "
                                       "per coordinate) between a goal's start and the measured configuration",
                                       0.0, 10.0)
        self.clock = MeasurementClock(self.params.dt, declare_measurement_gap(self))
        self.latest_only = declare_latest_only(self)
        return mission_file, reference_log_steps

    def load_mission(self, mission_file: str) -> tuple[Mission, ContactSchedule]:
        """The mission of `mission_file` and its contact phases, begun (or, for 'none', the neutral hold, idle until
        a goal); sets self.mission, its supervisor."""
        if mission_file == "none":
            # Until a goal comes, hold the configuration of the first state (set in on_state).
            mission = Mission(NEUTRAL_CONFIGURATION, np.zeros((0, 9)), np.zeros(0))
            self.mission = MissionSupervisor(self.params.dt, "idle")
            return mission, ContactSchedule.free(mission)
        mission, contact = load_contact_mission(mission_file or config_path("mission_paper.yaml"))
        self.mission = MissionSupervisor(self.params.dt)
        self.mission.begin(mission.duration, ContactMonitor(self.params, mission.tables.ends, contact.table())
                           if contact.has_contact else None)
        return mission, contact

    def create_topics(self, reference_log_steps: int) -> None:
        """Publishers, subscriptions, the RunMission action server and the diagnostics."""
        self.setpoint_publishers = [self.create_publisher(AttitudeSetpoint, drone_topic(i, "setpoint"), CONTROL_QOS)
                                    for i in (1, 2, 3)]
        self.reference_publisher = self.create_publisher(PassiveReference, REFERENCE_TOPIC, TELEMETRY_QOS)
        self.reference_log = StepBlock(reference_log_steps, REFERENCE_LOG_COLUMNS) if reference_log_steps else None
        self.reference_log_publisher = (self.create_publisher(ReferenceLog, REFERENCE_LOG_TOPIC, TELEMETRY_QOS)
                                        if reference_log_steps else None)
        self._reference_log_message = ReferenceLog()
        self._reference_log_message.header.frame_id = "world"
        self.status_publisher = self.create_publisher(ControllerStatus, STATUS_TOPIC, 10)
        self.path_publisher = self.create_publisher(Path, DESIRED_PATH_TOPIC, 10)
        self.estimate_publisher = (self.create_publisher(WrenchStamped, CONTACT_ESTIMATE_TOPIC, TELEMETRY_QOS)
                                   if self.params.tool_geometry != "none" else None)
        self._estimate_message = WrenchStamped()
        self.create_subscription(RobotState, STATE_TOPIC, self.on_state, control_qos(self.latest_only))
        self.create_subscription(DiagnosticStatus, RUN_FAILURE_TOPIC, self.on_run_failure, RUN_FAILURE_QOS)
        self.action_server = ActionServer(self, RunMission, MISSION_ACTION, execute_callback=self.execute_goal,
                                          goal_callback=lambda goal: GoalResponse.ACCEPT,
                                          cancel_callback=lambda goal: CancelResponse.ACCEPT)
        self.diagnostics = Diagnostics(self, "fpr passive controller", extra=lambda: (
            ("mission_state", self.mission.state), ("singularity_margin",
                                                    f"{self.controller.setpoints.singularity_margin:.3e}"),
            ("thrust_saturated", self.controller.setpoints.saturated.tolist()),
            ("states_out_of_sequence", self.states.dropped), ("resynchronisations", self.states.resyncs),
            ("stamps_not_advancing", self.clock.repeated), ("measurement_gaps", self.clock.gaps),
            ("disturbance_estimate", [round(v, 4) for v in self.controller.setpoints.disturbance.tolist()]),
            ("disturbance_clamped", self.controller.setpoints.disturbance_clamped),
            ("drag_estimate", [round(v, 4) for v in self.controller.setpoints.drag_estimate.ravel().tolist()]),
            ("drag_estimate_projected", self.controller.setpoints.drag_at_bound.ravel().tolist()),
            ("gains", values_text(self.params, GAINS))))

    def on_state(self, message: RobotState) -> None:
        try:
            q = finite_vector(message.q, 18, "q")
            q_dot = finite_vector(message.q_dot, 18, "q_dot")
        except ValueError as error:
            self.diagnostics.reject("robot state", error)
            return
        verdict = self.states.classify(message.step)
        if verdict in (Verdict.OLD, Verdict.JUMP):
            self.diagnostics.reject("robot state", ValueError(self.states.explain(verdict, message.step)))
            return
        if verdict is Verdict.REPEAT:
            # Re-sent by the simulator after a timeout (or held while PX4 boots): a setpoint may have been lost,
            # or a recorder matched late; send the same again, the reference of that step too.
            for publisher, setpoint in zip(self.setpoint_publishers, self._setpoints):
                publisher.publish(setpoint)
            if self._reference.step == message.step:
                self.reference_publisher.publish(self._reference)
            return
        if verdict is Verdict.RESYNC:
            self.resynchronise(message.step, q)
        self.last_passive = q[:9]
        idle = self.mission.state == "idle"
        self.mission.on_state(message.step)
        if idle:
            self.hold_position()
        t = self.mission.mission_time
        out = self.controller.update(t, q, q_dot, self.clock.elapsed(stamp_nanoseconds(message.header.stamp)))
        for index, (publisher, setpoint) in enumerate(zip(self.setpoint_publishers, self._setpoints)):
            setpoint.header.stamp = message.header.stamp
            setpoint.step = message.step
            setpoint.thrust_world.x, setpoint.thrust_world.y, setpoint.thrust_world.z = \
                out.thrust_world[index].tolist()
            setpoint.eta, setpoint.eta_dot, setpoint.eta_ddot = out.eta[index], out.eta_dot[index], \
                out.eta_ddot[index]
            # The drone's own measured angles: the attitude controller needs no second message.
            setpoint.measured_eta = q[9 + 3 * index:12 + 3 * index]
            setpoint.measured_eta_dot = q_dot[9 + 3 * index:12 + 3 * index]
            setpoint.saturated = bool(out.saturated[index])
            setpoint.singularity_margin = out.singularity_margin
            publisher.publish(setpoint)
            if verdict is Verdict.RESYNC:
                publisher.publish(setpoint)  # a new sequence, announced twice: the attitude controller follows at once
        if message.step % self.reference_every == 0:
            self._reference.header.stamp, self._reference.step = message.header.stamp, message.step
            self._reference.q_p, self._reference.q_p_dot, self._reference.q_p_ddot = out.reference
            self.reference_publisher.publish(self._reference)
        if self.reference_log is not None:
            self.log_reference(message, out.reference)
        if self.estimate_publisher is not None and message.step % self.estimate_every == 0:
            self.publish_contact_estimate(message, q)
        if message.step % self.path_every == 0:
            self.path_publisher.publish(self.desired_path.append_coordinates(message.header.stamp, out.reference[0]))
        self.diagnostics.loop_tick()
        self.track(message)

    def on_run_failure(self, status: DiagnosticStatus) -> None:
        """The simulator ended the run (its plant refused to step): a goal in progress is aborted with the reason,
        and so is any goal sent after it."""
        self.run_failure = f"{status.name}: {status.message}"
        self.get_logger().error(f"the run failed: {self.run_failure}")
        if self.goal_done is not None and not self.goal_done.done():
            self.goal_done.set_result(f"aborted: {self.run_failure}")

    def publish_contact_estimate(self, message: RobotState, q: np.ndarray) -> None:
        """This step's contact wrench estimate (world axes) in the tool frame's axes at the measured attitude."""
        try:
            rotation = tool_rotation(bryant_rotation(q[3:6]), self.params.tool_tip_orientation)
            wrench_stamped(message.header.stamp, wrench_in_frame(self.controller.interaction.state[2], rotation),
                           message=self._estimate_message)
        except ValueError as error:   # a non-finite estimate: not sent, said on diagnostics
            self.diagnostics.problem("contact_estimate", f"contact wrench estimate not published: {error}")
            return
        self.diagnostics.problem("contact_estimate", None)
        self.estimate_publisher.publish(self._estimate_message)

    def log_reference(self, message: RobotState, reference) -> None:
        """This step's row of the reference log; the block goes out when full (or first, if a reset came between)."""
        log = self.reference_log
        if not log.continues(message.step):
            self.send_reference_log()
        self._reference_log_message.header.stamp = message.header.stamp  # the last row's
        log.add(message.step, *reference)
        if log.full:
            self.send_reference_log()

    def send_reference_log(self) -> None:
        """Publish the rows the reference log holds (nothing if none), stamped with its last row's step."""
        first, count, columns = self.reference_log.take()
        if count:
            log = self._reference_log_message
            log.first_step, log.count = first, count
            log.q_p, log.q_p_dot, log.q_p_ddot = columns["q_p"], columns["q_p_dot"], columns["q_p_ddot"]
            self.reference_log_publisher.publish(log)

    def resynchronise(self, step: int, q: np.ndarray) -> None:
        """A new sequence of states (the simulator restarted or was reset): start over from this state."""
        reason = (f"the state source restarted or was reset (step {self.mission.last_step} -> {step}); controller "
                  "reset, holding the measured configuration")
        self.get_logger().warning(reason)
        self.controller.reset()
        self.clock.reset()
        self.desired_path.clear()
        self.last_passive = q[:9]
        if self.mission.state != "pending":
            if self.goal_done is not None and not self.goal_done.done():
                self.goal_done.set_result(f"aborted: {reason}")
            self.hold_position()

    def track(self, message: RobotState) -> None:
        out = self.controller.setpoints
        margin_problem = None
        if out.singularity_margin < self.params.singularity_threshold:
            margin_problem = (f"|det A| = {out.singularity_margin:.2e} below {self.params.singularity_threshold:g}: "
                              "near a singularity, thrust demands saturated")
        self.diagnostics.problem("singularity", margin_problem)
        self.diagnostics.problem("disturbance", (
            f"disturbance estimate at its bound control.observer_limit = {self.params.observer_limit:g}: the robot "
            "is far from the controller's model (parameters, a joint offset, a collision?)")
            if out.disturbance_clamped else None)
        self.diagnostics.problem("drag identification", (
            f"an identified drag coefficient held at the top of control.drag_identification_range = "
            f"{list(self.params.drag_identification_range)}: more than drag (a collision, a wrong mass?)")
            if out.drag_at_bound.max() > 0.0 else None)
        mission = self.mission
        mission.on_contact(self.controller.interaction.state[2])   # events on diagnostics while they last
        self.diagnostics.problem("contact", ", ".join(f"{event.kind} since t = {event.start:.3f} s ({event.worst:.2f} "
                                                      "N)" for event in mission.contact.active()) or None
                                 if mission.contact else None)
        if mission.on_answer(out.tracking_error):
            self.get_logger().info(f"mission done at step {message.step}")
            if self.goal_done is not None and not self.goal_done.done():
                self.goal_done.set_result(MISSION_COMPLETED)
        elif mission.state == "running" and self.goal_handle is not None and message.step % self.feedback_every == 0:
            feedback = RunMission.Feedback(progress=mission.mission_time / mission.duration,
                                           mission_time=mission.mission_time,
                                           segment=int(self.controller.mission.segment_index(
                                               mission.mission_time)) + 1,
                                           tracking_error=out.tracking_error)
            self.goal_handle.publish_feedback(feedback)
        if message.step % self.status_every == 0:
            status = self._status
            status.header.stamp, status.step = message.header.stamp, message.step
            status.mission_state, status.mission_time = mission.state, mission.mission_time
            status.singularity_margin = out.singularity_margin
            status.thrust_saturated = [bool(s) for s in out.saturated]
            status.tracking_error = out.tracking_error
            status.disturbance_estimate = out.disturbance
            status.disturbance_clamped = out.disturbance_clamped
            self.status_publisher.publish(status)

    async def execute_goal(self, goal_handle) -> RunMission.Result:
        goal = goal_handle.request
        result = RunMission.Result(coordinate_names=list(PASSIVE_COORDINATE_NAMES))
        try:
            if self.run_failure:
                raise MissionError(f"the run has ended: {self.run_failure}")
            start = self.last_passive if goal.use_current_start else goal.start
            mission = concatenate_segments(start, goal.waypoints, goal.durations)
            check_mission(mission, self.params)
            self.check_start(mission.start)
        except MissionError as error:
            result.success, result.message = False, f"mission rejected: {error}"
            self.get_logger().error(result.message)
            goal_handle.abort()
            return result
        if self.goal_done is not None and not self.goal_done.done():
            self.goal_done.set_result("preempted by a newer goal")
        self.controller.load_mission(mission)
        self.mission.begin(mission.duration)
        self.goal_handle = goal_handle
        self.goal_done = done = Future()
        self.get_logger().info(f"mission accepted: {len(goal.durations)} segments, {mission.duration:.1f} s")
        while not done.done():
            if goal_handle.is_cancel_requested:
                self.hold_position()
                goal_handle.canceled()
                result.success, result.message = False, "canceled; holding the current configuration"
                return result
            await self.sleep(0.05)
        outcome = done.result()
        if self.goal_handle is goal_handle:
            self.goal_handle = None
        result.mean_abs_error = self.mission.mean_abs_error.tolist()
        result.max_abs_error = self.mission.error_max.tolist()
        result.success = outcome == MISSION_COMPLETED
        result.message = outcome
        (goal_handle.succeed if result.success else goal_handle.abort)()
        return result

    def check_start(self, start: np.ndarray) -> None:
        """MissionError unless a state has come and `start` is within goal_start_tolerance of it."""
        if not self.mission.has_state:
            raise MissionError("no measured state yet, so the goal's start cannot be checked; send it once "
                               "/fpr/state flows")
        deviation = np.abs(start - self.last_passive)
        worst = int(np.argmax(deviation))
        if deviation[worst] > self.start_tolerance:
            raise MissionError(f"the goal's start is {deviation[worst]:.3f} (m or rad) from the measured "
                               f"configuration in {PASSIVE_COORDINATE_NAMES[worst]}, beyond goal_start_tolerance "
                               f"{self.start_tolerance:g}; start it at the measured configuration "
                               "(use_current_start) or move there first")

    def hold_position(self) -> None:
        """Replace the mission by holding the last measured configuration."""
        self.controller.load_mission(Mission(self.last_passive.copy(), np.zeros((0, 9)), np.zeros(0)))
        self.mission.hold()
        self.goal_handle = None

    async def sleep(self, seconds: float) -> None:
        future = Future()
        timer = self.create_timer(seconds, lambda: future.set_result(None) if not future.done() else None)
        await future
        self.destroy_timer(timer)


    def retune(self, params) -> list[str]:
        """New gains from `ros2 param set` (ros_interface.accept_live_tuning), used from the next step on."""
        changed = self.controller.retune(params)
        self.params = params
        return changed

def main(args=None) -> int:
    return run_node(PassiveControllerNode, (ParameterError, MissionError, FileNotFoundError), args)


if __name__ == "__main__":
    sys.exit(main())
