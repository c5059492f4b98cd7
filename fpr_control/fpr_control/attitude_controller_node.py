"""Attitude-controller node for one drone: pairs its state and setpoint of the same step, publishes u1 and tau.

Started three times with `drone_index` 1, 2, 3 (in namespaces /drone1.. /drone3). It answers a
step only when it holds both the drone's state and the passive controller's setpoint of that
same step, so it never acts on an old setpoint; when either stops coming it stops commanding.
"""
from __future__ import annotations

import sys

import numpy as np
from fpr_msgs.msg import AttitudeSetpoint, DroneCommand, DroneState
from rclpy.node import Node

from .attitude_controller import AttitudeController
from .parameters import ParameterError
from .ros_interface import CONTROL_QOS, Diagnostics, declare, declare_robot_parameters, run_node, drone_topic, finite_vector


class AttitudeControllerNode(Node):
    def __init__(self, **node_options) -> None:
        super().__init__("attitude_controller", **node_options)
        self.params = declare_robot_parameters(self)
        self.index = declare(self, "drone_index", 1, "which drone (1, 2 or 3) this controller flies", 1, 3)
        self.controller = AttitudeController(self.params, drones=1)
        self.state: tuple[int, np.ndarray, np.ndarray] | None = None
        self.setpoint: tuple[int, AttitudeSetpoint] | None = None
        self.last_answered = -1
        self.publisher = self.create_publisher(DroneCommand, drone_topic(self.index, "command"), CONTROL_QOS)
        self.create_subscription(DroneState, drone_topic(self.index, "state"), self.on_state, CONTROL_QOS)
        self.create_subscription(AttitudeSetpoint, drone_topic(self.index, "setpoint"), self.on_setpoint,
                                 CONTROL_QOS)
        self.diagnostics = Diagnostics(self, f"fpr attitude controller {self.index}",
                                       extra=lambda: (("last_step", self.last_answered),))
        self.command = DroneCommand(drone_index=self.index)

    def on_state(self, message: DroneState) -> None:
        try:
            if message.drone_index != self.index:
                raise ValueError(f"drone_index {message.drone_index}, expected {self.index}")
            eta = finite_vector(message.eta, 3, "eta")
            eta_dot = finite_vector(message.eta_dot, 3, "eta_dot")
        except ValueError as error:
            self.diagnostics.reject("drone state", error)
            return
        if message.step == self.last_answered:
            self.publisher.publish(self.command)  # re-sent after a timeout: the command may have been lost
            return
        if message.step < self.last_answered:
            return
        self.state = (message.step, eta, eta_dot)
        self.try_answer()

    def on_setpoint(self, message: AttitudeSetpoint) -> None:
        try:
            if message.drone_index != self.index:
                raise ValueError(f"drone_index {message.drone_index}, expected {self.index}")
            thrust = message.thrust_world
            finite_vector((thrust.x, thrust.y, thrust.z), 3, "thrust_world")
            for field in ("eta", "eta_dot", "eta_ddot"):
                finite_vector(getattr(message, field), 3, field)
        except ValueError as error:
            self.diagnostics.reject("setpoint", error)
            return
        if message.step == self.last_answered:
            self.publisher.publish(self.command)
            return
        if message.step < self.last_answered:
            return
        self.setpoint = (message.step, message)
        self.try_answer()

    def try_answer(self) -> None:
        if self.state is None or self.setpoint is None or self.state[0] != self.setpoint[0]:
            return
        step, eta, eta_dot = self.state
        setpoint = self.setpoint[1]
        thrust_world = np.array([setpoint.thrust_world.x, setpoint.thrust_world.y, setpoint.thrust_world.z])
        thrust, torque = self.controller.update(eta, eta_dot, thrust_world, np.asarray(setpoint.eta),
                                                np.asarray(setpoint.eta_dot), np.asarray(setpoint.eta_ddot))
        command = self.command
        command.header.stamp = setpoint.header.stamp
        command.step = step
        command.thrust = float(thrust)
        command.torque.x, command.torque.y, command.torque.z = torque.tolist()
        command.eta_desired = setpoint.eta
        command.eta_dot_desired = setpoint.eta_dot
        command.saturated = setpoint.saturated
        self.publisher.publish(command)
        self.last_answered = step
        self.diagnostics.loop_tick()


def main(args=None) -> int:
    return run_node(AttitudeControllerNode, (ParameterError,), args)


if __name__ == "__main__":
    sys.exit(main())
