"""State-estimator node (`state_estimator`): the robot's full state from the platform pose and the drones' telemetry.

A thin shell around `state_estimator.StateEstimator` (the maths and its conventions are documented there).

Inputs (all subscribed BEST_EFFORT, which also receives from RELIABLE publishers such as the bridge):
- the platform, parameter `platform_source`:
  'pose'     -> geometry_msgs/PoseStamped on `platform_topic` (motion capture; rates by finite differences
                of successive poses),
  'odometry' -> nav_msgs/Odometry on `platform_topic` (pose in the world; twist in child_frame_id, the
                platform frame F_p, as nav_msgs specifies: linear velocity rotated to the world here).
- each drone N = 1..3, parameter `drone_source`:
  'state'    -> fpr_msgs/DroneState on /droneN/<drone_topic> (default telemetry/state, what the MAVLink
                bridge publishes: position, velocity, eta, eta_dot),
  'pose'     -> geometry_msgs/PoseStamped on /droneN/<drone_topic> (default telemetry/pose; velocity and
                body rates by finite differences).
Output: fpr_msgs/RobotState on `output_topic` (default /fpr/state; set another one to run beside the
simulator and compare), one per platform sample, stamped with the platform sample's time; step counts
the published estimates.

Nothing is published (and the reason is counted and shown on /diagnostics) while a drone has not been
heard, a drone sample is more than `max_drone_age_s` away from the platform sample, the rates are not yet
known (the first finite-difference sample), an input is malformed (NaN, not a rotation, gimbal lock), or
-- unless `publish_inconsistent` -- the measurements contradict the rigid geometry (leg-length or
out-of-plane residual above `leg_length_tolerance_m`, or a tip velocity the leg cannot produce above
`velocity_tolerance_m_s`). The controllers then see no fresh state and stop commanding rather than act on
a wrong one. The residuals of every estimate are on /diagnostics as the consistency check.
"""
from __future__ import annotations

import math
import sys

import numpy as np
from fpr_msgs.msg import DroneState, RobotState
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from fpr_control.common.parameters import ParameterError, RobotParameters
from fpr_control.interface.ros_interface import (CONTROL_QOS, PLATFORM_POSE_TOPIC, STATE_TOPIC, Diagnostics, declare,
                            declare_robot_parameters, drone_topic, refuse_unknown_parameters, run_node)
from fpr_control.maths.rotations import angular_velocity_matrix, bryant_rotation
from fpr_control.controllers.state_estimator import (
    DroneMeasurement,
    EstimatorInputError,
    PlatformMeasurement,
    PoseDifferentiator,
    StateEstimator,
    rotation_from_quaternion,
)

SENSOR_QOS = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST, depth=5,
                        durability=DurabilityPolicy.VOLATILE)
PLATFORM_SOURCES = ("pose", "odometry")
DRONE_SOURCES = ("state", "pose")
_DEFAULT_DRONE_TOPICS = {"state": "telemetry/state", "pose": "telemetry/pose"}


