"""Attitude-controller node for one drone: answers each setpoint of a step with u1 and tau for that step.

Started three times with `drone_index` 1, 2, 3 (in namespaces /drone1.. /drone3), or three in one
process (`fpr_control.nodes.composed_controllers`). Its one input is the passive controller's
AttitudeSetpoint, which carries the drone's measured angles and rates of the same state, so the node
wakes once per step and never pairs a setpoint with a state of another step; when setpoints stop
coming it stops commanding.
Setpoints are taken in sequence only (`fpr_control.interface.lockstep.StepSequence`): a forged or far-ahead
step is dropped and counted; a repeated step is answered with the same command again (a re-send
after a loss); a confirmed new sequence (a restarted or reset simulator) clears the controller's
observer.
"""
from __future__ import annotations

import sys

import numpy as np
from fpr_msgs.msg import AttitudeSetpoint, DroneCommand
from rclpy.node import Node

from fpr_control.controllers.attitude_controller import AttitudeController
from fpr_control.interface.lockstep import StepSequence, Verdict
from fpr_control.controllers.measurement_clock import MeasurementClock, stamp_nanoseconds
from fpr_control.common.parameters import ParameterError
from fpr_control.interface.ros_interface import (CONTROL_QOS, Diagnostics, accept_live_tuning, control_qos, declare,
                            declare_latest_only, declare_measurement_gap, declare_robot_parameters, drone_topic,
                            finite_rows, refuse_unknown_parameters, run_node, values_text)


# The tunable gains this node uses, shown on /diagnostics.
GAINS = ("smc_lambda", "smc_ks", "smc_eps", "attitude_observer_gain", "attitude_observer_limit")

SETPOINT_FIELDS = ("thrust_world", "eta", "eta_dot", "eta_ddot", "measured_eta", "measured_eta_dot")


class AttitudeControllerNode(Node):
    def __init__(self, **node_options) -> None:
        super().__init__("attitude_controller", **node_options)
        self.params = declare_robot_parameters(self)
        self.index = declare(self, "drone_index", 1, "which drone (1, 2 or 3) this controller flies", 1, 3)
        self.clock = MeasurementClock(self.params.dt, declare_measurement_gap(self))
        latest_only = declare_latest_only(self)
        refuse_unknown_parameters(self)
        self.controller = AttitudeController(self.params, drones=1)
        accept_live_tuning(self, lambda: self.params, self.retune)
        self.setpoints = StepSequence()
        self.answered: int | None = None
        self.publisher = self.create_publisher(DroneCommand, drone_topic(self.index, "command"), CONTROL_QOS)
        self.create_subscription(AttitudeSetpoint, drone_topic(self.index, "setpoint"), self.on_setpoint,
                                 control_qos(latest_only))
        self.diagnostics = Diagnostics(self, f"fpr attitude controller {self.index}",
                                       extra=lambda: (
                                           ("last_step", -1 if self.answered is None else self.answered),
                                           ("setpoints_out_of_sequence", self.setpoints.dropped),
                                           ("resynchronisations", self.setpoints.resyncs),
                                           ("stamps_not_advancing", self.clock.repeated),
                                           ("measurement_gaps", self.clock.gaps),
                                           ("disturbance_estimate",
                                            [round(v, 3) for v in self.controller.disturbance[0].tolist()]),
                                           ("disturbance_clamped", bool(self.controller.disturbance_clamped[0])),
                                           ("gains", values_text(self.params, GAINS))))
        self.command = DroneCommand(drone_index=self.index)
        # A setpoint's fields as rows (SETPOINT_FIELDS), filled in place: one finite check per message, and
        # rows 0-3 are the (4, 1, 3) stack of t^d, eta^d, eta_dot^d, eta_ddot^d update_stacked takes.
        self._inputs = np.empty((len(SETPOINT_FIELDS), 3))
        self._setpoint_stack = self._inputs[:4].reshape(4, 1, 3)

    def on_setpoint(self, message: AttitudeSetpoint) -> None:
        inputs = self._inputs
        try:
            if message.drone_index != self.index:
                raise ValueError(f"drone_index {message.drone_index}, expected {self.index}")
            thrust = message.thrust_world
            inputs[0] = thrust.x, thrust.y, thrust.z
            inputs[1], inputs[2], inputs[3] = message.eta, message.eta_dot, message.eta_ddot
            inputs[4], inputs[5] = message.measured_eta, message.measured_eta_dot
            finite_rows(inputs, SETPOINT_FIELDS)
        except ValueError as error:
            self.diagnostics.reject("setpoint", error)
            return
        verdict = self.setpoints.classify(message.step)
        if verdict in (Verdict.OLD, Verdict.JUMP):
            self.diagnostics.reject("setpoint", ValueError(self.setpoints.explain(verdict, message.step)))
            return
        if verdict is Verdict.REPEAT:
            if self.answered == message.step:
                self.publisher.publish(self.command)  # re-sent after a timeout: the command may have been lost
            return
        if verdict is Verdict.RESYNC:
            self.controller.reset()
            self.clock.reset()
            self.get_logger().warning(f"the state source restarted or was reset (now step {message.step}); "
                                      "controller reset")
        dt = self.clock.elapsed(stamp_nanoseconds(message.header.stamp))
        thrust, torque = self.controller.update_stacked(inputs[4:5], inputs[5:6], self._setpoint_stack, dt)
        self.diagnostics.problem(
            "disturbance",
            (
                f"attitude disturbance estimate at its bound control.attitude_observer_limit = "
                f"{self.params.attitude_observer_limit:g} rad/s^2"
            )
            if self.controller.drone_disturbance_clamped()
            else None,
        )
        command = self.command
        command.header.stamp = message.header.stamp
        command.step = message.step
        command.thrust = float(thrust[0])
        command.torque.x, command.torque.y, command.torque.z = torque[0].tolist()
        command.eta_desired[:] = inputs[1]  # copies: the buffer is the next setpoint's
        command.eta_dot_desired[:] = inputs[2]
        command.saturated = message.saturated
        self.answered = message.step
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
