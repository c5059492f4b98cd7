"""Attitude-controller node for one drone: pairs its state and setpoint of the same step, publishes u1 and tau.

Started three times with `drone_index` 1, 2, 3 (in namespaces /drone1.. /drone3). It answers a
step only when it holds both the drone's state and the passive controller's setpoint of that
same step, so it never acts on an old setpoint; when either stops coming it stops commanding.
Steps are taken in sequence only (`fpr_control.lockstep.StepPairing`): a forged or far-ahead step on
either input is dropped and counted; a confirmed new sequence of states (a restarted or reset
simulator) clears the controller's observer and what it paired.
"""
from __future__ import annotations

import sys

import numpy as np
from fpr_msgs.msg import AttitudeSetpoint, DroneCommand, DroneState
from rclpy.node import Node

from .attitude_controller import AttitudeController
from .lockstep import StepPairing
from .parameters import ParameterError
from .ros_interface import (CONTROL_QOS, Diagnostics, accept_live_tuning, declare, declare_robot_parameters,
                            drone_topic, finite_vector, refuse_unknown_parameters, run_node, values_text)


# The tunable gains this node uses, shown on /diagnostics.
GAINS = ("smc_lambda", "smc_ks", "smc_eps", "attitude_observer_gain", "attitude_observer_limit")

class AttitudeControllerNode(Node):
    def __init__(self, **node_options) -> None:
        super().__init__("attitude_controller", **node_options)
        self.params = declare_robot_parameters(self)
        self.index = declare(self, "drone_index", 1, "which drone (1, 2 or 3) this controller flies", 1, 3)
        refuse_unknown_parameters(self)
        self.controller = AttitudeController(self.params, drones=1)
        accept_live_tuning(self, lambda: self.params, self.retune)
        self.pairing = StepPairing()
        self.publisher = self.create_publisher(DroneCommand, drone_topic(self.index, "command"), CONTROL_QOS)
        self.create_subscription(DroneState, drone_topic(self.index, "state"), self.on_state, CONTROL_QOS)
        self.create_subscription(AttitudeSetpoint, drone_topic(self.index, "setpoint"), self.on_setpoint,
                                 CONTROL_QOS)
        self.diagnostics = Diagnostics(self, f"fpr attitude controller {self.index}",
                                       extra=lambda: (
                                           ("last_step", -1 if self.pairing.answered is None else self.pairing.answered),
                                           ("states_out_of_sequence", self.pairing.states.dropped),
                                           ("setpoints_out_of_sequence", self.pairing.setpoints.dropped),
                                           ("resynchronisations", self.pairing.states.resyncs),
                                           ("disturbance_estimate",
                                            [round(v, 3) for v in self.controller.disturbance[0].tolist()]),
                                           ("disturbance_clamped", bool(self.controller.disturbance_clamped[0])),
                                           ("gains", values_text(self.params, GAINS))))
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
        self.act(self.pairing.offer_state(message.step, (eta, eta_dot)), "drone state", message.step,
                 self.pairing.states)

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
        self.act(self.pairing.offer_setpoint(message.step, message), "setpoint", message.step,
                 self.pairing.setpoints)

    def act(self, outcome: tuple, what: str, step: int, sequence) -> None:
        """Carry out what the pairing decided for one message."""
        if self.pairing.resynchronised:
            self.pairing.resynchronised = False
            self.controller.reset()
            self.get_logger().warning(f"the state source restarted or was reset (now step {step}); controller reset")
        if outcome[0] == "drop":
            self.diagnostics.reject(what, ValueError(sequence.explain(outcome[1], step)))
        elif outcome[0] == "repeat":
            self.publisher.publish(self.command)  # re-sent after a timeout: the command may have been lost
        elif outcome[0] == "answer":
            self.answer(*outcome[1], outcome[2])

    def answer(self, eta: np.ndarray, eta_dot: np.ndarray, setpoint: AttitudeSetpoint) -> None:
        step = setpoint.step
        thrust_world = np.array([setpoint.thrust_world.x, setpoint.thrust_world.y, setpoint.thrust_world.z])
        thrust, torque = self.controller.update(eta, eta_dot, thrust_world, np.asarray(setpoint.eta),
                                                np.asarray(setpoint.eta_dot), np.asarray(setpoint.eta_ddot))
        self.diagnostics.problem("disturbance", (
            f"attitude disturbance estimate at its bound control.attitude_observer_limit = "
            f"{self.params.attitude_observer_limit:g} rad/s^2") if self.controller.disturbance_clamped[0] else None)
        command = self.command
        command.header.stamp = setpoint.header.stamp
        command.step = step
        command.thrust = float(thrust)
        command.torque.x, command.torque.y, command.torque.z = torque.tolist()
        command.eta_desired = setpoint.eta
        command.eta_dot_desired = setpoint.eta_dot
        command.saturated = setpoint.saturated
        self.publisher.publish(command)
        self.diagnostics.loop_tick()


    def retune(self, params) -> list[str]:
        """New gains from `ros2 param set` (ros_interface.accept_live_tuning), used from the next step on."""
        changed = self.controller.retune(params)
        self.params = params
        return changed

def main(args=None) -> int:
    return run_node(AttitudeControllerNode, (ParameterError,), args)


if __name__ == "__main__":
    sys.exit(main())
