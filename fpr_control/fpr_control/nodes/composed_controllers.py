"""The controller nodes several to a process: the `attitude_controllers` and `controllers` executables.

Each node is the same class a separate process runs (the passive controller, the attitude controller
of drone N in namespace /droneN), spun on one executor: a message between two of them never leaves
the process, and one process fewer wakes per step. A parameter file configures each node through its
own section (`/passive_controller:`, `/droneN/attitude_controller:`) or all of them through `/**:`;
`-p` applies to every node of the process.

`controllers` (the passive controller and the three attitude controllers) is the process of the
stack's `composed` layout: of the layouts that keep the simulator in a process of its own it is the
fastest, because the setpoint hop stays inside it (docs/architecture.md, "Performance").
"""
from __future__ import annotations

import sys

from rclpy.parameter import Parameter

from fpr_control.nodes.attitude_controller_node import AttitudeControllerNode
from fpr_control.common.parameters import ParameterError
from fpr_control.nodes.passive_controller_node import PassiveControllerNode
from fpr_control.interface.ros_interface import run_nodes
from fpr_control.maths.trajectory import MissionError

CONTROLLER_REFUSALS = (ParameterError, MissionError, FileNotFoundError)  # the passive controller's: a bad mission


def attitude_controller_nodes() -> list[AttitudeControllerNode]:
    """The three attitude controllers, /droneN/attitude_controller with drone_index N."""
    return [AttitudeControllerNode(namespace=f"/drone{index}",
                                   parameter_overrides=[Parameter("drone_index", value=index)])
            for index in (1, 2, 3)]


def controller_nodes() -> list:
    """The passive controller, then the three attitude controllers."""
    return [PassiveControllerNode(), *attitude_controller_nodes()]


def main_attitude_controllers(args=None) -> int:
    """`attitude_controllers`: the three attitude controllers in one process."""
    return run_nodes(attitude_controller_nodes, "attitude_controllers", (ParameterError,), args)


def main_controllers(args=None) -> int:
    """`controllers`: the passive controller and the three attitude controllers in one process."""
    return run_nodes(controller_nodes, "controllers", CONTROLLER_REFUSALS, args)


if __name__ == "__main__":
    sys.exit(main_controllers())
