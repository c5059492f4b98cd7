"""The whole stack as nodes of one process on one executor: the fastest lockstep configuration on a small machine.

The nodes are the same classes as the separate processes' (simulator, passive controller, three
attitude controllers), constructed with their namespaces and spun by
one EventsExecutor, so messages stay in the process's DDS participant and no process switch sits
between two hops. `fpr_stack` (`fpr-launch --layout single`) is that process as an executable,
configured like any ROS process of several nodes: a parameter file with a section per node.
"""
from __future__ import annotations

from fpr_control.nodes.composed_controllers import CONTROLLER_REFUSALS, controller_nodes
from fpr_control.interface.ros_interface import run_nodes
from fpr_sim.nodes.simulator_node import SimulatorNode


def build_nodes() -> list:
    """The five nodes, in start order (the simulator last); their parameters come from the process's files."""
    return [*controller_nodes(), SimulatorNode()]


def main_stack(args=None) -> int:
    """`fpr_stack`: the simulator, the passive controller and the three attitude controllers in this process."""
    return run_nodes(build_nodes, "fpr_stack", CONTROLLER_REFUSALS, args)