def _seconds(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def _choice(node: Node, name: str, default: str, choices: tuple[str, ...], description: str) -> str:
    value = declare(node, name, default, f"{description}; one of {', '.join(choices)}")
    if value not in choices:
        raise ParameterError(f"parameter '{name}' = {value!r}: expected one of {', '.join(choices)}")
    return value


class StateEstimatorNode(Node):
    def __init__(self, **node_options) -> None:
        super().__init__("state_estimator", **node_options)
        self.params: RobotParameters = declare_robot_parameters(self)
        self.platform_source = _choice(self, "platform_source", "pose", PLATFORM_SOURCES,
                                       "platform measurement: PoseStamped (motion capture) or nav_msgs/Odometry")
        platform_topic = declare(self, "platform_topic", PLATFORM_POSE_TOPIC, "topic of the platform measurement")
        self.drone_source = _choice(self, "drone_source", "state", DRONE_SOURCES,
                                    "drone measurements: fpr_msgs/DroneState or PoseStamped")
        drone_topic_name = declare(self, "drone_topic", "", "per-drone topic under /droneN/ ('' = "
                                   "telemetry/state for drone_source 'state', telemetry/pose for 'pose')")
        drone_topic_name = drone_topic_name or _DEFAULT_DRONE_TOPICS[self.drone_source]
        output_topic = declare(self, "output_topic", STATE_TOPIC, "where the estimated RobotState goes")
        self.frame_id = declare(self, "frame_id", "world", "frame_id of the published state")
        tolerance = declare(self, "leg_length_tolerance_m", 0.05, "largest accepted leg-length and out-of-plane "
                            "residual of a drone position (m)", 1e-6, 1.0)
        velocity_tolerance = declare(self, "velocity_tolerance_m_s", 0.5, "largest accepted tip velocity that "
                                     "the leg cannot produce (m/s)", 1e-6, 100.0)
        self.max_age_s = declare(self, "max_drone_age_s", 0.1, "largest accepted time between a drone sample "
                                 "and the platform sample it is combined with (s)", 1e-4, 10.0)
        max_gap_s = declare(self, "max_rate_gap_s", 0.5, "finite differences over a longer gap are not used (s)",
                            1e-3, 10.0)
        self.publish_inconsistent = declare(self, "publish_inconsistent", False, "publish estimates that fail "
                                            "the consistency check too (they are always reported)")
        for name, value in (("platform_topic", platform_topic), ("output_topic", output_topic),
                            ("frame_id", self.frame_id)):
            if not isinstance(value, str) or not value:
                raise ParameterError(f"parameter '{name}' = {value!r}: expected a non-empty string")
        refuse_unknown_parameters(self)

        self.estimator = StateEstimator(self.params, leg_length_tolerance_m=tolerance,
                                        velocity_tolerance_m_s=velocity_tolerance)
        self.platform_rates = PoseDifferentiator(max_gap_s)
        self.drone_rates = [PoseDifferentiator(max_gap_s) for _ in range(3)]
        self.drones: list[tuple[float, DroneMeasurement] | None] = [None, None, None]
        self.step = 0
        self.skipped: dict[str, int] = {}
        self.inconsistent = 0
        self.last_estimate = None
        self.publisher = self.create_publisher(RobotState, output_topic, CONTROL_QOS)
        if self.platform_source == "pose":
            self.create_subscription(PoseStamped, platform_topic, self.on_platform_pose, SENSOR_QOS)
        else:
            self.create_subscription(Odometry, platform_topic, self.on_platform_odometry, SENSOR_QOS)
        for index in (1, 2, 3):
            topic = drone_topic(index, drone_topic_name)
            if self.drone_source == "state":
                self.create_subscription(DroneState, topic, lambda m, i=index: self.on_drone_state(i, m), SENSOR_QOS)
            else:
                self.create_subscription(PoseStamped, topic, lambda m, i=index: self.on_drone_pose(i, m), SENSOR_QOS)
        self.diagnostics = Diagnostics(self, "fpr state estimator", extra=self._diagnostic_values)
        self._message = RobotState()
        self._message.header.frame_id = self.frame_id
        self.get_logger().info(f"state estimator: platform {self.platform_source} on {platform_topic}, drones "
                               f"{self.drone_source} on /droneN/{drone_topic_name}, publishing {output_topic}")

    # ------------------------------------------------------------------ drones
    def on_drone_state(self, index: int, message: DroneState) -> None:
        try:
            if message.drone_index != index:
                raise EstimatorInputError(f"drone_index {message.drone_index} on drone {index}'s topic")
            eta = np.asarray(message.eta, dtype=float)
            eta_dot = np.asarray(message.eta_dot, dtype=float)
            values = np.array([message.position.x, message.position.y, message.position.z, message.velocity.x,
                               message.velocity.y, message.velocity.z, *eta, *eta_dot])
            if values.shape != (12,) or not np.all(np.isfinite(values)):
                raise EstimatorInputError("non-finite or missing values")
            measurement = DroneMeasurement(position=values[0:3], rotation=bryant_rotation(eta), velocity=values[3:6],
                                           body_rates=angular_velocity_matrix(eta) @ eta_dot)
        except (EstimatorInputError, ValueError) as error:
            self.diagnostics.reject(f"drone {index} state", error)
            return
        self.drones[index - 1] = (_seconds(message.header.stamp), measurement)

    def on_drone_pose(self, index: int, message: PoseStamped) -> None:
        try:
            position, rotation = self._pose(message.pose)
        except (EstimatorInputError, ValueError) as error:
            self.diagnostics.reject(f"drone {index} pose", error)
            return
        stamp = _seconds(message.header.stamp)
        rates = self.drone_rates[index - 1].update(stamp, position, rotation)
        velocity, omega = rates if rates is not None else (None, None)
        self.drones[index - 1] = (stamp, DroneMeasurement(position=position, rotation=rotation, velocity=velocity,
                                                          body_rates=omega))

    # ------------------------------------------------------------------ platform
    @staticmethod
    def _pose(pose) -> tuple[np.ndarray, np.ndarray]:
        position = np.array([pose.position.x, pose.position.y, pose.position.z], dtype=float)
        if not np.all(np.isfinite(position)):
            raise EstimatorInputError("position holds NaN or infinite values")
        o = pose.orientation
        return position, rotation_from_quaternion(o.x, o.y, o.z, o.w)

    def on_platform_pose(self, message: PoseStamped) -> None:
        try:
            position, rotation = self._pose(message.pose)
        except (EstimatorInputError, ValueError) as error:
            self.diagnostics.reject("platform pose", error)
            return
        stamp = _seconds(message.header.stamp)
        rates = self.platform_rates.update(stamp, position, rotation)
        velocity, omega = rates if rates is not None else (None, None)
        self.publish_estimate(message.header.stamp, PlatformMeasurement(position, rotation, velocity, omega))

    def on_platform_odometry(self, message: Odometry) -> None:
        try:
            position, rotation = self._pose(message.pose.pose)
            twist = message.twist.twist
            velocity_body = np.array([twist.linear.x, twist.linear.y, twist.linear.z], dtype=float)
            omega = np.array([twist.angular.x, twist.angular.y, twist.angular.z], dtype=float)
            if not np.all(np.isfinite(velocity_body)) or not np.all(np.isfinite(omega)):
                raise EstimatorInputError("twist holds NaN or infinite values")
        except (EstimatorInputError, ValueError) as error:
            self.diagnostics.reject("platform odometry", error)
            return
        # nav_msgs/Odometry: the twist is in child_frame_id, the platform frame F_p.
        self.publish_estimate(message.header.stamp,
                              PlatformMeasurement(position, rotation, rotation @ velocity_body, omega))

    # ------------------------------------------------------------------ output
    def _skip(self, reason: str) -> None:
        self.skipped[reason] = self.skipped.get(reason, 0) + 1

    def publish_estimate(self, header_stamp, platform: PlatformMeasurement) -> None:
        stamp = _seconds(header_stamp)
        drones = []
        for index, entry in enumerate(self.drones, start=1):
            if entry is None:
                self._skip(f"drone {index} not heard yet")
                self.diagnostics.problem("drones", f"no measurement from drone {index} yet")
                return
            if abs(stamp - entry[0]) > self.max_age_s:
                self._skip(f"drone {index} sample too old")
                self.diagnostics.problem("drones", f"drone {index} sample {stamp - entry[0]:+.3f} s from the "
                                                   f"platform's (max_drone_age_s {self.max_age_s:g})")
                return
            drones.append(entry[1])
        self.diagnostics.problem("drones", None)
        try:
            estimate = self.estimator.estimate(platform, drones)
        except (EstimatorInputError, ValueError) as error:
            self.diagnostics.reject("measurements", error)
            return
        self.last_estimate = estimate
        if not estimate.rates_known:
            self._skip("rates not known yet")
            return
        if not estimate.consistent:
            self.inconsistent += 1
            self.diagnostics.problem("consistency", "inconsistent measurements: " + "; ".join(estimate.problems))
            if not self.publish_inconsistent:
                return
        else:
            self.diagnostics.problem("consistency", None)
        message = self._message
        message.header.stamp = header_stamp
        message.step = self.step
        message.q = estimate.q.tolist()
        message.q_dot = estimate.q_dot.tolist()
        self.publisher.publish(message)
        self.step += 1
        self.diagnostics.loop_tick()

    def _diagnostic_values(self):
        values = [("published", self.step), ("inconsistent", self.inconsistent)]
        values += [(f"skipped: {reason}", count) for reason, count in sorted(self.skipped.items())]
        estimate = self.last_estimate
        if estimate is not None:
            for i in range(3):
                values.append((f"leg{i + 1}_length_residual_m", f"{estimate.leg_length_residual[i]:+.5f}"))
                values.append((f"leg{i + 1}_plane_residual_m", f"{estimate.leg_plane_residual[i]:+.5f}"))
                values.append((f"leg{i + 1}_velocity_residual_m_s", f"{estimate.velocity_residual[i]:.5f}"))
            values.append(("consistent", estimate.consistent))
            values.append(("worst_geometry_residual_m",
                           f"{estimate.worst_geometry_residual:.5f}" if math.isfinite(
                               estimate.worst_geometry_residual) else "nan"))
        return values


def main(args=None) -> int:
    return run_node(StateEstimatorNode, (ParameterError,), args)


if __name__ == "__main__":
    sys.exit(main())
